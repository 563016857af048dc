"""Fig. 3.6 (cart-pole balancing) and Fig. 3.7 (pendulum swing-up with the gated mixture
policy 3.109): learning curves of eNAC, GPOMDP and the Q -> A projection.

All three use the same step-size rule (a fixed KL step, ``step="fisher"``) and the same
batch size, so the comparison is between gradient estimators. The recorded return is the
mean undiscounted return of each update's batch (on-policy, exploration included).
"""

from __future__ import annotations

import numpy as np

from ..algorithms import ActionPolicyGradient
from ..policies import GatedMixturePolicy, LinearGaussianPolicy
from ..systems import CartPole, LinearQuadratic, PendulumSwingUp, SystemEpisodes
from .common import command_line, run_jobs, summarise

# ---------------------------------------------------------------- cart-pole

CP_START = 0.3  # initial gain as a fraction of the LQR gain (a poorly balancing start)
CP_EPISODES = 50
CP_METHODS = {
    "enac": dict(estimator="enac"),
    # eNAC with the psi(x_0)^T v term of (3.92): a quadratic value of the random start state
    "enac-x0": dict(estimator="enac", value_features=LinearQuadratic.quadratic_features),
    "gpomdp": dict(estimator="gpomdp", baseline="optimal"),
    # the Q -> A projection with a quadratic state basis for its baseline (exact for LQ
    # value functions: its best case) and with a constant baseline only
    "projection": dict(estimator="projection", value_features=LinearQuadratic.quadratic_features),
    "projection-const": dict(estimator="projection"),
}


def _cp_job(method, seed, n_updates, lr):
    cp = CartPole(horizon=200)
    pol = LinearGaussianPolicy(4, sigma_map="logistic")
    th0 = np.r_[CP_START * cp.lqr_gain(), 0.0]
    algo = ActionPolicyGradient(pol, th0, n_episodes=CP_EPISODES, learning_rate=lr, step="fisher",
                                **CP_METHODS[method])
    ep = SystemEpisodes(cp, pol, seed=1000 + seed)
    rows = []
    for u in range(n_updates):
        hs = ep.evaluate(algo.ask())
        rows.append((method, seed, u * CP_EPISODES, float(np.mean([h.ret for h in hs]))))
        algo.tell(hs)
    return rows


def cartpole_best():
    """Return of the LQR gain with minimal exploration (the optimum of the linearised
    problem), on 2000 episodes."""
    cp = CartPole(horizon=200)
    pol = LinearGaussianPolicy(4, sigma_map="logistic")
    th = np.r_[cp.lqr_gain(), -8.0]
    X, U, r, _ = cp.simulate(pol, np.tile(th, (2000, 1)), np.random.default_rng(0))
    return float(r.sum(1).mean())


def run_cartpole(seeds=10, out="runs/studies", workers=2, quick=False):
    n_updates = 10 if quick else 100
    jobs = [(m, s, n_updates, 1.0) for m in CP_METHODS for s in range(seeds)]
    rows = [r for res in run_jobs(_cp_job, jobs, workers) for r in res]
    return summarise("cartpole", rows, cartpole_best(), out, command_line("cartpole", seeds, out),
                     note=f"{CP_EPISODES} episodes/update, step='fisher' alpha=1, start {CP_START} x LQR gain; "
                          "R* = LQR gain with sigma -> 0", logy=True)


# ---------------------------------------------------------------- swing-up

SU_EPISODES = 50
SU_UPDATES = 150
SU_LR = 3.0
SU_METHODS = {
    "enac": dict(estimator="enac"),
    "gpomdp": dict(estimator="gpomdp", baseline="optimal"),
    "projection": dict(estimator="projection"),
}


def swingup_policy():
    return GatedMixturePolicy(2, centers=[-np.pi, 0.0, np.pi], widths=1.0, sigma_map="exp")


def swingup_init(seed):
    """Local controllers initialised unstable (positive feedback on the angle, as the
    proposal says), with high exploration (sigma = 2 N m); small random perturbation."""
    rng = np.random.default_rng([seed, 3])
    K = np.array([[1.0, 0.5, 0.0]] * 3) + 0.2 * rng.standard_normal((3, 3))
    return np.r_[K.reshape(-1), np.full(3, np.log(2.0))]


def _su_job(method, seed, n_updates, lr):
    sys_ = PendulumSwingUp(horizon=150)
    pol = swingup_policy()
    algo = ActionPolicyGradient(pol, swingup_init(seed), n_episodes=SU_EPISODES, learning_rate=lr, step="fisher",
                                **SU_METHODS[method])
    ep = SystemEpisodes(sys_, pol, seed=2000 + seed)
    rows = []
    for u in range(n_updates):
        hs = ep.evaluate(algo.ask())
        rows.append((method, seed, u * SU_EPISODES, float(np.mean([h.ret for h in hs]))))
        algo.tell(hs)
    return rows


class EnergyPumpingReference:
    """A hand-made swing-up (outside the learned policy class): pump energy at full torque
    in the direction of motion while below the upright energy, PD control within 0.6 rad
    of upright. Gives the reference R* of the study (no closed-form optimum exists)."""

    def sample_batch(self, thetas, X, rng):
        th, thd = X[:, 0], X[:, 1]
        E = 0.5 * thd**2 + 9.81 * (np.cos(th) - 1.0)  # 0 at upright rest, -2 g l hanging
        u = np.where(np.abs(th) < 0.6, -(40.0 * th + 10.0 * thd), 5.0 * np.sign(thd + 1e-9) * (E < 0))
        return np.clip(u, -5.0, 5.0)[:, None]


def swingup_reference():
    X, U, r, _ = PendulumSwingUp(horizon=150).simulate(EnergyPumpingReference(), np.zeros((200, 1)),
                                                       np.random.default_rng(0))
    return float(r.sum(1).mean()), float((np.abs(X[:, :, 0]) < 0.3).mean())


def run_swingup(seeds=10, out="runs/studies", workers=2, quick=False):
    n_updates = 10 if quick else SU_UPDATES
    jobs = [(m, s, n_updates, SU_LR) for m in SU_METHODS for s in range(seeds)]
    rows = [r for res in run_jobs(_su_job, jobs, workers) for r in res]
    best, up = swingup_reference()
    return summarise("swingup", rows, best, out, command_line("swingup", seeds, out),
                     note=f"R* = energy-pumping + PD reference controller (upright {100 * up:.0f} % of the time); "
                          f"{SU_EPISODES} episodes/update, step='fisher' alpha={SU_LR}")
