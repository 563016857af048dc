"""State that viewers and ROS 2 users can use without code (issue 14): frame poses and a wall-clock
stamp in the state record, the robot's URDF in the log, the ROS 2 mirror on rmw_zenoh's keys and
the ``ros2`` log profile, each read back with the tools such a user has (mcap, mcap-ros2-support,
rosbags, a plain Zenoh subscriber)."""
import json
import xml.etree.ElementTree as ET
import struct
import threading
import time

import numpy as np
import pytest
import zenoh

from motorik.errors import MotorikError
from motorik.robots import load_robot
from motorik.runtime.io.ros2 import messages as ros2
from motorik.runtime.io.log.mcap_log import URDF_ATTACHMENT, check_profile, read_messages
from motorik.runtime.io.log.metadata import read_metadata
from motorik.runtime.io.ros2.mirror import ros2_options
from motorik.runtime.io.wire.session import endpoint, free_port, open_session
from motorik.runtime.service.robot_view import pose_frames, robot_urdf
from motorik.runtime.service.run_session import run_skill_file

rosbags_typesys = pytest.importorskip("rosbags.typesys")
STORE = rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_JAZZY)
REACH = "skills/reach.yaml"


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _states(path):
    return [json.loads(m.data) for m in read_messages(path) if m.topic.endswith("/state")]


