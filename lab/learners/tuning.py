"""A fair share of tuning: the same grid size of one hyperparameter per method, searched
on tuning seeds that are never reporting seeds.

Every method gets the same number of candidate values (7, spaced by factors of 2 from
1/8 to 8 times the proposal's or the library's default) and the same tuning seeds; the value with
the best median score over the tuning seeds is then run on the reporting seeds 0..N-1.
Gradient methods tune their learning rate; methods without one (PoWER, PI^BB, reward-
weighted EM, CMA-ES) tune their initial exploration, which sets their step length.
The score is study-specific (stated in each study) and higher is better.
"""
from __future__ import annotations

import numpy as np

from .common import run_jobs

__all__ = ["TUNING_SEEDS", "tune", "pick_best", "grid_around", "TUNING_COLUMNS"]

TUNING_COLUMNS = ("method", "value", "seed", "score")

TUNING_SEEDS = (1000, 1001, 1002)


def grid_around(center: float, n: int = 7, factor: float = 2.0) -> tuple[float, ...]:
    """n values center * factor^k, k centred on 0 (n = 7: /8, /4, /2, 1, x2, x4, x8)."""
    ks = np.arange(n) - (n - 1) / 2
    return tuple(float(center * factor**k) for k in ks)


def tune(score_fn, grids: dict, *, seeds=TUNING_SEEDS, workers: int = 2):
    """For each method the grid value with the best median score on the tuning seeds.

    score_fn(method, value, seed) -> float must be a module-level function (worker
    processes). Returns ``(best {method: value}, rows [(method, value, seed, score)])``.
    """
    jobs = [(m, v, s) for m, grid in grids.items() for v in grid for s in seeds]
    scores = run_jobs(score_fn, jobs, workers)
    rows = [(m, v, s, float(sc)) for (m, v, s), sc in zip(jobs, scores)]
    return pick_best(rows, grids), rows


def pick_best(rows, grids: dict) -> dict:
    """{method: the grid value with the best median score} from (method, value, seed, score)
    rows (NaN scores, e.g. a diverged run, count as the worst)."""
    best = {}
    for m, grid in grids.items():
        med = [np.median([r[3] if np.isfinite(r[3]) else -np.inf for r in rows if r[0] == m and r[1] == v])
               for v in grid]
        best[m] = grid[int(np.argmax(med))]
    return best
