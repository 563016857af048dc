"""Checks of user input; every failure is a :class:`PrimitiveError` naming what is wrong."""

from __future__ import annotations

import numpy as np

from .errors import PrimitiveError

MIN_SAMPLES = 10  # below this, derivatives of a demonstration are not meaningful
# [s] the time constants a DMP accepts (a discrete duration, a rhythmic period or tau). The
# spring's generator holds K/tau^2 and D/tau: at 1e-300 s or 1e300 s squaring overflows (the
# tick died on it at a hot swap, issue 24); a millisecond to ~11.6 days covers every skill.
DURATION_MIN = 1e-3
DURATION_MAX = 1e6


def finite_array(value, name: str, shape: tuple | None = None) -> np.ndarray:
    """``value`` as a float64 array, checked finite and (optionally) of ``shape``.

    ``shape`` entries of ``None`` match any size.
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise PrimitiveError(f"{name}: expected an array of numbers, got {type(value).__name__} ({exc})") from None
    if shape is not None:
        ok = arr.ndim == len(shape) and all(s is None or s == a for s, a in zip(shape, arr.shape))
        if not ok:
            want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
            raise PrimitiveError(f"{name}: expected shape {want}, got {arr.shape}")
    if not np.isfinite(arr).all():  # one pass on the good path (every DMP set and start checks here)
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise PrimitiveError(f"{name}: non-finite value {arr[idx]} at index {idx}")
    return arr


def positive(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise PrimitiveError(f"{name}: expected a positive number, got {value!r}") from None
    if not (np.isfinite(v) and v > 0.0):
        raise PrimitiveError(f"{name}: expected a positive finite number, got {value!r}")
    return v


def duration(value, name: str) -> float:
    """A DMP time constant [s]: positive, finite and in [`DURATION_MIN`, `DURATION_MAX`];
    a `PrimitiveError` naming the bound otherwise."""
    v = positive(value, name)
    if not DURATION_MIN <= v <= DURATION_MAX:
        raise PrimitiveError(f"{name}: {v!r} s is outside [{DURATION_MIN:g}, {DURATION_MAX:g}] s "
                             f"(limit primitives.validation.DURATION_{'MIN' if v < DURATION_MIN else 'MAX'})",
                             field=name, value=v, expected=f"a duration in [{DURATION_MIN:g}, {DURATION_MAX:g}] s")
    return v


def count(value, name: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise PrimitiveError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


def demonstration(t, y, label: str, min_samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Validated ``t`` (T,) [s] strictly increasing and ``y`` (T, n) finite samples.

    A 1-D ``y`` is read as (T, 1). Nothing is resampled or dropped.
    """
    t = finite_array(t, f"{label} t", (None,))
    y = finite_array(y, f"{label} y")
    if y.ndim == 1:
        y = y[:, None]
    if y.ndim != 2:
        raise PrimitiveError(f"{label} y: expected shape (T, n) or (T,), got {y.shape}")
    if y.shape[0] != t.shape[0]:
        raise PrimitiveError(f"{label}: t has {t.shape[0]} samples but y has {y.shape[0]} rows; expected y of shape (T, n) with T = len(t)")
    if y.shape[1] == 0:
        raise PrimitiveError(f"{label} y: has no dimensions (shape {y.shape})")
    if t.shape[0] < min_samples:
        raise PrimitiveError(f"{label}: too short, {t.shape[0]} samples; need at least {min_samples}")
    dt = np.diff(t)
    if (dt <= 0).any():
        i = int(np.argmax(dt <= 0))
        raise PrimitiveError(f"{label} t: not strictly increasing at sample {i + 1} (t[{i}] = {t[i]!r}, t[{i + 1}] = {t[i + 1]!r})")
    ptp = np.ptp(y, axis=0)
    scale = max(1.0, float(np.abs(y).max()))
    if (ptp <= 1e-9 * scale).all():
        raise PrimitiveError(f"{label} y: does not move (peak-to-peak of every dimension <= {1e-9 * scale:.3g})")
    return t, y
