"""Shared plumbing of the studies: a process pool over jobs, CSV/JSON in and out, curves,
"episodes to a level", and the PNG."""

from __future__ import annotations

import concurrent.futures as cf
import csv
import json
import sys
from pathlib import Path

import numpy as np

from motorik.learners.session import plot_curve

COLUMNS = ("method", "seed", "episode", "return")


def command_line(name, seeds, out, quick=False):
    return f"python -m lab.learners {name} --seeds {seeds} --out {out}" + (" --quick" if quick else "")


def run_jobs(fn, jobs, workers):
    """Run ``fn(*job)`` for every job on ``workers`` processes (results in job order)."""
    from tqdm import tqdm

    if workers <= 1:
        return [fn(*j) for j in tqdm(jobs, leave=False, file=sys.stderr)]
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


def read_rows(path):
    """The rows of a study CSV as dicts of strings."""
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def write_meta(out, name, **meta):
    """``NAME_meta.json``: the settings of the run (the report's setup section reads it)."""
    p = Path(out) / f"{name}_meta.json"
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(meta, indent=1, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))


def read_meta(out, name):
    p = Path(out) / f"{name}_meta.json"
    return json.loads(p.read_text()) if p.exists() else {}


def curves(rows, column="return"):
    """{method: (episodes (U,), values (S, U), seeds)} from CSV dict rows
    (method, seed, episode, <column>); all seeds of a method share the episode grid."""
    out = {}
    for m in dict.fromkeys(r["method"] for r in rows):
        sub = [r for r in rows if r["method"] == m]
        seeds = sorted({int(r["seed"]) for r in sub})
        eps = np.array([float(r["episode"]) for r in sub if int(r["seed"]) == seeds[0]])
        ys = np.array([[float(r[column]) for r in sub if int(r["seed"]) == s] for s in seeds])
        out[m] = (eps, ys, seeds)
    return out


def first_reach(eps, ys, level):
    """Per seed: the first episode count at which the curve is >= level; inf if never."""
    res = []
    for y in ys:
        hit = np.nonzero(y >= level)[0]
        res.append(eps[hit[0]] if hit.size else np.inf)
    return np.array(res, float)


def capped(x, cap):
    """inf ('never') replaced by ``cap`` (beyond the budget) for rank tests."""
    x = np.asarray(x, float)
    return np.where(np.isfinite(x), x, cap)


def plot_methods(path, rows, title, *, column="return", ylabel="return", cost_log=False, ref=None, ref_label=None):
    """Median and p10-p90 band over seeds per method; ``cost_log``: plot -return on a log axis."""
    cm = curves(rows, column)
    data = {m: (e, -y if cost_log else y) for m, (e, y, _) in cm.items()}
    plot_curve(path, data, title, xlabel="episodes (rollouts)", ylabel=("cost = -" + ylabel + " (log)") if cost_log
               else ylabel, logy=cost_log, ref=None if ref is None else (-ref if cost_log else ref), ref_label=ref_label)
