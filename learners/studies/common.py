"""Shared plumbing of the studies: a process pool over (method, seed) jobs, the CSV,
the PNG and the "episodes to 95 %" table."""

from __future__ import annotations

import concurrent.futures as cf
import csv
import sys
from pathlib import Path

import numpy as np

from ..session import plot_curve

COLUMNS = ("method", "seed", "episode", "return")


def command_line(name, seeds, out):
    return f"python -m motorik.learners.studies {name} --seeds {seeds} --out {out}"


def run_jobs(fn, jobs, workers):
    """Run ``fn(*job)`` for every job on ``workers`` processes (in order of the jobs)."""
    from tqdm import tqdm

    if workers <= 1:
        return [fn(*j) for j in tqdm(jobs, leave=False)]
    with cf.ProcessPoolExecutor(max_workers=workers) as pool:
        futs = [pool.submit(fn, *j) for j in jobs]
        for _ in tqdm(cf.as_completed(futs), total=len(futs), leave=False, file=sys.stderr):
            pass
        return [f.result() for f in futs]


def write_rows(path, rows, columns=COLUMNS):
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        w.writerows(rows)


def curves_by_method(rows):
    """{method: (episodes (U,), returns (S, U))} from (method, seed, episode, return) rows
    (all seeds of a method share the episode grid)."""
    out = {}
    for m in dict.fromkeys(r[0] for r in rows):
        sub = [r for r in rows if r[0] == m]
        seeds = sorted(set(r[1] for r in sub))
        eps = np.array([r[2] for r in sub if r[1] == seeds[0]], float)
        ys = np.array([[r[3] for r in sub if r[1] == s] for s in seeds], float)
        out[m] = (eps, ys)
    return out


def episodes_to_fraction(eps, ys, r_best, frac=0.95):
    """Per seed: first episode count at which ``(R - R_0) / (R_best - R_0) >= frac``
    (R_0 the seed's first recorded return); NaN if never."""
    res = []
    for y in ys:
        prog = (y - y[0]) / (r_best - y[0]) if r_best != y[0] else np.ones_like(y)
        hit = np.nonzero(prog >= frac)[0]
        res.append(eps[hit[0]] if hit.size else np.nan)
    return np.array(res)


def summarise(name, rows, r_best, out, title, *, ylabel="return", logy=False, note=""):
    """Write CSV, PNG and the summary table; return the table as text."""
    out = Path(out)
    write_rows(out / f"{name}.csv", rows)
    cm = curves_by_method(rows)
    if logy:  # returns are negative costs: plot the cost on a log axis
        plot_curve(out / f"{name}.png", {m: (e, -y) for m, (e, y) in cm.items()}, title,
                   xlabel="episodes (rollouts)", ylabel="cost = -return (log)", logy=True)
    else:
        plot_curve(out / f"{name}.png", cm, title, xlabel="episodes (rollouts)", ylabel=ylabel)
    lines = [f"# {name}: episodes to reach 95 % of the best achievable return "
             f"(progress (R - R0)/(R* - R0) >= 0.95, R* = {r_best:.6g}); median over seeds [min, max]"]
    if note:
        lines.append(f"# {note}")
    lines.append(f"{'method':<28} {'reached':>8} {'median':>8} {'min':>8} {'max':>8} {'final R (mean)':>15}")
    for m, (eps, ys) in cm.items():
        e = episodes_to_fraction(eps, ys, r_best)
        ok = np.isfinite(e)
        med = np.median(e[ok]) if ok.any() else np.nan
        lines.append(f"{m:<28} {ok.sum():>3}/{len(e):<4} {med:>8.0f} {np.nanmin(e) if ok.any() else np.nan:>8.0f} "
                     f"{np.nanmax(e) if ok.any() else np.nan:>8.0f} {ys[:, -1].mean():>15.6g}")
    text = "\n".join(lines)
    (out / f"{name}_summary.txt").write_text(text + "\n")
    return text
