"""Reward-weighted methods without a learning rate (Sec. 3.4): probability matching /
reward-weighted EM (PoWER with ``n_best``) and PI^BB, the via-point peer."""
from __future__ import annotations

import numpy as np

from .base import Algorithm
from .checks import finite_returns, fraction, positive, positive_int, positive_vector
from .errors import LearnerError

__all__ = ["RewardWeightedEM", "PIBB"]


class RewardWeightedEM(Algorithm):
    """Probability matching / reward-weighted regression (Sec. 3.4), EM with no learning rate.

    ``theta_{n+1} = argmax_theta' sum_j w_j log N(theta_j | theta', Sigma)`` i.e. the
    weighted mean ``mean + sum_j w_j (theta_j - mean) / sum_j w_j`` (Dayan & Hinton 1997),
    with ``w_j`` the (improper-probability) reward of sample j. Jensen's inequality
    (3.111)-(3.112) makes each exact step non-decreasing in J for w >= 0.

    Parameters
    ----------
    mean, sigma : initial Gaussian (sigma float or (P,), > 0).
    n_samples : rollouts per update (PoWER: 1).
    n_best : None -> use this update's samples only (probability matching as in
        Fig. 3.10); int -> importance sampling over the ``n_best`` best rollouts seen so far
        (PoWER, Kober & Peters 2009).
    weighting : "raw" -> w = return (must be >= 0: returns are probabilities/rewards);
        "exp" -> w = exp(h (R - max R) / (max R - min R)) over the used samples
        (for returns of any sign; ``h`` = eliteness > 0).
    adapt_sigma : weighted variance update, clipped to [0.1, 10] x the initial variance
        (as in Kober's PoWER sample), computed over ``n_best_sigma`` rollouts.
    """

    def __init__(self, mean, sigma, *, n_samples=10, n_best=None, weighting="raw", h=10.0,
                 adapt_sigma=False, n_best_sigma=100, seed=0):
        self.mean = np.asarray(mean, float).copy()
        self.sigma = positive_vector(sigma, self.mean.size, "sigma", self.name)
        self.sigma0 = self.sigma.copy()
        self.n_samples = positive_int(n_samples, "n_samples", self.name)
        self.n_best = None if n_best is None else positive_int(n_best, "n_best", self.name)
        if weighting not in ("raw", "exp"):
            raise LearnerError(f"{self.name}: weighting must be 'raw' or 'exp', got {weighting!r}",
                               field="weighting", value=weighting)
        self.weighting, self.h = weighting, positive(h, "h", self.name)
        self.adapt_sigma = bool(adapt_sigma)
        self.n_best_sigma = positive_int(n_best_sigma, "n_best_sigma", self.name)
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
                raise LearnerError(f"{self.name}(weighting='raw'): returns must be >= 0 (use weighting='exp' "
                                   "for costs or signed returns)", field="returns", expected=">= 0")
            return R
        span = R.max() - R.min()
        return np.exp(self.h * (R - R.max()) / span) if span > 0 else np.ones_like(R)

    def tell(self, returns):
        self._require_asked(self._thetas)
        R = finite_returns(returns, len(self._thetas), self.name)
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


