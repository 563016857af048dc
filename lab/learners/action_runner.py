"""The shared shape of the action-space comparisons (cart-pole, swing-up, 1-DOF DMP):
tune each method's learning rate on the tuning seeds, then run it on the reporting seeds,
all seeds of one method in lockstep (:mod:`.lockstep`).

A study registers an :class:`ActionSetup` under its name; jobs carry only names and
numbers, so they pickle into worker processes.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from motorik.learners.action_space import ActionPolicyGradient
from .common import run_jobs, write_rows
from .lockstep import run_lockstep
from .tuning import TUNING_COLUMNS, TUNING_SEEDS, grid_around, pick_best

__all__ = ["ActionSetup", "SETUPS", "run_setup", "CURVE_COLUMNS", "final_returns"]

CURVE_COLUMNS = ("method", "seed", "episode", "return", "return_eval")
SETUPS: dict = {}
# which module registers which setup (a worker process imports it on first use)
_MODULES = {"cartpole": "cartpole", "swingup": "swingup", "swingup-mixture": "swingup", "dmp1d": "dmp_studies",
            "pointmass": "pointmass"}


def get_setup(name) -> "ActionSetup":
    if name not in SETUPS:
        import importlib

        importlib.import_module(f"{__package__}.{_MODULES[name]}")
    return SETUPS[name]


@dataclass
class ActionSetup:
    """What a study fixes; every method gets the same except its estimator and learning rate.

    make_system, make_policy : () -> system / policy (module-level callables).
    theta0 : seed -> (P,) initial parameters.
    methods : {label: ActionPolicyGradient keyword arguments (estimator, baseline, ...)}.
    n_episodes : episodes per update; lr_center : middle of the 7-point learning-rate grid.
    evaluate : thetas (K, P) -> (K,) noise-free returns of the means, or None.
    stream : base of the episode random streams (tuning and reporting use different ones).
    """

    name: str
    make_system: Callable
    make_policy: Callable
    theta0: Callable
    methods: dict
    n_episodes: int
    lr_center: float
    evaluate: Callable | None = None
    eval_every: int = 5
    stream: int = 0
    step: str = "fisher"
    extra: dict = field(default_factory=dict)


def _algos(setup, method, lrs_seeds):
    pol = setup.make_policy()
    return pol, [ActionPolicyGradient(pol, setup.theta0(seed), n_episodes=setup.n_episodes, learning_rate=lr,
                                      step=setup.step, **setup.methods[method], **setup.extra)
                 for lr, seed in lrs_seeds]


def score_of(curve):
    """Tuning score: the mean batch return over the run (area under the learning curve)."""
    return float(np.nanmean([c[1] for c in curve[1:]]))


def _tune_job(name, method, n_updates):
    setup = get_setup(name)
    grid = grid_around(setup.lr_center)
    combos = [(lr, s) for lr in grid for s in TUNING_SEEDS]
    pol, algos = _algos(setup, method, combos)
    curves = run_lockstep(setup.make_system(), pol, algos, n_updates, stream=setup.stream + 7919)
    return [(method, lr, s, score_of(c)) for (lr, s), c in zip(combos, curves)]


def _report_job(name, method, lr, seeds, n_updates):
    setup = get_setup(name)
    pol, algos = _algos(setup, method, [(lr, s) for s in seeds])
    curves = run_lockstep(setup.make_system(), pol, algos, n_updates, stream=setup.stream,
                          evaluate=setup.evaluate, eval_every=setup.eval_every)
    rows = [(method, s, n, R, ev) for s, c in zip(seeds, curves) for n, R, ev in c]
    events = sum(len(a.events) for a in algos)
    return rows, events


def run_setup(name, seeds, n_updates, workers, out):
    """Tune, then report. Writes ``NAME.csv`` and ``NAME_tuning.csv``; returns (rows, best
    learning rates, backtrack events per method)."""
    setup = get_setup(name)
    grids = {m: grid_around(setup.lr_center) for m in setup.methods}
    tuning = [r for res in run_jobs(_tune_job, [(name, m, n_updates) for m in setup.methods], workers) for r in res]
    best = pick_best(tuning, grids)
    res = run_jobs(_report_job, [(name, m, best[m], list(range(seeds)), n_updates) for m in setup.methods], workers)
    rows = [r for rr, _ in res for r in rr]
    events = {m: ev for m, (_, ev) in zip(setup.methods, res)}
    write_rows(f"{out}/{name}.csv", rows, CURVE_COLUMNS)
    write_rows(f"{out}/{name}_tuning.csv", tuning, TUNING_COLUMNS)
    return rows, best, events


def final_returns(rows, method, column="return", last=5):
    """Per seed: the mean of the last ``last`` recorded values of ``column``."""
    seeds = sorted({int(r["seed"]) for r in rows if r["method"] == method})
    out = []
    for s in seeds:
        v = [float(r[column]) for r in rows if r["method"] == method and int(r["seed"]) == s]
        v = [x for x in v if np.isfinite(x)]
        out.append(np.mean(v[-last:]))
    return np.array(out)


def reduced_rows(name, method, lr, seeds, n_updates, *, evaluate=False, eval_every=None):
    """A reduced run of one method at a fixed learning rate (the tests' version of a study),
    as the dict rows the claims read; evaluated at the start and the end (or every
    ``eval_every`` updates)."""
    setup = get_setup(name)
    pol, algos = _algos(setup, method, [(lr, s) for s in seeds])
    curves = run_lockstep(setup.make_system(), pol, algos, n_updates, stream=setup.stream,
                          evaluate=setup.evaluate if evaluate else None, eval_every=eval_every or n_updates)
    return [dict(zip(CURVE_COLUMNS, map(str, (method, s, n, R, ev)))) for s, c in zip(seeds, curves) for n, R, ev in c]
