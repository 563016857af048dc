"""Policy-search algorithms, all with one loop shape::

    thetas = algo.ask()            # (B, P) parameter vectors to run
    results = episodes.evaluate(thetas)
    algo.tell(results)             # returns (B,) or histories, see ``needs_histories``

``algo.theta`` is the current (mean) parameter vector. Algorithms are plain picklable
objects (their random generator included), so a session can save and resume them.

Parameter-space exploration (episodic; DMP weights, transition phases):
:class:`EpisodicPolicyGradient` (REINFORCE with optimal baselines, or eNAC, on
``theta ~ N(mean, diag sigma^2)``), :class:`FiniteDifference` (3.19),
:class:`RewardWeightedEM` (probability matching / reward-weighted regression, 3.4; with
``n_best`` it is PoWER), :class:`PIBB` (dmpbbo's PI^BB, the via-point peer).

Action-space exploration (``N(u | k^T x, sigma)``, the gated mixture 3.109):
:class:`ActionPolicyGradient` with estimator ``reinforce``, ``gpomdp``, ``projection``,
``enac`` or ``lstdq`` (NAC with LSTD-Q(lambda)).

Step-size rules: gradient methods take ``step="normalized"`` (theta += alpha g / |g|:
one learning rate works across problems of any return scale), ``step="fisher"``
(theta += alpha g / sqrt(g^T F g), a fixed KL step, invariant to how theta is scaled,
what the studies use) or ``step="fixed"`` (theta += alpha g).
The EM methods have no learning rate.
"""

from __future__ import annotations

import numpy as np

from . import estimators as est
from .episodes import as_returns, stack_histories
from .errors import LearnerError

__all__ = [
    "EpisodicPolicyGradient",
    "FiniteDifference",
    "RewardWeightedEM",
    "PIBB",
    "ActionPolicyGradient",
]

_STEPS = ("normalized", "fixed", "fisher")


def _vec(x, P, name):
    x = np.asarray(x, float)
    if x.ndim == 0:
        x = np.full(P, float(x))
    if x.shape != (P,):
        raise LearnerError(f"{name} must be a scalar or have shape ({P},), got {x.shape}")
    return x.copy()


def _positive_int(v, name, minimum=1):
    if int(v) != v or v < minimum:
        raise LearnerError(f"{name} must be an integer >= {minimum}, got {v!r}")
    return int(v)


def _step(grad, alpha, step, S=None):
    """The step-size rules. ``fisher``: a step of fixed length in the Fisher metric,
    ``alpha d / sqrt(d^T F d)`` with F estimated from the episode scores S (M, P) as
    ``<S S^T>``, i.e. KL(pi_old || pi_new) ~ alpha^2 / 2 (invariant to reparameterisation,
    the natural choice for natural gradients)."""
    if step == "fixed":
        return alpha * grad
    if step == "fisher":
        q = float(np.mean((S @ grad) ** 2))
        return alpha * grad / np.sqrt(q) if q > 0 else grad
    n = np.linalg.norm(grad)
    return alpha * grad / n if n > 0 else grad


class _Base:
    needs_histories = False

    def _check_tell(self, returns, B):
        R = as_returns(returns)
        if R.shape != (B,):
            raise LearnerError(f"{type(self).__name__}.tell: expected {B} returns (one per asked theta), got {R.shape}")
        if not np.all(np.isfinite(R)):
            raise LearnerError(f"{type(self).__name__}.tell: returns must be finite")
        return R


