"""The cost of a T-ball rollout against its physics floor, and serial rollouts/s, for one checkout or two.

A rollout (`WorldRollout.run`: the world built from the skill's source, the episode ticked in
fast mode until the ball lands or the skill ends) costs its wall time; its floor is its ticks
times the floor of one tick of the same world: Pinocchio ``computeAllTerms`` on the
controller's model plus one raw DART ``world.step()`` of the T-ball world (bench/_floor.py),
measured in the same process between the rollouts. Target (issue 21): a rollout costs
<= 5x (its ticks x its floor).

The same batch (``--batch`` parameter vectors around the imitation, seed 0, as in
bench/rollouts.py) runs serially in ``--rounds`` rounds, each round in a fresh worker process
of every interpreter given: this checkout's (``sys.executable``) and, with ``--compare
PYTHON``, another checkout's (e.g. ``/work/main/.venv/bin/python``: the code before a change).
Rounds alternate between the interpreters, so both see the same machine load; the ratio of
their medians is the before/after of one run.

Prints per interpreter: the per-rollout cost ratio (median [p10, p90] over every rollout of
every round; in wall time, and in this thread's CPU time against the floor's, which another
process's load inflates less), the setup (world, bind, core) per rollout, the floor per tick, serial rollouts/s
(median over rounds), and the load average.

Usage: OPENBLAS_NUM_THREADS=1 python bench/rollout_cost.py [--batch 6] [--rounds 3] [--compare /work/main/.venv/bin/python]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SKILL = os.path.normpath(os.path.join(HERE, "..", "skills", "tball.yaml"))


def worker(batch: int, skill: str) -> dict:
    """One round in this process: every rollout's wall [s], ticks and setup [s], the floor [us]."""
    sys.path.insert(0, HERE)
    from _floor import floor_times

    from motorik.robots import load_robot
    from motorik.runtime.control.scene_binding import build_world
    from motorik.runtime.learning.world_episodes import WorldRollout
    from motorik.runtime.learning.world_runtime import WorldRuntime
    from motorik.tasks import load_skill

    rollout = WorldRollout(skill)
    rng = np.random.default_rng(0)
    thetas = rollout.clip(rollout.theta0 + 0.1 * (rollout.high - rollout.low) * rng.standard_normal((batch, rollout.n_params)))
    robot = load_robot(rollout.robot_name)
    sk = load_skill(skill)
    probe = WorldRuntime(sk, robot, config=rollout.config)  # the controller's model with the skill's tools
    world = build_world(robot, load_skill(skill), rollout.config.dt)
    rollout.run(thetas[0])  # imports, caches: as in a learning run, the first rollout is not timed
    walls, cpus, ticks, setups, floors, floor_cpu = [], [], [], [], [], []
    for i, th in enumerate(thetas):
        c0 = time.thread_time()
        floors.append(floor_times(probe.model, world, 500))
        floor_cpu.append((time.thread_time() - c0) / 500)
        first = {}

        def on_tick(rt, r, first=first):
            if not first:
                first["t"] = time.perf_counter()

        c0, t0 = time.thread_time(), time.perf_counter()
        res = rollout.run(th, np.random.default_rng(5 + i), on_tick=on_tick)
        t1 = time.perf_counter()
        cpus.append(time.thread_time() - c0)
        walls.append(t1 - t0)
        ticks.append(res.ticks)
        setups.append(first.get("t", t1) - t0)
    floors.append(floor_times(probe.model, world, 500))
    return {"walls": walls, "cpus": cpus, "ticks": ticks, "setups": setups,
            "floor_us": float(np.median(np.concatenate(floors))), "floor_cpu_us": float(np.median(floor_cpu)) * 1e6}


def _q(a, p):
    return float(np.percentile(np.asarray(a, dtype=float), p))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=6, help="rollouts per round")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--skill", default=SKILL)
    ap.add_argument("--compare", metavar="PYTHON", help="another checkout's interpreter, run in alternate rounds")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    if args.worker:
        print(json.dumps(worker(args.batch, args.skill)))
        return 0
    pythons = {"this checkout": sys.executable}
    if args.compare:
        pythons["--compare"] = args.compare
    results = {k: [] for k in pythons}
    load0 = os.getloadavg()[0]
    for _ in range(args.rounds):
        for name, py in pythons.items():
            out = subprocess.run([py, os.path.abspath(__file__), "--worker", "--batch", str(args.batch), "--skill", args.skill],
                                 check=True, capture_output=True, text=True, cwd=HERE).stdout
            results[name].append(json.loads(out.strip().splitlines()[-1]))
    print(f"bench/rollout_cost.py: T-ball rollouts ({args.skill}), {args.batch} per round x {args.rounds} rounds, "
          f"serial; load average {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end, {os.cpu_count()} CPUs")
    rates = {}
    for name, py in pythons.items():
        rounds = results[name]
        cost, cost_cpu, setup, floor = [], [], [], []
        for r in rounds:
            floor.append(r["floor_us"])
            for w, c, k, s in zip(r["walls"], r["cpus"], r["ticks"], r["setups"]):
                cost.append(w / (k * r["floor_us"] * 1e-6))
                cost_cpu.append(c / (k * r["floor_cpu_us"] * 1e-6))
                setup.append(s * 1e3)
        rate = [len(r["walls"]) / sum(r["walls"]) for r in rounds]
        rates[name] = float(np.median(rate))
        ticks = [k for r in rounds for k in r["ticks"]]
        print(f"  {name} ({py}):")
        print(f"    rollout / (ticks x floor) {_q(cost, 50):6.2f}x [p10 {_q(cost, 10):.2f}, p90 {_q(cost, 90):.2f}]  "
              f"target <= 5x: {'met' if _q(cost, 50) <= 5 else 'NOT met'}")
        print(f"    in CPU time (this thread's; less sensitive to other load): {_q(cost_cpu, 50):6.2f}x "
              f"[p10 {_q(cost_cpu, 10):.2f}, p90 {_q(cost_cpu, 90):.2f}]; serial rollouts/s by CPU time "
              f"{np.median([len(r['cpus']) / sum(r['cpus']) for r in rounds]):.2f}")
        print(f"    floor {np.median(floor):.1f} us per tick; {np.median(ticks):.0f} ticks per rollout; "
              f"setup {_q(setup, 50):.1f} ms per rollout [p10 {_q(setup, 10):.1f}, p90 {_q(setup, 90):.1f}]")
        print(f"    {rates[name]:.2f} rollouts/s serial (median over rounds; min {min(rate):.2f}, max {max(rate):.2f})")
    if args.compare:
        print(f"  rollouts/s this checkout / --compare: {rates['this checkout'] / rates['--compare']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
