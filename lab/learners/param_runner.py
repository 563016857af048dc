"""The shared shape of the parameter-space comparisons (via-point, PoWER's 1-D task, the
1-DOF DMP, the swing-up gains, the point mass): every learner of ``motorik.learners`` that
explores in parameter space, and CMA-ES (PyPI ``cma``, imported here only) as the outside
peer, at the same budget of rollouts, each with a 7-point search of one hyperparameter on
the tuning seeds (:mod:`.tuning`).

A task is registered under a name (jobs pickle names, not objects) as a factory returning
a :class:`ParamTask`. All seeds (or tuning combos) of one method run in lockstep, one
batched ``returns`` call per update. Rows: (method, seed, episode, return) -- the
noise-free return of the current mean at 40 checkpoints, against the rollouts used.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from motorik.learners.em import PIBB, RewardWeightedEM
from motorik.learners.episodic import EpisodicPolicyGradient, FiniteDifference
from .common import run_jobs, write_rows
from .tuning import TUNING_COLUMNS, TUNING_SEEDS, grid_around, pick_best

__all__ = ["ParamTask", "TASKS", "METHODS", "make_algorithm", "run_lockstep", "run_param_study", "tuned_value",
           "TUNED"]


@dataclass
class ParamTask:
    """returns(thetas (B, P), rng) -> (B,) (may be stochastic); evaluate(thetas (K, P)) ->
    (K,) noise-free returns of K parameter vectors; theta0 (P,); sigma0: the initial
    exploration std dev every method starts from (the centre of the EM/CMA grids); nonneg:
    returns are >= 0 (PoWER's raw weights); lr_center: centre of the gradient methods'
    learning-rate grid."""

    returns: Callable
    evaluate: Callable
    theta0: np.ndarray
    sigma0: float
    nonneg: bool = False
    lr_center: float = 1.0


# name -> module that registers it
TASKS: dict = {}
_MODULES = {"viapoint": "dmp_tasks", "power1d": "dmp_tasks", "dmp1d": "dmp_tasks", "swingup-gains": "swingup",
            "pointmass": "pointmass"}


def get_task(name) -> ParamTask:
    if name not in TASKS:
        import importlib

        importlib.import_module(f"{__package__}.{_MODULES[name]}")
    return TASKS[name]()


# what each method tunes: "lr" (gradient methods) or "sigma" (the initial exploration)
METHODS = {
    "cma-es": "sigma",
    "power": "sigma",
    "pibb": "sigma",
    "reward-weighted-em": "sigma",
    "enac-param": "lr",
    "reinforce-param": "lr",
    "finite-difference": "lr",
}


FD_STEP = 0.05  # finite differences: parameter-unit step per unit of the task's learning-rate scale


def make_algorithm(method, task: ParamTask, value, seed):
    """The algorithm of ``method`` with its tuned hyperparameter ``value`` (sigma0 or lr)."""
    z, s0, P = task.theta0, task.sigma0, task.theta0.size
    sigma = value if METHODS[method] == "sigma" else s0
    lr = value if METHODS[method] == "lr" else None
    if method == "power":
        return RewardWeightedEM(z, sigma, n_samples=1, n_best=10, weighting="raw" if task.nonneg else "exp",
                                adapt_sigma=True, seed=seed)
    if method == "reward-weighted-em":
        return RewardWeightedEM(z, sigma, n_samples=10, weighting="exp", adapt_sigma=True, seed=seed)
    if method == "pibb":  # dmpbbo's via-point settings; the floor relative to the initial covariance
        return PIBB(z, sigma**2, n_samples=10, eliteness=10, covar_update="adapt", learning_rate=0.5,
                    min_level=1e-3, seed=seed)
    # eNAC regresses on 2P + 1 features (mean, log sigma, constant): 2P + 5 samples per update
    if method == "enac-param":
        return EpisodicPolicyGradient(z, sigma, estimator="enac", n_samples=2 * P + 5, learning_rate=lr,
                                      step="fisher", adapt_sigma=True, seed=seed)
    if method == "reinforce-param":
        return EpisodicPolicyGradient(z, sigma, estimator="reinforce", baseline="optimal", n_samples=2 * P + 5,
                                      learning_rate=lr, step="fisher", adapt_sigma=True, seed=seed)
    if method == "finite-difference":  # the normalised step is lr * FD_STEP * sigma0 in parameter units
        return FiniteDifference(z, 0.1 * sigma, n_perturbations=P, learning_rate=lr * FD_STEP * sigma, seed=seed)
    raise KeyError(method)


def grid_for(method, task: ParamTask):
    return grid_around(task.sigma0 if METHODS[method] == "sigma" else task.lr_center)


class _CMA:
    """CMA-ES (PyPI ``cma``) in the ask/tell shape of the algorithms."""

    def __init__(self, theta0, sigma0, seed):
        import cma

        self.es = cma.CMAEvolutionStrategy(theta0, sigma0, {"seed": seed + 1, "verbose": -9})

    @property
    def theta(self):
        return np.asarray(self.es.mean, float)

    def ask(self):
        self._X = np.array(self.es.ask())
        return self._X

    def tell(self, R):
        self.es.tell(list(self._X), list(-np.asarray(R, float)))


def run_lockstep(task_name, method, combos, budget, *, checkpoints=40, stream=0):
    """All (value, seed) combos of one method in lockstep, one ``returns`` call per update.

    Returns per combo [(rollouts, noise-free return of the mean)] at the start, whenever
    the rollouts pass a multiple of budget / checkpoints, and at the end.
    """
    task = get_task(task_name)
    algos = [_CMA(task.theta0, v, s) if method == "cma-es" else make_algorithm(method, task, v, s) for v, s in combos]
    K = len(algos)
    out = [[(0, float(R))] for R in task.evaluate(np.array([a.theta for a in algos]))]
    n, u, next_cp = 0, 0, budget / checkpoints
    while n < budget:
        asks = [a.ask() for a in algos]
        R = task.returns(np.vstack(asks), np.random.default_rng([stream, u]))
        i = 0
        for a, th in zip(algos, asks):
            a.tell(R[i: i + len(th)])
            i += len(th)
        n += len(asks[0])
        u += 1
        if n >= next_cp or n >= budget:
            ev = task.evaluate(np.array([a.theta for a in algos]))
            for k in range(K):
                out[k].append((n, float(ev[k])))
            while next_cp <= n:
                next_cp += budget / checkpoints
    return out


def score_of(rows, budget):
    """Tuning score: the mean noise-free return over the run (area under the learning
    curve on the rollout axis, each checkpoint holding until the next)."""
    n = np.array([r[0] for r in rows], float)
    R = np.array([r[1] for r in rows], float)
    w = np.diff(np.minimum(n, budget))
    return float(np.sum(R[:-1] * w) / max(w.sum(), 1))


def _tune_job(task_name, method, grid, budget):
    combos = [(v, s) for v in grid for s in TUNING_SEEDS]
    runs = run_lockstep(task_name, method, combos, budget, stream=7919)
    return [(method, v, s, score_of(r, budget)) for (v, s), r in zip(combos, runs)]


def _report_job(task_name, method, value, seeds, budget):
    runs = run_lockstep(task_name, method, [(value, s) for s in seeds], budget, stream=1)
    return [(method, s, n, R) for s, r in zip(seeds, runs) for n, R in r]


TUNED: dict = {}


def tuned_value(task_name, method):
    return TUNED[(task_name, method)]


def run_param_study(task_name, methods, seeds, budget, workers, out, *, tune_budget=None, csv_name=None):
    """Tune every method on the tuning seeds, run it on seeds 0..seeds-1; writes
    ``<csv_name>.csv`` and ``<csv_name>_tuning.csv``; returns (rows, best values)."""
    task = get_task(task_name)
    tb = tune_budget or budget
    grids = {m: grid_for(m, task) for m in methods}
    tuning = [r for res in run_jobs(_tune_job, [(task_name, m, grids[m], tb) for m in methods], workers) for r in res]
    best = pick_best(tuning, grids)
    for m, v in best.items():
        TUNED[(task_name, m)] = v
    res = run_jobs(_report_job, [(task_name, m, best[m], list(range(seeds)), budget) for m in methods], workers)
    rows = [r for rr in res for r in rr]
    name = csv_name or task_name
    write_rows(f"{out}/{name}.csv", rows)
    write_rows(f"{out}/{name}_tuning.csv", tuning, TUNING_COLUMNS)
    return rows, best