class EpisodicPolicyGradient(_Base):
    """Likelihood-ratio policy gradient with Gaussian exploration in parameter space.

    ``theta_j ~ N(mean, diag(sigma^2))``; score wrt the mean ``(theta_j - mean)/sigma^2``
    and, if ``adapt_sigma``, wrt ``log sigma``: ``(theta_j - mean)^2/sigma^2 - 1``.

    Parameters
    ----------
    mean : (P,) initial mean.
    sigma : float or (P,) initial exploration std dev.
    estimator : {"reinforce", "enac"}
        ``reinforce``: (3.25) with ``baseline`` (see :func:`.estimators.reinforce`);
        ``enac``: Thm 10, regress the return on [score, 1] -> natural gradient.
    baseline : str, for ``reinforce``.
    n_samples : rollouts per update.
    learning_rate : alpha; step : {"normalized", "fixed"}.
    adapt_sigma : also follow the gradient in log sigma (the parameter-space analogue of 3.103).
    seed : int.
    """

    def __init__(self, mean, sigma, *, estimator="enac", baseline="optimal", n_samples=10,
                 learning_rate=0.1, step="normalized", adapt_sigma=False, sigma_min=1e-6, seed=0):
        self.mean = np.asarray(mean, float).copy()
        P = self.mean.size
        self.sigma = _vec(sigma, P, "sigma")
        if estimator not in ("reinforce", "enac"):
            raise LearnerError(f"estimator must be 'reinforce' or 'enac', got {estimator!r}")
        if estimator == "reinforce" and baseline not in est.BASELINES_REINFORCE:
            raise LearnerError(f"baseline must be one of {est.BASELINES_REINFORCE}, got {baseline!r}")
        if step not in _STEPS:
            raise LearnerError(f"step must be one of {_STEPS}, got {step!r}")
        self.estimator, self.baseline, self.step = estimator, baseline, step
        self.n_samples = _positive_int(n_samples, "n_samples", 2)
        self.learning_rate = float(learning_rate)
        self.adapt_sigma = bool(adapt_sigma)
        self.sigma_min = float(sigma_min)
        self.rng = np.random.default_rng(seed)
        self._eps = None

    @property
    def theta(self):
        return self.mean

    def ask(self):
        self._eps = self.rng.standard_normal((self.n_samples, self.mean.size))
        return self.mean + self.sigma * self._eps

    def tell(self, returns):
        if self._eps is None:
            raise LearnerError("tell() before ask()")
        R = self._check_tell(returns, len(self._eps))
        S = self._eps / self.sigma
        if self.adapt_sigma:
            S = np.hstack([S, self._eps**2 - 1.0])
        if self.estimator == "enac":
            g, _ = est.enac(S, R)
        else:
            g = est.reinforce(S, R, self.baseline)
        d = _step(g, self.learning_rate, self.step, S)
        P = self.mean.size
        self.mean = self.mean + d[:P]
        if self.adapt_sigma:
            self.sigma = np.maximum(self.sigma * np.exp(np.clip(d[P:], -0.5, 0.5)), self.sigma_min)
        self._eps = None


class FiniteDifference(_Base):
    """Finite-difference gradient (3.19): run the mean ``n_reference`` times and
    ``n_perturbations`` perturbed copies ``mean + delta_i`` (delta_i ~ N(0, diag delta^2)),
    regress the return differences on the perturbations."""

    def __init__(self, mean, delta, *, n_perturbations=10, n_reference=1, learning_rate=0.1,
                 step="normalized", seed=0):
        self.mean = np.asarray(mean, float).copy()
        self.delta = _vec(delta, self.mean.size, "delta")
        if step not in ("normalized", "fixed"):
            raise LearnerError(f"step must be one of {_STEPS}, got {step!r}")
        self.step = step
        self.n_perturbations = _positive_int(n_perturbations, "n_perturbations")
        self.n_reference = _positive_int(n_reference, "n_reference")
        self.learning_rate = float(learning_rate)
        self.rng = np.random.default_rng(seed)
        self._d = None

    @property
    def theta(self):
        return self.mean

    def ask(self):
        self._d = self.delta * self.rng.standard_normal((self.n_perturbations, self.mean.size))
        return np.vstack([np.tile(self.mean, (self.n_reference, 1)), self.mean + self._d])

    def tell(self, returns):
        if self._d is None:
            raise LearnerError("tell() before ask()")
        R = self._check_tell(returns, self.n_reference + len(self._d))
        J0 = R[: self.n_reference].mean()
        g = est.finite_difference(self._d, R[self.n_reference:] - J0)
        self.mean = self.mean + _step(g, self.learning_rate, self.step)
        self._d = None


