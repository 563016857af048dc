"""A daemon without I/O holds the robot and says so (issue 24, item 4).

After the 4th I/O-process death in a minute the daemon went on running the skill with no
listener, no state, no log, no hold, and printed nothing; a 15 s SIGSTOP of the I/O process
left commands unanswerable while the skill kept running, with no hold.
"""
import os
import signal
import time

from motorik.runtime.io import CommandError, call
from test_daemon import LOAD_TIMEOUT, start_daemon, stop


def io_pid(daemon_pid: int) -> int:
    """The daemon's I/O process (``motorik.runtime.io.ring.writer_main``) among its children."""
    for tid in os.listdir(f"/proc/{daemon_pid}/task"):
        with open(f"/proc/{daemon_pid}/task/{tid}/children") as f:
            for pid in f.read().split():
                with open(f"/proc/{pid}/cmdline", "rb") as c:
                    if b"motorik.runtime.io.ring.writer_main" in c.read():
                        return int(pid)
    raise AssertionError("no I/O process among the daemon's children")


def test_a_silent_io_process_holds_a_running_skill_until_resume(tmp_path):
    proc, session = start_daemon(tmp_path, "--io-silence", "1.0")
    try:
        call(session, "panda", "load", {"path": "reach.yaml", "start": True}, timeout=LOAD_TIMEOUT)
        try:  # paused: the skill stays in the runtime (reach would be done in 2.5 s)
            call(session, "panda", "pause", timeout=LOAD_TIMEOUT)
        except CommandError as exc:
            # on a host at load 35 the I/O process itself can go unscheduled for over a second:
            # that holds the robot too, before we stop it (the conservative side)
            assert exc.code == "conflict" and "while holding" in str(exc), exc
        pid = io_pid(proc.pid)
        os.kill(pid, signal.SIGSTOP)  # alive, draining nothing, answering nobody
        time.sleep(3.0)
        os.kill(pid, signal.SIGCONT)
        st = call(session, "panda", "status", timeout=LOAD_TIMEOUT)
        assert st["state"] == "holding" and st["hold_reason"].startswith("I/O silent: the I/O process"), st
        assert "no command can reach the robot" in st["hold_reason"]
        assert call(session, "panda", "resume", timeout=LOAD_TIMEOUT)["state"] == "running"  # the operator goes on
    finally:
        session.close()
        stop(proc)
    err = proc.stderr.read()
    assert "has not drained the ring for" in err and "the robot holds" in err and "drains the ring again" in err, err
    assert "Traceback" not in err, err


def test_past_the_restart_budget_the_robot_holds_and_the_daemon_exits_3(tmp_path):
    proc, session = start_daemon(tmp_path, "--io-restarts", "0")
    try:
        call(session, "panda", "load", {"path": "reach.yaml", "start": True}, timeout=LOAD_TIMEOUT)
        os.kill(io_pid(proc.pid), signal.SIGKILL)
        code = proc.wait(timeout=60)  # before: it ran on deaf and silent, for ever
    finally:
        session.close()
        stop(proc)
    err = proc.stderr.read()
    assert code == 3, err
    assert "killed by SIGKILL" in err and "no restarts allowed" not in err and "1 deaths within 60 s" in err, err
    assert "the robot holds and the daemon stops (exit status 3): it cannot serve" in err, err


def test_after_one_io_death_status_names_the_continuation_log(tmp_path):
    """Before: status went on naming the dead writer's file while the replacement wrote another."""
    proc, session = start_daemon(tmp_path)
    try:
        call(session, "panda", "load", {"path": "reach.yaml", "start": True}, timeout=LOAD_TIMEOUT)
        first = call(session, "panda", "pause", timeout=LOAD_TIMEOUT)["log"]  # paused: the run (and its log) stay open
        os.kill(io_pid(proc.pid), signal.SIGKILL)
        deadline = time.monotonic() + 30
        while True:  # the replacement answers commands again (~3 s)
            try:
                st = call(session, "panda", "status", timeout=2.0)
                if st["log"] != first:
                    break
            except CommandError:
                pass
            assert time.monotonic() < deadline, "status never named a new log after the I/O process was replaced"
            time.sleep(0.2)
        assert st["log"] == first.replace(".mcap", ".cont1.mcap") and st["log_parts"] == [first, st["log"]], st
        assert "killed by SIGKILL" in st["log_fault"] and first in st["log_fault"], st
        assert os.path.exists(st["log"]) and proc.poll() is None
    finally:
        session.close()
        stop(proc)
