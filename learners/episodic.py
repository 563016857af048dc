"""Gradient methods that explore in parameter space (episodic: DMP weights, switch phases).

:class:`EpisodicPolicyGradient` -- REINFORCE with optimal baselines or eNAC on
``theta ~ N(mean, diag sigma^2)``; :class:`FiniteDifference` -- (3.19).
"""
from __future__ import annotations

import numpy as np

from . import estimators as est
from .base import GradientMethod
from .checks import finite_returns, positive, positive_int, positive_vector
from .errors import LearnerError

__all__ = ["EpisodicPolicyGradient", "FiniteDifference"]


class EpisodicPolicyGradient(GradientMethod):
    """Likelihood-ratio policy gradient with Gaussian exploration in parameter space.

    ``theta_j ~ N(mean, diag(sigma^2))``; score wrt the mean ``(theta_j - mean)/sigma^2``
    and, if ``adapt_sigma``, wrt ``log sigma``: ``(theta_j - mean)^2/sigma^2 - 1``.

    Parameters
    ----------
    mean : (P,) initial mean.
    sigma : float or (P,) initial exploration std dev, > 0.
    estimator : {"reinforce", "enac"}
        ``reinforce``: (3.25) with ``baseline`` (see :func:`.estimators.reinforce`);
        ``enac``: Thm 10, regress the return on [score, 1] -> natural gradient.
    baseline : str, for ``reinforce``.
    n_samples : rollouts per update (>= 2).
    learning_rate, step, max_step, divergence : the step rule and its guard (:mod:`.steps`).
    adapt_sigma : also follow the gradient in log sigma (the parameter-space analogue of 3.103).
    sigma_min : floor of an adapted sigma (> 0).
    seed : int.
    """

    def __init__(self, mean, sigma, *, estimator="enac", baseline="optimal", n_samples=10,
                 learning_rate=0.1, step="normalized", adapt_sigma=False, sigma_min=1e-6, max_step=None,
                 divergence="backtrack", seed=0):
        self.mean = np.asarray(mean, float).copy()
        P = self.mean.size
        self.sigma = positive_vector(sigma, P, "sigma", self.name)
        if estimator not in ("reinforce", "enac"):
            raise LearnerError(f"{self.name}: estimator must be 'reinforce' or 'enac', got {estimator!r}",
                               field="estimator", value=estimator)
        if estimator == "reinforce" and baseline not in est.BASELINES_REINFORCE:
            raise LearnerError(f"{self.name}: baseline must be one of {est.BASELINES_REINFORCE}, got {baseline!r}",
                               field="baseline", value=baseline)
        self.estimator, self.baseline = estimator, baseline
        self._setup_steps(learning_rate, step, max_step, divergence)
        self.n_samples = positive_int(n_samples, "n_samples", self.name, 2)
        self.adapt_sigma = bool(adapt_sigma)
        self.sigma_min = positive(sigma_min, "sigma_min", self.name)
        self.rng = np.random.default_rng(seed)
        self._eps = None

    @property
    def theta(self):
        return self.mean

    def _state(self):
        return self.mean.copy(), self.sigma.copy()

    def _restore(self, state):
        self.mean, self.sigma = state[0].copy(), state[1].copy()

    def ask(self):
        self._eps = self.rng.standard_normal((self.n_samples, self.mean.size))
        return self.mean + self.sigma * self._eps

    def tell(self, returns):
        self._require_asked(self._eps)
        eps, self._eps = self._eps, None
        try:
            R = finite_returns(returns, len(eps), self.name)
        except LearnerError as err:
            if np.size(returns) == len(eps) and self._overflowed(err):
                return
            raise
        if self._backtracked(R):
            return
        S = eps / self.sigma
        if self.adapt_sigma:
            S = np.hstack([S, eps**2 - 1.0])
        g = est.enac(S, R)[0] if self.estimator == "enac" else est.reinforce(S, R, self.baseline)
        d = self._apply(R, g, S)
        P = self.mean.size
        self.mean = self.mean + d[:P]
        if self.adapt_sigma:
            self.sigma = np.maximum(self.sigma * np.exp(np.clip(d[P:], -0.5, 0.5)), self.sigma_min)


class FiniteDifference(GradientMethod):
    """Finite-difference gradient (3.19): run the mean ``n_reference`` times and
    ``n_perturbations`` perturbed copies ``mean + delta_i`` (delta_i ~ N(0, diag delta^2)),
    regress the return differences on the perturbations.

    ``delta`` (float or (P,)) must be > 0; ``step`` is ``"normalized"`` or ``"fixed"``
    (no score, so no Fisher metric); ``max_step``, ``divergence`` as in :mod:`.steps`.
    """

    def __init__(self, mean, delta, *, n_perturbations=10, n_reference=1, learning_rate=0.1,
                 step="normalized", max_step=None, divergence="backtrack", seed=0):
        self.mean = np.asarray(mean, float).copy()
        self.delta = positive_vector(delta, self.mean.size, "delta", self.name)
        self._setup_steps(learning_rate, step, max_step, divergence, allowed=("normalized", "fixed"))
        self.n_perturbations = positive_int(n_perturbations, "n_perturbations", self.name)
        self.n_reference = positive_int(n_reference, "n_reference", self.name)
        self.rng = np.random.default_rng(seed)
        self._d = None

    @property
    def theta(self):
        return self.mean

    def _restore(self, state):
        self.mean = state.copy()

    def ask(self):
        self._d = self.delta * self.rng.standard_normal((self.n_perturbations, self.mean.size))
        return np.vstack([np.tile(self.mean, (self.n_reference, 1)), self.mean + self._d])

    def tell(self, returns):
        self._require_asked(self._d)
        dth, self._d = self._d, None
        try:
            R = finite_returns(returns, self.n_reference + len(dth), self.name)
        except LearnerError as err:
            if np.size(returns) == self.n_reference + len(dth) and self._overflowed(err):
                return
            raise
        if self._backtracked(R):
            return
        J0 = R[: self.n_reference].mean()
        g = est.finite_difference(dth, R[self.n_reference:] - J0)
        self.mean = self.mean + self._apply(R, g)
