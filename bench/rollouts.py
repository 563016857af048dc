"""Rollouts per second of T-ball episodes: serial, a process pool, and Ray on this machine.

The same batch (``--batch`` parameter vectors around the imitation, fixed seed) is run
``--reps`` times by each engine: `SerialEpisodes` (this process), `ProcessPoolEpisodes`
(``--workers`` processes) and `RayEpisodes` (a local Ray instance with ``--workers`` CPUs,
loopback only; its start-up is timed apart). Prints rollouts/s (median, min, max over the
repetitions), the ratio to serial, and whether all three returned the same returns (they
must: the same per-rollout seeds). Under a shared machine the numbers are noisy; the ratio
from one run is what to compare.

Usage: OPENBLAS_NUM_THREADS=1 python bench/rollouts.py [--batch 12] [--reps 2] [--workers 2]
"""
from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # the checkout, for lab/

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=12)
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)

    import ray

    from motorik.learners import ProcessPoolEpisodes, SerialEpisodes
    from motorik.learners.ray_episodes import RayEpisodes
    from lab.applications.tball import SKILL
    from motorik.runtime.learning.world_episodes import WorldRollout

    rollout = WorldRollout(SKILL)
    rng = np.random.default_rng(0)
    thetas = rollout.clip(rollout.theta0 + 0.1 * (rollout.high - rollout.low) * rng.standard_normal((args.batch, rollout.n_params)))
    t0 = time.perf_counter()
    on_ray = RayEpisodes(rollout, returns_only=True, seed=5, address="local", num_cpus=args.workers)
    ray_start = time.perf_counter() - t0
    pool = ProcessPoolEpisodes(rollout, returns_only=True, seed=5, workers=args.workers)
    serial = SerialEpisodes(rollout, returns_only=True, seed=5)
    engines = {"serial": serial, f"process pool ({args.workers})": pool, f"ray local ({args.workers} cpus)": on_ray}
    walls = {k: [] for k in engines}
    returns = {k: [] for k in engines}
    pool.evaluate(thetas[:args.workers])  # workers load the robot once, as in a learning run
    on_ray.evaluate(thetas[:args.workers])
    for name in engines:
        engines[name].batch_index = 0
    for rep in range(args.reps):
        for name, eng in engines.items():
            w0 = time.perf_counter()
            returns[name].append(eng.evaluate(thetas))
            walls[name].append(time.perf_counter() - w0)
    pool.close()
    on_ray.close()
    same = all(np.array_equal(returns["serial"][r], returns[n][r]) for n in engines for r in range(args.reps))
    print(f"bench/rollouts.py: T-ball episodes ({rollout.n_params} parameters), batch {args.batch}, {args.reps} reps; "
          f"ray {ray.__version__}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    base = np.median([args.batch / w for w in walls["serial"]])
    for name, w in walls.items():
        rate = np.array([args.batch / x for x in w])
        print(f"  {name:<22} {np.median(rate):6.2f} rollouts/s (min {rate.min():.2f}, max {rate.max():.2f})  "
              f"x{np.median(rate) / base:.2f} serial")
    print(f"  ray start-up {ray_start:.1f} s (once per learning run); same returns in all three: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
