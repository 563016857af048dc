"""What hosting a skill's world costs a real-time daemon (issue 21): load latency and the loop's rate.

    .venv/bin/python bench/daemon_world.py [--idle 6] [--loads 10]

A real-time daemon (1 kHz, logging on) in its own process; a state subscriber in another
process records every sample's simulated time and arrival time (bench/abuse.py's helpers:
the rate of a 1 s window is the ticks its samples span over its wall time). Phases:

1. ``idle``: nothing happens;
2. ``plain``: `--loads` loads of skills/reach.yaml (no scene; the floor of a load's latency);
3. ``world``: `--loads` loads of skills/wipe_table.yaml (its DART world with the table, the
   sponge and the wrist sensor is built on the command's thread, off the loop);
4. ``starts``: `--loads` times ``load wipe_table start`` (a new world built, then installed
   at the safe point with the robot carried over), 0.3 s of it, ``stop``;
5. ``inworld``: nothing happens, the robot idling in the last start's world;
6. ``back``: ``load reach start`` (back to the robot alone) and 4 s of it;
7. ``idle`` again.

Printed: per phase the median and p10/p90 of the 1 s window rates and their ratio to the
idle median (target >= 0.95), the load round trips (median, p10, p90) and their ratio to the
plain loads', the daemon's overruns per phase, and the host's load average.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.join(ROOT, "bench"))
sys.path.insert(0, os.path.join(ROOT, "tests"))

from abuse import SUBSCRIBER, start_daemon, wait_ready, window_rates  # noqa: E402

from motorik.runtime.io import call, endpoint, free_port, open_session  # noqa: E402

SKILLS = os.path.join(ROOT, "skills")


def pct(x) -> str:
    x = np.asarray(x, dtype=float)
    if not x.size:
        return "n/a"
    return f"median {np.median(x):.4g} (p10 {np.percentile(x, 10):.4g}, p90 {np.percentile(x, 90):.4g})"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--idle", type=float, default=6.0)
    ap.add_argument("--loads", type=int, default=10)
    args = ap.parse_args()
    print(f"bench/daemon_world.py: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
    port = free_port()
    ep = endpoint(port)
    daemon = start_daemon(tempfile.mkdtemp(prefix="world-logs-"), port, quiet=True)
    session = open_session(connect=ep)
    sub = None
    try:
        wait_ready(session)
        time.sleep(2.0)  # the skill checker's worker finishes importing
        sub = subprocess.Popen([sys.executable, "-c", SUBSCRIBER, ep], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                               text=True)
        sub.stdout.readline()
        marks, rtt = [], {}

        def phase(name, fn):
            o0 = call(session, "panda", "status")["overruns"]
            a = time.monotonic_ns()
            fn()
            b = time.monotonic_ns()
            marks.append((name, a, b, call(session, "panda", "status")["overruns"] - o0))

        def loads(name, body, after=None):
            def run():
                out = rtt.setdefault(name, [])
                for _ in range(args.loads):
                    t0 = time.perf_counter()
                    call(session, "panda", "load", body, timeout=60.0)
                    out.append(time.perf_counter() - t0)
                    if after is not None:
                        after()
                    time.sleep(0.5)  # the loop's rate between loads is part of the phase
            return run

        def stop_after():
            time.sleep(0.3)
            call(session, "panda", "stop", timeout=10.0)

        phase("idle", lambda: time.sleep(args.idle))
        phase("plain", loads("plain", {"path": os.path.join(SKILLS, "reach.yaml")}))
        phase("world", loads("world", {"path": os.path.join(SKILLS, "wipe_table.yaml")}))
        phase("starts", loads("starts", {"path": os.path.join(SKILLS, "wipe_table.yaml"), "start": True}, stop_after))
        phase("inworld", lambda: time.sleep(args.idle))  # the robot idles in wipe_table's world

        def back():
            call(session, "panda", "load", {"path": os.path.join(SKILLS, "reach.yaml"), "start": True}, timeout=60.0)
            time.sleep(4.0)  # reach runs to done, in the robot-alone world
        phase("back", back)
        phase("idle2", lambda: time.sleep(args.idle))
        out, _ = sub.communicate("", timeout=60)
        import orjson

        data = orjson.loads(out)
        wall, sim = np.array(data["wall"], dtype=np.int64), np.array(data["sim"])
        idle = None
        for name, a, b, overruns in marks:
            rates = window_rates(wall, sim, a, b)
            med = float(np.median(rates)) if rates else float("nan")
            idle = med if idle is None else idle
            print(f"{name:7s} rate [Hz] {pct(rates)}; ratio to idle {med / idle:.3f}; overruns {overruns} "
                  f"in {(b - a) / 1e9:.1f} s")
        for name, x in rtt.items():
            print(f"load round trip {name:6s} [s] {pct(x)}; ratio to plain {np.median(x) / np.median(rtt['plain']):.2f}")
        print(f"load average {os.getloadavg()[0]:.1f} at the end (other work on the host makes rates noisy)")
    finally:
        if sub is not None and sub.poll() is None:
            sub.kill()
        session.close()
        daemon.terminate()
        daemon.wait(timeout=30)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
