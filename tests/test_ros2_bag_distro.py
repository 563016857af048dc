"""A ``--log-profile ros2`` bag is written like the rosbag2 of the chosen distro (issue 25):
message definitions, QoS text, type hashes and the ``rosbag2`` metadata record that names it.

Each schema text of the bag is parsed with rosbags' ``get_types_from_msg`` and compared, field by
field and constant by constant (with the constants' types: Humble's ``Log`` levels are
``byte``, Jazzy's ``uint8``), with rosbags' typestore of that distro. What rosbag2 writes is
taken from its sources: Humble's ``rosbag2_storage_mcap`` (``ROS_DISTRO`` metadata, QoS as
integers, no type hash) and Jazzy's (``serialized_metadata`` with ``ros_distro``, QoS enum names,
``topic_type_hash``)."""
import os
import subprocess
import sys

import pytest
import yaml
from mcap.reader import make_reader

from motorik.errors import MotorikError
from motorik.runtime.io.log.metadata import read_metadata
from motorik.runtime.io.ros2 import messages as ros2
from motorik.runtime.service.run_session import run_skill_file

rosbags_typesys = pytest.importorskip("rosbags.typesys")
from rosbags.typesys import Stores, get_typestore, get_types_from_msg  # noqa: E402

STORES = {"humble": Stores.ROS2_HUMBLE, "jazzy": Stores.ROS2_JAZZY, "kilted": Stores.ROS2_KILTED,
          "rolling": Stores.LATEST}
TYPES = (ros2.JOINT_STATE, ros2.TF_MESSAGE, ros2.STRING, ros2.LOG, ros2.CLOCK)
ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
REACH = os.path.join(ROOT, "skills", "reach.yaml")
SEP = "\n" + "=" * 80 + "\n"


def parsed(text: str, ros_type: str) -> dict:
    """Every type of a ros2msg schema text, parsed by rosbags: {type name: (constants, fields)}."""
    root, *deps = text.split(SEP)
    types = dict(get_types_from_msg(root, ros_type))
    for block in deps:
        head, _, body = block.partition("\n")
        assert head.startswith("MSG: "), head
        pkg, name = head[5:].split("/")  # rosbag2's spelling: pkg/Type, as the field names it
        types.update(get_types_from_msg(body, f"{pkg}/msg/{name}"))
    return types


def assert_definitions_are(store_name, texts: dict) -> None:
    """The schema texts, parsed, equal the typestore's definitions field by field, with the
    constants' names, types and values."""
    store = get_typestore(STORES[store_name])
    for ros_type, text in texts.items():
        types = parsed(text, ros_type)
        assert ros_type in types
        for name, (consts, fields) in types.items():
            want_consts, want_fields = store.fielddefs[name]
            assert consts == want_consts, (store_name, name, consts, want_consts)
            assert fields == want_fields, (store_name, name, fields, want_fields)


@pytest.mark.parametrize("distro", ros2.DISTROS)
def test_each_distros_definitions_are_its_typestores(distro):
    texts = {t: ros2.msgdef(t, distro) for t in TYPES}
    assert_definitions_are(distro, texts)
    # rosbag2's layout: a blank line, 80 '=', "MSG: " and the type as its field spells it
    assert all(line.count("/") == 1 for t in texts.values() for line in t.splitlines() if line.startswith("MSG: "))
    assert "string frame_id\n" + SEP + "MSG: builtin_interfaces/Time\n" in texts[ros2.JOINT_STATE]
    const_type = "byte" if distro == "humble" else "uint8"
    assert texts[ros2.LOG].startswith(f"{const_type} DEBUG=10\n")


def test_humble_and_jazzy_logs_are_not_interchangeable():
    """The control: Jazzy's Log text is not Humble's definition, and the other way round."""
    with pytest.raises(AssertionError, match="byte"):
        assert_definitions_are("humble", {ros2.LOG: ros2.msgdef(ros2.LOG, "jazzy")})
    with pytest.raises(AssertionError, match="uint8"):
        assert_definitions_are("jazzy", {ros2.LOG: ros2.msgdef(ros2.LOG, "humble")})
    with pytest.raises(MotorikError, match="ROS 2 distro: 'iron'"):
        ros2.msgdef(ros2.LOG, "iron")


