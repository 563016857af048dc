"""A state subscriber in another process, for benchmarks.

A Python subscriber callback in the benchmark's own process would take the GIL from the
tick on every sample and the benchmark would measure that contention, not the runtime. A
viewer lives in another process; so does this one: it counts the samples it receives and
prints the count when its stdin is closed.
"""
from __future__ import annotations

import subprocess
import sys

_CHILD = """
import sys
from motorik.runtime.io import open_session
n = [0]
def on(sample):
    n[0] += 1
with open_session(connect=sys.argv[1]) as s:
    sub = s.declare_subscriber(sys.argv[2], on)
    print("ready", flush=True)
    sys.stdin.read()  # until the benchmark closes our stdin
    print(n[0], flush=True)
"""


class CountingSubscriber:
    """Start with ``CountingSubscriber(endpoint, key)``; ``stop()`` returns the count (-1 on timeout)."""

    def __init__(self, endpoint: str, key: str = "motorik/panda/state"):
        self.proc = subprocess.Popen([sys.executable, "-c", _CHILD, endpoint, key],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self.proc.stdout.readline()  # "ready": declared and connected

    def stop(self) -> int:
        try:
            out = self.proc.communicate(timeout=10)[0]
            return int(out.strip() or 0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return -1
