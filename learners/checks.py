"""Argument and result checks shared by the learners: every refusal is a located `LearnerError`.

Exploration that cannot explore (a zero or negative std dev, a singular covariance) and
results that cannot be learned from (NaN returns, returns where histories are needed) are
refused where they enter -- at construction or in ``tell`` -- never discovered hundreds of
updates later as a parameter vector that did not move or a LAPACK failure.
"""
from __future__ import annotations

import math

import numpy as np

from .episodes import History
from .errors import LearnerError

__all__ = ["positive", "positive_vector", "positive_int", "fraction", "finite_returns", "checked_histories"]


def positive(value, name: str, who: str, *, allow_zero: bool = False) -> float:
    """``value`` as a float > 0 (>= 0 with ``allow_zero``), finite."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise LearnerError(f"{who}: {name} must be a number, got {value!r}", field=name, value=value) from None
    ok = math.isfinite(v) and (v >= 0 if allow_zero else v > 0)
    if not ok:
        want = "finite and >= 0" if allow_zero else "finite and > 0"
        raise LearnerError(f"{who}: {name} must be {want}, got {value!r}", field=name, value=value, expected=want)
    return v


def positive_vector(value, P: int, name: str, who: str) -> np.ndarray:
    """A scalar or (P,) array of finite values > 0, as a fresh (P,) array."""
    x = np.asarray(value, float)
    if x.ndim == 0:
        x = np.full(P, float(x))
    if x.shape != (P,):
        raise LearnerError(f"{who}: {name} must be a scalar or have shape ({P},), got shape {x.shape}",
                           field=name, expected=f"scalar or ({P},)")
    bad = ~(np.isfinite(x) & (x > 0))
    if bad.any():
        i = int(np.argmax(bad))
        raise LearnerError(f"{who}: {name} must be finite and > 0 (an exploration that cannot explore never "
                           f"moves), got {name}[{i}] = {float(x[i])!r}", field=name, value=float(x[i]),
                           expected="finite and > 0")
    return x.copy()


def positive_int(value, name: str, who: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or int(value) != value or value < minimum:
        raise LearnerError(f"{who}: {name} must be an integer >= {minimum}, got {value!r}", field=name,
                           value=value, expected=f"integer >= {minimum}")
    return int(value)


def fraction(value, name: str, who: str, *, low_open: bool = True, high_open: bool = False) -> float:
    """A float in (0, 1] by default (``low_open``/``high_open`` choose the interval's ends)."""
    v = float(value)
    lo_ok = v > 0 if low_open else v >= 0
    hi_ok = v < 1 if high_open else v <= 1
    if not (math.isfinite(v) and lo_ok and hi_ok):
        want = f"{'(' if low_open else '['}0, 1{')' if high_open else ']'}"
        raise LearnerError(f"{who}: {name} must lie in {want}, got {value!r}", field=name, value=value, expected=want)
    return v


def finite_returns(results, B: int, who: str) -> np.ndarray:
    """Returns (B,) from an array of returns or a list of histories, all finite."""
    if isinstance(results, (list, tuple)) and results and isinstance(results[0], History):
        R = np.array([h.ret for h in results])
    else:
        R = np.asarray(results, float).reshape(-1)
    if R.shape != (B,):
        raise LearnerError(f"{who}.tell: expected {B} returns (one per asked theta), got shape {R.shape}",
                           field="returns", expected=f"({B},)")
    bad = ~np.isfinite(R)
    if bad.any():
        j = int(np.argmax(bad))
        raise LearnerError(f"{who}.tell: return of episode {j} is {float(R[j])!r}; returns must be finite "
                           f"({int(bad.sum())} of {B} are not)", field=f"returns[{j}]", value=float(R[j]),
                           expected="finite")
    return R


def checked_histories(results, M: int, who: str):
    """``results`` as a list of M :class:`History` whose states, actions and rewards are finite."""
    if isinstance(results, np.ndarray) or not isinstance(results, (list, tuple)) or \
            (len(results) and not all(isinstance(h, History) for h in results)):
        got = (f"an ndarray of shape {results.shape}" if isinstance(results, np.ndarray)
               else f"a {type(results).__name__}" if not isinstance(results, (list, tuple))
               else f"a list holding {type(next(h for h in results if not isinstance(h, History))).__name__}")
        raise LearnerError(f"{who}.tell: expected a list of {M} History (action-space estimators need the states, "
                           f"actions and rewards of every step), got {got}; evaluate with an Episodes whose "
                           "returns_only is False (e.g. SystemEpisodes)", field="histories",
                           expected=f"list of {M} History")
    if len(results) != M:
        raise LearnerError(f"{who}.tell: expected {M} histories (one per asked theta), got {len(results)}",
                           field="histories", value=len(results), expected=str(M))
    for j, h in enumerate(results):
        for name in ("rewards", "states", "actions"):
            a = getattr(h, name)
            bad = ~np.isfinite(a)
            if bad.any():
                t = int(np.argwhere(bad)[0][0])
                raise LearnerError(f"{who}.tell: episode {j} has a non-finite {name[:-1]} at step {t} "
                                   f"({a.reshape(len(a), -1)[t].tolist()}); {name} must be finite",
                                   field=f"histories[{j}].{name}[{t}]", expected="finite")
    return list(results)
