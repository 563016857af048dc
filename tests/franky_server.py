"""A franky-sim server (the FR3 simulated behind the libfranka protocol) in a child process, on a
loopback address it picks itself (127.0.0.1, or the next free 127.x.y.z when another server holds
port 1337): ``with FrankySim() as sim: sim.host``. Bounded in time, always torn down. Used by
tests/test_franka_plant.py and bench/franka.py."""
from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time

START_TIMEOUT = 60.0  # [s] importing MuJoCo and building the scene on a loaded machine
PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """In the child: SIGKILL when the test process dies, however it dies (a timeout's SIGKILL
    would otherwise leave the server holding 127.0.0.1:1337 for the next run)."""
    import ctypes

    ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


class FrankySim:
    def __init__(self, timeout: float = START_TIMEOUT):
        self.timeout = timeout
        self.proc: subprocess.Popen | None = None
        self.host = ""
        self.output: list[str] = []

    def start(self) -> "FrankySim":
        # -s mujoco: franky-sim 1.0.4's "auto" raises when the optional Genesis backend is missing
        self.proc = subprocess.Popen([sys.executable, "-u", "-m", "franky_sim.run_server", "-s", "mujoco"],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     preexec_fn=_die_with_parent)
        deadline = time.monotonic() + self.timeout
        buf = ""
        fd = self.proc.stdout.fileno()
        while time.monotonic() < deadline:
            ready, _, _ = select.select([fd], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:
                break
            chunk = os.read(fd, 4096).decode(errors="replace")
            if not chunk:
                break
            buf += chunk
            for line in buf.splitlines():
                if "robot IP address" in line:
                    self.host = line.split("'")[1]
                    self.output = buf.splitlines()
                    return self
        self.stop()
        raise RuntimeError(f"franky-sim did not come up in {self.timeout:.0f} s; its output:\n{buf}")

    def kill(self) -> None:
        """SIGKILL: the robot vanishes without a word, as a pulled cable or a crashed controller."""
        if self.proc is not None and self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGKILL)

    def stop(self) -> None:
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5.0)
        self.proc.stdout.close()
        self.proc = None

    def __enter__(self) -> "FrankySim":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
