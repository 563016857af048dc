"""Fig. 3.7: pendulum swing-up -- the proposal's mixture policy, and a policy class in which
the learners do swing up.

System (proposal Sec. 3.3.2.3, (3.108)): ``m l^2 thdd = -mu thd + m g l sin th + tau``,
m = 1 kg, l = 1 m, mu = 0.05, tau clipped to +-5 N m, per-step cost
``(th/pi)^2 - 0.01 (2/pi)^2 log cos(pi tau / (2 tau_max))`` times dt (the printed
"reward" is a cost: it is smallest upright), dt = 0.05 s, 150 steps (7.5 s), starting
hanging (th = pi +- 0.1 rad). Reference R_ref: a hand-made energy-pumping swing-up with PD
capture (outside both policy classes); "swings up" = a noise-free return within 10 % of it.

``swingup-mixture`` -- the proposal's setup: the gated mixture (3.109) of three local
linear policies N(u | k_i^T [x, 1], sigma_i^2), gates N(th | c_i, 1) at c = [-pi, 0, pi],
local controllers initialised unstable (positive feedback on the angle, k_i ~ [1, 0.5,
0] + 0.2 N(0, 1)) with high exploration (sigma = 2 N m), as the proposal says. eNAC,
GPOMDP, projection.

``swingup`` -- our policy class: a linear Gaussian policy on three fixed features of the
state, ``u = k . phi(x) + sigma eps`` with ``phi = [(1 - G) thd (-E) / 10, G th, G thd]``,
E = thd^2 / 2 + g (cos th - 1) the energy (0 upright at rest), G = exp(-th^2 / (2 0.5^2))
a gate around upright: energy pumping away from the top, PD near it -- the structure of
the reference, with the gains to learn. Start: k = 0 (no torque), sigma = 2 N m. Every
learner: eNAC, GPOMDP and the projection in action space (eNAC and the projection with a
ridge of 100 on the w block: the PD features are zero until the pendulum first reaches the
top, and an unregularised natural gradient takes unbounded steps along unexcited
directions), and in parameter space (``swingup-gains``: the 3 gains, one noise-free
episode per rollout from a random start; 3000 rollouts) PoWER, PI^BB, reward-weighted EM,
episodic eNAC, REINFORCE, finite differences and CMA-ES.

Deviations, and why: the proposal's mixture did not swing up in our hands with any
method or learning rate (the result below), so the swing-up target is met in a second
policy class, stated as such; 50 episodes per update (the proposal gives none); learning
rates (``step="fisher"``, grid 0.25..16: an earlier 5-point grid 0.5..8 put every action-
space method's best at its top; on this one eNAC and GPOMDP pick 8, inside, the projection
16, again the top) and the parameter-space methods' exploration (0.25..16 N m) or learning
rate (0.125..8) tuned on seeds 1000-1002 (7-point grids) by the mean return over the run;
200 updates (10 000 episodes) in action space.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from motorik.learners.policies import GatedMixturePolicy, LinearGaussianPolicy
from motorik.learners.systems import PendulumSwingUp
from .action_runner import SETUPS, ActionSetup, final_returns, run_setup
from .claims import LEVEL, Claim
from .common import command_line, read_meta, read_rows, write_meta, write_rows
from .param_runner import TASKS, ParamTask, run_param_study
from .stats import binomial_at_least, fmt_spread, mann_whitney

NAME = "swingup"
FIGURE = "Fig. 3.7"
TITLE = "Pendulum swing-up"
EPISODES = 50
BAND = 0.10  # "swings up": within 10 % of the reference return
PARAM_BUDGET = 3000  # rollouts of the parameter-space learners (CMA-ES converges in ~500)
ACTION_METHODS = {
    "enac": dict(estimator="enac", ridge=100.0),
    "gpomdp": dict(estimator="gpomdp", baseline="optimal"),
    "projection": dict(estimator="projection", ridge=100.0),
}
MIXTURE_METHODS = {
    "enac": dict(estimator="enac"),
    "gpomdp": dict(estimator="gpomdp", baseline="optimal"),
    "projection": dict(estimator="projection"),
}
PARAM_METHODS = ("cma-es", "power", "pibb", "reward-weighted-em", "enac-param", "reinforce-param", "finite-difference")


# ------------------------------------------------------------------ the reference

class EnergyPumpingReference:
    """Pump at full torque in the direction of motion while below the upright energy; PD
    within 0.6 rad of upright. Outside the learned policy classes; gives R_ref."""

    def sample_batch(self, thetas, X, rng):
        th, thd = X[:, 0], X[:, 1]
        E = 0.5 * thd**2 + 9.81 * (np.cos(th) - 1.0)
        u = np.where(np.abs(th) < 0.6, -(40.0 * th + 10.0 * thd), 5.0 * np.sign(thd + 1e-9) * (E < 0))
        return np.clip(u, -5.0, 5.0)[:, None]


def reference():
    """(R_ref, fraction of the time within 0.3 rad of upright) over 200 episodes."""
    X, U, r, _ = PendulumSwingUp(horizon=150).simulate(EnergyPumpingReference(), np.zeros((200, 1)),
                                                       np.random.default_rng(0))
    return float(r.sum(1).mean()), float((np.abs(X[:, :, 0]) < 0.3).mean())


# ------------------------------------------------------------------ the feature policy

def swingup_features(X):
    """phi(x) (..., 3) = [(1 - G) thd (-E) / 10, G th, G thd] for x = [th, thd] (..., 2)."""
    th, thd = X[..., 0], X[..., 1]
    E = 0.5 * thd**2 + 9.81 * (np.cos(th) - 1.0)
    G = np.exp(-0.5 * (th / 0.5) ** 2)
    return np.stack([(1 - G) * thd * (-E) / 10.0, G * th, G * thd], axis=-1)


def _system():
    return PendulumSwingUp(horizon=150)


def _feature_policy():
    return LinearGaussianPolicy(3, features=swingup_features, sigma_map="exp")


def _theta0(seed):
    return np.r_[np.zeros(3), np.log(2.0)]


def _evaluate_with(policy, thetas, sigma_index):
    """Noise-free return of each mean on 20 fixed starts."""
    th = np.array(thetas, float)
    th[:, sigma_index] = -30.0
    K = len(th)
    _, _, r, _ = _system().simulate(policy, np.repeat(th, 20, axis=0), np.random.default_rng(4242))
    return r.sum(1).reshape(K, 20).mean(1)


def evaluate_features(thetas):
    return _evaluate_with(_feature_policy(), thetas, [3])


def mixture_policy():
    return GatedMixturePolicy(2, centers=[-np.pi, 0.0, np.pi], widths=1.0, sigma_map="exp")


def _mixture_theta0(seed):
    rng = np.random.default_rng([seed, 3])
    K = np.array([[1.0, 0.5, 0.0]] * 3) + 0.2 * rng.standard_normal((3, 3))
    return np.r_[K.reshape(-1), np.full(3, np.log(2.0))]


def evaluate_mixture(thetas):
    return _evaluate_with(mixture_policy(), thetas, [9, 10, 11])


SETUPS["swingup"] = ActionSetup("swingup", _system, _feature_policy, _theta0, ACTION_METHODS, EPISODES,
                                lr_center=2.0, evaluate=evaluate_features, eval_every=5, stream=2000)
SETUPS["swingup-mixture"] = ActionSetup("swingup-mixture", _system, mixture_policy, _mixture_theta0, MIXTURE_METHODS,
                                        EPISODES, lr_center=2.0, evaluate=evaluate_mixture, eval_every=5, stream=3000)


class _GainPolicy:
    """The feature policy with a gain vector per row and no exploration (parameter space)."""

    def sample_batch(self, thetas, X, rng):
        return np.einsum("bn,bn->b", swingup_features(X), thetas[:, :3])[:, None]


def _gains_returns(thetas, rng):
    _, _, r, _ = _system().simulate(_GainPolicy(), np.atleast_2d(thetas), rng)
    return r.sum(1)


def _gains_evaluate(thetas):
    th = np.atleast_2d(thetas)
    _, _, r, _ = _system().simulate(_GainPolicy(), np.repeat(th, 20, axis=0), np.random.default_rng(4242))
    return r.sum(1).reshape(len(th), 20).mean(1)


TASKS["swingup-gains"] = lambda: ParamTask(_gains_returns, _gains_evaluate, np.zeros(3), sigma0=2.0, lr_center=1.0)


# ------------------------------------------------------------------ study

def run(seeds=20, out="runs/studies", workers=2, quick=False):
    n_updates = 20 if quick else 200
    r_ref, up = reference()
    rows_f, best_f, ev_f = run_setup("swingup", seeds, n_updates, workers, out)
    rows_m, best_m, ev_m = run_setup("swingup-mixture", seeds, n_updates, workers, out)
    _, best_p = run_param_study("swingup-gains", PARAM_METHODS, seeds, PARAM_BUDGET // (10 if quick else 1), workers,
                                out)
    write_meta(out, NAME, seeds=seeds, quick=quick, n_updates=n_updates, episodes_per_update=EPISODES, r_ref=r_ref,
               ref_upright=up, band=BAND, learning_rates_features=best_f, learning_rates_mixture=best_m,
               param_tuned=best_p, backtrack_events={"features": ev_f, "mixture": ev_m})
    _plot(out, command_line(NAME, seeds, out, quick), r_ref)
    text = summary(out)
    (Path(out) / f"{NAME}_summary.txt").write_text(text + "\n")
    return text


def _finals(out):
    """{label: per-seed final noise-free returns} for every method of every setup."""
    res = {}
    for setup, methods in (("swingup", ACTION_METHODS), ("swingup-mixture", MIXTURE_METHODS)):
        rows = read_rows(Path(out) / f"{setup}.csv")
        for m in methods:
            res[f"{setup}:{m}"] = final_returns(rows, m, "return_eval", last=1)
    rows = read_rows(Path(out) / "swingup-gains.csv")
    for m in dict.fromkeys(r["method"] for r in rows):
        res[f"swingup-gains:{m}"] = final_returns(rows, m, "return", last=1)
    return res


def summary(out):
    meta = read_meta(out, NAME)
    r_ref = meta["r_ref"]
    lines = [f"# {NAME}: final noise-free return of the mean, median [p25, p75]; R_ref = {r_ref:.4g} "
             f"(energy pumping + PD); swings up = within {100 * BAND:.0f} % of R_ref (>= {(1 + BAND) * r_ref:.4g})"]
    for label, f in _finals(out).items():
        ok = int(np.sum(f >= (1 + BAND) * r_ref))
        lines.append(f"{label:<32} {fmt_spread(f)}   swings up on {ok}/{len(f)} seeds")
    return "\n".join(lines)


def claims(out):
    meta = read_meta(out, NAME)
    r_ref = meta["r_ref"]
    thr = (1 + BAND) * r_ref
    F = _finals(out)
    cl = []
    prop = ("[with the mixture policy] both GPOMDP and the natural gradient obtained from the projection do not always "
            "converge to a swing-up ... Episodic Natural Actor-Critic yields a surprising high pace in learning")
    for m in MIXTURE_METHODS:
        f = F[f"swingup-mixture:{m}"]
        k = int(np.sum(f >= thr))
        cl.append(Claim("Fig. 3.7 (mixture 3.109)", prop,
                        f"{m} with the proposal's mixture policy swings up on {k}/{len(f)} seeds",
                        f"final noise-free return {fmt_spread(f)} vs R_ref {r_ref:.3g} (threshold {thr:.3g})",
                        "count over reporting seeds", True,
                        ("reproduced" if k > len(f) / 2 else "refuted") if m == "enac" else
                        ("reproduced" if k < len(f) / 2 else "refuted")))
    from scipy.stats import binomtest

    for label, f in F.items():
        if not label.startswith("swingup:") and not label.startswith("swingup-gains:"):
            continue
        k, n = int(np.sum(f >= thr)), len(f)
        p_most, p_few = binomial_at_least(k, n, 0.5), float(binomtest(k, n, 0.5, alternative="less").pvalue)
        if p_most < LEVEL:
            stmt, p, holds, verdict = f"{label} swings up on most seeds ({k}/{n})", p_most, True, "target met"
        elif p_few < LEVEL:
            stmt, p, holds, verdict = f"{label} fails to swing up on most seeds ({k}/{n})", p_few, True, \
                "does not swing up"
        else:
            stmt, p, holds, verdict = f"{label} swings up on {k}/{n} seeds (neither most nor few)", min(p_most, p_few), \
                False, "partly"
        cl.append(Claim("Fig. 3.7 (energy features)", "a learner swings the pendulum up and balances it (target)", stmt,
                        f"final noise-free return {fmt_spread(f)}; threshold {thr:.3g} (R_ref {r_ref:.3g})",
                        f"exact binomial test of the success rate against 0.5, p = {p:.2g}", holds, verdict))
    a, b = F["swingup:enac"], F["swingup:gpomdp"]
    p_ab, p_ba = mann_whitney(a, b, "greater"), mann_whitney(b, a, "greater")
    better = "enac" if p_ab < LEVEL else ("gpomdp" if p_ba < LEVEL else None)
    cl.append(Claim("Fig. 3.7 (energy features)", "Episodic Natural Actor-Critic ... clearly outperforms the first two",
                    f"{better} ends higher than {'gpomdp' if better == 'enac' else 'enac'}" if better else
                    "eNAC and GPOMDP end at returns that do not differ",
                    f"eNAC {fmt_spread(a)}, GPOMDP {fmt_spread(b)}",
                    f"one-sided Mann-Whitney U, p = {min(p_ab, p_ba):.2g}", better is not None,
                    {"enac": "reproduced", "gpomdp": "refuted", None: "not reproduced"}[better]))
    return cl


def _plot(out, title, r_ref):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .common import curves

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    for ax, setup, col, sub in ((axes[0], "swingup-mixture", "return_eval", "proposal's mixture (3.109), action space"),
                                (axes[1], "swingup", "return_eval", "energy features, action space"),
                                (axes[2], "swingup-gains", "return", "energy features, parameter space")):
        rows = [r for r in read_rows(Path(out) / f"{setup}.csv") if np.isfinite(float(r[col]))]
        for m, (e, y, _) in curves(rows, col).items():
            ax.plot(e, np.median(y, 0), label=m)
            ax.fill_between(e, np.percentile(y, 10, 0), np.percentile(y, 90, 0), alpha=0.15)
        ax.axhline(r_ref, color="k", ls="--", lw=0.8, label="energy pumping + PD")
        ax.axhline((1 + BAND) * r_ref, color="k", ls=":", lw=0.8, label="within 10 %")
        ax.set_title(sub, fontsize=9)
        ax.set_xlabel("episodes")
        ax.set_ylabel("noise-free return of the mean")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=8)
    fig.tight_layout()
    fig.savefig(Path(out) / f"{NAME}.png", dpi=110)
    plt.close(fig)
