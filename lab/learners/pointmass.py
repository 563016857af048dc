"""A user's problem: the 2-D point mass of :mod:`motorik.learners.examples.point_mass`
(a unit mass driven to a target 1.1 m away in 50 steps of 0.1 s; policy u = K [p - p*, v]
+ noise, 8 gains), learned by every learner against CMA-ES at the same budget (1000
episodes) and the same tuning (7-point grids on seeds 1000-1002, :mod:`.tuning`).

Action space: eNAC, GPOMDP and the projection with the two-action Gaussian policy (20
episodes per update, ``step="fisher"``, sigma = 1 N per action at the start). Parameter
space: the 8 gains with a noise-free episode per rollout -- PoWER, PI^BB, reward-weighted
EM, episodic eNAC and REINFORCE, finite differences, CMA-ES (sigma0 = 1).
The level: 95 % of the way from the start (K = 0, return -6.25) to the best stationary
gain (L-BFGS-B on the noise-free return). This is the comparison bench/learners.py prints.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from motorik.learners.examples.point_mass import PointMass2D, deterministic_return, point_mass_policy
from .action_runner import SETUPS, ActionSetup, run_setup
from .common import capped, command_line, curves, first_reach, plot_methods, read_meta, read_rows, write_meta
from .param_runner import TASKS, ParamTask, run_param_study
from .stats import fmt_spread

NAME = "pointmass"
TITLE = "2-D point mass to a target (a user's problem)"
BUDGET = 1000
EPISODES = 20
ACTION_METHODS = {
    "enac": dict(estimator="enac"),
    "gpomdp": dict(estimator="gpomdp", baseline="optimal"),
    "projection": dict(estimator="projection"),
}
PARAM_METHODS = ("cma-es", "power", "pibb", "reward-weighted-em", "enac-param", "reinforce-param", "finite-difference")


def _theta0(seed):
    return np.r_[np.zeros(8), 0.0, 0.0]


def _evaluate(thetas):
    return deterministic_return(np.asarray(thetas)[:, :8])


SETUPS[NAME] = ActionSetup(NAME, PointMass2D, point_mass_policy, _theta0, ACTION_METHODS, EPISODES, lr_center=0.5,
                           evaluate=_evaluate, eval_every=1, stream=5000)
TASKS[NAME] = lambda: ParamTask(lambda th, rng: deterministic_return(th), deterministic_return, np.zeros(8), 1.0,
                                lr_center=1.0)


def optimum():
    """Best stationary gain's noise-free return (L-BFGS-B from K = 0 and from an eNAC result)."""
    from scipy.optimize import minimize

    f = lambda k: -float(deterministic_return(k)[0])  # noqa: E731
    best = min((minimize(f, x0, method="L-BFGS-B") for x0 in (np.zeros(8), np.r_[-4.5, 0, -3, 0, 0, -4.5, 0, -3])),
               key=lambda r: r.fun)
    return -float(best.fun)


def run(seeds=20, out="runs/studies", workers=2, quick=False):
    budget = 200 if quick else BUDGET
    _, best_p = run_param_study(NAME, PARAM_METHODS, seeds, budget, workers, out, csv_name=NAME)
    import os
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        _, best_a, events = run_setup(NAME, seeds, budget // EPISODES, workers, tmp)
        os.replace(Path(tmp) / f"{NAME}.csv", Path(out) / f"{NAME}_action.csv")
        os.replace(Path(tmp) / f"{NAME}_tuning.csv", Path(out) / f"{NAME}_action_tuning.csv")
    write_meta(out, NAME, seeds=seeds, quick=quick, budget=budget, param_tuned=best_p, action_learning_rates=best_a,
               backtrack_events=events, r_star=optimum(), r0=-6.25)
    plot_methods(Path(out) / f"{NAME}.png", rows(out), command_line(NAME, seeds, out, quick), cost_log=True,
                 ref=read_meta(out, NAME)["r_star"], ref_label="best stationary gain")
    text = summary(out)
    (Path(out) / f"{NAME}_summary.txt").write_text(text + "\n")
    return text


def rows(out):
    r = read_rows(Path(out) / f"{NAME}.csv")
    act = read_rows(Path(out) / f"{NAME}_action.csv")
    return r + [{"method": f"{a['method']} (action)", "seed": a["seed"], "episode": a["episode"],
                 "return": a["return_eval"]} for a in act]


def table(out):
    """{method: (rollouts to the level per seed, final returns per seed)} and the level."""
    meta = read_meta(out, NAME)
    level = meta["r0"] + 0.95 * (meta["r_star"] - meta["r0"])
    return {m: (first_reach(e, y, level), y[:, -1]) for m, (e, y, _) in curves(rows(out)).items()}, level


def summary(out):
    meta = read_meta(out, NAME)
    tab, level = table(out)
    lines = [f"# {NAME}: rollouts to 95 % of the way from -6.25 to R* = {meta['r_star']:.4g} (level {level:.4g}), "
             f"budget {meta['budget']}; median [p25, p75] over seeds"]
    for m, (reach, final) in tab.items():
        ok = np.isfinite(reach)
        lines.append(f"{m:<24} reached {ok.sum():>2}/{len(reach)}  rollouts {fmt_spread(capped(reach, np.inf), '{:.0f}'):<30}"
                     f" final {fmt_spread(final, '{:.4g}')}")
    return "\n".join(lines)


def claims(out):
    from .dmp_studies import _faster, compare

    tab, level = table(out)
    budget = read_meta(out, NAME)["budget"]
    reach = {m: r for m, (r, _) in tab.items()}
    what = f"95 % of the way to R* (return {level:.4g})"
    return [_faster(reach, m, "cma-es", budget, "point mass (user problem)", f"{m} against CMA-ES (the peer)", what,
                    compare(m, "cma-es")) for m in reach if m != "cma-es"]