def _check_poses(panda, states):
    """Each state's panda_hand pose is the forward kinematics of its q (position 1e-12 m, rotation 1e-12)."""
    assert states and all("panda_hand" in s["poses"] for s in states)
    for s in states[:: max(1, len(states) // 20)]:
        q = np.array(s["q"])
        p = s["poses"]["panda_hand"]
        np.testing.assert_allclose([p["position"][k] for k in "xyz"], panda.model.frame_position(q, "panda_hand"),
                                   atol=1e-12)
        import pinocchio as pin

        quat = pin.Quaternion(_rotation(panda, q))
        got = np.array([p["orientation"][k] for k in "xyzw"])
        np.testing.assert_allclose(np.abs(got @ quat.coeffs()), 1.0, atol=1e-12)  # the same rotation (q ~ -q)


def _rotation(panda, q):
    import pinocchio as pin

    m = panda.model.pin_model
    d = m.createData()
    pin.framesForwardKinematics(m, d, q)
    return d.oMf[m.getFrameId("panda_hand")].rotation


@pytest.mark.parametrize("io_process", [False, True], ids=["in-process", "io-process"])
def test_state_carries_frame_poses_and_the_wall_clock(panda, tmp_path, io_process):
    log = tmp_path / "run.mcap"
    w0 = time.time_ns()
    s = run_skill_file(REACH, fast=not io_process, duration=0.3, log_path=str(log), bus=False, io_process=io_process)
    w1 = time.time_ns()
    assert not s.log_incomplete
    states = _states(log)
    assert len(states) == s.ticks
    _check_poses(panda, states)
    stamps = np.array([st["stamp_ns"] for st in states])
    assert w0 <= stamps[0] and stamps[-1] <= w1 and np.all(np.diff(stamps) >= 0)
    if io_process:  # paced to the wall clock, never ahead of it: the stamps span at least the simulated time
        t = np.array([st["t"] for st in states])
        assert stamps[-1] - stamps[0] >= (t[-1] - t[0] - 2e-3) * 1e9


def test_pose_frames_are_the_end_effector_and_the_skills_frames(panda):
    from motorik.tasks import load_skill

    assert pose_frames(panda) == ["panda_hand"]
    assert pose_frames(panda, load_skill("skills/fork_join.yaml"))[0] == "panda_hand"


@pytest.mark.parametrize("io_process", [False, True], ids=["in-process", "io-process"])
def test_the_log_holds_the_robots_urdf(panda, tmp_path, io_process):
    from mcap.reader import make_reader

    log = tmp_path / "run.mcap"
    run_skill_file(REACH, fast=not io_process, duration=0.05, log_path=str(log), bus=False, io_process=io_process)
    with open(log, "rb") as f:
        atts = list(make_reader(f).iter_attachments())
    assert [a.name for a in atts] == [URDF_ATTACHMENT]
    with open(panda.source.path, encoding="utf-8") as f:
        assert atts[0].data.decode() == f.read() == robot_urdf(panda)  # the file, with its visuals for a viewer
    assert atts[0].media_type == "application/xml" and b"<visual" in atts[0].data
    assert read_metadata(log)["urdf"] == URDF_ATTACHMENT


def test_ros2_profile_log_is_read_by_ros2_tools(panda, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    log = tmp_path / "ros2.mcap"
    s = run_skill_file(REACH, fast=True, duration=0.2, log_path=str(log), bus=False, log_profile="ros2")
    with open(log, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
    assert {sc.encoding for sc in summary.schemas.values()} == {"ros2msg"}
    assert {ch.message_encoding for ch in summary.channels.values()} == {"cdr"}
    by_topic: dict = {}
    with open(log, "rb") as f:  # mcap-ros2-support decodes every channel from its ros2msg schema
        for _, channel, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            by_topic.setdefault(channel.topic, []).append(msg)
    js, states = by_topic["/joint_states"], by_topic["/motorik/panda/state"]
    assert len(js) == len(states) == s.ticks
    log_times = {}
    with open(log, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            log_times.setdefault(channel.topic, []).append(message.log_time)
    stamp = lambda h: h.stamp.sec * 10**9 + h.stamp.nanosec
    # every non-fixed URDF joint: the model's seven and the two finger joints it locks, at 0
    urdf_joints = [j.get("name") for j in ET.fromstring(robot_urdf(panda)).findall("joint") if j.get("type") != "fixed"]
    for k in range(0, len(js), 25):
        j, doc = js[k], json.loads(states[k].data)
        assert sorted(j.name) == sorted(urdf_joints) and list(j.name[:7]) == panda.model.joint_names
        np.testing.assert_array_equal(j.position[:7], doc["q"])
        np.testing.assert_array_equal(j.position[7:], [0.0, 0.0])
        np.testing.assert_array_equal(j.effort[:7], doc["u"])
        # one time axis: the header stamp is the message's log time (fast mode: not the wall clock)
        assert stamp(j.header) == log_times["/joint_states"][k]
    clock = by_topic["/clock"]
    assert len(clock) == s.ticks and all(stamp_ns(c.clock) == t for c, t in zip(clock, log_times["/clock"]))
    # tf: the URDF's tree; every parent is a URDF link; fixed links once on /tf_static
    links = {l.get("name") for l in ET.fromstring(robot_urdf(panda)).findall("link")}
    tf, static = by_topic["/tf"], by_topic["/tf_static"]
    assert len(tf) == -(-s.ticks // 20) and len(static) == 1
    for msg in tf[:3] + static:
        assert all(t.header.frame_id in links and t.child_frame_id in links for t in msg.transforms)
    assert {t.child_frame_id for t in static[0].transforms} >= {"panda_hand", "panda_leftfinger", "panda_link8"}
    assert all(stamp(t.header) == lt for msg, lt in zip(tf, log_times["/tf"]) for t in msg.transforms)
    # composing the tree from the root gives the hand where the state record says it is
    last = json.loads(states[(len(tf) - 1) * 20].data)["poses"]["panda_hand"]["position"]
    edges = {t.child_frame_id: t for msg in (tf[-1], static[0]) for t in msg.transforms}
    np.testing.assert_allclose(_compose(edges, "panda_hand")[:3, 3], [last[k] for k in "xyz"], atol=1e-9)
    # rosbag2's per-channel QoS: transient local where ROS latches, so `ros2 bag play` latches too
    from rosbags.rosbag2.metadata import parse_qos
    qos = {ch.topic: parse_qos(ch.metadata["offered_qos_profiles"]) for ch in summary.channels.values()}
    assert set(qos) == set(by_topic) and all(len(q) == 1 for q in qos.values())
    durability = {t: q[0].durability.name for t, q in qos.items()}
    assert durability["/robot_description"] == durability["/tf_static"] == durability["/rosout"] == "TRANSIENT_LOCAL"
    assert durability["/joint_states"] == durability["/tf"] == "VOLATILE" and qos["/robot_description"][0].depth == 1
    assert by_topic["/robot_description"][0].data == robot_urdf(panda)
    events = [json.loads(m.data) for m in by_topic["/motorik/panda/events"]]
    assert events and [m.msg for m in by_topic["/rosout"]] == [f"[{e['kind']}] {e['message']}" for e in events]
    # and rosbags, the other ROS 2 library, decodes the raw CDR the same way
    raw = [m for m in read_messages(log) if m.topic == "/joint_states"]
    msg = STORE.deserialize_cdr(raw[0].data, ros2.JOINT_STATE)
    np.testing.assert_array_equal(msg.position, js[0].position)


def stamp_ns(t) -> int:
    return t.sec * 10**9 + t.nanosec


def _compose(edges: dict, child: str) -> np.ndarray:
    """The 4x4 pose of `child` in the tree's root, composed from each link's transform in its parent."""
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    while child in edges:
        e = edges[child].transform
        M = np.eye(4)
        M[:3, :3] = Rotation.from_quat([e.rotation.x, e.rotation.y, e.rotation.z, e.rotation.w]).as_matrix()
        M[:3, 3] = [e.translation.x, e.translation.y, e.translation.z]
        T = M @ T
        child = edges[child].header.frame_id
    return T


def _mirror_run(tmp_path, *, io_process: bool, domain: int):
    """A short run that connects to a listening subscriber session; what arrived on the ROS 2 keys."""
    port = free_port()
    sub = open_session(listen=endpoint(port))
    got, tokens, lock = [], set(), threading.Lock()

    def on_sample(s):
        with lock:
            got.append((str(s.key_expr), bytes(s.payload.to_bytes()), bytes(s.attachment.to_bytes())))

    def on_token(s):
        if s.kind == zenoh.SampleKind.PUT:
            tokens.add(str(s.key_expr))

    subs = [sub.declare_subscriber(f"{domain}/joint_states/**", on_sample),
            sub.declare_subscriber(f"{domain}/tf/**", on_sample),
            sub.liveliness().declare_subscriber(f"@ros2_lv/{domain}/**", on_token)]
    try:
        log = tmp_path / "mirror.mcap"
        s = run_skill_file(REACH, fast=not io_process, duration=0.4, log_path=str(log), connect=endpoint(port),
                           io_process=io_process, ros2=ros2_options(domain))
        time.sleep(0.3)
    finally:
        for x in subs:
            x.undeclare()
        sub.close()
    return s, log, got, tokens


@pytest.mark.parametrize("io_process", [False, True], ids=["in-process", "io-process"])
def test_ros2_mirror_publishes_cdr_on_rmw_zenoh_keys(panda, tmp_path, io_process):
    s, log, got, tokens = _mirror_run(tmp_path, io_process=io_process, domain=7)
    js_key = ros2.data_key("/joint_states", ros2.JOINT_STATE, 7)
    tf_key = ros2.data_key("/tf", ros2.TF_MESSAGE, 7)
    js = [(p, a) for k, p, a in got if k == js_key]
    tf = [(p, a) for k, p, a in got if k == tf_key]
    assert {k for k, _, _ in got} == {js_key, tf_key}
    # discovery takes a moment (the first samples may go before the subscription is known) and the
    # publisher is DROP (a loaded machine loses some): a good part arrives, never more than were sent
    assert 0.2 * s.ticks <= len(js) <= s.ticks, (len(js), s.ticks)
    # header stamps on the log's time axis (started_ns + t), the same as the log times
    t0 = int(read_metadata(log)["started_ns"])
    states = {int(round(st["t"] * 1e9)): st for st in _states(log)}
    seqs = []
    for payload, att in js:
        msg = STORE.deserialize_cdr(payload, ros2.JOINT_STATE)
        seq, source_ns, n = struct.unpack_from("<qqB", att)
        assert n == 16 and len(att) == 17 + 16
        assert source_ns == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        np.testing.assert_array_equal(msg.position[:7], states[source_ns - t0]["q"])  # the very state record of that tick
        assert list(msg.name) == panda.model.joint_names + ["panda_finger_joint1", "panda_finger_joint2"]
        seqs.append(seq)
    # in order, one sequence number each (DROP: a loaded machine may lose some, never reorder or repeat)
    assert np.all(np.diff(seqs) >= 1) and seqs[-1] <= s.ticks
    # /tf: the seven links below the arm's joints, each in its parent link (the URDF's tree)
    tree = [[(t.header.frame_id, t.child_frame_id) for t in STORE.deserialize_cdr(p, ros2.TF_MESSAGE).transforms]
            for p, _ in tf]
    assert tree and all(pairs == [(f"panda_link{i}", f"panda_link{i + 1}") for i in range(7)] for pairs in tree)
    node = [t for t in tokens if "/NN/" in t]
    pubs = [t for t in tokens if "/MP/" in t]
    assert len(node) == 1 and node[0].endswith("/motorik_panda")
    assert sorted(p.split("/")[9] for p in pubs) == ["%clock", "%joint_states", "%robot_description", "%tf", "%tf_static"]
    # the publisher GID of every sample is the one rmw_zenoh's graph derives from its token
    (js_token,) = [p for p in pubs if p.split("/")[9] == "%joint_states"]
    assert {a[17:] for _, a in js} == {ros2.entity_gid(js_token)}


def test_bad_ros2_and_profile_options_are_named(tmp_path, monkeypatch, capsys):
    with pytest.raises(MotorikError, match=r"--log-profile: 'ros3' is not a log profile; expected one of motorik, ros2"):
        check_profile("ros3")
    with pytest.raises(MotorikError, match=r"--log-profile: 'json'"):
        run_skill_file(REACH, fast=True, duration=0.01, bus=False, log_profile="json")
    for bad in ("x", 233, -1, 1.5):
        with pytest.raises(MotorikError, match=r"--ros2-domain: .*expected a ROS 2 domain id, an integer 0..232"):
            ros2_options(bad)
    monkeypatch.setenv("ROS_DOMAIN_ID", "12")
    assert ros2_options() == {"domain_id": 12, "distro": "jazzy", "router": None}
    monkeypatch.setenv("ROS_DOMAIN_ID", "abc")
    with pytest.raises(MotorikError, match="ROS_DOMAIN_ID: 'abc'"):
        ros2_options()
    with pytest.raises(MotorikError, match="--ros2: .*cannot go with --no-bus"):
        run_skill_file(REACH, fast=True, duration=0.01, bus=False, ros2={"domain_id": 0})
    from motorik.runtime.cli import main

    monkeypatch.setattr("sys.argv", ["motorik", "run"])
    assert main(["run", REACH, "--fast", "--no-bus", "--log-profile", "ros3", "--log", str(tmp_path / "x.mcap")]) == 2
    assert "--log-profile: 'ros3' is not a log profile" in capsys.readouterr().err
    assert not (tmp_path / "x.mcap").exists()  # refused before a log was reserved
    assert main(["run", REACH, "--fast", "--ros2", "--ros2-domain", "300", "--no-log"]) == 2
    assert "--ros2-domain: '300'" in capsys.readouterr().err


def test_replay_refuses_a_ros2_log_by_name(tmp_path):
    from motorik.runtime.io.log.replay import load_log

    log = tmp_path / "ros2.mcap"
    run_skill_file(REACH, fast=True, duration=0.02, log_path=str(log), bus=False, log_profile="ros2")
    with pytest.raises(MotorikError, match=r"ros2.mcap: a ROS 2 log .*play it with `ros2 bag play`"):
        load_log(log)
