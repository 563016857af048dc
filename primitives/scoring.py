"""Scores of a segmentation against known boundaries: precision/recall/F1, boundary error,
kind accuracy, and the calibration of the boundaries' confidences.

One implementation for the tests and ``bench/segment.py`` (and for a user who checks the
parser on their own labelled recordings). Boundary times are matched one-to-one: each true
boundary takes the nearest unused predicted one within ``tol`` [s], true boundaries in time
order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BoundaryScore", "match_boundaries", "score_boundaries", "kind_accuracy", "reliability", "expected_calibration_error"]


@dataclass
class BoundaryScore:
    """Precision, recall, F1 and the matched boundaries' timing error.

    Attributes
    ----------
    precision, recall, f1 : float
        In [0, 1]; with no true and no predicted boundary all three are 1.
    tp, n_pred, n_true : int
        Matched pairs, predicted and true boundaries.
    errors : ndarray (tp,)
        |predicted - true| [s] of the matched pairs.
    correct : ndarray (n_pred,) of bool
        Per predicted boundary (in the order given): matched to a true one.
    """

    precision: float
    recall: float
    f1: float
    tp: int
    n_pred: int
    n_true: int
    errors: np.ndarray
    correct: np.ndarray

    @property
    def mean_error(self) -> float:
        """Mean |predicted - true| [s] of the matched boundaries (nan when none matched)."""
        return float(self.errors.mean()) if self.errors.size else float("nan")


def _distance(pred: np.ndarray, true: float, window) -> np.ndarray:
    """|pred - true|, or the distance to the interval ``window`` (0 inside it)."""
    if window is None:
        return np.abs(pred - true)
    lo, hi = window
    return np.maximum(np.maximum(lo - pred, pred - hi), 0.0)


def match_boundaries(pred, true, tol: float, windows=None) -> list[tuple[int, int]]:
    """One-to-one pairs ``(i_pred, i_true)`` of boundary times within ``tol`` [s] (of the
    true time, or of its interval in ``windows`` when given: one ``(start, end)`` per true
    boundary)."""
    pred = np.asarray(pred, dtype=float).reshape(-1)
    true = np.asarray(true, dtype=float).reshape(-1)
    used: set[int] = set()
    pairs = []
    for j in np.argsort(true, kind="stable").tolist():
        d = _distance(pred, true[j], None if windows is None else windows[j])
        for i in np.argsort(d, kind="stable").tolist():
            if d[i] > tol:
                break
            if i not in used:
                used.add(i)
                pairs.append((i, j))
                break
    return pairs


def score_boundaries(pred, true, tol: float, windows=None) -> BoundaryScore:
    """:class:`BoundaryScore` of predicted boundary times ``pred`` against ``true`` [s]
    (``windows``: as :func:`match_boundaries`; the errors stay distances to ``true``)."""
    pred = np.asarray(pred, dtype=float).reshape(-1)
    true = np.asarray(true, dtype=float).reshape(-1)
    pairs = match_boundaries(pred, true, tol, windows)
    tp = len(pairs)
    P = tp / pred.size if pred.size else float(true.size == 0)
    R = tp / true.size if true.size else float(pred.size == 0)
    F = 2 * P * R / (P + R) if P + R > 0 else 0.0
    correct = np.zeros(pred.size, dtype=bool)
    for i, _ in pairs:
        correct[i] = True
    errors = np.array([abs(pred[i] - true[j]) for i, j in pairs])
    return BoundaryScore(P, R, F, tp, int(pred.size), int(true.size), errors, correct)


def kind_accuracy(segments, truth) -> float:
    """Fraction of true segments ``(start, end, kind)`` whose midpoint lies in a predicted
    segment (with ``start``, ``end``, ``kind`` attributes) of the same kind."""
    ok = 0
    for s0, s1, kind in truth:
        mid = 0.5 * (s0 + s1)
        ok += next((s.kind for s in segments if s.start <= mid <= s.end), None) == kind
    return ok / len(truth) if truth else 1.0


def reliability(confidence, correct, bins: int = 10) -> list[dict]:
    """Reliability table of confidences in [0, 1] against outcomes (bool).

    One row per non-empty bin of equal width: ``lo``, ``hi``, ``n``, ``mean_confidence``,
    ``accuracy`` (fraction correct). A calibrated score has accuracy ~ mean confidence in
    every bin.
    """
    c = np.asarray(confidence, dtype=float).reshape(-1)
    y = np.asarray(correct, dtype=bool).reshape(-1)
    edges = np.linspace(0.0, 1.0, bins + 1)
    idx = np.clip(np.searchsorted(edges, c, side="right") - 1, 0, bins - 1)
    rows = []
    for b in range(bins):
        m = idx == b
        if m.any():
            rows.append({"lo": float(edges[b]), "hi": float(edges[b + 1]), "n": int(m.sum()),
                         "mean_confidence": float(c[m].mean()), "accuracy": float(y[m].mean())})
    return rows


def expected_calibration_error(confidence, correct, bins: int = 10) -> float:
    """ECE: the sample-weighted mean of |accuracy - mean confidence| over the bins of
    :func:`reliability` (0 = calibrated)."""
    rows = reliability(confidence, correct, bins)
    n = sum(r["n"] for r in rows)
    if n == 0:
        return float("nan")
    return float(sum(r["n"] * abs(r["accuracy"] - r["mean_confidence"]) for r in rows) / n)


def fit_logistic(X, y, ridge: float = 1e-3, iterations: int = 50) -> np.ndarray:
    """Logistic regression ``P(y | x) = 1 / (1 + exp(-(w0 + w . x)))`` by Newton's method
    (iteratively reweighted least squares) with a small ridge on ``w`` (not on ``w0``).

    ``X`` (N, d) features, ``y`` (N,) bools. Returns ``(w0, w_1 .. w_d)`` (d + 1,). Used to
    calibrate the segmenter's confidences (``bench/segment.py --calibrate``).
    """
    X = np.asarray(X, dtype=float)
    y = np.asarray(y, dtype=float).reshape(-1)
    A = np.concatenate([np.ones((X.shape[0], 1)), X], axis=1)
    w = np.zeros(A.shape[1])
    reg = np.full(A.shape[1], ridge * X.shape[0])
    reg[0] = 0.0
    for _ in range(iterations):
        p = 1.0 / (1.0 + np.exp(-np.clip(A @ w, -700, 700)))
        g = A.T @ (p - y) + reg * w
        H = (A * (p * (1 - p))[:, None]).T @ A + np.diag(reg) + 1e-12 * np.eye(A.shape[1])
        step = np.linalg.solve(H, g)
        w -= step
        if np.abs(step).max() < 1e-10:
            break
    return w
