"""Policy gradients with exploration in action space (Sec. 3.2-3.3): the learner needs the
states, actions and rewards of every step (:class:`~.episodes.History`)."""
from __future__ import annotations

import numpy as np

from . import estimators as est
from .base import GradientMethod
from .checks import checked_histories, fraction, positive, positive_int
from .episodes import stack_histories
from .errors import LearnerError

__all__ = ["ActionPolicyGradient"]


class ActionPolicyGradient(GradientMethod):
    """Policy gradients with exploration in action space (histories needed).

    Parameters
    ----------
    policy : an action-space policy (:class:`.policies.LinearGaussianPolicy`, ...): the
        interface is ``n_params``, ``sample_batch(thetas, X, rng)`` and
        ``grad_log(theta, X, U)`` (see :mod:`.policies`).
    theta : (P,) initial parameters (including the exploration parameters, which the
        natural gradient adapts like any other, cf. 3.103).
    estimator : {"reinforce", "gpomdp", "projection", "enac", "lstdq"}.
    baseline : for reinforce/gpomdp (see :mod:`.estimators`); reinforce's ``"parametric"``
        baseline (Thm 6) uses ``value_features`` of the start state.
    n_episodes : episodes per update (>= 2).
    learning_rate, step, max_step, divergence : the step rule and its guard (:mod:`.steps`).
    gamma : discount of the objective in (0, 1] (1.0: undiscounted, finite episodes).
    lam : lambda in [0, 1]: of LSTD-Q(lambda) for ``lstdq``; the eligibility decay (3.52)
        for ``gpomdp`` (1 = unbiased GPOMDP).
    value_features : callable X (..., n) -> (..., K): the critic's basis for ``lstdq``,
        the baseline basis psi for ``projection``, the start-state basis psi(x_0) of (3.92)
        for ``enac`` and of Thm 6 for reinforce's ``parametric`` baseline (default: constant).
    ridge : Tikhonov term >= 0 on the w block of the regressions (0 = none): keeps the
        natural gradient finite along score directions the batch hardly excited.
    """

    needs_histories = True
    ESTIMATORS = ("reinforce", "gpomdp", "projection", "enac", "lstdq")

    def __init__(self, policy, theta, *, estimator="enac", baseline="optimal", n_episodes=10,
                 learning_rate=0.05, step="normalized", gamma=1.0, lam=None, value_features=None,
                 ridge=0.0, max_step=None, divergence="backtrack"):
        who = type(self).__name__
        if estimator not in self.ESTIMATORS:
            raise LearnerError(f"{who}: estimator must be one of {self.ESTIMATORS}, got {estimator!r}",
                               field="estimator", value=estimator)
        if estimator == "reinforce" and baseline not in est.BASELINES_REINFORCE:
            raise LearnerError(f"{who}: baseline must be one of {est.BASELINES_REINFORCE}, got {baseline!r}",
                               field="baseline", value=baseline)
        if estimator == "gpomdp" and baseline not in est.BASELINES_GPOMDP:
            raise LearnerError(f"{who}: baseline must be one of {est.BASELINES_GPOMDP}, got {baseline!r}",
                               field="baseline", value=baseline)
        if estimator == "lstdq" and value_features is None:
            raise LearnerError(f"{who}: estimator 'lstdq' needs value_features (the critic's state basis)",
                               field="value_features")
        if estimator == "reinforce" and baseline == "parametric" and value_features is None:
            raise LearnerError(f"{who}: baseline 'parametric' needs value_features (psi of the start state)",
                               field="value_features")
        self.policy = policy
        P = int(policy.n_params)
        th = np.asarray(theta, float)
        if th.shape != (P,) or not np.all(np.isfinite(th)):
            raise LearnerError(f"{who}: theta must be a finite vector of shape ({P},) for {type(policy).__name__}, "
                               f"got shape {th.shape}", field="theta", expected=f"({P},)")
        self._theta = th.copy()
        self.estimator, self.baseline = estimator, baseline
        self._setup_steps(learning_rate, step, max_step, divergence)
        self.n_episodes = positive_int(n_episodes, "n_episodes", who, 2)
        self.gamma = fraction(gamma, "gamma", who)
        self.lam = (0.0 if estimator == "lstdq" else 1.0) if lam is None else fraction(lam, "lam", who, low_open=False)
        self.value_features = value_features
        self.ridge = positive(ridge, "ridge", who, allow_zero=True)
        self._asked = False

    @property
    def theta(self):
        return self._theta

    def _restore(self, state):
        self._theta = state.copy()

    def ask(self):
        self._asked = True
        return np.tile(self._theta, (self.n_episodes, 1))

    def gradient(self, histories):
        """The estimator's (natural or vanilla) gradient from histories, without stepping."""
        return self._gradient(checked_histories(histories, len(histories), self.name))[0]

    def _gradient(self, histories):
        X, U, r, act = stack_histories(histories)
        g = self.policy.grad_log(self._theta, X[:, :-1], U) * act[..., None]
        S, R = est.episodic_terms(g, r, self.gamma)
        return self._estimate(X, g, r, S, R), S, R

    def _estimate(self, X, g, r, S, R):
        e = self.estimator
        vf = self.value_features
        if e == "reinforce":
            return est.reinforce(S, R, self.baseline, psi=None if vf is None else vf(X[:, 0]))
        if e == "gpomdp":
            return est.gpomdp(g, r, self.baseline, self.gamma, lam=self.lam)
        if e == "enac":
            return est.enac(S, R, psi0=None if vf is None else vf(X[:, 0]), ridge=self.ridge)[0]
        if e == "projection":
            return est.projection(g, r, psi=None if vf is None else vf(X[:, :-1]), gamma=self.gamma, ridge=self.ridge)
        return est.lstdq(g, vf(X), r, gamma=self.gamma, lam=self.lam, ridge=self.ridge)

    def tell(self, histories):
        self._require_asked(self._asked)
        self._asked = False
        try:
            hs = checked_histories(histories, self.n_episodes, self.name)
        except LearnerError as err:
            if isinstance(histories, (list, tuple)) and len(histories) == self.n_episodes and self._overflowed(err):
                return
            raise
        grad, S, R = self._gradient(hs)
        if self._backtracked(R):
            return
        self._theta = self._theta + self._apply(R, grad, S)
