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


def _median_us(fn, calls: int, rounds: int):
    """Median and interquartile range of the per-call time [µs] over ``rounds`` batches of ``calls``."""
    per = []
    for _ in range(rounds):
        t0 = time.perf_counter_ns()
        fn(calls)
        per.append((time.perf_counter_ns() - t0) / calls / 1e3)
    per = np.array(per)
    return float(np.median(per)), float(np.percentile(per, 75) - np.percentile(per, 25))


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=200, help="random Panda states cycled through (default 200)")
    parser.add_argument("--rounds", type=int, default=15, help="timing batches; the median is over these (default 15)")
    args = parser.parse_args(argv)

    import pinocchio as pin

    from motorik.robots import load_robot
    from motorik.runtime.constraints import FrameAttractor, JointAttractor, PostureLaw
    from motorik.runtime.gauss import GaussSolver, gauss_solve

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
    calls = 2000
    for fn in (floor, solver_loop(GaussSolver(m.nv, "M^-2"), 2)):  # warm-up
        fn(calls)
    rows = []
    for metric in ("M^-2", "M^-1", "I"):
        solver = GaussSolver(m.nv, metric)
        for n_levels in (1, 2, 3):
            # interleave floor and candidate so that machine load hits both alike
            f_med, f_iqr = _median_us(floor, calls, args.rounds)
            s_med, s_iqr = _median_us(solver_loop(solver, n_levels), calls, args.rounds)
            g_med, _ = _median_us(functional_loop(metric, n_levels), calls, args.rounds)
            rows.append((metric, n_levels, s_med, s_iqr, g_med, f_med, f_iqr))
    print(f"\n{'metric':<6} {'levels':>6} {'solve [us]':>11} {'(IQR)':>7} {'gauss_solve [us]':>17} "
          f"{'computeAllTerms [us]':>21} {'ratio solve/floor':>18}")
    for metric, n_levels, s_med, s_iqr, g_med, f_med, f_iqr in rows:
        print(f"{metric:<6} {n_levels:>6} {s_med:>11.1f} {s_iqr:>7.1f} {g_med:>17.1f} {f_med:>21.2f} {s_med / f_med:>17.1f}x")
    two = [r for r in rows if r[1] == 2]
    worst = max(r[2] / r[5] for r in two)
    print(f"\n2-level target (<= 8x computeAllTerms): M^-2 {two[0][2] / two[0][5]:.1f}x, worst metric {worst:.1f}x -> "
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
    calls_pink = 500
    p_med, p_iqr = _median_us(pink_iteration, calls_pink, args.rounds)
    f_med, _ = _median_us(floor, calls, args.rounds)
    s_med, _ = _median_us(solver_loop(GaussSolver(m.nv, "M^-2"), 2), calls, args.rounds)
    print(f"\npink {_version('pin-pink')} (quadprog): solve_ik + integrate_inplace for hand position + posture: "
          f"{p_med:.1f} us (IQR {p_iqr:.1f}) per iteration = {p_med / f_med:.1f}x computeAllTerms ({f_med:.2f} us);")
    print(f"  beside it, a 2-level Gauss solve (M^-2) in the same run: {s_med:.1f} us. pink is a velocity QP "
          "(includes its own kinematics and limit handling), the Gauss solve a torque law on precomputed terms: "
          "a reference point, not a like-for-like ratio.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
