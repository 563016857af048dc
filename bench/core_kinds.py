"""Every primitive kind through the public tick, against the physics floor of the skill's own world.

For each skill (the shipped ones, and two kinds written afresh: the wipe with the impedance law,
and a reach under the passive null-space law), in the same process and in interleaved rounds:

* floor: Pinocchio ``computeAllTerms`` on the runtime's own controller model (with the skill's
  tools) + one raw ``world.step()`` of a copy of the skill's own DART world (its table, box,
  sensors), the robot held in gravity compensation at rest;
* tick: ``Runtime.tick()`` of ``make_runtime(skill)`` (a `WorldRuntime` for a scene skill) in
  fast mode (no pacing, no I/O), joint limits on, on the path it takes by itself (``auto``:
  the compiled core unless a primitive needs the reference) and, with ``--reference``, on the
  reference path too. A skill that ends is restarted (the restart is not timed).

Prints per skill the path taken, the medians with p10/p90 [us] and the ratio to the floor
(target: tick <= 4x its floor), and the machine's load average.

Usage: python bench/core_kinds.py [--ticks 3000] [--rounds 3] [--skills wipe_table tumble_box] [--reference]
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _floor import floor_times  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
SKILLS = os.path.join(HERE, "..", "skills")
SHIPPED = ("reach", "fork_join", "travelling_salesman", "tball", "tumble_box", "wipe_table")
FRESH = ("impedance_wipe", "passive_reach")


def _q(a, p):
    return float(np.percentile(np.asarray(a, dtype=float), p))


def _row(name, a_us, floor_us, width=30):
    med, p10, p90 = _q(a_us, 50), _q(a_us, 10), _q(a_us, 90)
    return f"{name:<{width}} {med:>8.1f} [{p10:>7.1f}, {p90:>7.1f}]  {med / floor_us:>6.2f}x"


def load(name):
    """``(skill, config overrides)`` of a shipped skill or one of the fresh kinds."""
    from motorik.tasks import load_skill, loads_skill

    if name == "impedance_wipe":
        with open(os.path.join(SKILLS, "wipe_table.yaml")) as f:
            text = f.read()
        text = text.replace("force: {law: hybrid, sensor: hand, normal: [0, 0, 1], target: 10, gain: 5}",
                            "force: {law: impedance, sensor: hand, normal: [0, 0, 1], target: 10, mass: 10}")
        return loads_skill(text), {}
    if name == "passive_reach":
        return load_skill(os.path.join(SKILLS, "reach.yaml")), {"null_space": "passive"}
    return load_skill(os.path.join(SKILLS, f"{name}.yaml")), {}


def floor_round(rt, skill, n):
    """``n`` (computeAllTerms, world.step) pairs [us] on a copy of the runtime's world."""
    from motorik.runtime.control.scene_binding import build_world

    return floor_times(rt.model, build_world(rt.robot, skill, rt.config.dt), n)


def tick_round(rt, n):
    """``n`` timed ``Runtime.tick()`` calls [us] (restarts between them untimed)."""
    out = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter_ns()
        rec = rt.tick()
        out[i] = (time.perf_counter_ns() - t0) / 1e3
        if rec.done or rec.fault:
            rt.restart()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=3000, help="timed ticks per skill per round")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--skills", nargs="+", default=list(SHIPPED + FRESH))
    ap.add_argument("--reference", action="store_true", help="also time the reference path")
    args = ap.parse_args(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

    from motorik.robots import load_robot
    from motorik.runtime import RuntimeConfig
    from motorik.runtime.learning.world_runtime import make_runtime

    robot = load_robot("panda")
    load0 = os.getloadavg()[0]
    print(f"motorik tick per primitive kind on panda; load average {load0:.1f} on {os.cpu_count()} CPUs")
    print(f"{'':<30} {'median':>8} [{'p10':>7}, {'p90':>7}]  x floor   (us)")
    cores = ("auto", "reference") if args.reference else ("auto",)
    for name in args.skills:
        skill_cfg = {}
        runtimes = {}
        for core in cores:
            skill, skill_cfg = load(name)
            runtimes[core] = make_runtime(skill, robot, config=RuntimeConfig(realtime=False, core=core, **skill_cfg))
        floors, ticks = [], {c: [] for c in cores}
        for _ in range(args.rounds):
            floors.append(floor_round(runtimes["auto"], load(name)[0], 1000))
            for core, rt in runtimes.items():
                ticks[core].append(tick_round(rt, args.ticks))
        floors.append(floor_round(runtimes["auto"], load(name)[0], 1000))
        floor = np.concatenate(floors)
        f50 = _q(floor, 50)
        rt = runtimes["auto"]
        path = rt.config.core + (f" ({rt.reference_reason})" if rt.reference_reason else "")
        print(f"== {name}: path {path}")
        print("  " + _row("floor (cAT + own world step)", floor, f50, 28))
        for core in cores:
            t = np.concatenate(ticks[core])
            label = f"tick ({runtimes[core].config.core})"
            verdict = ("met" if _q(t, 50) <= 4 * f50 else "NOT met") if core == "auto" else ""
            print("  " + _row(label, t, f50, 28) + (f"   target <= 4x: {verdict}" if verdict else ""))
    print(f"load average {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
