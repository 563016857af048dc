"""Does one primitive reproduce this stretch? The model-selection test of the segmenter.

A *primitive* here is a discrete DMP (FORMULATION.md) with a fixed number ``capacity`` of
basis functions, started from the stretch's first state (position and velocity: a primitive
that follows another starts where and as fast as the previous one left off) with its goal at
the stretch's last position. Its forcing weights are fitted by the trajectory method of
:meth:`.DiscreteDMP.fit` (least squares on the integrated response, so the residual *is*
the reproduction error). The capacity is per primitive, not per second: a stroke's shape, not
its duration or speed, decides whether it fits.

The test between two neighbouring segments ``[a, c]`` and ``[c, b]``: the boundary at ``c``
is needed when one primitive fitted to the union ``[a, b]`` misses the reproduction tolerance,
``rmse(a, b) > eps(a, b)`` with ::

    eps(a, b)^2 = (tolerance * spread(a, b))^2 + sum_j sigma_j^2

``spread`` being the RMS distance of the union's samples from their mean (the tolerance is
relative to the movement's size, so units and amplitude do not matter) and ``sigma_j`` the
measurement noise per channel (a fit cannot be asked to be better than the data). The
log-ratio ``log(rmse / eps)`` is the evidence for the boundary (> 0: needed).

For speed every stretch is evaluated on a grid of at most ``FIT_RATE`` Hz, and everything that
depends only on the stretch's number of samples (basis responses and the Cholesky factor of their normal equations) is
cached: the residual of a stretch then costs two small matrix products.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from . import spring
from .basis import gaussian_basis, gaussian_features

__all__ = ["StrokeModel", "FIT_RATE"]

FIT_RATE = 100.0  # [Hz] grid of the model-selection fits: strokes carry no detail above ~10 Hz
_ALPHA_Z = 25.0
_ALPHA_S = math.log(100.0)


class StrokeModel:
    """Residuals of fixed-capacity primitives on stretches of one demonstration.

    Parameters
    ----------
    y, yd : ndarray (G, n)
        Smoothed positions and velocities [unit/s] on a uniform grid of step ``dt`` [s].
    dt : float
    capacity : int
        Basis functions of one primitive (per dimension).
    tolerance : float
        Reproduction tolerance relative to the stretch's spread.
    noise_std : ndarray (n,)
        Measurement noise per channel [unit].
    """

    def __init__(self, y: np.ndarray, yd: np.ndarray, dt: float, capacity: int, tolerance: float,
                 noise_std: np.ndarray) -> None:
        self.stride = max(1, int(round(1.0 / (FIT_RATE * dt))))
        self.y = y[:: self.stride]
        self.yd = yd[:: self.stride]
        self.dt = dt * self.stride
        self.capacity = int(capacity)
        self.tolerance = float(tolerance)
        self.noise2 = float(np.sum(np.asarray(noise_std, float) ** 2))
        self._centers, self._h = gaussian_basis(self.capacity)
        self._cache: dict[int, tuple] = {}

    # grid indices of the analysis (full rate) <-> of the fit grid
    def to_fit(self, i: int) -> int:
        return min(int(round(i / self.stride)), self.y.shape[0] - 1)

    def to_grid(self, k: int) -> int:
        return int(k * self.stride)

    def _responses(self, T: int):
        """Forcing responses R (K, T), the Cholesky factor of R R^T, responses (T,) to y0, g, v0."""
        hit = self._cache.get(T)
        if hit is not None:
            return hit
        tau = (T - 1) * self.dt
        K, D = _ALPHA_Z * _ALPHA_Z / 4.0, _ALPHA_Z
        p = np.arange(T) / (T - 1)
        s = np.exp(-_ALPHA_S * p)
        phi = s[:, None] * gaussian_features(p, self._centers, self._h)
        U = np.concatenate([phi.T, s[None], (1.0 - s)[None], np.zeros((1, T))])  # (K + 3, T)
        y0 = np.zeros(U.shape[0])
        yd0 = np.zeros(U.shape[0])
        y0[self.capacity] = 1.0  # response to the start position: u = y0 s from y(0) = y0
        yd0[self.capacity + 2] = 1.0  # response to the start velocity [per unit/s]
        resp, _ = spring.simulate(U, y0, yd0, self.dt, tau, K, D, velocity=False)
        R = resp[: self.capacity]
        gram = R @ R.T
        gram[np.diag_indices_from(gram)] += 1e-12 * np.trace(gram) / self.capacity
        chol = cho_factor(gram)
        out = (R, chol, resp[self.capacity], resp[self.capacity + 1], resp[self.capacity + 2])
        if len(self._cache) > 4096:
            self._cache.clear()
        self._cache[T] = out
        return out

    def residual(self, a: int, b: int) -> tuple[float, float]:
        """``(rmse, eps)`` of one primitive on fit-grid samples ``a .. b`` (inclusive).

        rmse: root mean over samples of the squared reproduction error (norm over channels).
        """
        T = b - a + 1
        y = self.y[a : b + 1]
        spread2 = float(np.mean(np.sum((y - y.mean(axis=0)) ** 2, axis=1)))
        eps = math.sqrt(self.tolerance**2 * spread2 + self.noise2)
        if T <= self.capacity + 2:  # as many weights as samples: reproduced exactly
            return 0.0, eps
        R, chol, r_y0, r_g, r_v = self._responses(T)
        target = y - np.outer(r_y0, y[0]) - np.outer(r_g, y[-1]) - np.outer(r_v, self.yd[a])
        proj = R @ target  # (K, n): the normal equations' right-hand side
        rss = max(float(np.sum(target * target) - np.sum(proj * cho_solve(chol, proj))), 0.0)
        return math.sqrt(rss / T), eps

    def evidence(self, a: int, b: int) -> float:
        """``log(rmse / eps)`` of the union ``a .. b``: > 0 when one primitive misses it."""
        rmse, eps = self.residual(a, b)
        return math.log(max(rmse, 1e-300) / eps)

    def split_cost(self, a: int, c: int, b: int) -> float:
        """Squared reproduction error summed over the two primitives ``a .. c`` and ``c .. b``."""
        r1, _ = self.residual(a, c)
        r2, _ = self.residual(c, b)
        return r1 * r1 * (c - a + 1) + r2 * r2 * (b - c + 1)
