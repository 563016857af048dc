"""The smaller items of issue 23 (item 7), each as a user meets it: the state record names the
limit that binds and carries a Petri net's marking as an object (record and schema agree); a
replay on a port a daemon holds says so and what to do; `motorik run --wait-for-subscribers`
lets a late `motorik echo` see the start; `... | head` ends a command quietly; the docs' own
examples run (FORMAT.md's ``limits:``, the README's hand-wired logging with ``frames=``, a
plain Zenoh client against the documented reply format)."""
import json
import os
import re
import subprocess
import sys
import time

import pytest
import zenoh

from motorik.runtime.io import endpoint, free_port, open_session
from motorik.runtime.io.log.mcap_log import read_messages
from motorik.runtime.io.wire.schemas import SCHEMAS, STATE
from motorik.runtime.service.run_session import run_skill_file
from motorik.tasks import loads_skill

from test_daemon import daemon  # noqa: F401 (daemon: the fixture)

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}

# a Petri net forks a turn of the base joint (faster than the skill's velocity limit allows)
# and a wave of the flange, and joins when the turn is done
TURN_AND_WAVE = """\
skill: turn_and_wave
robot: panda
limits: {velocity: 0.4}
primitives:
  turn: {joints: [0], discrete: {goal: [0.3], duration: 0.3}}
  wave: {joints: [6], rhythmic: {period: 1.0, amplitude: 0.05, shape: sine, anchor: [0.785]}}
petri:
  places:
    ready:
    turning: {active: turn}
    waving: {active: wave}
    resting:
  marking: [ready]
  transitions:
    fork: {in: ready, out: [turning, waving]}
    join: {in: [turning, waving], out: resting, when: {all: [{done: turn}, "time_in_mode > 0.8"]}}
  final: [resting]
"""

_JSON_TYPES = {"string": str, "object": dict, "array": (list, tuple), "number": (int, float), "integer": int,
               "null": type(None), "boolean": bool}


def _conforms(value, schema) -> bool:
    """The value has one of the schema's declared JSON types, recursively for arrays' items and
    objects' additionalProperties (the parts of the State schema a record can disagree with)."""
    types = schema.get("type")
    if types is not None:
        types = [types] if isinstance(types, str) else types
        if not any(isinstance(value, _JSON_TYPES[t]) and not (t in ("number", "integer") and isinstance(value, bool))
                   for t in types):
            return False
    if isinstance(value, list) and "items" in schema:
        return all(_conforms(v, schema["items"]) for v in value)
    if isinstance(value, dict) and isinstance(schema.get("additionalProperties"), dict):
        return all(_conforms(v, schema["additionalProperties"]) for v in value.values())
    return True


def test_the_state_record_names_the_binding_limit_and_a_structured_marking(tmp_path):
    path = tmp_path / "turn_and_wave.yaml"
    path.write_text(TURN_AND_WAVE)
    log = tmp_path / "tw.mcap"
    summary = run_skill_file(str(path), fast=True, bus=False, log_path=str(log))
    assert summary.done, summary.lines()
    states = [json.loads(m.data) for m in read_messages(str(log)) if m.topic == "motorik/panda/state"]
    assert len(states) == summary.ticks
    schema = SCHEMAS[STATE]["properties"]
    for s in states:
        bad = [k for k, v in s.items() if k in schema and not _conforms(v, schema[k])]
        assert not bad and set(s) <= set(schema), (bad, s)
    by_mode = {}
    for s in states:
        by_mode.setdefault(s["mode"], s["marking"])
    assert by_mode == {"ready": {"ready": 1}, "turning+waving": {"turning": 1, "waving": 1}, "resting": {"resting": 1}}
    binding = [s["limits"] for s in states if s["limits"]]
    assert binding and all("panda_joint1 velocity upper" in lim for lim in binding[:10]), binding[:3]
    assert states[-1]["limits"] == []  # at rest nothing binds


def test_an_automaton_record_has_no_marking(tmp_path):
    log = tmp_path / "reach.mcap"
    run_skill_file(os.path.join(ROOT, "skills", "reach.yaml"), fast=True, bus=False, log_path=str(log), duration=0.2)
    states = [json.loads(m.data) for m in read_messages(str(log)) if m.topic == "motorik/panda/state"]
    assert {s["mode"] for s in states} == {"reach"} and {json.dumps(s["marking"]) for s in states} == {"null"}


def test_a_replay_on_a_port_in_use_says_so_and_names_a_free_one(tmp_path):
    log = tmp_path / "reach.mcap"
    run_skill_file(os.path.join(ROOT, "skills", "reach.yaml"), fast=True, bus=False, log_path=str(log), duration=0.1)
    port = free_port()
    with open_session(listen=endpoint(port)):  # a daemon, or another replay, holds the port
        proc = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", "replay", str(log), "-q",
                               "--listen", endpoint(port)], capture_output=True, text=True, timeout=60, env=ENV)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    (line,) = proc.stderr.splitlines()
    m = re.fullmatch(rf"motorik: replay: {re.escape(endpoint(port))} is in use; replay on a free port with --listen "
                     r"(tcp/127\.0\.0\.1:(\d+)) and point the viewer there \(motorik echo replay/motorik/<robot>/state "
                     r"--connect \1\)", line)
    assert m and int(m.group(2)) != port, line


