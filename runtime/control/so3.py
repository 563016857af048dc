"""Rotations as rotation vectors: ``exp3`` / ``log3`` (Rodrigues), for orientation targets and errors."""
from __future__ import annotations

import math

import numpy as np


def log3(R: np.ndarray) -> np.ndarray:
    """Rotation vector ``ω θ`` of a rotation matrix ``R`` (3, 3), i.e. ``R = exp([ω θ]×)``, (3,) [rad].

    Accurate near θ = 0 (first-order series) and near θ = π (from the symmetric part).
    """
    cos = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    cos = min(1.0, max(-1.0, cos))
    axis = np.array((R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]))  # 2 sin(θ) ω
    theta = math.acos(cos)
    if theta < 1e-6:
        return 0.5 * axis  # sin θ ≈ θ
    if math.pi - theta > 1e-4:
        return (theta / (2.0 * math.sin(theta))) * axis
    # near π the antisymmetric part vanishes: the axis comes from the symmetric part,
    # (R + Rᵀ)/2 = cos θ I + (1 − cos θ) ω ωᵀ
    B = (0.5 * (R + R.T) - cos * np.eye(3)) / (1.0 - cos)
    i = int(np.argmax(np.diag(B)))
    w = B[:, i] / math.sqrt(max(B[i, i], 1e-300))
    if w @ axis < 0:
        w = -w
    return theta * w


def exp3(r: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of the rotation vector ``r`` (3,) [rad] (Rodrigues)."""
    theta = float(np.sqrt(r @ r))
    K = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    if theta < 1e-12:
        return np.eye(3) + K
    K /= theta
    return np.eye(3) + np.sin(theta) * K + (1.0 - np.cos(theta)) * (K @ K)
