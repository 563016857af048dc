"""Gaussian exploration policies in action space.

This is the policy interface the action-space learners use; a user's own policy class
needs only these. Each policy has ``n_params``, ``sample(theta, x, rng) -> u`` (one step),
``sample_batch(thetas (B, P), X (B, n), rng) -> U (B, m)`` (one step of B episodes, each
with its own parameters; used by the batch simulators) and ``grad_log(theta, X, U) -> (..., P)``: the score
``d/dtheta log pi(u | x)`` for states X (..., n) and actions U (..., m), vectorised over
any leading axes (episodes, steps).

Parameter-space (episodic) exploration, a Gaussian over the parameter vector itself,
lives in :mod:`.algorithms` because its score is just ``(theta_i - mean) / sigma^2``.
"""

from __future__ import annotations

import numpy as np

from .config import Configured
from .errors import LearnerError

__all__ = ["LinearGaussianPolicy", "GatedMixturePolicy", "sigma_of"]

_SIGMA_MAPS = ("logistic", "exp")


def _count(v, name):
    if isinstance(v, bool) or int(v) != v or v < 1:
        raise LearnerError(f"LinearGaussianPolicy: {name} must be an integer >= 1, got {v!r}", field=name, value=v)
    return int(v)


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


class LinearGaussianPolicy(Configured):
    """``pi(u | x) = N(u | K phi(x), diag(sigma^2))``, m actions (3.107 for m = 1).

    theta = [K (m, n) row-major, xi (m,)]: ``n_params = m n + m``; for one action this is
    ``[k (n,), xi]`` as in (3.107). Action j has std dev ``sigma_j = sigma_map(xi_j)``;
    the actions are independent given the state.

    Parameters
    ----------
    n_inputs : int
        Length n of what the gains multiply: the state x, or ``features(x)`` if given.
    n_actions : int
        m, the length of the action u (default 1).
    features : callable X (..., n_state) -> (..., n_inputs), optional
        A fixed nonlinear basis (e.g. energy and gated PD terms for the swing-up); the
        policy stays linear in its parameters, so every estimator applies unchanged. Must
        be picklable (a module-level function) for process pools.
    sigma_map : {"logistic", "exp"}
        How xi maps to the std dev sigma (see :func:`sigma_of`). (3.107) writes
        ``N(u | k^T x, 1/(1+exp(-xi)))``; we read the second argument as the std dev.

    A history whose actions are not (T, m) is refused (a 2-action history given to a
    1-action policy would otherwise be read through its first column only).
    """

    def __init__(self, n_inputs: int, *, n_actions: int = 1, features=None, sigma_map: str = "logistic"):
        sigma_of(0.0, sigma_map)
        self.n_inputs = _count(n_inputs, "n_inputs")
        self.n_actions = _count(n_actions, "n_actions")
        if features is not None and not callable(features):
            raise LearnerError(f"LinearGaussianPolicy: features must be callable X -> phi(X), got {features!r}",
                               field="features")
        self.features = features
        self.sigma_map = sigma_map
        self.n_params = self.n_actions * self.n_inputs + self.n_actions

    @property
    def n_states(self) -> int:
        """Alias of ``n_inputs`` (the state length when there are no features)."""
        return self.n_inputs

    def _split(self, theta):
        theta = np.asarray(theta, float)
        if theta.shape[-1:] != (self.n_params,):
            raise LearnerError(f"LinearGaussianPolicy: theta must have shape ({self.n_params},) "
                               f"({self.n_actions} x {self.n_inputs} gains + {self.n_actions} exploration), "
                               f"got {theta.shape}", field="theta", expected=f"({self.n_params},)")
        m, n = self.n_actions, self.n_inputs
        return theta[..., : m * n].reshape(theta.shape[:-1] + (m, n)), theta[..., m * n:]

    def inputs(self, X):
        """phi(X) (..., n_inputs) for states X (..., n_state)."""
        X = np.asarray(X, float)
        F = X if self.features is None else np.asarray(self.features(X), float)
        if F.shape[-1] != self.n_inputs:
            raise LearnerError(f"LinearGaussianPolicy: expected {'features' if self.features else 'states'} of "
                               f"length {self.n_inputs}, got shape {F.shape}", field="X",
                               expected=f"(..., {self.n_inputs})")
        return F

    def mean(self, theta, X):
        """Mean action K phi(x): (..., m) for X (..., n_state)."""
        K, _ = self._split(theta)
        return self.inputs(X) @ K.T

    def sample(self, theta, x, rng):
        """One action (m,) for one state x."""
        K, xi = self._split(theta)
        s, _ = sigma_of(xi, self.sigma_map)
        return K @ self.inputs(x) + s * rng.standard_normal(self.n_actions)

    def sample_batch(self, thetas, X, rng):
        """Actions (B, m) for per-row parameters thetas (B, P) and states X (B, n_state)."""
        K, xi = self._split(np.asarray(thetas, float))
        s, _ = sigma_of(xi, self.sigma_map)
        return np.einsum("bjn,bn->bj", K, self.inputs(X)) + s * rng.standard_normal((len(X), self.n_actions))

    def grad_log(self, theta, X, U):
        """Score (..., P) for X (..., n_state), U (..., m)."""
        K, xi = self._split(theta)
        s, ds = sigma_of(xi, self.sigma_map)
        F = self.inputs(X)
        U = np.asarray(U, float)
        if U.shape[-1] != self.n_actions or U.shape[:-1] != F.shape[:-1]:
            raise LearnerError(f"LinearGaussianPolicy: actions must have shape {F.shape[:-1] + (self.n_actions,)} "
                               f"({self.n_actions} per step), got {U.shape}", field="actions",
                               expected=f"(..., {self.n_actions})")
        e = U - F @ K.T  # (..., m)
        gK = (e / s**2)[..., :, None] * F[..., None, :]  # (..., m, n)
        gxi = (e**2 / s**3 - 1.0 / s) * ds
        return np.concatenate([gK.reshape(gK.shape[:-2] + (-1,)), gxi], axis=-1)


class GatedMixturePolicy(Configured):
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
        if np.shape(U)[-1] != 1:
            raise LearnerError(f"GatedMixturePolicy: one action per step, got actions of shape {np.shape(U)}",
                               field="actions", expected="(..., 1)")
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

