"""Velocities and accelerations of a demonstration from its positions."""

from __future__ import annotations

import numpy as np

UNIFORM_RTOL = 1e-6  # sample spacing counted as uniform below this relative spread


def is_uniform(t: np.ndarray) -> bool:
    dt = np.diff(t)
    return bool(np.ptp(dt) <= UNIFORM_RTOL * dt.mean())


def default_window(n_samples: int) -> int:
    """Savitzky-Golay window [samples]: about 2 % of the demonstration, odd, >= 7."""
    w = max(7, int(round(0.02 * n_samples)))
    w += (w + 1) % 2
    return min(w, n_samples - (1 - n_samples % 2))


def derivatives(t: np.ndarray, y: np.ndarray, window: int | None = None, polyorder: int = 4
                ) -> tuple[np.ndarray, np.ndarray]:
    """``(yd, ydd)``, each (T, n), of positions ``y`` (T, n) sampled at ``t`` (T,) [s].

    Uniform sampling: Savitzky-Golay derivative filters (local polynomial of ``polyorder``
    over ``window`` samples; at the ends the polynomial fitted to the first/last window),
    which differentiate a smooth movement almost exactly and attenuate sensor noise.
    Non-uniform sampling: second-order finite differences (:func:`numpy.gradient`), no
    smoothing; pass ``yd``/``ydd`` yourself if such data are noisy. ``window=1`` asks for
    finite differences on uniform data too.
    """
    n = t.shape[0]
    if window is None:
        window = default_window(n)
    if window > 1 and is_uniform(t) and n > polyorder + 1:
        window = min(window, n - (1 - n % 2))
        window += (window + 1) % 2
        po = min(polyorder, window - 1)
        dt = float((t[-1] - t[0]) / (n - 1))
        # imported here: scipy.signal costs ~2 s to import, which `import motorik.primitives`
        # (and so loading any skill, even in a running daemon) must not pay
        from scipy.signal import savgol_filter

        yd = savgol_filter(y, window, po, deriv=1, delta=dt, axis=0, mode="interp")
        ydd = savgol_filter(y, window, po, deriv=2, delta=dt, axis=0, mode="interp")
        return yd, ydd
    yd = np.gradient(y, t, axis=0, edge_order=2)
    ydd = np.gradient(yd, t, axis=0, edge_order=2)
    return yd, ydd