class RewardWeightedEM(_Base):
    """Probability matching / reward-weighted regression (Sec. 3.4), EM with no learning rate.

    ``theta_{n+1} = argmax_theta' sum_j w_j log N(theta_j | theta', Sigma)`` i.e. the
    weighted mean ``mean + sum_j w_j (theta_j - mean) / sum_j w_j`` (Dayan & Hinton 1997),
    with ``w_j`` the (improper-probability) reward of sample j. Jensen's inequality
    (3.111)-(3.112) makes each exact step non-decreasing in J for w >= 0.

    Parameters
    ----------
    mean, sigma : initial Gaussian (sigma float or (P,)).
    n_samples : rollouts per update (PoWER: 1).
    n_best : None -> use this update's samples only (probability matching as in
        Fig. 3.10); int -> importance sampling over the ``n_best`` best rollouts seen so far
        (PoWER, Kober & Peters 2009).
    weighting : "raw" -> w = return (must be >= 0: returns are probabilities/rewards);
        "exp" -> w = exp(h (R - max R) / (max R - min R)) over the used samples
        (for returns of any sign; ``h`` = eliteness).
    adapt_sigma : weighted variance update, clipped to [0.1, 10] x the initial variance
        (as in Kober's PoWER sample), computed over ``n_best_sigma`` rollouts.
    """

    def __init__(self, mean, sigma, *, n_samples=10, n_best=None, weighting="raw", h=10.0,
                 adapt_sigma=False, n_best_sigma=100, seed=0):
        self.mean = np.asarray(mean, float).copy()
        self.sigma = _vec(sigma, self.mean.size, "sigma")
        self.sigma0 = self.sigma.copy()
        self.n_samples = _positive_int(n_samples, "n_samples")
        self.n_best = None if n_best is None else _positive_int(n_best, "n_best")
        if weighting not in ("raw", "exp"):
            raise LearnerError(f"weighting must be 'raw' or 'exp', got {weighting!r}")
        self.weighting, self.h = weighting, float(h)
        self.adapt_sigma = bool(adapt_sigma)
        self.n_best_sigma = _positive_int(n_best_sigma, "n_best_sigma")
        self.rng = np.random.default_rng(seed)
        self.memory_theta = np.empty((0, self.mean.size))
        self.memory_return = np.empty(0)
        self._thetas = None

    @property
    def theta(self):
        return self.mean

    def ask(self):
        self._thetas = self.mean + self.sigma * self.rng.standard_normal((self.n_samples, self.mean.size))
        return self._thetas

    def _weights(self, R):
        if self.weighting == "raw":
            if np.any(R < 0):
                raise LearnerError("RewardWeightedEM(weighting='raw'): returns must be >= 0 "
                                   "(use weighting='exp' for costs or signed returns)")
            return R
        span = R.max() - R.min()
        return np.exp(self.h * (R - R.max()) / span) if span > 0 else np.ones_like(R)

    def tell(self, returns):
        if self._thetas is None:
            raise LearnerError("tell() before ask()")
        R = self._check_tell(returns, len(self._thetas))
        if self.n_best is None:
            Th, Rs = self._thetas, R
        else:
            self.memory_theta = np.vstack([self.memory_theta, self._thetas])
            self.memory_return = np.concatenate([self.memory_return, R])
            keep = np.argsort(self.memory_return)[::-1][: max(self.n_best, self.n_best_sigma)]
            self.memory_theta, self.memory_return = self.memory_theta[keep], self.memory_return[keep]
            Th, Rs = self.memory_theta[: self.n_best], self.memory_return[: self.n_best]
        w = self._weights(Rs)
        old = self.mean
        if w.sum() > 0:
            self.mean = old + w @ (Th - old) / w.sum()
        if self.adapt_sigma:
            if self.n_best is None:
                ThS, RS = Th, Rs
            else:
                ThS, RS = self.memory_theta[: self.n_best_sigma], self.memory_return[: self.n_best_sigma]
            if len(RS) > 1:
                ws = self._weights(RS)
                var = ws @ (ThS - old) ** 2 / max(ws.sum(), 1e-300)
                self.sigma = np.sqrt(np.clip(var, 0.1 * self.sigma0**2, 10 * self.sigma0**2))
        self._thetas = None


