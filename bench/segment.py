"""Demonstration parser benchmark: boundary precision/recall/F1, discrete/rhythmic accuracy,
library reuse and reproduction RMSE, beside a generic change-point detector (ruptures).

    .venv/bin/python bench/segment.py [--seeds 10] [--tolerance 0.05] [--noise 0.002]

Data (tests/parser_synth.py, the same generator as the tests): per seed a multi-stroke
demonstration (5 strokes, 2 DOF, alternating rests and co-articulated overlaps up to 15 % of
the shorter stroke), a mixed one (strokes, two rhythms, one with an amplitude or frequency
change), and a superimposed one (a stroke under a rhythm), sampled at 200 Hz with Gaussian
noise. Boundaries count as found within +-tolerance (one-to-one matching).

Peers, on the same data: ruptures ``KernelCPD(kernel="rbf")`` on the standardised smoothed
velocities and accelerations (the same smoother output motorik uses; of [y, v], v, |v| and
[v, a] the best for it), (a) told the true number of
boundaries (oracle K, its best case) and (b) with a BIC-like penalty. ruptures has no notion
of discrete/rhythmic, library or reproduction: those columns are motorik's alone.
Prints medians over seeds (and the 25-75 % spread), the ratio of F1s, versions; saves a PNG
of the per-seed F1 under runs/.
"""
from __future__ import annotations

import argparse
import importlib.metadata
import os
import platform
import sys
import tempfile
import time

import numpy as np
from tqdm import tqdm

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))

import parser_synth as ps  # noqa: E402
import ruptures as rpt  # noqa: E402

from motorik.primitives import PrimitiveLibrary  # noqa: E402
from motorik.primitives.demo_io import Demonstration  # noqa: E402
from motorik.primitives.parse import parse_demonstration  # noqa: E402
from motorik.primitives.segmentation import segment  # noqa: E402
from motorik.primitives.smoothing import smooth  # noqa: E402
from motorik.tasks.sequence import replay_kinematic, sequential_skill  # noqa: E402


def prf(pred, true, tol):
    """Precision, recall, F1 of boundary times with one-to-one matching within tol [s]."""
    pred, true = sorted(pred), sorted(true)
    used, tp = set(), 0
    for b in true:
        cand = [(abs(p - b), i) for i, p in enumerate(pred) if i not in used and abs(p - b) <= tol]
        if cand:
            used.add(min(cand)[1])
            tp += 1
    P = tp / len(pred) if pred else float(not true)
    R = tp / len(true) if true else float(not pred)
    return P, R, (2 * P * R / (P + R) if P + R else 0.0)


def kind_accuracy(segments, truth) -> float:
    """Fraction of true segments whose midpoint lies in a predicted segment of the same kind."""
    ok = 0
    for s0, s1, kind in truth:
        mid = 0.5 * (s0 + s1)
        pk = next((s.kind for s in segments if s.start <= mid <= s.end), None)
        ok += pk == kind
    return ok / len(truth)


def reproduction_rmse(d, parsed, tmp) -> float:
    sk = sequential_skill(parsed.sequence, name="bench", out_dir=tmp)
    dt = float(d.t[1] - d.t[0])
    _, yr, _ = replay_kinematic(sk.skill, parsed.segmentation.y[0], dt, sk.duration + 10 * dt)
    return float(np.sqrt(np.mean((yr[: d.t.size] - d.clean) ** 2)))


