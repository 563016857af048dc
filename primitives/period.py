"""Period of a periodic demonstration: autocorrelation, then harmonic least squares."""

from __future__ import annotations

import numpy as np

from .derivatives import is_uniform
from .errors import PrimitiveError

MAX_HARMONICS = 10


def _coarse(x: np.ndarray, dt: float) -> float:
    """First strong autocorrelation peak [s] of the (T, n) zero-mean, unit-variance signal."""
    T = x.shape[0]
    nfft = 1 << int(np.ceil(np.log2(2 * T)))
    spec = np.fft.rfft(x, nfft, axis=0)
    ac = np.fft.irfft((spec * spec.conj()).real, nfft, axis=0)[:T].sum(axis=1)
    ac /= np.arange(T, 0, -1)  # unbiased: each lag averages over its overlap only
    ac /= ac[0]
    max_lag = T // 2
    below = np.flatnonzero(ac[:max_lag] < 0.0)
    if below.size == 0:
        raise PrimitiveError("demonstration: no period found (autocorrelation never drops below zero); a rhythmic demonstration needs at least two cycles")
    start = below[0]
    seg = ac[start:max_lag]
    peaks = np.flatnonzero((seg[1:-1] > seg[:-2]) & (seg[1:-1] >= seg[2:])) + 1
    if peaks.size == 0:
        raise PrimitiveError("demonstration: no period found (no autocorrelation peak within half its duration); a rhythmic demonstration needs at least two cycles")
    strong = peaks[seg[peaks] >= 0.8 * seg[peaks].max()]
    k = start + strong[0]
    y0, y1, y2 = ac[k - 1], ac[k], ac[k + 1]
    denom = y0 - 2 * y1 + y2
    shift = 0.5 * (y0 - y2) / denom if denom != 0 else 0.0
    return (k + shift) * dt


def _residual(period: float, t: np.ndarray, x: np.ndarray, harmonics: int) -> float:
    """Residual sum of squares of the best Fourier series (``harmonics`` terms) of ``x``."""
    z = np.exp(1j * (2 * np.pi / period) * t)
    zk = np.cumprod(np.broadcast_to(z[:, None], (t.size, harmonics)), axis=1)
    A = np.concatenate([np.ones((t.size, 1)), zk.real, zk.imag], axis=1)
    G = A.T @ A
    b = A.T @ x
    coef = np.linalg.solve(G, b)
    return float((x * x).sum() - (b * coef).sum())


def estimate_period(t: np.ndarray, y: np.ndarray) -> float:
    """Period [s] of ``y`` (T, n) sampled at ``t`` (T,) [s] (validated by the caller).

    Coarse: first strong peak of the summed per-dimension autocorrelation (parabolic
    interpolation). Fine: the period minimising the residual of a least-squares Fourier
    series fit, refined with 1, 3 and up to 10 harmonics in shrinking brackets (each about
    the main lobe of the highest harmonic). Accurate to well below 1 % for demos of >= 2
    cycles. Non-uniform samples are interpolated to a uniform grid for the coarse step only.
    """
    t = t - t[0]
    x = y - y.mean(axis=0)
    sd = x.std(axis=0)
    x = x[:, sd > 1e-12 * max(1.0, float(sd.max()))]
    x = x / x.std(axis=0)
    if is_uniform(t):
        dt = float(t[-1] / (t.size - 1))
        xu = x
    else:
        dt = float(t[-1] / (t.size - 1))
        tu = np.arange(t.size) * dt
        xu = np.stack([np.interp(tu, t, c) for c in x.T], axis=1)
    period = _coarse(xu, dt)
    cycles = t[-1] / period
    nyquist = int(0.5 * period / float(np.diff(t).max()))
    for h in sorted({1, min(3, MAX_HARMONICS), min(MAX_HARMONICS, max(1, nyquist - 1))}):
        half = min(0.1, 0.5 / (h * cycles))
        from scipy.optimize import minimize_scalar  # lazy: scipy.optimize costs ~1 s to import
        res = minimize_scalar(_residual, bounds=(period * (1 - half), period * (1 + half)),
                              args=(t, x, h), method="bounded",
                              options={"xatol": 1e-8 * period})
        period = float(res.x)
    return period
