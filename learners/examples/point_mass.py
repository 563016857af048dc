"""Your own problem: a 2-D point mass driven to a target, learned with a two-action policy.

This is the pattern for any problem of your own: a batch simulator with
``simulate(policy, thetas, rng)``, a policy with ``n_params``/``sample_batch``/``grad_log``
(here :class:`~motorik.learners.LinearGaussianPolicy` with ``n_actions=2``), an
:class:`~motorik.learners.Episodes` that runs them (:class:`~motorik.learners.SystemEpisodes`),
and the ask/tell loop (or :class:`~motorik.learners.LearningSession`, which saves and
resumes it). Run ``python -m motorik.learners.examples.point_mass``.

The problem. A unit mass in the plane, ``p'' = u`` [m/s^2], sampled at ``dt = 0.1 s``
(exact zero-order-hold discretisation), starts at rest at the origin; the target is
``p* = (1, 0.5) m``; 50 steps (5 s). Per step the reward is
``-(|p - p*|^2 + 0.01 |u|^2) dt``. The policy sees the state relative to the target,
``x = [p - p*, v]`` (4,), and commands the force ``u = K x + sigma * eps`` (2,) with
K (2 x 4) and one exploration std dev per action: 8 gains + 2 exploration parameters.

Two ways to learn the same gains:

* **action space** (:class:`~motorik.learners.ActionPolicyGradient`, eNAC/GPOMDP/...):
  the learner needs each step's state, action and reward (histories) and explores on u;
* **parameter space** (:class:`~motorik.learners.EpisodicPolicyGradient`,
  :class:`~motorik.learners.RewardWeightedEM`, :class:`~motorik.learners.PIBB`, CMA-ES):
  a return per gain vector, exploration on K itself, the episode noise-free
  (:func:`deterministic_return`).

Where the gradient methods stand against CMA-ES on this problem is measured by
``bench/learners.py`` (same budget, same tuning).
"""
from __future__ import annotations

import numpy as np

from ..action_space import ActionPolicyGradient
from ..policies import LinearGaussianPolicy
from ..systems import SystemEpisodes

__all__ = ["PointMass2D", "point_mass_policy", "deterministic_return", "learn", "main"]

TARGET = np.array([1.0, 0.5])  # [m]


class PointMass2D:
    """The batch simulator: ``simulate(policy, thetas (B, P), rng)`` ->
    ``X (B, T+1, 4), U (B, T, 2), r (B, T), active (B, T)``; state ``[p - p*, v]``."""

    def __init__(self, *, horizon: int = 50, dt: float = 0.1, w_u: float = 0.01, target=TARGET):
        self.sim_horizon, self.dt, self.w_u = int(horizon), float(dt), float(w_u)
        self.target = np.asarray(target, float)
        # exact discretisation of p'' = u with u held over a sample
        self.A = np.block([[np.eye(2), dt * np.eye(2)], [np.zeros((2, 2)), np.eye(2)]])
        self.Bu = np.vstack([0.5 * dt**2 * np.eye(2), dt * np.eye(2)])

    def simulate(self, policy, thetas, rng):
        thetas = np.atleast_2d(np.asarray(thetas, float))
        B, T = len(thetas), self.sim_horizon
        X, U, r = np.empty((B, T + 1, 4)), np.empty((B, T, 2)), np.empty((B, T))
        X[:, 0] = np.r_[-self.target, 0.0, 0.0]  # at rest at the origin
        for t in range(T):
            u = policy.sample_batch(thetas, X[:, t], rng)
            U[:, t] = u
            r[:, t] = -(np.sum(X[:, t, :2] ** 2, 1) + self.w_u * np.sum(u**2, 1)) * self.dt
            X[:, t + 1] = X[:, t] @ self.A.T + u @ self.Bu.T
        return X, U, r, np.ones((B, T), bool)  # active: no episode ends early


def point_mass_policy() -> LinearGaussianPolicy:
    """u = K x + diag(sigma) eps: 4 inputs, 2 actions, std dev exp(xi)."""
    return LinearGaussianPolicy(4, n_actions=2, sigma_map="exp")


def deterministic_return(gains, system: PointMass2D | None = None) -> np.ndarray:
    """Noise-free return of gain vectors (B, 8) (or (8,)) -> (B,): the parameter-space objective."""
    system = system or PointMass2D()
    K = np.atleast_2d(np.asarray(gains, float))
    thetas = np.hstack([K, np.full((len(K), 2), -30.0)])  # sigma = exp(-30): no exploration
    _, _, r, _ = system.simulate(point_mass_policy(), thetas, np.random.default_rng(0))
    return r.sum(1)


def learn(n_updates: int = 40, *, estimator: str = "enac", n_episodes: int = 20, learning_rate: float = 0.5,
          sigma0: float = 1.0, seed: int = 0):
    """eNAC (or another estimator) in action space from K = 0; returns (theta, curve) with
    the noise-free return of the mean before and after every update (n_updates + 1,)."""
    system = PointMass2D()
    policy = point_mass_policy()
    theta0 = np.r_[np.zeros(8), np.full(2, np.log(sigma0))]
    algo = ActionPolicyGradient(policy, theta0, estimator=estimator, n_episodes=n_episodes,
                                learning_rate=learning_rate, step="fisher")
    episodes = SystemEpisodes(system, policy, seed=seed)
    curve = [deterministic_return(algo.theta[:8], system)[0]]
    for _ in range(n_updates):
        algo.tell(episodes.evaluate(algo.ask()))
        curve.append(deterministic_return(algo.theta[:8], system)[0])
    return algo.theta, np.array(curve)


def main():
    theta, curve = learn()
    K = theta[:8].reshape(2, 4)
    print(f"point mass, eNAC in action space, 20 episodes/update: noise-free return {curve[0]:.3f} -> {curve[-1]:.3f}")
    print("learned gains K (rows: force x, y; columns: e_x, e_y, v_x, v_y):")
    print(np.array2string(K, precision=2, suppress_small=True))


if __name__ == "__main__":
    main()
