"""A state subscriber in another process, for benchmarks.

A Python subscriber callback in the benchmark's own process would take the GIL from the
tick on every sample and the benchmark would measure that contention, not the runtime. A
viewer lives in another process; so does this one. It counts the samples it receives, and
with ``latency=True`` also keeps each state's ``t`` and its arrival time on CLOCK_MONOTONIC
(which is system-wide on Linux, so it compares with the tick's own stamps), and reports them
when its stdin is closed.
"""
from __future__ import annotations

import json
import subprocess
import sys

_CHILD = """
import json, sys, time
from motorik.runtime.io import open_session
n = [0]
arrivals = []
latency = sys.argv[3] == "1"
if int(sys.argv[4]):  # a viewer given real-time priority: its own starvation out of the latency
    import os
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(sys.argv[4])))
def on(sample):
    n[0] += 1
    if latency:
        arrivals.append((time.monotonic_ns(), sample.payload.to_bytes()))
with open_session(connect=sys.argv[1]) as s:
    sub = s.declare_subscriber(sys.argv[2], on)
    print("ready", flush=True)
    sys.stdin.read()  # until the benchmark closes our stdin
    sub.undeclare()
    if latency:  # parse after the run: the callback stays as light as a viewer's
        pairs = [(json.loads(p)["t"], ns) for ns, p in arrivals]
        print(json.dumps({"n": n[0], "t": [p[0] for p in pairs], "ns": [p[1] for p in pairs]}), flush=True)
    else:
        print(n[0], flush=True)
"""


class CountingSubscriber:
    """Start with ``CountingSubscriber(endpoint, key)``; ``stop()`` returns the count (-1 on timeout).

    ``latency=True``: ``stop()`` returns ``(count, t [s], arrival [ns, CLOCK_MONOTONIC])``;
    ``priority``: run it under SCHED_FIFO (needs root), so that a loaded machine's scheduling of
    the viewer does not count as the runtime's latency."""

    def __init__(self, endpoint: str, key: str = "motorik/panda/state", *, latency: bool = False, priority: int = 0):
        self.latency = latency
        self.proc = subprocess.Popen([sys.executable, "-c", _CHILD, endpoint, key, "1" if latency else "0", str(priority)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self.proc.stdout.readline()  # "ready": declared and connected

    def stop(self):
        try:
            out = self.proc.communicate(timeout=60)[0].strip()
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return (-1, [], []) if self.latency else -1
        if not self.latency:
            return int(out or 0)
        doc = json.loads(out.splitlines()[-1])
        return doc["n"], doc["t"], doc["ns"]