class PIBB(_Base):
    """PI^BB (Stulp & Sigaud 2013), as in dmpbbo's via-point demo: the peer method.

    Costs c_j = -R_j; weights ``exp(-h (c - min c)/(max c - min c))`` with h = ``eliteness``;
    mean = weighted mean of the samples; covariance ``"adapt"``: weighted covariance
    around the old mean, blended with ``learning_rate``, eigenvalues floored at
    ``min_level`` (dmpbbo's UpdaterCovarAdaptation); ``"decay"``: Sigma *= decay; ``"none"``.
    """

    def __init__(self, mean, covar, *, n_samples=10, eliteness=10.0, covar_update="adapt",
                 learning_rate=0.5, min_level=1.0, decay=0.9, seed=0):
        self.mean = np.asarray(mean, float).copy()
        P = self.mean.size
        C = np.asarray(covar, float)
        self.covar = C * np.eye(P) if C.ndim == 0 else C.copy()
        if self.covar.shape != (P, P):
            raise LearnerError(f"covar must be a scalar or ({P}, {P}), got {C.shape}")
        if covar_update not in ("adapt", "decay", "none"):
            raise LearnerError(f"covar_update must be 'adapt', 'decay' or 'none', got {covar_update!r}")
        self.covar_update = covar_update
        self.n_samples = _positive_int(n_samples, "n_samples", 2)
        self.eliteness, self.learning_rate = float(eliteness), float(learning_rate)
        self.min_level, self.decay = float(min_level), float(decay)
        self.rng = np.random.default_rng(seed)
        self._thetas = None

    @property
    def theta(self):
        return self.mean

    def ask(self):
        self._thetas = self.rng.multivariate_normal(self.mean, self.covar, size=self.n_samples)
        return self._thetas

    def tell(self, returns):
        if self._thetas is None:
            raise LearnerError("tell() before ask()")
        c = -self._check_tell(returns, len(self._thetas))
        span = c.max() - c.min()
        w = np.exp(-self.eliteness * (c - c.min()) / span) if span > 0 else np.ones_like(c)
        w /= w.sum()
        old = self.mean
        self.mean = w @ self._thetas
        if self.covar_update == "adapt":
            d = self._thetas - old
            C = (w[:, None] * d).T @ d
            C = (1 - self.learning_rate) * self.covar + self.learning_rate * C
            ev, V = np.linalg.eigh(C)
            self.covar = (V * np.maximum(ev, self.min_level)) @ V.T
        elif self.covar_update == "decay":
            self.covar = self.covar * self.decay
        self._thetas = None


