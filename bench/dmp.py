"""Benchmark: motorik.primitives.DiscreteDMP / QuaternionDMP vs movement_primitives' DMP / CartesianDMP.

Part 1, imitation of real human movement (issue 15): fitting 50 basis functions per dimension
to 1000 samples of recorded handwriting, 2-D (each of the 30 LASA letters, demonstration 0)
and 7-D (the x/y channels of four letters side by side, 10 combinations), in one run: fit time
of each library (medians over repeats), the ratio motorik / peer per demo, and the
reproduction RMSE of each (rollout at the demo's step vs. the demo). motorik's fit is timed
"cold" (its per-length design cache cleared before every fit: what fitting demos of new
lengths costs) and "warm" (a second demo of the same length: what a library of same-length
demos or a re-fit costs).

Part 2, the same demonstrations for both (minimum-jerk reaches, 1000 samples at 1 ms, 1-DOF
and 7-DOF): rollout time per step, step() time, reproduction RMSE, and a batch of 100
rollouts vs. 100 single ones.

Part 3, orientation (issue 12): ten pose demos (minimum-jerk position reach, a 2.5 rad turn about
a wobbling axis), motorik's DiscreteDMP for the position with QuaternionDMP for the orientation
against movement_primitives' CartesianDMP (Ude et al. 2014): fit, rollout and step() time,
position RMSE and RMS orientation angle error; plus one demo turning 4 rad (its start more
than π from the goal).

Prints medians (and min..max, or p10/p90 over demos) and the ratio motorik / peer measured in
the same run. Timing with OPENBLAS_NUM_THREADS=1.

    .venv/bin/python bench/dmp.py [--repeats 7] [--no-plot] [--part all|1|2|3]
"""

from __future__ import annotations

import argparse
import platform
import os
import sys
import time
from importlib.metadata import version
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # the checkout, for lab/

import numpy as np

from motorik.primitives import DiscreteDMP
from motorik.primitives.imitation import trajectory_design

N_SAMPLES, DT, N_BASIS, BATCH = 1000, 1e-3, 50, 100


