"""Position, velocity and acceleration of a noisy demonstration: a Kalman/RTS smoother.

Each channel is a kinematic chain driven by white noise (filterpy's ``KalmanFilter`` and
``rts_smoother``):

* ``model="acceleration"`` (constant acceleration, white jerk): state ``[p, v, a]``,
  ``F = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]]``, ``Q = q * Q_c(dt)`` with ``q`` the jerk
  spectral density [unit^2 / s^5];
* ``model="jerk"`` (constant jerk, white snap): state ``[p, v, a, j]``.

Only the position is measured, with variance ``r`` [unit^2]. The channels are independent, so
they run as one block-diagonal filter (one pass of filterpy for all channels) and the
log-likelihood splits per channel.

Noise levels, when not given:

* ``r`` from the high-frequency residual: the third difference of a smooth movement sampled
  densely is almost zero, that of white noise has variance 20 r (the binomial weights
  1, -3, 3, -1); a median absolute deviation makes it robust to the few samples where the
  movement itself has a large jerk;
* ``q`` by maximum likelihood (the innovations' likelihood) over a small logarithmic grid of
  the dimensionless ratio ``q dt^5 / r`` (the only thing the smoother's gain depends on),
  refined by a parabola through the best three grid points. Long recordings are decimated for
  the search only (the model is continuous in time, so ``q`` keeps its meaning).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter

from .errors import PrimitiveError

__all__ = ["Smoothed", "smooth", "measurement_noise"]

_MODELS = {"acceleration": 3, "jerk": 4}
_LOG_RATIO_GRID = np.arange(-13.0, 1.01, 2.0)  # log10(q dt^5 / r): heavy smoothing .. almost none
_ML_SAMPLES = 400  # the likelihood search runs on at most this many (decimated) samples


@dataclass
class Smoothed:
    """Result of :func:`smooth`.

    Attributes
    ----------
    y, yd, ydd : ndarray, shape (T, n)
        Smoothed position, velocity [unit/s] and acceleration [unit/s^2].
    r : ndarray, shape (n,)
        Measurement noise variance used [unit^2].
    q : ndarray, shape (n,)
        Process noise spectral density used [unit^2/s^5] (jerk model: [unit^2/s^7]).
    model : str
        ``"acceleration"`` or ``"jerk"``.
    yd_std : ndarray, shape (T, n)
        Posterior standard deviation of the velocity [unit/s]: how far from zero a speed must
        be to be told from the noise (the rest threshold of :func:`.segmentation.segment`).
    y_std : ndarray, shape (T, n)
        Posterior standard deviation of the position [unit]: the smoothed position's own
        error, the floor of any reproduction error.
    """

    y: np.ndarray
    yd: np.ndarray
    ydd: np.ndarray
    r: np.ndarray
    q: np.ndarray
    model: str
    yd_std: np.ndarray | None = None
    y_std: np.ndarray | None = None

    @property
    def noise_std(self) -> np.ndarray:
        """sqrt(r), (n,) [unit]."""
        return np.sqrt(self.r)


def measurement_noise(y: np.ndarray) -> np.ndarray:
    """Measurement noise variance per channel, (n,) [unit^2], from the third difference of ``y`` (T, n).

    Never zero: a noiseless channel gets a floor of (1e-7 * its range)^2 so the filter stays
    well conditioned.
    """
    y = np.asarray(y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    scale = np.maximum(np.ptp(y, axis=0), np.abs(y).max(axis=0) * 1e-3) + 1e-12
    floor = (1e-7 * scale) ** 2
    if y.shape[0] < 8:
        return floor
    d3 = np.diff(y, n=3, axis=0)
    mad = np.median(np.abs(d3 - np.median(d3, axis=0)), axis=0)
    sigma2 = (mad / 0.6744897501960817) ** 2 / 20.0
    return np.maximum(sigma2, floor)


def _transition(dim: int, dt: float) -> np.ndarray:
    F = np.eye(dim)
    for k in range(1, dim):
        F += np.diag(np.full(dim - k, dt**k / float(np.prod(np.arange(1, k + 1)))), k)
    return F


def _block_model(dim: int, n: int, dts: np.ndarray, q: np.ndarray) -> tuple[list, list]:
    """Per-step block-diagonal transition and process-noise matrices (one block per channel)."""
    Fs, Qs = [], []
    cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}  # uniform sampling: one pair for all steps
    for dt in dts.tolist():
        if dt not in cache:
            Qb = Q_continuous_white_noise(dim, dt, 1.0) if dt > 0 else np.zeros((dim, dim))
            cache[dt] = (np.kron(np.eye(n), _transition(dim, dt)), np.kron(np.diag(q), Qb))
        F, Q = cache[dt]
        Fs.append(F)
        Qs.append(Q)
    return Fs, Qs


def _run(t: np.ndarray, y: np.ndarray, dim: int, r: np.ndarray, q: np.ndarray, smooth_too: bool):
    """One block-diagonal filter pass (and optionally RTS); per-channel log-likelihood (n,)."""
    T, n = y.shape
    dts = np.concatenate([[0.0], np.diff(t)])
    Fs, Qs = _block_model(dim, n, dts, q)
    kf = KalmanFilter(dim_x=dim * n, dim_z=n)
    pos = np.arange(n) * dim
    H = np.zeros((n, dim * n))
    H[np.arange(n), pos] = 1.0
    kf.H = H
    kf.R = np.diag(r)
    x0 = np.zeros(dim * n)
    x0[pos] = y[0]
    kf.x = x0[:, None]
    # diffuse but finite prior on the derivatives: a few times the finite-difference scale
    span = max(float(t[-1] - t[0]), 1e-9)
    vs = (np.ptp(y, axis=0) + np.sqrt(r)) / span * 10.0
    P0 = np.zeros(dim * n)
    P0[pos] = r
    for k in range(1, dim):
        P0[pos + k] = (vs * (10.0 / span) ** (k - 1)) ** 2
    kf.P = np.diag(P0)
    kf.Q = Qs[0]
    kf.F = Fs[0]
    # (T, n, 1): batch_filter hands H to update(), which then skips reshaping z (filterpy 2.0)
    means, covs, means_p, covs_p = kf.batch_filter(y[:, :, None], Fs=Fs, Qs=Qs)
    # per-channel innovations: the blocks are independent, so S is diagonal
    xp = means_p[:, pos, 0]
    S = covs_p[:, pos, pos] + r
    e = y - xp
    skip = min(dim, T - 1)  # the first samples only resolve the diffuse prior
    ll = -0.5 * np.sum(np.log(2.0 * np.pi * S[skip:]) + e[skip:] ** 2 / S[skip:], axis=0)
    if not smooth_too:
        return ll, None
    xs, Ps, _, _ = kf.rts_smoother(means, covs, Fs=Fs, Qs=Qs)
    vel_std = np.sqrt(np.maximum(Ps[:, pos + 1, pos + 1], 0.0))  # (T, n) posterior std of the velocity
    pos_std = np.sqrt(np.maximum(Ps[:, pos, pos], 0.0))
    return ll, (xs[:, :, 0], vel_std, pos_std)


def smooth(t, y, *, model: str = "acceleration", r=None, q=None) -> Smoothed:
    """Smoothed position, velocity and acceleration of noisy positions.

    Parameters
    ----------
    t : array_like, shape (T,)
        Sample times [s], strictly increasing (uniform or not).
    y : array_like, shape (T, n) or (T,)
        Measured positions.
    model : {"acceleration", "jerk"}
        White-jerk (constant-acceleration) or white-snap (constant-jerk) model.
    r : float or array_like (n,), optional
        Measurement noise variance [unit^2]; default estimated (:func:`measurement_noise`).
    q : float or array_like (n,), optional
        Process noise spectral density; default by maximum likelihood over a grid.

    Returns
    -------
    Smoothed
        ``y``, ``yd``, ``ydd`` (T, n) and the noise levels used.
    """
    if model not in _MODELS:
        raise PrimitiveError(f"smooth: model {model!r}; expected one of {sorted(_MODELS)}")
    dim = _MODELS[model]
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    if t.ndim != 1 or y.ndim != 2 or y.shape[0] != t.shape[0]:
        raise PrimitiveError(f"smooth: expected t (T,) and y (T, n), got {t.shape} and {y.shape}")
    T, n = y.shape
    if T < 3:
        raise PrimitiveError(f"smooth: {T} sample(s); need at least 3 to estimate velocity and acceleration")
    if not (np.isfinite(t).all() and np.isfinite(y).all()):
        raise PrimitiveError("smooth: t and y must be finite (read the demonstration with demo_io, which reports NaN runs)")
    if (np.diff(t) <= 0).any():
        raise PrimitiveError("smooth: t must be strictly increasing")
    r = measurement_noise(y) if r is None else np.broadcast_to(np.asarray(r, dtype=float), (n,)).copy()
    if (r <= 0).any() or not np.isfinite(r).all():
        raise PrimitiveError(f"smooth: r must be positive finite variances, got {r}")
    dt = float(np.median(np.diff(t)))
    if q is None:
        stride = max(1, int(np.ceil(T / _ML_SAMPLES)))
        ts, ys = t[::stride], y[::stride]
        dts = dt * stride
        grid = _LOG_RATIO_GRID
        lls = np.array([_run(ts, ys, dim, r, 10.0**g * r / dts ** (2 * dim - 1), False)[0] for g in grid])  # (G, n)
        best = np.empty(n)
        for j in range(n):
            k = int(np.argmax(lls[:, j]))
            best[j] = grid[k]
            if 0 < k < len(grid) - 1:  # vertex of the parabola through the three best points
                l0, l1, l2 = lls[k - 1, j], lls[k, j], lls[k + 1, j]
                den = l0 - 2.0 * l1 + l2
                if den < 0:
                    best[j] = grid[k] + 0.5 * (grid[1] - grid[0]) * (l0 - l2) / den
        q = 10.0**best * r / dts ** (2 * dim - 1)
    else:
        q = np.broadcast_to(np.asarray(q, dtype=float), (n,)).copy()
        if (q <= 0).any() or not np.isfinite(q).all():
            raise PrimitiveError(f"smooth: q must be positive finite spectral densities, got {q}")
    _, (xs, vel_std, pos_std) = _run(t, y, dim, r, q, True)
    xs = xs.reshape(T, n, dim)
    return Smoothed(xs[:, :, 0].copy(), xs[:, :, 1].copy(), xs[:, :, 2].copy(), r, q, model, vel_std, pos_std)