class PIBB(Algorithm):
    """PI^BB (Stulp & Sigaud 2013), as in dmpbbo's via-point demo: the peer method.

    Costs c_j = -R_j; weights ``exp(-h (c - min c)/(max c - min c))`` with h = ``eliteness``;
    mean = weighted mean of the samples. Covariance ``"adapt"``: weighted covariance around
    the old mean, blended with ``learning_rate`` (dmpbbo's UpdaterCovarAdaptation);
    ``"decay"``: Sigma *= ``decay``; ``"none"``.

    The floor is **relative**: with ``C0`` the initial covariance, the eigenvalues of the
    whitened covariance ``C0^-1/2 C C0^-1/2`` are kept >= ``min_level`` (default 1e-3, i.e.
    no direction's variance falls below 1e-3 of where it started), for both ``adapt`` and
    ``decay``. dmpbbo's ``min_level`` is an absolute eigenvalue floor (1.0 for its initial
    covariance of 1000 in the via-point demo, the same ratio); an absolute default would
    blow a small initial covariance up on the first update and shrink nothing on a large one.
    """

    def __init__(self, mean, covar, *, n_samples=10, eliteness=10.0, covar_update="adapt",
                 learning_rate=0.5, min_level=1e-3, decay=0.9, seed=0):
        self.mean = np.asarray(mean, float).copy()
        P = self.mean.size
        C = np.asarray(covar, float)
        if C.ndim == 0:
            C = positive(C, "covar", self.name) * np.eye(P)
        elif C.ndim == 1:
            C = np.diag(positive_vector(C, P, "covar (diagonal)", self.name))
        if C.shape != (P, P):
            raise LearnerError(f"{self.name}: covar must be a scalar, ({P},) diagonal or ({P}, {P}), got shape "
                               f"{np.shape(covar)}", field="covar", expected=f"({P}, {P})")
        if not np.allclose(C, C.T) or not np.all(np.isfinite(C)) or np.linalg.eigvalsh(C).min() <= 0:
            raise LearnerError(f"{self.name}: covar must be symmetric positive definite (smallest eigenvalue "
                               f"{np.linalg.eigvalsh((C + C.T) / 2).min():.3g}); a singular covariance does not "
                               "explore some directions at all", field="covar", expected="positive definite")
        self.covar = C.copy()
        ev, V = np.linalg.eigh(C)
        self._C0_half = (V * np.sqrt(ev)) @ V.T
        self._C0_ihalf = (V / np.sqrt(ev)) @ V.T
        if covar_update not in ("adapt", "decay", "none"):
            raise LearnerError(f"{self.name}: covar_update must be 'adapt', 'decay' or 'none', got {covar_update!r}",
                               field="covar_update", value=covar_update)
        self.covar_update = covar_update
        self.n_samples = positive_int(n_samples, "n_samples", self.name, 2)
        self.eliteness = positive(eliteness, "eliteness", self.name)
        self.learning_rate = fraction(learning_rate, "learning_rate", self.name)
        self.min_level = fraction(min_level, "min_level", self.name, low_open=False)
        self.decay = fraction(decay, "decay", self.name)
        self.rng = np.random.default_rng(seed)
        self._thetas = None

    @property
    def theta(self):
        return self.mean

    def ask(self):
        # Cholesky factor instead of multivariate_normal, which takes an SVD on every call
        Lc = np.linalg.cholesky(self.covar)
        self._thetas = self.mean + self.rng.standard_normal((self.n_samples, self.mean.size)) @ Lc.T
        return self._thetas

    def _floored(self, C):
        """C with the eigenvalues of C0^-1/2 C C0^-1/2 floored at min_level."""
        Wc = self._C0_ihalf @ C @ self._C0_ihalf
        Wc = (Wc + Wc.T) / 2
        ev, V = np.linalg.eigh(Wc)
        if ev[0] >= self.min_level:
            return (C + C.T) / 2
        return self._C0_half @ ((V * np.maximum(ev, self.min_level)) @ V.T) @ self._C0_half

    def tell(self, returns):
        self._require_asked(self._thetas)
        c = -finite_returns(returns, len(self._thetas), self.name)
        span = c.max() - c.min()
        w = np.exp(-self.eliteness * (c - c.min()) / span) if span > 0 else np.ones_like(c)
        w /= w.sum()
        old = self.mean
        self.mean = w @ self._thetas
        if self.covar_update == "adapt":
            d = self._thetas - old
            C = (w[:, None] * d).T @ d
            self.covar = self._floored((1 - self.learning_rate) * self.covar + self.learning_rate * C)
        elif self.covar_update == "decay":
            self.covar = self._floored(self.covar * self.decay)
        self._thetas = None
