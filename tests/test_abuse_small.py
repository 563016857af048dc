"""The smaller findings of the issue-24 campaign, each a located error or a fixed behaviour."""
import os
import shutil
import time

import pytest

from motorik.errors import MotorikError
from motorik.runtime.cli.daemon import command_line, printable
from motorik.runtime.io.errors import WireError
from motorik.runtime.io.wire.schemas import decode_json
from motorik.runtime.loop.config import RuntimeConfig
from motorik.tasks.errors import SkillError
from motorik.tasks.yamlsrc import parse_yaml

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))


@pytest.mark.parametrize("payload, words", [
    (b'{"yaml": ' + b"[" * 100_000 + b"]" * 100_000 + b"}", "nested too deeply"),
    (b'{"name": "T", "value": 1' + b"0" * 5000 + b"}", "4300"),
])
def test_a_hostile_json_body_is_a_located_error_not_internal(payload, words):
    with pytest.raises(WireError) as info:  # was RecursionError / ValueError: 'internal' replies
        decode_json(payload, what="motorik/panda/cmd/set: body")
    assert str(info.value).startswith("motorik/panda/cmd/set: body: ") and words in str(info.value), str(info.value)


@pytest.mark.parametrize("text, where", [
    ("skill: " + "[" * 100_000 + "]" * 100_000 + "\n", "<x>:1:"),
    ("a: " + "{b: " * 100_000 + "1" + "}" * 100_000 + "\n", "<x>:1:"),
])
def test_deep_yaml_is_refused_at_level_65(text, where):
    with pytest.raises(SkillError, match=r"nested too deeply \(more than 64 levels\)") as info:
        parse_yaml(text, "<x>")
    assert str(info.value).startswith(where)


def test_an_integer_over_4300_digits_in_yaml_is_a_short_located_error():
    with pytest.raises(SkillError) as info:
        parse_yaml("n: 1" + "0" * 5000 + "\n", "<x>")
    msg = str(info.value)
    assert msg.startswith("<x>:1:4: cannot read scalar") and "4300 digits" in msg and len(msg) < 200, msg


def test_yaml_1_2_exponents_without_a_sign_are_numbers():
    v = parse_yaml("mass: 1.0e12\ntau: 1e-3\nname: e5\nq: '1e3'\n", "<x>").plain()
    assert v == {"mass": 1.0e12, "tau": 1e-3, "name": "e5", "q": "1e3"}


def test_a_clients_control_characters_never_reach_the_console_raw():
    line = command_line("set", {"primitive": "\x1b[2J\u202e"}, "error bad_request: unknown primitive '\x1b[2J'", 0.001)
    assert "\x1b" not in line and "\u202e" not in line and "\\x1b[2J" in line, line
    assert printable("ok \x07\x9b") == "ok \\x07\\x9b"


@pytest.mark.parametrize("kw, words", [
    ({"dt": 10.0}, "DT_MAX"), ({"dt": 1e-9}, "DT_MIN"), ({"dt": 1e-5, "realtime": True}, "DT_MIN_REALTIME"),
])
def test_tick_periods_outside_their_bounds_are_refused_naming_them(kw, words):
    with pytest.raises(MotorikError, match=words):
        RuntimeConfig(**kw)
    RuntimeConfig(dt=2e-3, realtime=True)  # an ordinary one


def test_a_mesh_over_its_size_limit_is_refused_before_it_is_read(tmp_path):
    from motorik.tasks import input_limits
    from motorik.tasks.loader import loads_with_problems

    big = tmp_path / "big.stl"
    with open(big, "wb") as f:  # sparse: no disk used
        f.truncate(input_limits.MESH_BYTES + 1)
    text = ("skill: m\nrobot: panda\nscene:\n  objects:\n    rock: {file: big.stl, mass: 1.0}\n"
            "primitives:\n  p: {joints: [0], discrete: {goal: [0.0]}}\nautomaton:\n  modes:\n    m: {active: [p], final: true}\n")
    skill, P = loads_with_problems(text, str(tmp_path / "m.yaml"), str(tmp_path), analyse=False)
    msgs = [str(e) for e in P.errors]
    assert any("MESH_BYTES" in m and ":5:" in m for m in msgs), msgs


def test_a_skill_directory_behind_a_symlink_is_served_by_its_configured_path(tmp_path):
    from motorik.robots import load_robot
    from motorik.runtime.io import endpoint, free_port, open_session
    from motorik.runtime.service.daemon import Daemon

    real = tmp_path / "real"
    real.mkdir()
    shutil.copy(os.path.join(ROOT, "skills", "reach.yaml"), real / "reach.yaml")
    link = tmp_path / "link"
    link.symlink_to(real, target_is_directory=True)
    session = open_session(listen=endpoint(free_port()))
    d = Daemon(load_robot("panda"), session, skill_dirs=[str(link)], log_dir=str(tmp_path / "logs"),
               config=RuntimeConfig(realtime=False))
    try:
        for path in (str(link / "reach.yaml"), str(real / "reach.yaml"), "reach.yaml"):
            assert d.handle("load", {"path": path})["skill"] == "reach", path  # the first was forbidden
        with pytest.raises(MotorikError, match="forbidden"):
            d.handle("load", {"path": str(link / ".." / "real" / ".." / ".." / "etc" / "passwd")})
    finally:
        d.close()
        session.close()


def test_a_daemon_from_a_zenoh_config_says_which_address_it_listens_on(tmp_path):
    import subprocess
    import sys

    from motorik.runtime.io import endpoint, free_port

    ep = endpoint(free_port())
    cfg = tmp_path / "robot.json5"
    cfg.write_text('{mode: "peer", listen: {endpoints: ["%s"]}, scouting: {multicast: {enabled: false}, '
                   'gossip: {enabled: false}}}' % ep)
    proc = subprocess.Popen([sys.executable, "-m", "motorik.runtime.cli", "daemon", "--zenoh-config", str(cfg),
                             "--no-log", "--fast", "--duration", "0.01", "-q"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        first = proc.stdout.readline().strip()
    finally:
        proc.wait(timeout=60)
    assert first == f"listening on {ep}", (first, proc.stderr.read())  # was: "listening on the configured endpoints"
