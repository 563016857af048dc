"""Real time for every shipped skill: N seconds each at 1 kHz with bus and log, overruns counted.

Issue 21's target: 60 s per skill, no SCHED_FIFO, nothing else running on a 2-core machine:
at most 0.1 % overruns for every shipped skill (``wipe_table``, ``tball`` and ``tumble_box``
included); none with SCHED_FIFO (``--rt-priority 80``, needs root or CAP_SYS_NICE).

Each skill runs as ``motorik run --log`` runs it (``bench/tick.py``'s production pass): the runtime ``make_runtime`` builds (its world
when it has a scene), records pushed into the shared-memory ring, the I/O process publishing
state/tf/events (and the scene's objects and wrenches) on a loopback Zenoh peer and writing the
MCAP log, a viewer in a third process subscribed to the state. A skill that ends is restarted,
so every second is controlled. Nothing is wrapped around the tick: the figures are the pacer's
own (``RealtimeStats``: an overrun is a tick that ended after the next one was due).

Prints per skill: ticks, overruns (count, %, worst), start lateness p99, the tick's compute
time (median, p99), records logged of ticks, states the viewer received; the machine's load
average before and after (the target assumes nothing else runs). Saves ``runs/bench/overruns.json``.

Usage: python bench/overruns.py [--seconds 60] [--skills reach wipe_table] [--rt-priority 80]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

SKILLS = os.path.join(HERE, "..", "skills")
SHIPPED = ("reach", "fork_join", "travelling_salesman", "tball", "tumble_box", "wipe_table")


def run_skill(robot, skill_path: str, seconds: float, log_path: str, rt_priority: int | None,
              spin_margin: float | None = None) -> dict:
    """One skill's run, as `bench/tick.py`'s production pass runs it; the row of the table."""
    from tick import production_round

    compute, stats, path, log, received = production_round(robot, skill_path, seconds, log_path,
                                                           rt_priority=rt_priority, spin_margin=spin_margin)
    return {"path": path, "ticks": stats["ticks"], "overruns": stats["overruns"],
            "worst_overrun_ms": stats["worst_overrun_s"] * 1e3, "lateness_p99_us": stats["p99_jitter_s"] * 1e6,
            "compute_p50_us": float(np.percentile(compute, 50)), "compute_p99_us": float(np.percentile(compute, 99)),
            "records_logged": int((log or {}).get("records", 0) or 0), "received": int(max(received, 0))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="real-time seconds per skill")
    ap.add_argument("--skills", nargs="+", default=list(SHIPPED))
    ap.add_argument("--rt-priority", type=int, default=None, help="SCHED_FIFO priority of the loop (I/O 10 below)")
    ap.add_argument("--spin-margin", type=float, default=None, metavar="S",
                    help="the pacer sleeps until S before a tick is due, then spins (default: RuntimeConfig's)")
    ap.add_argument("--out", default=os.path.join(HERE, "..", "runs", "bench"))
    args = ap.parse_args(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from tqdm import tqdm

    from motorik.robots import load_robot

    robot = load_robot("panda")
    tmp = tempfile.mkdtemp(prefix="motorik-overruns-")
    load0 = os.getloadavg()
    rows = {}
    for name in tqdm(args.skills, desc="skills", unit="skill"):
        rows[name] = run_skill(robot, os.path.join(SKILLS, f"{name}.yaml"), args.seconds,
                               os.path.join(tmp, f"{name}.mcap"), args.rt_priority, args.spin_margin)
    load1 = os.getloadavg()
    from motorik.runtime.loop.config import RuntimeConfig

    sched = (f"SCHED_FIFO {args.rt_priority}" if args.rt_priority else "no SCHED_FIFO") + \
        f", spin margin {1e6 * (args.spin_margin if args.spin_margin is not None else RuntimeConfig().spin_margin):.0f} us"
    print(f"bench/overruns.py: {args.seconds:g} s per skill at 1 kHz, bus + log + viewer, {sched}; "
          f"{os.cpu_count()} CPUs, load average {load0[0]:.2f} before, {load1[0]:.2f} after")
    target = 0.0 if args.rt_priority else 0.1
    print(f"{'skill':<20} {'path':<9} {'ticks':>6} {'overruns':>8} {'%':>6} {'worst ms':>8} {'late p99 us':>11} "
          f"{'tick p50':>8} {'p99 us':>7} {'logged':>7} {'viewer':>7}  target <= {target:g} %")
    met = True
    for name, r in rows.items():
        pct = 100.0 * r["overruns"] / max(r["ticks"], 1)
        ok = pct <= target
        met &= ok
        print(f"{name:<20} {r['path']:<9} {r['ticks']:>6} {r['overruns']:>8} {pct:>6.3f} {r['worst_overrun_ms']:>8.2f} "
              f"{r['lateness_p99_us']:>11.1f} {r['compute_p50_us']:>8.1f} {r['compute_p99_us']:>7.1f} "
              f"{r['records_logged']:>7} {r['received']:>7}  {'met' if ok else 'NOT met'}")
    print(f"target (issue 21: <= {target:g} % overruns for every skill, {sched}): {'met' if met else 'NOT met'}")
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "overruns.json"), "w") as f:
        json.dump({"seconds": args.seconds, "rt_priority": args.rt_priority, "spin_margin": args.spin_margin, "load": [load0, load1], "skills": rows}, f,
                  indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