def test_a_daemon_on_a_port_in_use_says_so_and_names_a_free_one(tmp_path):
    port = free_port()
    with open_session(listen=endpoint(port)):  # a replay, or another daemon, holds the port
        proc = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", "daemon", "--listen", endpoint(port), "--fast",
                               "--no-log", "--duration", "1"], capture_output=True, text=True, timeout=120, env=ENV)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    (line,) = proc.stderr.splitlines()
    assert re.fullmatch(rf"motorik: daemon: {re.escape(endpoint(port))} is in use: another daemon or a replay runs there; "
                        r"give --listen tcp/127\.0\.0\.1:\d+ \(and --connect it from the clients\)", line), line


def test_run_waits_for_a_late_subscriber_which_then_sees_the_start(tmp_path):
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "motorik.runtime.cli", "run", os.path.join(ROOT, "skills", "reach.yaml"),
                             "--fast", "--no-log", "--no-plot", "--listen", endpoint(port), "--wait-for-subscribers", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        first = proc.stdout.readline()
        assert first.startswith(f"waiting for 1 subscriber(s) on {endpoint(port)}"), (first, proc.stderr.read())
        time.sleep(1.0)  # the user starts the viewer late
        assert proc.poll() is None
        events = []
        with open_session(connect=endpoint(port)) as s:
            s.declare_subscriber("motorik/panda/events", lambda sample: events.append(json.loads(sample.payload.to_bytes())))
            out, err = proc.communicate(timeout=120)
            time.sleep(0.2)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "1 subscriber(s): starting" in out
    messages = [e["message"] for e in events if e["kind"] == "transition"]
    assert messages[:2] == ["start: (none) -> reach when start (t=0.000 s)",
                            "reach->hold: reach -> hold when done('reach') (t=2.833 s)"], messages


def test_a_reader_that_goes_away_ends_a_command_quietly(tmp_path):
    log = tmp_path / "reach.mcap"
    run_skill_file(os.path.join(ROOT, "skills", "reach.yaml"), fast=True, bus=False, log_path=str(log), duration=0.1)
    for args in (["log", "info", str(log)], ["log", "info", "--json", str(log)], ["check", os.path.join(ROOT, "skills", "reach.yaml")]):
        proc = subprocess.Popen([sys.executable, "-m", "motorik.runtime.cli", *args], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, env=ENV)
        proc.stdout.close()  # `| head` that has read enough
        err = proc.stderr.read().decode()
        proc.wait(timeout=60)
        assert err == "" and proc.returncode == 141, (args, proc.returncode, err)


def test_format_md_limits_example_is_a_valid_limits_block():
    text = open(os.path.join(ROOT, "tasks", "FORMAT.md"), encoding="utf-8").read()
    block = text.split("## Joint limits", 1)[1].split("```yaml\n", 1)[1].split("```", 1)[0]
    assert block.startswith("limits:\n")
    skill = loads_skill("skill: l\nrobot: panda\n" + block + """
primitives:
  hold: {joints: [0], discrete: {goal: [0.0]}}
automaton:
  modes: {m: {active: [hold], final: true}}
""", name="limits.yaml")
    from motorik.robots import load_robot
    from motorik.runtime.control.limits import JointLimits

    limits, _ = JointLimits.for_robot(load_robot("panda").model, skill.limits)
    assert limits.q_upper[3] == -0.1 and limits.qd_max.max() == 1.5 and limits.tau_max[0] == 60
    assert "on `tf`" in text and "`world` -> the object's name" in text  # where a scene's object poses are


def test_the_readme_hand_wired_logging_logs_the_driven_frames_poses(tmp_path):
    text = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()
    (code,) = [b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "RecordSink(" in b]
    assert "frames=" in code
    code = code.replace('"skills/reach.yaml"', repr(os.path.join(ROOT, "skills", "reach.yaml")))
    code = code.replace('"runs/reach-by-hand.mcap"', repr(str(tmp_path / "by-hand.mcap")))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=180, cwd=tmp_path, env=ENV)
    assert proc.returncode == 0, proc.stderr
    states = [json.loads(m.data) for m in read_messages(str(tmp_path / "by-hand.mcap")) if m.topic.endswith("/state")]
    assert states and set(states[-1]["poses"]) == {"panda_hand"}
    assert abs(states[-1]["poses"]["panda_hand"]["position"]["x"] - 0.5) < 1e-3  # the reach's goal
    info = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", "replay", str(tmp_path / "by-hand.mcap"), "--resim"],
                          capture_output=True, text=True, timeout=180, env=ENV)
    assert info.returncode == 0, info.stdout + info.stderr


def test_the_readme_plain_zenoh_client_gets_the_documented_replies(daemon):
    proc, session = daemon
    listen = proc.args[proc.args.index("--listen") + 1]
    text = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()
    (code,) = [b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "import json, zenoh" in b]
    assert "tcp/127.0.0.1:7447" in code
    code = code.replace("tcp/127.0.0.1:7447", listen)
    bad = code.replace('"motorik/panda/cmd/status", payload=json.dumps({"request_id": "me-1"})',
                       '"motorik/panda/cmd/load", payload=json.dumps({"request_id": "me-2", "yaml": "skill: [", "pth": 1})')
    assert bad != code
    out = []
    for program in (code, bad):
        p = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, timeout=60, env=ENV)
        assert p.returncode == 0, p.stderr
        out.append(p.stdout.strip())
    ok, err = out
    assert ok.startswith("ok {'ok': True, 'request_id': 'me-1', 'result': {") and "'state': " in ok, ok
    assert err.startswith("error {'code': 'bad_request', 'message': \"cmd/load: unknown field(s) ['pth']"), err
    assert err.endswith("'request_id': 'me-2'}"), err