def demo(n_dims: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(-1, 1, n_dims), rng.uniform(-1, 1, n_dims)
    t = np.arange(N_SAMPLES) * DT
    x = t / t[-1]
    return t, a + (b - a) * (10 * x**3 - 15 * x**4 + 6 * x**5)[:, None]


def timed(fn, repeats: int, inner: int = 1):
    """Median, min, max [s] per call of ``fn`` over ``repeats`` runs of ``inner`` calls."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            res = fn()
        out.append((time.perf_counter() - t0) / inner)
    return float(np.median(out)), float(np.min(out)), float(np.max(out)), res


def peer_fit(t, y):
    from movement_primitives.dmp import DMP

    # the peer integrates at its dt: the demo's own step, so that its rollout has the demo's samples
    d = DMP(y.shape[1], execution_time=float(t[-1]), dt=float(t[1] - t[0]), n_weights_per_dim=N_BASIS)
    d.imitate(t, y)
    d.configure(start_y=y[0], goal_y=y[-1])
    return d


def peer_steps(d, y, n):
    d.reset()
    yy, yd = y[0].copy(), np.zeros(y.shape[1])
    for _ in range(n):
        yy, yd = d.step(yy, yd)
    return yy


def own_steps(d, n):
    d.reset()
    for _ in range(n):
        out = d.step(DT)
    return out


def rmse(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)))


def fmt(x, unit):
    scale = {"ms": 1e3, "us": 1e6}[unit]
    return f"{x[0] * scale:9.3f} ({x[1] * scale:.3g}..{x[2] * scale:.3g})"


def real_demos():
    """(label, t (1000,), y (1000, n)): 2-D LASA letters and 7-D side-by-side combinations."""
    from lab.fixtures.handwriting import _raw, lasa_shapes

    def resampled(name, k=0):
        t, p = _raw(name, k)
        t = t - t[0]
        tu = np.linspace(0.0, t[-1], N_SAMPLES)
        return tu, np.stack([np.interp(tu, t, c) for c in (p / 100.0).T], axis=1)  # [dm]: O(0.4)

    shapes = lasa_shapes()
    out2 = [(f"2-D {name}", *resampled(name)) for name in shapes]
    rng = np.random.default_rng(0)
    out7 = []
    for c in range(10):
        names = rng.choice(shapes, 4, replace=False)
        parts = [resampled(nm) for nm in names]
        t = parts[0][0]  # one clock: every letter resampled to 1000 samples over the first's duration
        y = np.concatenate([p[1] for p in parts], axis=1)[:, :7]
        out7.append((f"7-D {'+'.join(names)}", t, y))
    return out2, out7


def fit_real(R: int) -> list[dict]:
    """Fit times and RMSEs of both libraries on the real demos (Part 1)."""
    rows = []
    out2, out7 = real_demos()
    for label, t, y in out2 + out7:
        def cold():
            trajectory_design.cache_clear()
            return DiscreteDMP.fit(t, y, n_basis=N_BASIS)

        f_cold = timed(cold, R, 3)
        f_warm = timed(lambda: DiscreteDMP.fit(t, y, n_basis=N_BASIS), R, 3)
        f_peer = timed(lambda: peer_fit(t, y), R, 3)
        dt = float(t[1] - t[0])
        e_own = rmse(f_warm[3].rollout(dt=dt, duration=float(t[-1])).y[: len(y)], y)
        T_peer, Y_peer = f_peer[3].open_loop()
        Y_peer = np.column_stack([np.interp(t, np.asarray(T_peer), np.asarray(Y_peer)[:, j]) for j in range(y.shape[1])])
        e_peer = rmse(Y_peer, y)
        rows.append({"demo": label, "dims": y.shape[1], "cold": f_cold[0], "warm": f_warm[0], "peer": f_peer[0],
                     "rmse_own": e_own, "rmse_peer": e_peer})
    return rows


def report_real(rows: list[dict]) -> None:
    print("Part 1: imitation of recorded handwriting (LASA), 1000 samples, 50 basis functions per dimension;")
    print("        per demo the median of the repeats; below: median [p10-p90] over demos of the per-demo values")
    for dims in (2, 7):
        rs = [r for r in rows if r["dims"] == dims]

        def q(key, scale=1.0):
            x = np.array([r[key] for r in rs]) * scale
            return f"{np.median(x):.3g} [{np.percentile(x, 10):.3g}-{np.percentile(x, 90):.3g}]"

        for r in rs:
            r["ratio_cold"], r["ratio_warm"] = r["cold"] / r["peer"], r["warm"] / r["peer"]
            r["ratio_rmse"] = r["rmse_own"] / r["rmse_peer"]
        print(f"  {dims}-D ({len(rs)} demos)  fit [ms]: motorik cold {q('cold', 1e3)}  warm {q('warm', 1e3)}  "
              f"movement_primitives {q('peer', 1e3)}")
        print(f"  {dims}-D  ratio motorik / peer: cold {q('ratio_cold')}  warm {q('ratio_warm')}   "
              f"RMSE: motorik {q('rmse_own')}  peer {q('rmse_peer')}  ratio {q('ratio_rmse')}")
    print("  target (issue 15): fit ratio <= 0.3 on 2-D and 7-D at equal or better RMSE\n")


# -- Part 3: orientation, QuaternionDMP (+ DiscreteDMP for the position) vs CartesianDMP ------------
def pose_demo(seed: int, turn: float = 2.5):
    """A 1 s pose demo at 1 ms: a minimum-jerk reach of the position and a rotation of ``turn``
    rad about an axis that wobbles (so the angular velocity turns), from a random start."""
    from motorik.primitives.rotations import quat_from_rotvec, quat_multiply

    rng = np.random.default_rng(100 + seed)
    t = np.arange(N_SAMPLES) * DT
    s = t / t[-1]
    sm = 10 * s**3 - 15 * s**4 + 6 * s**5
    a, b = rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.5, 0.5, 3)
    x = a + (b - a) * sm[:, None]
    axis0 = rng.standard_normal(3)
    wob = rng.standard_normal((2, 3))
    axis = axis0 + 0.4 * np.sin(3 * s)[:, None] * wob[0] + 0.3 * np.cos(2 * s)[:, None] * wob[1]
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    q = quat_multiply(quat_from_rotvec(rng.standard_normal(3)), quat_from_rotvec((turn * sm)[:, None] * axis))
    return t, x, q


def own_pose_fit(t, x, q):
    from motorik.primitives import QuaternionDMP

    return DiscreteDMP.fit(t, x, n_basis=N_BASIS), QuaternionDMP.fit(t, q, n_basis=N_BASIS)


def peer_pose_fit(t, x, q):
    from movement_primitives.dmp import CartesianDMP

    d = CartesianDMP(execution_time=float(t[-1]), dt=float(t[1] - t[0]), n_weights_per_dim=N_BASIS)
    d.imitate(t, np.hstack((x, q)))
    d.configure(start_y=np.hstack((x[0], q[0])), goal_y=np.hstack((x[-1], q[-1])))
    return d


def own_pose_steps(pos, ori, n):
    pos.reset()
    ori.reset()
    for _ in range(n):
        a = pos.step(DT)
        b = ori.step(DT)
    return a, b


def peer_pose_steps(d, y0, n):
    d.reset()
    y, yd = y0.copy(), np.zeros(6)
    for _ in range(n):
        y, yd = d.step(y, yd)
    return y


def orientation_part(R: int) -> None:
    """Pose demos for both: fit, rollout, step() and reproduction error of position and orientation."""
    from motorik.primitives.rotations import angle_between

    print("Part 3: orientation (issue 12): motorik DiscreteDMP (position) + QuaternionDMP (orientation) vs")
    print("        movement_primitives CartesianDMP (Ude et al. 2014; its default cython quaternion step),")
    print(f"        pose demos of {N_SAMPLES} samples at {DT * 1e3:g} ms, {N_BASIS} basis functions per dimension;")
    print("        per demo the median of the repeats; below: median [p10-p90] over 10 demos")
    rows = []
    for seed in range(10):
        t, x, q = pose_demo(seed)
        f_own = timed(lambda: own_pose_fit(t, x, q), R, 3)
        f_peer = timed(lambda: peer_pose_fit(t, x, q), R, 3)
        pos, ori = f_own[3]
        peer = f_peer[3]
        r_own = timed(lambda: (pos.rollout(dt=DT, duration=float(t[-1])), ori.rollout(dt=DT, duration=float(t[-1]))), R, 5)
        r_peer = timed(lambda: peer.open_loop(), R, 1)
        s_own = timed(lambda: own_pose_steps(pos, ori, 1000), R)
        s_peer = timed(lambda: peer_pose_steps(peer, np.hstack((x[0], q[0])), 1000), max(3, R // 2))
        rp, ro = r_own[3]
        Yp = np.asarray(r_peer[3][1])[: len(t)]
        rows.append({"fit": f_own[0], "fit_peer": f_peer[0], "roll": r_own[0], "roll_peer": r_peer[0],
                     "step": s_own[0] / 1000, "step_peer": s_peer[0] / 1000,
                     "pos": rmse(rp.y, x), "pos_peer": rmse(Yp[:, :3], x),
                     "ang": float(np.sqrt(np.mean(angle_between(ro.q, q) ** 2))),
                     "ang_peer": float(np.sqrt(np.mean(angle_between(Yp[:, 3:] / np.linalg.norm(Yp[:, 3:], axis=1,
                                                                                                 keepdims=True), q) ** 2)))})

    def q_(key, scale=1.0):
        v = np.array([r[key] for r in rows]) * scale
        return f"{np.median(v):.3g} [{np.percentile(v, 10):.3g}-{np.percentile(v, 90):.3g}]"

    for r in rows:
        for k in ("fit", "roll", "step", "pos", "ang"):
            r[k + "_ratio"] = r[k] / r[k + "_peer"]
    for label, key, scale in (("fit [ms]", "fit", 1e3), ("rollout of the demo [ms]", "roll", 1e3),
                              ("step() per call [us]", "step", 1e6), ("position RMSE [m]", "pos", 1.0),
                              ("orientation RMS angle [rad]", "ang", 1.0)):
        print(f"  {label:<28} motorik {q_(key, scale):>26}  peer {q_(key + '_peer', scale):>26}  "
              f"ratio {q_(key + '_ratio')}")
    # a demonstration that swings more than π away from its goal (4 rad in all)
    t, x, q = pose_demo(0, turn=4.0)
    pos, ori = own_pose_fit(t, x, q)
    peer = peer_pose_fit(t, x, q)
    Yp = np.asarray(peer.open_loop()[1])[: len(t)]
    own_err = float(np.sqrt(np.mean(angle_between(ori.rollout(dt=DT, duration=float(t[-1])).q, q) ** 2)))
    peer_err = float(np.sqrt(np.mean(angle_between(Yp[:, 3:] / np.linalg.norm(Yp[:, 3:], axis=1, keepdims=True), q) ** 2)))
    print(f"  a 4 rad turn (start more than π from the goal): orientation RMS angle motorik {own_err:.3g} rad, "
          f"peer {peer_err:.3g} rad")
    print("  target (issue 12): fit and step ratio <= 1 at equal or better accuracy (ratio <= 1)\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--no-plot", action="store_true")
    ap.add_argument("--part", choices=("all", "1", "2", "3"), default="all",
                    help="1 = real handwriting, 2 = minimum-jerk reaches, 3 = orientation (default all)")
    args = ap.parse_args(argv)
    R = args.repeats
    print("bench/dmp.py: DiscreteDMP vs movement_primitives DMP")
    print(f"python {platform.python_version()}, numpy {np.__version__}, scipy {version('scipy')}, "
          f"motorik {version('motorik')}, movement-primitives {version('movement-primitives')}")
    print(f"{platform.machine()}, {platform.processor() or 'cpu'}; demo: minimum jerk, {N_SAMPLES} samples at {DT * 1e3:g} ms, "
          f"{N_BASIS} basis functions, medians (min..max) of {R} runs; peer rollout = open_loop "
          f"(its default rk4-cython step), peer step = DMP.step\n")
    if args.part in ("all", "3"):
        orientation_part(R)
    if args.part == "3":
        return 0
    if args.part in ("all", "1"):
        report_real(fit_real(R))
    if args.part == "1":
        return 0
    print("Part 2: minimum-jerk reaches, same demo for both")
    rows = []
    plots = {}
    for n in (1, 7):
        t, y = demo(n)
        f_own = timed(lambda: DiscreteDMP.fit(t, y, n_basis=N_BASIS), R, 5)
        f_own_d = timed(lambda: DiscreteDMP.fit(t, y, n_basis=N_BASIS, method="derivatives"), R, 5)
        f_peer = timed(lambda: peer_fit(t, y), R, 5)
        own, peer = f_own[3], f_peer[3]
        r_own = timed(lambda: own.rollout(dt=DT, duration=float(t[-1])), R, 20)
        r_peer = timed(lambda: peer.open_loop(), R, 2)
        T_own = len(r_own[3].t)
        T_peer = len(r_peer[3][0])
        per_own = tuple(v / T_own for v in r_own[:3])
        per_peer = tuple(v / T_peer for v in r_peer[:3])
        s_own = timed(lambda: own_steps(own, 1000), R)
        s_peer = timed(lambda: peer_steps(peer, y, 1000), max(3, R // 2))
        s_own = tuple(v / 1000 for v in s_own[:3])
        s_peer = tuple(v / 1000 for v in s_peer[:3])
        e_own = rmse(r_own[3].y, y)
        e_own_d = rmse(f_own_d[3].rollout(dt=DT, duration=float(t[-1])).y, y)
        e_peer = rmse(r_peer[3][1][: len(y)], y)
        plots[n] = (t, y, r_own[3].y, r_peer[3][1][: len(y)])
        rows += [
            (f"{n}-DOF fit [ms]", fmt(f_own, "ms"), fmt(f_peer, "ms"), f_own[0] / f_peer[0]),
            (f"{n}-DOF fit, method=derivatives [ms]", fmt(f_own_d, "ms"), fmt(f_peer, "ms"), f_own_d[0] / f_peer[0]),
            (f"{n}-DOF rollout per step [us]", fmt(per_own, "us"), fmt(per_peer, "us"), per_own[0] / per_peer[0]),
            (f"{n}-DOF step() per call [us]", fmt(s_own, "us"), fmt(s_peer, "us"), s_own[0] / s_peer[0]),
            (f"{n}-DOF reproduction RMSE", f"{e_own:9.3g}", f"{e_peer:9.3g}", e_own / e_peer),
            (f"{n}-DOF RMSE, method=derivatives", f"{e_own_d:9.3g}", f"{e_peer:9.3g}", e_own_d / e_peer),
        ]
        if n == 7:
            rng = np.random.default_rng(1)
            thetas = own.theta + rng.normal(scale=0.05, size=(BATCH, own.n_params))
            b = timed(lambda: own.rollout_batch(thetas=thetas, dt=DT, duration=float(t[-1])), R)

            def singles():
                d = own.copy()
                for th in thetas:
                    d.theta = th
                    d.rollout(dt=DT, duration=float(t[-1]))

            def singles_step():
                d = own.copy()
                for th in thetas:
                    d.theta = th
                    own_steps(d, T_own - 1)

            def singles_peer():
                for th in thetas:
                    peer.set_weights(th)
                    peer.open_loop()

            s1 = timed(singles, max(3, R // 2))
            s2 = timed(singles_step, 3)
            s3 = timed(singles_peer, 3)
            rows += [
                (f"7-DOF batch of {BATCH} rollouts [ms]", fmt(b, "ms"), "", None),
                (f"  vs {BATCH} single rollout() [ms]", fmt(s1, "ms"), "", s1[0] / b[0]),
                (f"  vs {BATCH} step()-loop rollouts [ms]", fmt(s2, "ms"), "", s2[0] / b[0]),
                (f"  vs {BATCH} peer open_loop() [ms]", "", fmt(s3, "ms"), s3[0] / b[0]),
            ]
    w = max(len(r[0]) for r in rows)
    print(f"{'quantity':<{w}}  {'motorik':>26}  {'movement_primitives':>26}  ratio")
    for name, a, b_, ratio in rows:
        rs = "" if ratio is None else (f"{ratio:.3g}" if not name.startswith("  vs") else f"batch {ratio:.3g}x faster")
        print(f"{name:<{w}}  {a:>26}  {b_:>26}  {rs}")
    print("\nratio = motorik / peer (lower is better for times and RMSE); batch rows: speed-up of the batch.")
    print("targets (issue 3): RMSE ratio <= 1, fit ratio <= 0.2, rollout step ratio <= 0.33, batch >= 30x.")
    if not args.no_plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        t, y, yo, yp = plots[7]
        fig, ax = plt.subplots(1, 2, figsize=(10, 4))
        ax[0].plot(t, y, "k", lw=2, alpha=0.3)
        ax[0].plot(t, yo, "--")
        ax[0].set(xlabel="t [s]", ylabel="y", title="7-DOF demo (grey) and motorik rollout")
        ax[1].semilogy(t, np.abs(yo - y).max(1) + 1e-16, label="motorik")
        ax[1].semilogy(t, np.abs(yp - y).max(1) + 1e-16, label="movement_primitives")
        ax[1].set(xlabel="t [s]", ylabel="max |error| over DOFs", title="reproduction error")
        ax[1].legend()
        fig.suptitle("python bench/dmp.py " + " ".join(argv if argv is not None else sys.argv[1:]))
        fig.tight_layout()
        out = Path("runs") / "bench_dmp.png"
        out.parent.mkdir(exist_ok=True)
        fig.savefig(out, dpi=100)
        print(f"plot: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
