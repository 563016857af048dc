"""Fig. 3.6: cart-pole balancing -- eNAC against GPOMDP and the Q -> A projection.

Setup (proposal Sec. 3.3.2.2): the cart-pole (3.105)-(3.106) with l = 0.75 m, m = 0.15 kg,
m_c = 1 kg, g = 9.81 m/s^2, sampled at 60 Hz, reward -(x^T Q x + R u^2), Q = diag(1.25,
1, 12, 0.25), R = 0.01, policy (3.107) N(u | k^T x, 1 / (1 + exp(-xi))). Methods:
``enac-x0`` (3.92 with psi(x_0) quadratic in the random start state), ``enac`` (constant
basis only, 3.93), ``gpomdp`` (optimal baseline), ``projection`` (Q -> A with a quadratic
state basis for its baseline: its best case, exact for LQ value functions).

Deviations, and why (the proposal gives none of these): episodes of 200 steps (3.3 s)
from a start uniform in x, theta in [-0.2, 0.2] (m, rad), failing at |theta| > 0.7 rad
or |x| > 3 m with the failure state's cost charged until the end (so falling is never
cheaper than balancing); the start gain 0.3 x the LQR gain with xi = 0 (sigma = 0.5 N):
a policy that balances poorly (the proposal starts "from a poor policy" without numbers);
50 episodes per update for every method; the same step rule for all (a fixed KL step,
``step="fisher"``) so the comparison is between gradient estimators; learning rates from
the 7-point grid 0.125..8 tuned on seeds 1000-1002 by the mean batch return over the run
(an earlier 5-point grid 0.25..4 put the eNAC and projection bests at its top; on this
one they are again at the top, 8, while GPOMDP's best, 4, is inside: if anything the
search favours GPOMDP).

Recorded: per update the batch's mean return (on-policy, exploration included: the
objective J(theta) the learners climb) and every 5 updates the noise-free return of the
mean on 100 fixed starts. R* = the LQR gain with sigma -> 0 (the optimum of the
linearised problem).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from motorik.learners.policies import LinearGaussianPolicy
from motorik.learners.systems import CartPole, LinearQuadratic
from .action_runner import SETUPS, ActionSetup, final_returns, run_setup
from .claims import LEVEL, Claim
from .common import command_line, capped, curves, first_reach, plot_methods, read_meta, read_rows, write_meta
from .stats import bootstrap_ci, fmt_spread, mann_whitney

NAME = "cartpole"
FIGURE = "Fig. 3.6"
TITLE = "Cart-pole balancing"
START = 0.3  # initial gain as a fraction of the LQR gain
EPISODES = 50
METHODS = {
    "enac-x0": dict(estimator="enac", value_features=LinearQuadratic.quadratic_features),
    "enac": dict(estimator="enac"),
    "gpomdp": dict(estimator="gpomdp", baseline="optimal"),
    "projection": dict(estimator="projection", value_features=LinearQuadratic.quadratic_features),
}


def _system():
    return CartPole(horizon=200)


def _policy():
    return LinearGaussianPolicy(4, sigma_map="logistic")


def _theta0(seed):
    return np.r_[START * CartPole(horizon=200).lqr_gain(), 0.0]


def evaluate(thetas):
    """Noise-free return of each mean gain on 100 fixed starts (K,)."""
    K = len(thetas)
    th = np.repeat(np.c_[np.asarray(thetas)[:, :-1], np.full(K, -30.0)], 100, axis=0)
    _, _, r, _ = _system().simulate(_policy(), th, np.random.default_rng(12345))
    return r.sum(1).reshape(K, 100).mean(1)


SETUPS[NAME] = ActionSetup(NAME, _system, _policy, _theta0, METHODS, EPISODES, lr_center=1.0,
                           evaluate=evaluate, eval_every=5, stream=1000)


def lqr_return():
    cp = _system()
    return float(evaluate(np.r_[cp.lqr_gain(), -30.0][None])[0])


def run(seeds=20, out="runs/studies", workers=2, quick=False):
    n_updates = 15 if quick else 60
    rows, best, events = run_setup(NAME, seeds, n_updates, workers, out)
    r_star = lqr_return()
    write_meta(out, NAME, seeds=seeds, quick=quick, n_updates=n_updates, episodes_per_update=EPISODES,
               learning_rates=best, backtrack_events=events, r_star=r_star, start=START)
    rows = read_rows(Path(out) / f"{NAME}.csv")
    plot_methods(Path(out) / f"{NAME}.png", rows, command_line(NAME, seeds, out, quick), ylabel="batch mean return",
                 cost_log=True, ref=r_star, ref_label="LQR gain, sigma -> 0")
    text = summary(out)
    (Path(out) / f"{NAME}_summary.txt").write_text(text + "\n")
    return text


def summary(out):
    rows = read_rows(Path(out) / f"{NAME}.csv")
    meta = read_meta(out, NAME)
    lines = [f"# {NAME}: final batch mean return (mean of the last 5 updates) and noise-free return of the mean; "
             f"R* = {meta.get('r_star', float('nan')):.4g}; learning rates {meta.get('learning_rates')}"]
    for m in METHODS:
        lines.append(f"{m:<12} final {fmt_spread(final_returns(rows, m))}   noise-free "
                     f"{fmt_spread(final_returns(rows, m, 'return_eval', last=1))}")
    return "\n".join(lines)


def ordering_claim(rows, a, b, figure, proposal, column="return", last=5, what="final batch mean return"):
    """"a ends higher than b" / "b ends higher than a" / inconclusive, one-sided Mann-Whitney."""
    A, B = final_returns(rows, a, column, last), final_returns(rows, b, column, last)
    p_ab, p_ba = mann_whitney(A, B, "greater"), mann_whitney(B, A, "greater")
    measured = f"{what}: {a} {fmt_spread(A)}, {b} {fmt_spread(B)}"
    if p_ab < LEVEL:
        return Claim(figure, proposal, f"{a} ends with a higher {what} than {b}", measured,
                     f"one-sided Mann-Whitney U, p = {p_ab:.2g} (level {LEVEL})", True, "reproduced")
    if p_ba < LEVEL:
        return Claim(figure, proposal, f"{b} ends with a higher {what} than {a}", measured,
                     f"one-sided Mann-Whitney U, p = {p_ba:.2g} (level {LEVEL})", True, "refuted")
    return Claim(figure, proposal, f"{a} and {b} end with {what}s that do not differ at level {LEVEL}", measured,
                 f"one-sided Mann-Whitney U, p = {min(p_ab, p_ba):.2g} either way", False, "not reproduced")


def claims(out):
    rows = read_rows(Path(out) / f"{NAME}.csv")
    prop = "episodic natural actor-critic clearly outperforms both other methods [GPOMDP, the projection]"
    return [ordering_claim(rows, "enac-x0", "gpomdp", "Fig. 3.6", prop),
            ordering_claim(rows, "enac-x0", "projection", "Fig. 3.6", prop),
            ordering_claim(rows, "enac", "gpomdp", "Fig. 3.6", prop + " (eNAC without psi(x0))"),
            ordering_claim(rows, "enac-x0", "enac", "Fig. 3.6", "(3.92): the start-state term psi(x_0)^T v")]
