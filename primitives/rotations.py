"""Rotations for orientation primitives: unit quaternions, rotation vectors, the SO(3) Jacobians.

Conventions: quaternions are ``(w, x, y, z)`` with ``w`` the scalar part (as pytransform3d
and movement_primitives); a rotation vector ``r`` (3,) [rad] is ``axis * angle`` and
``exp(r)`` its rotation. Every function takes one value or a stack of them: ``(..., 3)``,
``(..., 4)`` or ``(..., 3, 3)``, and returns the same leading shape.

The right Jacobian ``J_r`` of SO(3) relates the derivative of the exponential coordinates
``ρ`` of ``R = G exp(ρ)`` to the body angular velocity: ``Rᵀ Ṙ = [J_r(ρ) ρ̇]×``, with
``J_r(ρ) = I − a(θ) [ρ]× + b(θ) [ρ]×²``, ``a = (1 − cos θ)/θ²``, ``b = (θ − sin θ)/θ³``,
``θ = |ρ|`` (Chirikjian, "Stochastic Models, Information Theory, and Lie Groups", vol. 2,
2012; Solà, Deray & Atchuthan, "A micro Lie theory for state estimation in robotics", 2018).
Near ``θ = 0`` the coefficients come from their Taylor series (no cancellation).
"""
from __future__ import annotations

import warnings

import numpy as np

from .errors import PrimitiveError

__all__ = ["QuaternionWarning", "unit_quaternion", "quat_multiply", "quat_conjugate", "quat_from_rotvec",
           "rotvec_from_quat", "quat_from_matrix", "matrix_from_quat", "matrix_from_rotvec", "rotvec_from_matrix",
           "quat_rotate", "angle_between", "right_jacobian_apply", "right_jacobian_inv_apply", "right_jacobian_dot_apply",
           "QUAT_NORM_TOLERANCE"]

QUAT_NORM_TOLERANCE = 1e-2  # a quaternion whose norm is off by more than this is not taken for a rotation
_SILENT = 1e-9  # round-off: normalised without a word
_SERIES = 1e-2  # [rad] below this angle the Jacobian coefficients come from their Taylor series


class QuaternionWarning(UserWarning):
    """A quaternion that was close to unit norm and has been normalised."""


