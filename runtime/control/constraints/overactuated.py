"""Over-actuated (muscle-like) plants: the actuation map ``D`` of (4.18)-(4.19)."""
from __future__ import annotations

import numpy as np

from ..errors import ControlError


class ActuationMap:
    """``D u = M q̈ + C q̇ + G`` (4.18): ``m`` actuators drive ``nv`` joints through ``D`` (nv, m).

    Pass it to the solver (``GaussSolver(nv, "I", actuation=D)`` or ``gauss_solve(...,
    actuation=D)``); a joint attractor then yields (4.21), ``u = D⁺ M (q̈_d + K_D (q̇_d − q̇)
    + K_P (q_d − q)) + D⁺ (C + G)`` for ``N = I`` (the printed (4.21) repeats the ``− K_P``
    sign typo of (4.16)). The proposal's route via ``M̃ = D⁺ M`` in (4.20) is not a square
    system; the solver instead minimises ``uᵀ N u`` subject to ``A M⁻¹ (D u + F) = b``
    directly, which gives (4.21) because ``(M⁻¹ D)⁺ = D⁺ M`` for a full-row-rank ``D``.

    Parameters
    ----------
    D : array_like, shape (nv, m)
        Actuation map [m] (lever arms), full row rank.
    """

    def __init__(self, D):
        D = np.array(D, dtype=float)
        if D.ndim != 2 or D.shape[1] < D.shape[0] or not np.all(np.isfinite(D)):
            raise ControlError(f"ActuationMap.D: expected a finite (nv, m) array with m >= nv, got shape {D.shape}")
        if np.linalg.matrix_rank(D) < D.shape[0]:
            raise ControlError("ActuationMap.D: must have full row rank (every joint actuated)")
        self.D = D
        self.nv, self.m = D.shape

    @classmethod
    def antagonistic(cls, lever_arms) -> "ActuationMap":
        """One agonist-antagonist pair per joint, (4.19): row i is ``−l_i`` (actuator 2i), ``+l_i`` (2i+1)."""
        l = np.asarray(lever_arms, dtype=float).ravel()
        if len(l) == 0 or not np.all(np.isfinite(l)) or np.any(l == 0):
            raise ControlError(f"ActuationMap.antagonistic: lever arms must be finite and non-zero, got {lever_arms!r}")
        n = len(l)
        D = np.zeros((n, 2 * n))
        D[np.arange(n), 2 * np.arange(n)] = -l
        D[np.arange(n), 2 * np.arange(n) + 1] = l
        return cls(D)

    def joint_torques(self, u) -> np.ndarray:
        """``D u`` (nv,) [N m] for actuator forces ``u`` (m,) [N]."""
        return self.D @ np.asarray(u, dtype=float)
