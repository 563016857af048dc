"""Gaussian exploration policies in action space.

Each policy has ``n_params``, ``sample(theta, x, rng) -> u`` (one step),
``sample_batch(thetas (B, P), X (B, n), rng) -> U (B, m)`` (one step of B episodes, each
with its own parameters; used by the batch simulators) and ``grad_log(theta, X, U) -> (..., P)``: the score
``d/dtheta log pi(u | x)`` for states X (..., n) and actions U (..., m), vectorised over
any leading axes (episodes, steps).

Parameter-space (episodic) exploration, a Gaussian over the parameter vector itself,
lives in :mod:`.algorithms` because its score is just ``(theta_i - mean) / sigma^2``.
"""

from __future__ import annotations

import numpy as np

from .errors import LearnerError

__all__ = ["LinearGaussianPolicy", "GatedMixturePolicy", "sigma_of"]

_SIGMA_MAPS = ("logistic", "exp")


def sigma_of(xi, sigma_map: str):
    """Exploration std dev from its free parameter xi, and d sigma / d xi.

    ``logistic``: sigma = 1 / (1 + exp(-xi)) as in (3.107) (bounded by 1, in action units);
    ``exp``: sigma = exp(xi).
    """
    if sigma_map == "logistic":
        s = 1.0 / (1.0 + np.exp(-xi))
        return s, s * (1.0 - s)
    if sigma_map == "exp":
        s = np.exp(xi)
        return s, s
    raise LearnerError(f"sigma_map must be one of {_SIGMA_MAPS}, got {sigma_map!r}")


class LinearGaussianPolicy:
    """``pi(u | x) = N(u | k^T x, sigma^2)``, theta = [k (n,), xi] (3.107), one action.

    Parameters
    ----------
    n_states : int
        Length n of the state x.
    sigma_map : {"logistic", "exp"}
        How xi maps to the std dev sigma (see :func:`sigma_of`). (3.107) writes
        ``N(u | k^T x, 1/(1+exp(-xi)))``; we read the second argument as the std dev.
    """

    def __init__(self, n_states: int, *, sigma_map: str = "logistic"):
        sigma_of(0.0, sigma_map)
        self.n_states = int(n_states)
        self.sigma_map = sigma_map
        self.n_params = self.n_states + 1

    def _split(self, theta):
        theta = np.asarray(theta, float)
        if theta.shape != (self.n_params,):
            raise LearnerError(f"LinearGaussianPolicy: theta must have shape ({self.n_params},), got {theta.shape}")
        return theta[:-1], theta[-1]

    def mean(self, theta, X):
        k, _ = self._split(theta)
        return np.asarray(X) @ k

    def sample(self, theta, x, rng):
        k, xi = self._split(theta)
        s, _ = sigma_of(xi, self.sigma_map)
        return np.array([x @ k + s * rng.standard_normal()])

    def sample_batch(self, thetas, X, rng):
        """Actions (B, 1) for per-row parameters thetas (B, P) and states X (B, n)."""
        thetas = np.asarray(thetas, float)
        s, _ = sigma_of(thetas[:, -1], self.sigma_map)
        return (np.einsum("bn,bn->b", X, thetas[:, :-1]) + s * rng.standard_normal(len(X)))[:, None]

    def grad_log(self, theta, X, U):
        """Score (..., n + 1) for X (..., n), U (..., 1)."""
        k, xi = self._split(theta)
        s, ds = sigma_of(xi, self.sigma_map)
        X = np.asarray(X, float)
        e = np.asarray(U, float)[..., 0] - X @ k
        gk = (e / s**2)[..., None] * X
        gxi = (e**2 / s**3 - 1.0 / s) * ds
        return np.concatenate([gk, gxi[..., None]], axis=-1)


