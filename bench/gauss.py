"""Benchmark: the Gauss solver on the Panda, against Pinocchio's computeAllTerms (the floor) and pink.

Prints the median microseconds per ``GaussSolver.solve`` (and per functional ``gauss_solve``)
for 1, 2 and 3 priority levels, each beside the same-run median of
``pinocchio.computeAllTerms`` (the rigid-body terms every tick needs anyway) as a ratio,
and pink's per-iteration time for an end-effector position task plus a posture task (a
velocity-level QP solved with quadprog: a reference point, not a like-for-like ratio).

Levels: 1 = hand position (3 rows); 2 = + hand orientation (3 rows); 3 = + joint posture
(7 rows, rank 1 in what is left). Each with the null-space law u1 = u0 + C + G.

Usage: .venv/bin/python bench/gauss.py [--states 200] [--rounds 15]
Target (issue 2): a 2-level solve within 8x of computeAllTerms.
"""
from __future__ import annotations

import argparse
import platform
import sys
import time
from importlib import metadata

import numpy as np


def _paired_us(fn, floor, calls: int, rounds: int, floor_calls: int | None = None):
    """Alternate batches of ``fn`` and ``floor`` so that machine load hits both alike.

    Returns (median µs of fn, IQR, median µs of floor, median of the per-pair ratios).
    """
    floor_calls = floor_calls or calls
    a, b = [], []
    for _ in range(rounds):
        t0 = time.perf_counter_ns()
        floor(floor_calls)
        t1 = time.perf_counter_ns()
        fn(calls)
        t2 = time.perf_counter_ns()
        b.append((t1 - t0) / floor_calls / 1e3)
        a.append((t2 - t1) / calls / 1e3)
    a, b = np.array(a), np.array(b)
    return (float(np.median(a)), float(np.percentile(a, 75) - np.percentile(a, 25)), float(np.median(b)),
            float(np.median(a / b)))


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=200, help="random Panda states cycled through (default 200)")
    parser.add_argument("--rounds", type=int, default=31, help="timing batches; the median is over these (default 31)")
    args = parser.parse_args(argv)

    import pinocchio as pin

    from motorik.robots import load_robot
    from motorik.runtime.control.constraints import FrameAttractor, JointAttractor, PostureLaw
    from motorik.runtime.control.gauss import GaussSolver, gauss_solve

    robot = load_robot("panda")
    m = robot.model
    rng = np.random.default_rng(0)
    pos = FrameAttractor("panda_hand", kp=400.0, kd=40.0, mode="position")
    ori = FrameAttractor("panda_hand", kp=100.0, kd=20.0, mode="orientation")
    post = JointAttractor(m.nv, kp=25.0, kd=10.0)
    post.set_target(m.q_rest)
    law = PostureLaw(m.q_rest, 25.0, 10.0)
    # precomputed inputs: the benchmark times the solve alone
    states, inputs = [], []
    for _ in range(args.states):
        q = m.q_lower + (m.q_upper - m.q_lower) * rng.uniform(0.05, 0.95, m.nv)
        qd = rng.uniform(-1.0, 1.0, m.nv)
        m.compute(q, qd)
        pos.set_target(m.position("panda_hand") + rng.normal(scale=0.05, size=3))
        ori.set_target(rotation=m.rotation("panda_hand"))
        A0, b0 = pos.compute(m, q, qd)
        A1, b1 = ori.compute(m, q, qd)
        A2, b2 = post.compute(m, q, qd)
        cons = [(A0.copy(), b0.copy()), (A1.copy(), b1.copy()), (A2.copy(), b2.copy())]
        inputs.append((m.M.copy(), -m.h.copy(), cons, law.u1(m, q, qd).copy()))
        states.append((q, qd))
    pm, pdata = m.pin_model, m.pin_model.createData()
    S = len(states)

    def floor(calls):
        for i in range(calls):
            q, qd = states[i % S]
            pin.computeAllTerms(pm, pdata, q, qd)

    def solver_loop(solver, n_levels):
        def run(calls):
            solve = solver.solve
            for i in range(calls):
                M, F, cons, u1 = inputs[i % S]
                solve(M, F, [[c] for c in cons[:n_levels]], u1)
        return run

    def functional_loop(metric, n_levels):
        def run(calls):
            for i in range(calls):
                M, F, cons, u1 = inputs[i % S]
                gauss_solve(M, F, [[c] for c in cons[:n_levels]], N=metric, u1=u1)
        return run

    print("motorik bench/gauss.py: Gauss solver on panda (nv = 7), levels = hand position | + orientation | + posture")
    print(f"python {platform.python_version()}, numpy {np.__version__}, scipy {_version('scipy')}, "
          f"pin {_version('pin')}, pin-pink {_version('pin-pink')}, quadprog {_version('quadprog')}, "
          f"motorik {_version('motorik')}; {platform.machine()} {platform.system()}")
    calls = 500
    for fn in (floor, solver_loop(GaussSolver(m.nv, "M^-2"), 2)):  # warm-up
        fn(calls)
    rows = []
    for metric in ("M^-2", "M^-1", "I"):
        solver = GaussSolver(m.nv, metric)
        for n_levels in (1, 2, 3):
            s_med, s_iqr, f_med, ratio = _paired_us(solver_loop(solver, n_levels), floor, calls, args.rounds)
            g_med, _, _, g_ratio = _paired_us(functional_loop(metric, n_levels), floor, calls, args.rounds)
            rows.append((metric, n_levels, s_med, s_iqr, g_med, f_med, ratio, g_ratio))
    print(f"\n{'metric':<6} {'levels':>6} {'solve [us]':>11} {'(IQR)':>7} {'gauss_solve [us]':>17} "
          f"{'computeAllTerms [us]':>21} {'solve/floor':>12} {'gauss_solve/floor':>18}")
    for metric, n_levels, s_med, s_iqr, g_med, f_med, ratio, g_ratio in rows:
        print(f"{metric:<6} {n_levels:>6} {s_med:>11.1f} {s_iqr:>7.1f} {g_med:>17.1f} {f_med:>21.2f} {ratio:>11.1f}x"
              f" {g_ratio:>17.1f}x")
    print("(ratios: median over paired batches, floor and candidate run back to back; solve = a reused "
          "GaussSolver, gauss_solve = the functional face)")
    two = [r for r in rows if r[1] == 2]
    worst = max(r[6] for r in two)
    print(f"\n2-level target (<= 8x computeAllTerms): M^-2 {two[0][6]:.1f}x, worst metric {worst:.1f}x -> "
          f"{'met' if worst <= 8.0 else 'NOT met'}")

    # pink: one differential-IK iteration (QP with quadprog) for hand position + posture
    try:
        import pink
        from pink.tasks import FrameTask, PostureTask
    except ImportError as exc:
        print(f"pink not available ({exc}); install the bench extra (pin-pink, quadprog)")
        return 0
    configuration = pink.Configuration(pm, pm.createData(), m.q_rest.copy())
    hand = FrameTask("panda_hand", position_cost=1.0, orientation_cost=0.0)
    posture = PostureTask(cost=1e-3)
    target = configuration.get_transform_frame_to_world("panda_hand").copy()
    target.translation = target.translation + np.array([0.05, 0.05, -0.05])
    hand.set_target(target)
    posture.set_target(m.q_rest.copy())
    tasks = [hand, posture]
    dt = 1e-3

    def pink_iteration(calls):
        for _ in range(calls):
            v = pink.solve_ik(configuration, tasks, dt, solver="quadprog")
            configuration.integrate_inplace(v, dt)

    pink_iteration(200)
    p_med, p_iqr, f_med, p_ratio = _paired_us(pink_iteration, floor, 200, args.rounds, floor_calls=500)
    s_med, _, _, s_ratio = _paired_us(solver_loop(GaussSolver(m.nv, "M^-2"), 2), floor, 500, args.rounds)
    print(f"\npink {_version('pin-pink')} (quadprog): solve_ik + integrate_inplace for hand position + posture: "
          f"{p_med:.1f} us (IQR {p_iqr:.1f}) per iteration = {p_ratio:.1f}x computeAllTerms ({f_med:.2f} us);")
    print(f"  beside it, a 2-level Gauss solve (M^-2) in the same run: {s_med:.1f} us = {s_ratio:.1f}x. pink is a "
          "velocity QP (with its own kinematics), the Gauss solve a torque law on precomputed terms: "
          "a reference point, not a like-for-like ratio.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