def unit_quaternion(q, name: str = "quaternion") -> np.ndarray:
    """``q`` (..., 4) as finite unit quaternions ``(w, x, y, z)``.

    A norm within ``QUAT_NORM_TOLERANCE`` of 1 is normalised (with a `QuaternionWarning`
    beyond round-off); anything else is a `PrimitiveError` naming ``name``, the entry and its
    norm, since it is not a rotation.
    """
    a = np.array(q, dtype=float)
    if a.ndim == 0 or a.shape[-1] != 4:
        raise PrimitiveError(f"{name}: expected a unit quaternion (w, x, y, z), 4 values per entry, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))[0]
        raise PrimitiveError(f"{name}: entry {tuple(int(i) for i in bad[:-1]) or ''} contains NaN or inf".replace(" ()", ""))
    norm = np.sqrt(np.sum(a * a, axis=-1))
    off = np.abs(norm - 1.0)
    worst = int(np.argmax(off)) if off.ndim else 0
    worst_off = float(off.reshape(-1)[worst]) if off.ndim else float(off)
    worst_norm = float(norm.reshape(-1)[worst]) if norm.ndim else float(norm)
    where = f" (entry {worst})" if a.ndim > 1 else ""
    if worst_off > QUAT_NORM_TOLERANCE:
        raise PrimitiveError(f"{name}{where}: norm {worst_norm:.6g} is not 1; expected a unit quaternion (w, x, y, z) "
                             f"(norm within {QUAT_NORM_TOLERANCE:g} of 1 is normalised)")
    if worst_off > _SILENT:
        warnings.warn(f"{name}{where}: quaternion norm {worst_norm:.9g}, normalised to 1", QuaternionWarning, stacklevel=2)
    return a / norm[..., None]


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p ⊗ q`` (..., 4)."""
    pw, px, py, pz = np.moveaxis(np.asarray(p, dtype=float), -1, 0)
    qw, qx, qy, qz = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack((pw * qw - px * qx - py * qy - pz * qz,
                     pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw), axis=-1)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """``q̄`` (..., 4): the inverse of a unit quaternion."""
    out = np.array(q, dtype=float)
    out[..., 1:] *= -1.0
    return out


def _half_angle_sinc(theta: np.ndarray) -> np.ndarray:
    """``sin(θ/2)/θ`` without 0/0."""
    small = theta < _SERIES
    t = np.where(small, 1.0, theta)
    return np.where(small, 0.5 - theta * theta / 48.0, np.sin(0.5 * t) / t)


def quat_from_rotvec(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (..., 4) of the rotation vector ``r`` (..., 3) [rad] (the exponential map)."""
    r = np.asarray(r, dtype=float)
    theta = np.sqrt(np.sum(r * r, axis=-1))
    w = np.cos(0.5 * theta)
    return np.concatenate((w[..., None], _half_angle_sinc(theta)[..., None] * r), axis=-1)


def rotvec_from_quat(q: np.ndarray, shortest: bool = True) -> np.ndarray:
    """Rotation vector (..., 3) of the unit quaternion ``q`` (..., 4) (the logarithm).

    ``shortest``: the angle is in ``[0, π]`` (``q`` and ``−q`` give the same vector); else the
    sign of ``q`` is kept and the angle is in ``[0, 2π)``, so that a sign-continuous
    quaternion path gives a continuous rotation-vector path (unwrapping a demonstration).
    """
    q = np.asarray(q, dtype=float)
    w = q[..., 0]
    v = q[..., 1:]
    if shortest:
        sign = np.where(w < 0.0, -1.0, 1.0)
        w = w * sign
        v = v * sign[..., None]
    s = np.sqrt(np.sum(v * v, axis=-1))
    angle = 2.0 * np.arctan2(s, w)
    small = s < 1e-12
    # angle / sin(angle/2): 2/w near the identity (w ≈ 1)
    scale = np.where(small, 2.0 / np.where(np.abs(w) > 0, w, 1.0), angle / np.where(small, 1.0, s))
    return scale[..., None] * v


def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (..., 3, 3) of the unit quaternion ``q`` (..., 4)."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack((np.stack((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)), -1),
                     np.stack((2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)), -1),
                     np.stack((2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)), -1)), -2)


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (..., 4) with ``w >= 0`` of the rotation matrix ``R`` (..., 3, 3) (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    tr = R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2]
    cands = np.stack((tr, R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]), axis=-1)
    k = np.argmax(cands, axis=-1)
    out = np.empty(R.shape[:-2] + (4,))
    # the largest of 4 w², 4 x², 4 y², 4 z² is computed directly; the others from off-diagonal sums
    for i in range(4):
        sel = k == i
        if not np.any(sel):
            continue
        Rs = R[sel]
        if i == 0:
            s = 2.0 * np.sqrt(1.0 + Rs[:, 0, 0] + Rs[:, 1, 1] + Rs[:, 2, 2])
            q = np.stack((0.25 * s, (Rs[:, 2, 1] - Rs[:, 1, 2]) / s, (Rs[:, 0, 2] - Rs[:, 2, 0]) / s,
                          (Rs[:, 1, 0] - Rs[:, 0, 1]) / s), -1)
        elif i == 1:
            s = 2.0 * np.sqrt(1.0 + Rs[:, 0, 0] - Rs[:, 1, 1] - Rs[:, 2, 2])
            q = np.stack(((Rs[:, 2, 1] - Rs[:, 1, 2]) / s, 0.25 * s, (Rs[:, 0, 1] + Rs[:, 1, 0]) / s,
                          (Rs[:, 0, 2] + Rs[:, 2, 0]) / s), -1)
        elif i == 2:
            s = 2.0 * np.sqrt(1.0 + Rs[:, 1, 1] - Rs[:, 0, 0] - Rs[:, 2, 2])
            q = np.stack(((Rs[:, 0, 2] - Rs[:, 2, 0]) / s, (Rs[:, 0, 1] + Rs[:, 1, 0]) / s, 0.25 * s,
                          (Rs[:, 1, 2] + Rs[:, 2, 1]) / s), -1)
        else:
            s = 2.0 * np.sqrt(1.0 + Rs[:, 2, 2] - Rs[:, 0, 0] - Rs[:, 1, 1])
            q = np.stack(((Rs[:, 1, 0] - Rs[:, 0, 1]) / s, (Rs[:, 0, 2] + Rs[:, 2, 0]) / s,
                          (Rs[:, 1, 2] + Rs[:, 2, 1]) / s, 0.25 * s), -1)
        out[sel] = q
    out *= np.where(out[..., :1] < 0.0, -1.0, 1.0)
    return out / np.sqrt(np.sum(out * out, axis=-1, keepdims=True))


def matrix_from_rotvec(r: np.ndarray) -> np.ndarray:
    """Rotation matrix (..., 3, 3) of the rotation vector ``r`` (..., 3) (Rodrigues)."""
    return matrix_from_quat(quat_from_rotvec(r))