class GatedMixturePolicy:
    """Gated mixture of local linear Gaussian policies (3.109).

    ``pi(u | x) = sum_i g_i(x) N(u | k_i^T [x, 1], sigma_i^2)`` with gates
    ``g_i(x) = N(x_1 | c_i, w_i^2) / sum_j N(x_1 | c_j, w_j^2)`` on the first state
    coordinate (fixed, not learned). theta = [k_1 (n+1), .., k_N (n+1), xi_1 .. xi_N].

    Parameters
    ----------
    n_states : int
    centers : array (N,)
        Gate centres c_i on x_1 (the swing-up uses [-pi, 0, pi]).
    widths : array (N,) or float
        Gate std devs w_i.
    sigma_map : {"logistic", "exp"}
    """

    def __init__(self, n_states: int, centers, widths, *, sigma_map: str = "exp"):
        sigma_of(0.0, sigma_map)
        self.n_states = int(n_states)
        self.centers = np.asarray(centers, float).reshape(-1)
        self.widths = np.broadcast_to(np.asarray(widths, float), self.centers.shape).copy()
        self.N = self.centers.size
        self.sigma_map = sigma_map
        self.n_params = self.N * (self.n_states + 1) + self.N

    def _split(self, theta):
        theta = np.asarray(theta, float)
        if theta.shape != (self.n_params,):
            raise LearnerError(f"GatedMixturePolicy: theta must have shape ({self.n_params},), got {theta.shape}")
        K = theta[: self.N * (self.n_states + 1)].reshape(self.N, self.n_states + 1)
        return K, theta[self.N * (self.n_states + 1):]

    def gates(self, X):
        """g (..., N) for X (..., n)."""
        d = (np.asarray(X)[..., :1] - self.centers) / self.widths
        logits = -0.5 * d**2 - np.log(self.widths)
        logits -= logits.max(axis=-1, keepdims=True)
        g = np.exp(logits)
        return g / g.sum(axis=-1, keepdims=True)

    def sample(self, theta, x, rng):
        K, xi = self._split(theta)
        s, _ = sigma_of(xi, self.sigma_map)
        g = self.gates(x)
        i = rng.choice(self.N, p=g)
        xa = np.append(x, 1.0)
        return np.array([K[i] @ xa + s[i] * rng.standard_normal()])

    def sample_batch(self, thetas, X, rng):
        """Actions (B, 1): per row, draw a local policy from the gates, then its action."""
        thetas = np.asarray(thetas, float)
        B = len(X)
        nK = self.N * (self.n_states + 1)
        K = thetas[:, :nK].reshape(B, self.N, self.n_states + 1)
        s, _ = sigma_of(thetas[:, nK:], self.sigma_map)
        g = self.gates(X)
        i = (rng.random(B)[:, None] > np.cumsum(g, axis=1)).sum(1).clip(max=self.N - 1)
        Xa = np.concatenate([X, np.ones((B, 1))], axis=1)
        rows = np.arange(B)
        mu = np.einsum("bn,bn->b", K[rows, i], Xa)
        return (mu + s[rows, i] * rng.standard_normal(B))[:, None]

    def grad_log(self, theta, X, U):
        """Score (..., P) via the responsibilities h_i = g_i N_i / sum_j g_j N_j."""
        K, xi = self._split(theta)
        s, ds = sigma_of(xi, self.sigma_map)
        X = np.asarray(X, float)
        Xa = np.concatenate([X, np.ones(X.shape[:-1] + (1,))], axis=-1)
        mu = Xa @ K.T  # (..., N)
        e = np.asarray(U, float)[..., :1] - mu
        logN = -0.5 * (e / s) ** 2 - np.log(s)
        logw = np.log(self.gates(X) + 1e-300) + logN
        logw -= logw.max(axis=-1, keepdims=True)
        h = np.exp(logw)
        h /= h.sum(axis=-1, keepdims=True)
        gK = (h * e / s**2)[..., None] * Xa[..., None, :]  # (..., N, n+1)
        gxi = h * (e**2 / s**3 - 1.0 / s) * ds
        return np.concatenate([gK.reshape(gK.shape[:-2] + (-1,)), gxi], axis=-1)