def ruptures_boundaries(d, sm, k: int | None) -> list[float]:
    X = np.concatenate([sm.yd, sm.ydd], axis=1)  # of the feature sets tried ([y,v], v, |v|, [v,a]) the best
    X = (X - X.mean(axis=0)) / (X.std(axis=0) + 1e-12)
    algo = rpt.KernelCPD(kernel="rbf", min_size=max(2, int(0.15 / (d.t[1] - d.t[0])))).fit(X)
    if k is not None:
        if k == 0:
            return []
        bk = algo.predict(n_bkps=k)
    else:
        bk = algo.predict(pen=np.log(len(d.t)) * X.shape[1] * 0.5)
    return [float(d.t[i]) for i in bk[:-1]]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--tolerance", type=float, default=0.05)
    ap.add_argument("--noise", type=float, default=2e-3)
    args = ap.parse_args()
    gens = {"multistroke": lambda s: ps.multistroke(s, noise=args.noise),
            "mixed": lambda s: ps.mixed(s, noise=args.noise),
            "superimposed": lambda s: ps.superimposed(s, noise=args.noise)}
    rows: dict[str, dict[str, list]] = {g: {} for g in gens}
    jobs = [(g, s) for g in gens for s in range(args.seeds)]
    for g, seed in tqdm(jobs, desc="segment bench"):
        d = gens[g](seed)
        r = rows[g]
        t0 = time.perf_counter()
        sm = smooth(d.t, d.y)
        seg = segment(d.t, d.y, smoothed=sm)
        t_ours = time.perf_counter() - t0
        P, R, F = prf([b.t for b in seg.boundaries], d.boundaries, args.tolerance)
        with tempfile.TemporaryDirectory() as tmp:
            lib = PrimitiveLibrary(os.path.join(tmp, "lib"))
            demo = Demonstration(d.t, d.y, tuple(f"q{i}" for i in range(d.y.shape[1])), f"{g}-{seed}")
            parsed = parse_demonstration(demo, lib, 0.15, segmentation=seg)
            rmse = reproduction_rmse(d, parsed, tmp)
            # reuse: parsing the same demonstration again must add nothing
            n_lib = len(lib)
            again = parse_demonstration(demo, lib, 0.15, segmentation=seg)
            reuse = sum(it.reused for it in again.items) / max(len(again.items), 1)
            grew = len(lib) - n_lib
        t0 = time.perf_counter()
        rk = ruptures_boundaries(d, sm, len(d.boundaries))
        t_rk = time.perf_counter() - t0
        rp = ruptures_boundaries(d, sm, None)
        for key, val in [("P", P), ("R", R), ("F1", F), ("acc", kind_accuracy(seg.segments, d.segments)),
                         ("rmse", rmse), ("reuse", reuse), ("grew", grew), ("t", t_ours),
                         ("rk_F1", prf(rk, d.boundaries, args.tolerance)[2]),
                         ("rk_P", prf(rk, d.boundaries, args.tolerance)[0]),
                         ("rp_F1", prf(rp, d.boundaries, args.tolerance)[2]), ("t_rk", t_rk),
                         ("rk_F1_3x", prf(rk, d.boundaries, 3 * args.tolerance)[2]),
                         ("F1_3x", prf([b.t for b in seg.boundaries], d.boundaries, 3 * args.tolerance)[2])]:
            r.setdefault(key, []).append(val)

    def med(x):
        x = np.asarray(x, float)
        return f"{np.median(x):.3f} [{np.percentile(x, 25):.3f}-{np.percentile(x, 75):.3f}]"

    print(f"motorik segment benchmark: {args.seeds} seeds, tolerance +-{args.tolerance * 1000:.0f} ms, noise {args.noise} rad, 200 Hz")
    print(f"{'data':13s} {'P':>20s} {'R':>20s} {'F1':>20s} {'ruptures F1 (oracle K)':>24s} {'ruptures F1 (pen)':>20s} {'F1 ratio':>9s} {'F1 @3x tol':>11s} {'ruptures @3x':>13s}")
    for g, r in rows.items():
        peer = float(np.median(r["rk_F1"]))
        ratio = f"{np.median(r['F1']) / peer:9.2f}" if peer > 0 else f"{'inf':>9s}"
        print(f"{g:13s} {med(r['P']):>20s} {med(r['R']):>20s} {med(r['F1']):>20s} {med(r['rk_F1']):>24s} {med(r['rp_F1']):>20s} {ratio} "
              f"{np.median(r['F1_3x']):11.3f} {np.median(r['rk_F1_3x']):13.3f}")
    print(f"{'data':13s} {'kind accuracy':>20s} {'replay RMSE [rad]':>20s} {'reuse on re-parse':>20s} {'lib growth':>11s} {'t motorik [s]':>20s} {'t ruptures [s]':>20s}")
    for g, r in rows.items():
        print(f"{g:13s} {med(r['acc']):>20s} {med(r['rmse']):>20s} {med(r['reuse']):>20s} {int(np.sum(r['grew'])):11d} {med(r['t']):>20s} {med(r['t_rk']):>20s}")
    print("(superimposed has no true boundary: ruptures told K = 0 is trivially perfect there; "
          "kind accuracy, RMSE, reuse are motorik's only: ruptures has no such output)")
    vers = {p: importlib.metadata.version(p) for p in ("numpy", "scipy", "filterpy", "ruptures")}
    print("versions:", ", ".join(f"{k} {v}" for k, v in vers.items()), f"python {platform.python_version()}")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 3.5))
        for i, (g, r) in enumerate(rows.items()):
            x = np.arange(len(r["F1"]))
            ax.plot(x, r["F1"], "o-", label=f"motorik {g}", color=f"C{i}")
            ax.plot(x, r["rk_F1"], "x--", label=f"ruptures (oracle K) {g}", color=f"C{i}", alpha=0.6)
        ax.set_xlabel("seed")
        ax.set_ylabel(f"boundary F1 (+-{args.tolerance * 1000:.0f} ms)")
        ax.set_ylim(-0.05, 1.05)
        ax.legend(fontsize=6)
        ax.set_title("bench/segment.py " + " ".join(sys.argv[1:]), fontsize=8)
        os.makedirs("runs", exist_ok=True)
        fig.tight_layout()
        fig.savefig("runs/bench_segment_f1.png", dpi=110)
        print("figure: runs/bench_segment_f1.png")
    except Exception as exc:  # noqa: BLE001 - the numbers above are the result
        print(f"(no figure: {exc})")


if __name__ == "__main__":
    main()
