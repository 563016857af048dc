"""What arrival costs: a primitive reporting its goal distance, angle and speed every tick.

    .venv/bin/python bench/arrival.py [--ticks 500] [--repeats 15] [--core reference|compiled]

The guard terms ``goal_dist``/``goal_angle``/``speed('p')`` and the ``reached`` criterion read
values each active `BoundPrimitive` computes after its advance (`BoundPrimitive.arrival`:
the DMP's current goal, the frame's position/rotation and Jacobian-times-q̇ from the cached
kinematics). Measured in the same run, in alternating batches of real ticks of
``skills/fork_join.yaml`` (a hand reach at priority 0, a 7-joint posture at priority 1):
the tick with arrival, and the same tick with ``arrival``/``report`` replaced by no-ops (the
floor: the tick as it was without the terms). Also the per-call cost of ``arrival`` beside
``advance`` for each primitive. Medians with p10/p90; the machine's load is printed.
"""
from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def pct(xs) -> str:
    p10, p50, p90 = np.percentile(xs, [10, 50, 90])
    return f"{p50:8.1f}  [{p10:7.1f}, {p90:7.1f}]"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--core", default="reference", choices=("reference", "compiled"))
    args = ap.parse_args(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from motorik.robots import load_robot
    from motorik.runtime import Runtime
    from motorik.runtime.control.binding import BoundPrimitive
    from motorik.runtime.loop.config import RuntimeConfig
    from motorik.tasks import load_skill

    print(f"bench/arrival.py  python {platform.python_version()}  numpy {np.__version__}  core {args.core}  "
          f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} cpus")
    robot = load_robot("panda")
    path = os.path.join(ROOT, "skills", "fork_join.yaml")
    real_arrival, real_report = BoundPrimitive.arrival, BoundPrimitive.report
    noop = lambda *a, **k: None  # noqa: E731
    times = {"with arrival": [], "without (floor)": []}
    for rep in range(args.repeats):
        for variant in (("with arrival", real_arrival, real_report), ("without (floor)", noop, noop)):
            name, arrival, report = variant
            BoundPrimitive.arrival, BoundPrimitive.report = arrival, report
            try:
                rt = Runtime(load_skill(path), robot,
                             config=RuntimeConfig(realtime=False, core=args.core, limits=args.core == "reference"))
                for _ in range(200):  # into the fork: both primitives active
                    rt.tick()
                t0 = time.perf_counter_ns()
                for _ in range(args.ticks):
                    rt.tick()
                times[name].append((time.perf_counter_ns() - t0) / args.ticks / 1e3)
            finally:
                BoundPrimitive.arrival, BoundPrimitive.report = real_arrival, real_report
    print(f"\n{args.repeats} batches of {args.ticks} ticks, alternating; us per tick: median [p10, p90]")
    for name, xs in times.items():
        print(f"  tick {name:18s} {pct(xs)}")
    ratio = np.array(times["with arrival"]) / np.array(times["without (floor)"])
    print(f"  ratio with/without (per batch pair): median {np.median(ratio):.3f}  "
          f"[{np.percentile(ratio, 10):.3f}, {np.percentile(ratio, 90):.3f}]")

    model = robot.model
    sk = load_skill(path)
    q = np.asarray(model.q_rest, dtype=float)
    qd = np.full(model.nv, 0.1)
    model.compute(q, qd)
    print("\nper call, us: median [p10, p90] of 21 batches of 500")
    for name in ("reach", "posture"):
        bp = BoundPrimitive(sk.primitives[name], model)
        bp.start(model, q, qd, None)
        adv, arr = [], []
        for _ in range(21):
            t0 = time.perf_counter_ns()
            for _ in range(500):
                bp.advance(1e-3, model, q, qd)
            adv.append((time.perf_counter_ns() - t0) / 500 / 1e3)
            t0 = time.perf_counter_ns()
            for _ in range(500):
                bp.arrival(model, q, qd)
            arr.append((time.perf_counter_ns() - t0) / 500 / 1e3)
        print(f"  {name:8s} advance (incl. arrival) {pct(adv)}   arrival alone {pct(arr)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
