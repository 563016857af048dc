"""Gain handling shared by the constraints: a scalar, a diagonal (k,) or a full (k, k) gain."""
from __future__ import annotations

import numpy as np

from ..errors import ControlError


def as_gain(value, k: int, name: str):
    """Return ``value`` as a float, a (k,) diagonal or a (k, k) matrix; ControlError otherwise.

    Parameters
    ----------
    value : float or array_like
        The gain.
    k : int
        Dimension of the constrained quantity.
    name : str
        Used in the error message (e.g. ``"FrameAttractor.kp"``).
    """
    g = np.asarray(value, dtype=float)
    if g.ndim == 0:
        out = float(g)
    elif g.shape == (k,) or g.shape == (k, k):
        out = g.copy()
    else:
        raise ControlError(f"{name}: expected a scalar, ({k},) or ({k}, {k}) gain, got shape {g.shape}")
    if not np.all(np.isfinite(g)):
        raise ControlError(f"{name}: gain contains NaN or inf")
    return out


def apply_gain(gain, e: np.ndarray) -> np.ndarray:
    """``K e`` for a scalar, diagonal or full gain ``K``."""
    if isinstance(gain, float) or gain.ndim == 1:
        return gain * e
    return gain @ e


def as_vector(value, k: int, name: str) -> np.ndarray:
    """``value`` as a finite float array of shape (k,); ControlError naming ``name`` otherwise."""
    v = np.array(value, dtype=float)
    if v.ndim == 0:
        v = np.full(k, float(v))
    if v.shape != (k,):
        raise ControlError(f"{name}: expected shape ({k},), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ControlError(f"{name}: contains NaN or inf")
    return v