def rotvec_from_matrix(R: np.ndarray) -> np.ndarray:
    """Rotation vector (..., 3) with angle in ``[0, π]`` of the rotation matrix ``R`` (..., 3, 3)."""
    return rotvec_from_quat(quat_from_matrix(R))


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R(q) v`` (..., 3) for unit quaternions ``q`` (..., 4) and vectors ``v`` (..., 3)."""
    q = np.asarray(q, dtype=float)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


# -- the right Jacobian of SO(3) and its derivatives --------------------------------------------
def _coefficients(theta: np.ndarray):
    """``a, b`` of ``J_r`` and ``a'(θ)/θ, b'(θ)/θ`` (for ``J̇_r``), each (...,)."""
    t2 = theta * theta
    small = theta < _SERIES
    t = np.where(small, 1.0, theta)
    s, c = np.sin(t), np.cos(t)
    a = np.where(small, 0.5 - t2 / 24.0 + t2 * t2 / 720.0, (1.0 - c) / (t * t))
    b = np.where(small, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0, (t - s) / (t * t * t))
    da = np.where(small, -1.0 / 12.0 + t2 / 180.0 - t2 * t2 / 6720.0, (t * s - 2.0 * (1.0 - c)) / t**4)
    db = np.where(small, -1.0 / 60.0 + t2 / 1260.0 - t2 * t2 / 60480.0, ((1.0 - c) * t - 3.0 * (t - s)) / t**5)
    return a, b, da, db


def right_jacobian_apply(rho: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``J_r(ρ) v`` (..., 3): the body angular velocity of ``G exp(ρ)`` for ``ρ̇ = v``."""
    rho = np.asarray(rho, dtype=float)
    theta = np.sqrt(np.sum(rho * rho, axis=-1))
    a, b, _, _ = _coefficients(theta)
    rv = np.cross(rho, v)
    return v - a[..., None] * rv + b[..., None] * np.cross(rho, rv)


def right_jacobian_inv_apply(rho: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``J_r(ρ)⁻¹ w`` (..., 3): ``ρ̇`` for the body angular velocity ``w`` (defined for ``|ρ| < 2π``).

    ``J_r⁻¹ = I + ½ [ρ]× + c(θ) [ρ]×²``, ``c = (1 − (θ/2) cot(θ/2)) / θ²`` (smooth through θ = π).
    """
    rho = np.asarray(rho, dtype=float)
    theta = np.sqrt(np.sum(rho * rho, axis=-1))
    small = theta < _SERIES
    t = np.where(small, 1.0, theta)
    t2 = theta * theta
    c = np.where(small, 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0,
                 (1.0 - 0.5 * t * np.cos(0.5 * t) / np.sin(0.5 * t)) / (t * t))
    rw = np.cross(rho, w)
    return w + 0.5 * rw + c[..., None] * np.cross(rho, rw)


def right_jacobian_dot_apply(rho: np.ndarray, rhod: np.ndarray) -> np.ndarray:
    """``(d/dt J_r(ρ)) ρ̇`` (..., 3), so that the body angular acceleration is ``J_r ρ̈ + J̇_r ρ̇``.

    With ``[ρ̇]× ρ̇ = 0``: ``J̇_r ρ̇ = −ȧ (ρ × ρ̇) + ḃ ρ × (ρ × ρ̇) + b ρ̇ × (ρ × ρ̇)``, where
    ``ȧ = (a'(θ)/θ)(ρ·ρ̇)`` and ``ḃ = (b'(θ)/θ)(ρ·ρ̇)``.
    """
    rho = np.asarray(rho, dtype=float)
    theta = np.sqrt(np.sum(rho * rho, axis=-1))
    _, b, da, db = _coefficients(theta)
    dot = np.sum(rho * rhod, axis=-1)
    rr = np.cross(rho, rhod)
    return (-(da * dot)[..., None] * rr + (db * dot)[..., None] * np.cross(rho, rr)
            + b[..., None] * np.cross(rhod, rr))


def angle_between(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotation angle (...,) [rad] in ``[0, π]`` from ``p`` to ``q`` (unit quaternions).

    From the relative quaternion ``p̄ ⊗ q`` as ``2 atan2(|v|, |w|)``: accurate for tiny angles
    too (``arccos`` of ``p · q`` loses half the digits there)."""
    r = quat_multiply(quat_conjugate(p), q)
    return 2.0 * np.arctan2(np.sqrt(np.sum(r[..., 1:] ** 2, axis=-1)), np.abs(r[..., 0]))

