"""Storage faults never reach the robot (issue 17.1): a full, limited or failing disk stops the log, not the
run; the part written stays readable; free space is checked before the start and watched while running.

The faults are made without root by a file-size limit (RLIMIT_FSIZE in a subprocess: writes fail
with EFBIG), and with root also on a small tmpfs."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from motorik.runtime.io.errors import WireError
from motorik.runtime.io.log.mcap_log import is_complete, read_messages
from motorik.runtime.io.log.recover import recover
from motorik.runtime.service.run_session import run_skill_file

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
REACH = os.path.join(ROOT, "skills", "reach.yaml")


def _states(path):
    return [json.loads(m.data)["t"] for m in read_messages(path) if m.topic.endswith("/state")]


def test_a_log_refuses_a_full_disk_and_an_existing_file_before_the_start(tmp_path):
    with pytest.raises(WireError, match=r"--log: only .* MiB free .* a log needs at least") as e:
        run_skill_file(REACH, fast=True, bus=False, log_path=str(tmp_path / "x.mcap"), duration=0.1, log_min_free=2**62)
    assert e.value.code == "storage" and not (tmp_path / "x.mcap").exists()
    (tmp_path / "y.mcap").write_bytes(b"an earlier run")
    with pytest.raises(WireError, match="exists; a log never overwrites another"):
        run_skill_file(REACH, fast=True, bus=False, log_path=str(tmp_path / "y.mcap"), duration=0.1)
    assert (tmp_path / "y.mcap").read_bytes() == b"an earlier run"


# A run under a file-size limit (RLIMIT_FSIZE, no root needed): the log hits EFBIG after ~0.3 s.
LIMITED = r"""
import json, resource, sys
resource.setrlimit(resource.RLIMIT_FSIZE, (96 * 1024, resource.RLIM_INFINITY))
from motorik.runtime.service.run_session import run_skill_file
s = run_skill_file(sys.argv[1], fast=sys.argv[3] == "fast", bus=False, log_path=sys.argv[2], duration=1.2,
                   on_log_fault=sys.argv[4], log_min_free=0)
print(json.dumps({"ticks": s.ticks, "fault": s.fault, "notices": s.notices, "log": s.log_result,
                  "incomplete": s.log_incomplete}))
"""


@pytest.mark.parametrize("mode,policy", [("realtime", "continue"), ("fast", "continue"), ("realtime", "hold")])
def test_a_file_size_limit_stops_the_log_not_the_run(tmp_path, mode, policy):
    log = tmp_path / "limited.mcap"
    out = subprocess.run([sys.executable, "-c", LIMITED, REACH, str(log), mode, policy], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout.splitlines()[-1])
    assert s["ticks"] == 1200  # the loop went on for the whole run
    (t, kind, message), = s["notices"]
    assert kind == "log_stopped" and "File too large (EFBIG)" in message and "the run goes on" in message
    assert "File too large" in s["incomplete"] and s["log"]["complete"] is False
    if policy == "hold":
        assert s["fault"].startswith("log stopped:")
    else:
        assert s["fault"] == ""
    states = _states(log)  # the part written is readable as it is ...
    assert 0 < len(states) < 1200 and np.allclose(states, np.arange(len(states)) * 1e-3)
    report = recover(log, tmp_path / "rec.mcap")  # ... and recover makes it complete
    assert report.per_topic["motorik/panda/state"] == len(states) and is_complete(tmp_path / "rec.mcap")


def _tmpfs(path, size):
    path.mkdir()
    try:
        subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], check=True,
                       capture_output=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        pytest.skip("mounting a tmpfs needs root (the RLIMIT_FSIZE tests cover the same faults without it)")


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("mount") is None, reason="mounting a tmpfs needs root")
def test_a_small_disk_stops_the_log_complete_when_space_runs_low(tmp_path):
    disk = tmp_path / "disk"
    _tmpfs(disk, "2m")
    try:
        log = disk / "run.mcap"
        s = run_skill_file(REACH, fast=False, bus=False, log_path=str(log), duration=2.5, log_min_free=int(1.7 * 2**20))
        assert s.ticks == 2500 and not s.fault
        (t, kind, message), = s.notices
        assert kind == "log_stopped" and "below 1.7 MiB" in message
        assert is_complete(log)  # the watch stopped it with room left for the footer
        last = [json.loads(m.data) for m in read_messages(log) if m.topic.endswith("/events")][-1]
        assert last["kind"] == "log_stopped" and last["message"] == message
        assert 0 < len(_states(log)) < 2500
    finally:
        subprocess.run(["umount", str(disk)], check=False, timeout=10)
