"""The daemon in a subprocess, a client over loopback Zenoh."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from motorik.runtime.io import CommandError, Keys, call, endpoint, free_port, open_session
from motorik.runtime.io.log.mcap_log import is_complete, read_messages

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
LOAD_TIMEOUT = 30.0  # a load is checked in a worker process at a lower priority: slow on a busy machine


def start_daemon(tmp_path, *extra):
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "motorik.runtime.cli", "daemon", "--listen", endpoint(port), "--skills",
         os.path.join(ROOT, "skills"), "--log-dir", str(tmp_path), *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    first = proc.stdout.readline().strip()
    assert first == f"listening on {endpoint(port)}", (first, proc.stderr.read() if proc.poll() is not None else "")
    session = open_session(connect=endpoint(port))
    try:
        wait_answering(session, "panda", proc)
    except CommandError:
        session.close()
        stop(proc)
        raise
    return proc, session


def wait_answering(session, robot: str = "panda", proc=None, seconds: float = 60.0) -> dict:
    """The first status a daemon's command queryable answers (it declares it after its
    "listening" line); CommandError after ``seconds``, or as soon as ``proc`` has exited."""
    deadline = time.monotonic() + seconds
    while True:
        try:
            return call(session, robot, "status", timeout=1.0)
        except CommandError:
            if time.monotonic() > deadline or (proc is not None and proc.poll() is not None):
                raise


def stop(proc, sig=signal.SIGTERM):
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture
def daemon(tmp_path):
    proc, session = start_daemon(tmp_path)
    yield proc, session
    session.close()
    stop(proc)


def test_load_start_receive_state_stop(daemon, tmp_path):
    proc, session = daemon
    received = []
    sub = session.declare_subscriber(Keys("panda").state, lambda s: received.append(s.payload.to_bytes()))
    events = []
    sub_ev = session.declare_subscriber(Keys("panda").events, lambda s: events.append(json.loads(s.payload.to_bytes())))
    result = call(session, "panda", "load", {"path": "reach.yaml"}, timeout=LOAD_TIMEOUT)
    assert result["skill"] == "reach" and result["reloaded"] is False
    status = call(session, "panda", "start")
    assert status["state"] == "running" and status["log"].startswith(str(tmp_path))
    def skill_records():
        return [r for r in map(json.loads, list(received)) if r["mode"] in ("reach", "hold")]

    deadline = time.monotonic() + 10
    while len(skill_records()) < 200 and time.monotonic() < deadline:
        time.sleep(0.05)
    recs = skill_records()
    assert len(recs) >= 200 and len(recs[-1]["q"]) == 7
    assert all(b["t"] > a["t"] for a, b in zip(recs, recs[1:]))  # in order, none repeated
    status = call(session, "panda", "stop")
    assert status["state"] == "loaded" and status["previous"] == "running" and status["did"] == "stopped skill 'reach'"
    assert any(e["kind"] == "start" for e in events)
    assert is_complete(status["log"])  # stop closes the run's log
    sub.undeclare()
    sub_ev.undeclare()


def test_malformed_commands_get_error_replies_and_daemon_lives(daemon):
    proc, session = daemon
    cases = [
        ("load", {"path": "/etc/passwd"}, "is forbidden"),
        ("load", {"yaml": "skill: [unclosed"}, "<cmd/load>"),
        ("load", {}, "exactly one of"),
        ("load", {"path": "reach.yaml", "strat": True}, "unknown field"),
        ("start", {}, "no skill loaded"),
        ("event", {"name": 3}, "'name' must be str"),
        ("set", {"primitive": "reach", "param": "g", "value": [1, 2]}, "no skill loaded"),
    ]
    for verb, body, expected in cases:
        with pytest.raises(CommandError, match=expected):
            call(session, "panda", verb, body, timeout=LOAD_TIMEOUT)
    # not JSON at all
    replies = list(session.get(Keys("panda").cmd("status"), payload=b"{not json", timeout=2.0))
    assert replies and replies[0].err is not None
    assert "line 1" in json.loads(replies[0].err.payload.to_bytes())["message"]
    with pytest.raises(CommandError, match="unknown verb"):
        call(session, "panda", "explode")
    assert call(session, "panda", "status")["state"] == "idle"
    # a valid goal change after loading
    call(session, "panda", "load", {"path": "reach.yaml"}, timeout=LOAD_TIMEOUT)
    with pytest.raises(CommandError, match="list of 3 finite numbers"):
        call(session, "panda", "set", {"primitive": "reach", "param": "g", "value": [0.5, "x", 0.4]})
    assert call(session, "panda", "set", {"primitive": "reach", "param": "g", "value": [0.5, 0.1, 0.4]})["state"] == "loaded"
    assert proc.poll() is None


def test_hot_reload_swaps_without_stopping(daemon):
    proc, session = daemon
    call(session, "panda", "load", {"path": "reach.yaml", "start": True}, timeout=LOAD_TIMEOUT)
    time.sleep(0.3)
    with open(os.path.join(ROOT, "skills", "reach.yaml")) as f:
        text = f.read()
    result = call(session, "panda", "load", {"yaml": text.replace("[0.5, 0.0, 0.4]", "[0.5, 0.05, 0.4]")}, timeout=LOAD_TIMEOUT)
    assert result["reloaded"] is True
    status = call(session, "panda", "status")
    assert status["state"] == "running" and not status["fault"]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_leaves_a_complete_log(tmp_path, sig):
    proc, session = start_daemon(tmp_path)
    try:
        call(session, "panda", "load", {"path": "reach.yaml", "start": True}, timeout=LOAD_TIMEOUT)
        log = call(session, "panda", "status")["log"]
        time.sleep(0.5)
    except BaseException:
        proc.kill()  # never leave a daemon behind
        raise
    finally:
        session.close()
    stop(proc, sig)
    assert proc.returncode == 0
    assert is_complete(log)
    states = [m for m in read_messages(log) if m.topic.endswith("/state")]
    assert len(states) > 100


def test_sigkill_of_the_loop_leaves_a_complete_log(tmp_path):
    """The I/O process outlives a SIGKILLed loop: it drains the ring and closes the log complete
    (SIGKILL of both, the process group, is in test_daemon_io.py: recover reads that one)."""
    proc, session = start_daemon(tmp_path)
    try:
        call(session, "panda", "load", {"path": "reach.yaml", "start": True}, timeout=LOAD_TIMEOUT)
        log = call(session, "panda", "status")["log"]
        time.sleep(0.8)
        last_t = call(session, "panda", "status")["t"]
    except BaseException:
        proc.kill()
        raise
    finally:
        session.close()
    proc.kill()
    proc.wait()
    deadline = time.monotonic() + 15
    while not is_complete(log) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert is_complete(log)
    states = [json.loads(m.data) for m in read_messages(log) if m.topic.endswith("/state")]
    # nothing the loop pushed before the kill is lost (status was read before the kill; its t is
    # the simulation time after the last tick, the record's t the time at its start)
    assert states[-1]["t"] >= last_t - 1.5e-3
    assert all(abs(b["t"] - a["t"] - 1e-3) < 1e-9 for a, b in zip(states, states[1:]))  # every tick, in order
