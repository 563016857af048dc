"""The daemon's I/O (issue 17): commands through the I/O process, unique logs on the run's wall clock,
a full disk that stops the log and not the robot, a SIGKILLed process group, no unauthenticated remote listener."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from motorik.runtime.io import CommandError, Keys, call, endpoint, free_port, open_session
from motorik.runtime.io.log.mcap_log import is_complete, read_messages
from motorik.runtime.io.log.recover import recover
from motorik.runtime.io.wire.schemas import decode_json
from test_daemon import wait_answering

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
LOAD_TIMEOUT = 30.0  # a load is checked in a worker process at a lower priority: slow on a busy machine


def start_daemon(tmp_path, *extra, preexec=None, new_session=False):
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "motorik.runtime.cli", "daemon", "--listen", endpoint(port), "--skills",
         os.path.join(ROOT, "skills"), "--log-dir", str(tmp_path), *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, preexec_fn=preexec,
        start_new_session=new_session)
    try:  # a daemon that never answers is not left running (it would load every later test)
        first = proc.stdout.readline().strip()
        assert first == f"listening on {endpoint(port)}", (first, proc.stderr.read() if proc.poll() is not None else "")
        session = open_session(connect=endpoint(port))
        try:
            wait_answering(session, "panda", proc, seconds=20)
        except BaseException:
            session.close()
            raise
    except BaseException:
        stop(proc)
        raise
    return proc, session


def stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture(scope="module")
def daemon(tmp_path_factory):
    logs = tmp_path_factory.mktemp("logs")
    proc, session = start_daemon(logs)
    yield proc, session, logs
    session.close()
    stop(proc)


def test_an_error_through_the_safe_point_is_answered_at_once(daemon):
    proc, session, _ = daemon
    t0 = time.monotonic()
    replies = list(session.get(Keys("panda").cmd("start"), payload=b"{}", timeout=10.0))
    elapsed = time.monotonic() - t0
    assert len(replies) == 1 and replies[0].err is not None  # no second "Timeout" reply
    err = decode_json(replies[0].err.payload.to_bytes())
    assert err["code"] == "conflict" and "no skill loaded" in err["message"]
    assert elapsed < 5.0, elapsed


def test_three_starts_within_a_second_write_three_logs_on_the_wall_clock(daemon):
    proc, session, logs = daemon
    time.sleep(1.5)  # the daemon's simulated time runs ahead of any run's start
    call(session, "panda", "load", {"path": "reach.yaml"}, timeout=LOAD_TIMEOUT)
    paths, walls = [], []
    for _ in range(3):
        walls.append(time.time_ns())
        paths.append(call(session, "panda", "start")["log"])
        time.sleep(0.1)
        call(session, "panda", "stop")
    assert len(set(paths)) == 3 and all(os.path.dirname(p) == str(logs) for p in paths)
    for path, wall in zip(paths, walls):
        assert is_complete(path)
        states = [m for m in read_messages(path) if m.topic.endswith("/state")]
        assert len(states) >= 10
        # log time of the first record = the wall clock of its start, not the daemon's uptime
        assert abs(states[0].log_time - wall) < 0.5e9, (states[0].log_time - wall) / 1e9
        starts = [json.loads(m.data) for m in read_messages(path) if m.topic.endswith("/events")]
        assert [e["kind"] for e in starts][:1] == ["start"]


def test_insecure_remote_listening_is_refused_before_anything_binds(tmp_path):
    out = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", "daemon", "--listen", "tcp/0.0.0.0:7601",
                          "--allow-remote", "--log-dir", str(tmp_path)], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 2 and out.stdout == ""
    assert "without TLS and user/password authentication" in out.stderr and "--insecure" in out.stderr


def _limit_file_size():
    import resource

    resource.setrlimit(resource.RLIMIT_FSIZE, (128 * 1024, resource.RLIM_INFINITY))


def test_a_file_size_limit_stops_the_log_and_the_robot_goes_on(tmp_path):
    proc, session = start_daemon(tmp_path, "--log-min-free", "0", preexec=_limit_file_size)
    events, states = [], []
    keys = Keys("panda")
    subs = [session.declare_subscriber(keys.events, lambda s: events.append(json.loads(s.payload.to_bytes()))),
            session.declare_subscriber(keys.state, lambda s: states.append(json.loads(s.payload.to_bytes())["t"]))]
    try:
        call(session, "panda", "load", {"path": "reach.yaml", "start": True}, timeout=LOAD_TIMEOUT)
        log = call(session, "panda", "status")["log"]
        deadline = time.monotonic() + 20
        while not any(e["kind"] == "log_stopped" for e in events) and time.monotonic() < deadline:
            time.sleep(0.05)
        (stopped,) = [e for e in events if e["kind"] == "log_stopped"]
        assert "File too large (EFBIG)" in stopped["message"] and log in stopped["message"]
        n = len(states)
        deadline = time.monotonic() + 10.0  # the loop still runs and publishes (a loaded machine: slower)
        while len(states) <= n + 100 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(states) > n + 100, (n, len(states))
        st = call(session, "panda", "status", timeout=LOAD_TIMEOUT)  # the skill went on: running or done, no hold
        assert st["state"] in ("running", "done") and proc.poll() is None, (st, [(e["kind"], e["message"][:80]) for e in events])
        logged = [m for m in read_messages(log) if m.topic.endswith("/state")]  # the part written is readable
        assert 0 < len(logged) and recover(log, tmp_path / "rec.mcap").per_topic["motorik/panda/state"] == len(logged)
    finally:
        for s in subs:
            s.undeclare()
        session.close()
        stop(proc)
    assert proc.returncode == 0


def test_sigkill_of_the_process_group_leaves_a_log_recover_completes(tmp_path):
    proc, session = start_daemon(tmp_path, new_session=True)
    try:
        call(session, "panda", "load", {"path": "reach.yaml", "start": True}, timeout=LOAD_TIMEOUT)
        log = call(session, "panda", "status")["log"]
        time.sleep(0.8)
        last_t = call(session, "panda", "status")["t"]
    finally:
        session.close()
    os.killpg(proc.pid, signal.SIGKILL)  # the loop and its I/O process at once
    proc.wait()
    time.sleep(0.2)
    assert not is_complete(log)
    states = [json.loads(m.data) for m in read_messages(log) if m.topic.endswith("/state")]
    assert states and states[-1]["t"] >= last_t - 0.15  # at most ~100 ms lost (status was read before the kill)
    report = recover(log, tmp_path / "recovered.mcap")
    assert is_complete(report.output) and report.lossless
    assert report.per_topic["motorik/panda/state"] == len(states)


def test_a_busy_port_is_a_located_error_from_the_io_process(tmp_path):
    port = free_port()
    with open_session(listen=endpoint(port)):
        out = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", "daemon", "--listen", endpoint(port),
                              "--log-dir", str(tmp_path)], capture_output=True, text=True, timeout=60, cwd=ROOT)
    # the daemon says the port is taken and names a free one (its I/O process opened the session)
    assert out.returncode == 2 and f"{endpoint(port)} is in use" in out.stderr and "give --listen tcp/127.0.0.1:" in out.stderr
    assert "Traceback" not in out.stderr