def bag(path) -> tuple:
    """(schema texts by type, channel metadata by topic, metadata records by name) of an MCAP file."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        records = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    schemas = {s.name: s.data.decode() for s in summary.schemas.values()}
    channels = {c.topic: dict(c.metadata) for c in summary.channels.values()}
    return schemas, channels, records


def test_humble_bag_from_the_cli_without_a_mirror(tmp_path):
    """``motorik run --log-profile ros2 --ros2-distro humble`` (no --ros2; the I/O process writes
    the log): Humble's definitions, its rosbag2's QoS integers, no type hash, ROS_DISTRO."""
    log = tmp_path / "humble.mcap"
    out = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", "run", REACH, "--fast", "--duration", "0.05",
                          "--no-bus", "--no-plot", "--log", str(log), "--log-profile", "ros2", "--ros2-distro", "humble"],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert out.returncode == 0, out.stdout + out.stderr
    schemas, channels, records = bag(log)
    assert set(schemas) == set(TYPES)
    assert_definitions_are("humble", schemas)
    assert records["rosbag2"] == {"ROS_DISTRO": "humble"}
    assert read_metadata(log)["ros2_distro"] == "humble"
    for topic, meta in channels.items():
        assert "topic_type_hash" not in meta, topic
        (qos,) = yaml.safe_load(meta["offered_qos_profiles"])
        # Humble's player reads these with .as<int>(): every enum an integer (rmw/types.h)
        assert all(isinstance(qos[k], int) for k in ("history", "reliability", "durability", "liveliness")), qos
    latched = yaml.safe_load(channels["/robot_description"]["offered_qos_profiles"])[0]
    assert (latched["history"], latched["depth"], latched["reliability"], latched["durability"]) == (1, 1, 1, 1)
    clock = yaml.safe_load(channels["/clock"]["offered_qos_profiles"])[0]
    assert (clock["reliability"], clock["durability"]) == (2, 2)  # best effort, volatile
    from rosbags.rosbag2.metadata import parse_qos

    assert parse_qos(channels["/tf_static"]["offered_qos_profiles"])[0].durability.name == "TRANSIENT_LOCAL"


def test_jazzy_bag_in_process(tmp_path):
    """The in-process log (``LocalIO``) of the default distro: Jazzy's definitions, QoS enum names,
    each channel's RIHS01 hash, and the bag's metadata as Jazzy's rosbag2 writes it."""
    log = tmp_path / "jazzy.mcap"
    run_skill_file(REACH, fast=True, duration=0.05, log_path=str(log), bus=False, log_profile="ros2",
                   io_process=False)
    schemas, channels, records = bag(log)
    assert_definitions_are("jazzy", schemas)
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {"/joint_states": ros2.JOINT_STATE, "/tf": ros2.TF_MESSAGE, "/rosout": ros2.LOG, "/clock": ros2.CLOCK,
             "/robot_description": ros2.STRING}
    for topic, ros_type in types.items():
        assert channels[topic]["topic_type_hash"] == store.hash_rihs01(ros_type)
        assert yaml.safe_load(channels[topic]["offered_qos_profiles"])[0]["history"] == "keep_last"
    meta = yaml.safe_load(records["rosbag2"]["serialized_metadata"])
    assert meta["version"] == 9 and meta["ros_distro"] == "jazzy" and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == [log.name] and meta["custom_data"] == {}
    assert read_metadata(log)["ros2_distro"] == "jazzy"


def test_daemon_writes_the_distros_bag(tmp_path):
    """``motorik daemon --log-profile ros2 --ros2-distro kilted``: a run's log is Kilted's bag."""
    from test_daemon import LOAD_TIMEOUT, start_daemon, stop
    from motorik.runtime.io import call

    proc, session = start_daemon(tmp_path, "--log-profile", "ros2", "--ros2-distro", "kilted")
    try:
        call(session, "panda", "load", {"path": "reach.yaml"}, timeout=LOAD_TIMEOUT)
        call(session, "panda", "start")
        log = call(session, "panda", "stop")["log"]
    finally:
        session.close()
        stop(proc)
    schemas, channels, records = bag(log)
    assert_definitions_are("kilted", schemas)
    assert yaml.safe_load(records["rosbag2"]["serialized_metadata"])["ros_distro"] == "kilted"
    assert channels["/rosout"]["topic_type_hash"] == ros2.TYPE_HASHES[ros2.LOG]


def test_one_run_has_one_distro(capsys):
    from motorik.runtime.cli import main
    from motorik.runtime.io.ros2.mirror import log_distro, ros2_options

    assert log_distro(None) == "jazzy" and log_distro(ros2_options(0, distro="kilted")) == "kilted"
    assert log_distro(None, "humble") == "humble"
    with pytest.raises(MotorikError, match="--ros2-distro: the log's 'humble' and the mirror's 'jazzy' differ"):
        log_distro(ros2_options(0), "humble")
    # a distro names whose ROS 2 the mirror or the bag is for: with neither it is a mistake
    assert main(["run", REACH, "--fast", "--no-bus", "--no-log", "--ros2-distro", "humble"]) == 2
    assert "--ros2-distro: only with --ros2 or --log-profile ros2" in capsys.readouterr().err
