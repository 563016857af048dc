"""The motor-primitive studies: Fig. 3.8 (``dmp1d``), dmpbbo's via-point task
(``viapoint``) and Kober's PoWER task (``power1d``). Tasks: :mod:`.dmp_tasks`.

Every parameter-space learner of ``motorik.learners`` and CMA-ES run at the same budget of
rollouts, each after a 7-point search of one hyperparameter on seeds 1000-1002 (learning
rate for the gradient methods, initial exploration for the others; :mod:`.tuning`) by the
area under its learning curve; the reporting seeds are 0..N-1.

``viapoint`` -- dmpbbo's demo_bbo_of_dmps (1-D): tau = 0.5 s, y0 = 1.8, g = 4.0, 10 basis
functions, dt = 0.01, integrated to 1.5 tau; cost = max(|y(0.3 s) - 3| - 0.1, 0) + 5e-5
sum(ydd^2) / n_steps; weights start at 0; the exact optimum is known (convex).
Deviations: dmpbbo's PI^BB floor (1.0 of a 1000 covariance) is the relative 1e-3 here; our
DMP is the Pastor/Hoffmann form with a fixed-amplitude forcing term, not dmpbbo's.
The level: PI^BB's median cost after dmpbbo's 400 rollouts, on the same reporting seeds.

``power1d`` -- Kober's PoWER sample: dt = 0.005, T = 1 s, 10 basis functions, y0 = 0,
g = 1, weights start at 0, return = mean_t exp(-(1 - y_t)^2) (Kober's file uses
exp(-|1 - y|); we keep the smooth form of the earlier study).

``dmp1d`` -- Fig. 3.8: y0 = 0, g = 1, tau = 1 s, dt = 0.01, 10 basis functions; cost
sum_i c1 yd_i^2 + c2 (y_N - g)^2, c1 = 1, c2 = 1000 (the printed "reward" is a cost).
eNAC, GPOMDP and the projection explore the forcing value at every step (action space,
:mod:`.forcing_dmp`; 25 episodes per update, sigma starts at 0.5, learning rates tuned
like the rest); the parameter-space learners and CMA-ES explore the weights (sigma0 0.5).
The proposal gives neither the exploration, the batch size nor the step sizes.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from motorik.learners.policies import LinearGaussianPolicy
from .action_runner import SETUPS, ActionSetup, run_setup
from .claims import LEVEL, Claim
from .common import capped, command_line, curves, first_reach, plot_methods, read_meta, read_rows, write_meta
from .dmp_tasks import DMP1DTask, Power1DTask, ViaPointTask, numerical_optimum, viapoint_optimum
from .param_runner import run_param_study
from .stats import bootstrap_ci, fmt_spread, mann_whitney

PARAM_METHODS = ("cma-es", "power", "pibb", "reward-weighted-em", "enac-param", "reinforce-param", "finite-difference")
FIGURES = {"viapoint": "via-point (dmpbbo)", "power1d": "PoWER 1-D (Kober)", "dmp1d": "Fig. 3.8"}
TITLES = {"viapoint": "dmpbbo's via-point task", "power1d": "Kober's PoWER task",
          "dmp1d": "1-DOF motor primitive point-to-point task"}

# ------------------------------------------------------------------ Fig. 3.8 in action space

DMP1D_EPISODES = 25
DMP1D_ACTION = {
    "enac": dict(estimator="enac"),
    "gpomdp": dict(estimator="gpomdp", baseline="optimal"),
    "projection": dict(estimator="projection"),
}


def _dmp1d_system():
    return DMP1DTask().sim


def _dmp1d_policy():
    return LinearGaussianPolicy(10, sigma_map="exp")


def _dmp1d_theta0(seed):
    return np.r_[np.zeros(10), np.log(0.5)]


def _dmp1d_evaluate(thetas):
    return DMP1DTask()(np.asarray(thetas)[:, :-1])


SETUPS["dmp1d"] = ActionSetup("dmp1d", _dmp1d_system, _dmp1d_policy, _dmp1d_theta0, DMP1D_ACTION, DMP1D_EPISODES,
                              lr_center=2.0, evaluate=_dmp1d_evaluate, eval_every=1, stream=4000)


# ------------------------------------------------------------------ runs

def _budget(name, quick):
    return {"viapoint": 60 if quick else 400, "power1d": 60 if quick else 500, "dmp1d": 100 if quick else 2000}[name]


def _optimum(name):
    if name == "viapoint":
        return -viapoint_optimum(ViaPointTask())[0]
    return numerical_optimum(Power1DTask() if name == "power1d" else DMP1DTask())[0]


def _run(name, seeds, out, workers, quick):
    """viapoint and power1d (parameter space only)."""
    budget = _budget(name, quick)
    _, best = run_param_study(name, PARAM_METHODS, seeds, budget, workers, out)
    meta = dict(seeds=seeds, quick=quick, budget=budget, param_tuned=best, r_star=_optimum(name))
    write_meta(out, name, **meta)
    rows = _rows(out, name)
    plot_methods(Path(out) / f"{name}.png", rows, command_line(name, seeds, out, quick), cost_log=True,
                 ref=meta["r_star"], ref_label="optimum")
    text = summary(out, name)
    (Path(out) / f"{name}_summary.txt").write_text(text + "\n")
    return text


def _rows(out, name):
    """Parameter-space rows, and for dmp1d the action-space rows (noise-free return) too."""
    rows = read_rows(Path(out) / f"{name}.csv")
    if name == "dmp1d":
        act = read_rows(Path(out) / "dmp1d_action.csv") if (Path(out) / "dmp1d_action.csv").exists() else []
        rows = [r for r in rows if "return_eval" not in r] + [
            {"method": f"{r['method']} (action)", "seed": r["seed"], "episode": r["episode"], "return": r["return_eval"]}
            for r in act]
    return rows


def run_viapoint(seeds=20, out="runs/studies", workers=2, quick=False):
    return _run("viapoint", seeds, out, workers, quick)


def run_power1d(seeds=20, out="runs/studies", workers=2, quick=False):
    return _run("power1d", seeds, out, workers, quick)


def run_dmp1d(seeds=20, out="runs/studies", workers=2, quick=False):
    # the action-space curves go to dmp1d_action.csv (run_setup writes NAME.csv: keep them apart)
    budget = _budget("dmp1d", quick)
    _, best = run_param_study("dmp1d", PARAM_METHODS, seeds, budget, workers, out)
    import os
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        _, best_a, events = run_setup("dmp1d", seeds, budget // DMP1D_EPISODES, workers, tmp)
        os.replace(Path(tmp) / "dmp1d.csv", Path(out) / "dmp1d_action.csv")
        os.replace(Path(tmp) / "dmp1d_tuning.csv", Path(out) / "dmp1d_action_tuning.csv")
    meta = dict(seeds=seeds, quick=quick, budget=budget, param_tuned=best, r_star=_optimum("dmp1d"),
                action_learning_rates=best_a, backtrack_events=events, episodes_per_update=DMP1D_EPISODES)
    write_meta(out, "dmp1d", **meta)
    rows = _rows(out, "dmp1d")
    plot_methods(Path(out) / "dmp1d.png", rows, command_line("dmp1d", seeds, out, quick), cost_log=True,
                 ref=meta["r_star"], ref_label="optimum (L-BFGS-B)")
    text = summary(out, "dmp1d")
    (Path(out) / "dmp1d_summary.txt").write_text(text + "\n")
    return text


# ------------------------------------------------------------------ summaries and claims

def level_of(out, name):
    """The level the rollout counts refer to (a return): via-point -- PI^BB's median after its
    full budget (dmpbbo's 400 rollouts); otherwise 95 % of the way from the start to R*."""
    rows = _rows(out, name)
    cm = curves(rows)
    if name == "viapoint":
        return float(np.median(cm["pibb"][1][:, -1])), "PI^BB's median return after its 400 rollouts"
    r_star = read_meta(out, name)["r_star"]
    r0 = float(np.median(cm["cma-es"][1][:, 0]))
    return r0 + 0.95 * (r_star - r0), f"95 % of the way from the start {r0:.4g} to R* = {r_star:.4g}"


def rollouts_to_level(out, name):
    rows = _rows(out, name)
    level, _ = level_of(out, name)
    return {m: first_reach(e, y, level) for m, (e, y, _) in curves(rows).items()}, level


def summary(out, name):
    rows = _rows(out, name)
    meta = read_meta(out, name)
    reach, level = rollouts_to_level(out, name)
    _, what = level_of(out, name)
    lines = [f"# {name}: rollouts to reach {what} (level {level:.5g}); final return; R* = {meta['r_star']:.5g}",
             f"{'method':<24} {'reached':>8}  rollouts to level, median [p25, p75]   final return"]
    for m, (e, y, _) in curves(rows).items():
        r = reach[m]
        ok = np.isfinite(r)
        lines.append(f"{m:<24} {ok.sum():>3}/{len(r):<4}  {fmt_spread(capped(r, np.inf), '{:.0f}'):<36} "
                     f"{fmt_spread(y[:, -1], '{:.5g}')}")
    return "\n".join(lines)


def _faster(reach, a, b, budget, figure, proposal, level_text, labels=("reproduced", "refuted", "not reproduced")):
    """"a reaches the level in fewer rollouts than b" (or the reverse, or neither), one-sided
    Mann-Whitney U; ``labels``: the verdicts for (a faster, b faster, no difference)."""
    A, B = capped(reach[a], 2 * budget), capped(reach[b], 2 * budget)
    p_ab, p_ba = mann_whitney(A, B, "less"), mann_whitney(B, A, "less")
    measured = (f"rollouts to {level_text}: {a} {fmt_spread(capped(reach[a], np.inf), '{:.0f}')}, "
                f"{b} {fmt_spread(capped(reach[b], np.inf), '{:.0f}')} ('never' counts as 2x the budget)")
    if p_ab < LEVEL:
        return Claim(figure, proposal, f"{a} reaches the level in fewer rollouts than {b}", measured,
                     f"one-sided Mann-Whitney U, p = {p_ab:.2g} (level {LEVEL})", True, labels[0])
    if p_ba < LEVEL:
        return Claim(figure, proposal, f"{b} reaches the level in fewer rollouts than {a}", measured,
                     f"one-sided Mann-Whitney U, p = {p_ba:.2g} (level {LEVEL})", True, labels[1])
    return Claim(figure, proposal, f"{a} and {b} need rollout counts that do not differ at level {LEVEL}", measured,
                 f"one-sided Mann-Whitney U, p = {min(p_ab, p_ba):.2g} either way", False, labels[2])


def compare(a, b):
    """Verdicts for a comparison the proposal does not make (e.g. against CMA-ES): who is faster."""
    return (f"{a} faster", f"{b} faster", "no difference")


def claims(out, name):
    reach, level = rollouts_to_level(out, name)
    _, what = level_of(out, name)
    budget = read_meta(out, name)["budget"]
    fig = FIGURES[name]
    cl = []
    if name == "viapoint":
        # the target: a learner at <= 200 rollouts and faster than CMA-ES on the reporting seeds
        # the fastest learner: lowest median rollouts to the level, ties broken by the 75th percentile
        key = {m: (np.median(capped(r, 2 * budget)), np.percentile(capped(r, 2 * budget), 75))
               for m, r in reach.items() if m != "cma-es"}
        best = min(key, key=key.get)
        r = capped(reach[best], 2 * budget)
        med, lo, hi = bootstrap_ci(r)
        cl.append(Claim(fig, "target: <= 200 rollouts to PI^BB's 400-rollout cost, on seeds not used for tuning",
                        f"{best} (the fastest learner) needs <= 200 rollouts" if hi <= 200 else
                        f"{best} (the fastest learner) needs {med:.0f} rollouts (95 % CI {lo:.0f}-{hi:.0f})",
                        f"rollouts to {what}: {best} median {med:.0f} (95 % CI {lo:.0f}-{hi:.0f})",
                        "bootstrap 95 % interval of the median", hi <= 200, "target met" if hi <= 200 else
                        "target not met"))
        cl.append(_faster(reach, best, "cma-es", budget, fig, "target: fewer rollouts than CMA-ES", what,
                          ("target met", "target not met", "target not met")))
        cl.append(_faster(reach, "pibb", "cma-es", budget, fig, "dmpbbo's PI^BB against CMA-ES", what,
                          compare("pibb", "cma-es")))
    elif name == "power1d":
        cl.append(_faster(reach, "power", "cma-es", budget, fig, "PoWER (Kober & Peters 2009) against CMA-ES", what,
                          compare("power", "cma-es")))
        cl.append(_faster(reach, "power", "enac-param", budget, fig, "PoWER against episodic eNAC (Kober & Peters "
                          "report PoWER faster than eNAC)", what))
    else:
        prop = "[Fig. 3.8: the convergence of both GPOMDP and the episodic Natural Actor-Critic] -- eNAC faster"
        cl.append(_faster(reach, "enac (action)", "gpomdp (action)", budget, fig, prop, what))
        cl.append(_faster(reach, "enac (action)", "projection (action)", budget, fig, prop + " (vs the projection)",
                          what))
        cl.append(_faster(reach, "power", "enac (action)", budget, fig,
                          "a probabilistic method (PoWER) against action-space eNAC", what,
                          compare("power", "enac (action)")))
    return cl