class ActionPolicyGradient(_Base):
    """Policy gradients with exploration in action space (histories needed).

    Parameters
    ----------
    policy : an action-space policy (:class:`.policies.LinearGaussianPolicy`, ...).
    theta : (P,) initial parameters (including the exploration parameters, which the
        natural gradient adapts like any other, cf. 3.103).
    estimator : {"reinforce", "gpomdp", "projection", "enac", "lstdq"}.
    baseline : for reinforce/gpomdp (see :mod:`.estimators`).
    n_episodes : episodes per update.
    learning_rate, step : the step-size rule.
    gamma : discount of the objective (1.0: undiscounted, finite episodes).
    lam : lambda of LSTD-Q(lambda).
    value_features : callable X (..., n) -> (..., K), the critic's basis for ``lstdq``,
        the baseline basis psi for ``projection`` and the start-state basis psi(x_0) for
        ``enac`` (3.92) (default: constant).
    ridge : Tikhonov term on the w block of the regressions (0 = none).
    """

    needs_histories = True
    ESTIMATORS = ("reinforce", "gpomdp", "projection", "enac", "lstdq")

    def __init__(self, policy, theta, *, estimator="enac", baseline="optimal", n_episodes=10,
                 learning_rate=0.05, step="normalized", gamma=1.0, lam=0.0, value_features=None,
                 ridge=0.0, max_step=None):
        if estimator not in self.ESTIMATORS:
            raise LearnerError(f"estimator must be one of {self.ESTIMATORS}, got {estimator!r}")
        if estimator == "reinforce" and baseline not in est.BASELINES_REINFORCE:
            raise LearnerError(f"baseline must be one of {est.BASELINES_REINFORCE}, got {baseline!r}")
        if estimator == "gpomdp" and baseline not in est.BASELINES_GPOMDP:
            raise LearnerError(f"baseline must be one of {est.BASELINES_GPOMDP}, got {baseline!r}")
        if estimator == "lstdq" and value_features is None:
            raise LearnerError("estimator 'lstdq' needs value_features (the critic's state basis)")
        if step not in _STEPS:
            raise LearnerError(f"step must be one of {_STEPS}, got {step!r}")
        self.policy = policy
        self._theta = _vec(theta, policy.n_params, "theta")
        self.estimator, self.baseline, self.step = estimator, baseline, step
        self.n_episodes = _positive_int(n_episodes, "n_episodes", 2)
        self.learning_rate, self.gamma, self.lam = float(learning_rate), float(gamma), float(lam)
        self.value_features = value_features
        self.ridge = float(ridge)
        self.max_step = max_step
        self._asked = False

    @property
    def theta(self):
        return self._theta

    def ask(self):
        self._asked = True
        return np.tile(self._theta, (self.n_episodes, 1))

    def gradient(self, histories):
        """The estimator's (natural or vanilla) gradient from histories, without stepping."""
        return self._gradient(histories)[0]

    def _gradient(self, histories):
        X, U, r, act = stack_histories(histories)
        g = self.policy.grad_log(self._theta, X[:, :-1], U) * act[..., None]
        S, R = est.episodic_terms(g, r, self.gamma)
        return self._estimate(X, g, r, S, R), S

    def _estimate(self, X, g, r, S, R):
        e = self.estimator
        if e == "reinforce":
            return est.reinforce(S, R, self.baseline)
        if e == "gpomdp":
            return est.gpomdp(g, r, self.baseline, self.gamma)
        if e == "enac":
            psi0 = None if self.value_features is None else self.value_features(X[:, 0])
            return est.enac(S, R, psi0=psi0, ridge=self.ridge)[0]
        if e == "projection":
            psi = None if self.value_features is None else self.value_features(X[:, :-1])
            return est.projection(g, r, psi=psi, gamma=self.gamma, ridge=self.ridge)
        return est.lstdq(g, self.value_features(X), r, gamma=self.gamma, lam=self.lam, ridge=self.ridge)

    def tell(self, histories):
        if not self._asked:
            raise LearnerError("tell() before ask()")
        if len(histories) != self.n_episodes:
            raise LearnerError(f"ActionPolicyGradient.tell: expected {self.n_episodes} histories, got {len(histories)}")
        grad, S = self._gradient(histories)
        d = _step(grad, self.learning_rate, self.step, S)
        if self.max_step is not None:
            n = np.linalg.norm(d)
            if n > self.max_step:
                d *= self.max_step / n
        self._theta = self._theta + d
        self._asked = False
