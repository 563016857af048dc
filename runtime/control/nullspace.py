"""Null-space laws: the joint-space law ``u1`` the Gauss solver lets act below every task (Thm 16).

Two laws, selectable by name (`NULL_SPACE_LAWS`, `null_space_law`):

``"proposal"`` — `PostureLaw`, Sec. 4.4: ``u1 = M (K_P0 (q_rest − q) − K_D0 q̇) + C q̇ + G``.
    The solver projects it with the metric's own projector: with an exact model the joint
    accelerations become ``q̈ = J_G# (ẍ* − J̇ q̇) + N_G (K_P0 e − K_D0 q̇)``, where
    ``N_G = I − G⁻¹Jᵀ(J G⁻¹ Jᵀ)⁻¹ J`` is the ``G``-orthogonal projector onto the null space of
    the task rows and ``G = M N M`` (``G = I`` for ``N = M⁻²``, ``M`` for ``N = M⁻¹``, ``M²`` for
    ``N = I``). Only for ``N = M⁻²`` is ``N_G`` symmetric in the metric of the PD itself:
    there the null-space PD dissipates ``½|q̇|²``; for ``N = I`` the strongly oblique ``N_{M²}``
    makes the projected PD non-dissipative and the redundant joints of the Panda run away
    on the figure-eight (134 rad/s).

``"passive"`` — `PassivePostureLaw`, minimum-norm null-space PD: the PD is projected onto
    the null space of the stacked task rows ``A`` *before* the solver sees it, with the
    minimum-norm (Euclidean) projector ``N_E = I − A⁺ A``:
    ``u1 = M N_E (K_P0 (q_rest − q) − K_D0 q̇) + C q̇ + G``. Every metric's projector leaves a
    null-space acceleration alone (``N_G N_E = N_E``, both project onto the null space of
    ``A``), so the law's acceleration is ``N_E (K_P0 e − K_D0 q̇)`` under *every* metric: on
    the null-space velocity ``v = N_E q̇`` (the joint velocity the task does not explain by
    minimum-norm inverse kinematics, ``q̇ − A⁺ A q̇``) it is the PD ``−K_D0 v + K_P0 N_E e``,
    which dissipates ``½|v|²`` whatever ``N`` is. The metric reaches the null space only
    through the bounded drift ``N_E J_G# (ẍ* − J̇ q̇)`` of the task term itself. For
    ``N = M⁻²`` both laws give the same command.

Both live in the tick: called once per control step after ``model.compute(q, qd)``.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from .constraints.posture import PostureLaw
from .errors import ControlError

__all__ = ["NULL_SPACE_LAWS", "PassivePostureLaw", "PostureLaw", "null_space_law", "stacked_rows"]


def stacked_rows(levels) -> np.ndarray:
    """The rows ``A`` (k, nv) of every constraint of every level, stacked (k = 0: none)."""
    rows = [A for level in levels for A, _ in ([level] if isinstance(level, tuple) else level)]
    if not rows:
        return np.zeros((0, 0))
    return rows[0] if len(rows) == 1 else np.concatenate(rows)


class PassivePostureLaw(PostureLaw):
    """The minimum-norm null-space PD to a rest posture, passive under every metric (module docstring).

    ``u0 = M N_E (K_P0 (q_rest − q) − K_D0 q̇)``, ``N_E = I − A⁺ A`` for the stacked task rows
    ``A`` (k, nv) of this tick, and ``u1 = u0 + C q̇ + G``.

    Parameters
    ----------
    q_rest : (nv,) rest posture [rad].
    kp, kd : float or (nv,) ``K_P0`` [1/s²], ``K_D0`` [1/s].
    rank_tol : float
        Singular values of ``A`` below ``rank_tol * σ_max`` count as zero (as the solver's).
    """

    def __init__(self, q_rest, kp, kd, rank_tol: float = 1e-10):
        super().__init__(q_rest, kp, kd)
        self.rank_tol = float(rank_tol)

    def projector(self, A: np.ndarray) -> np.ndarray:
        """``N_E = I − A⁺ A`` (nv, nv) for rows ``A`` (k, nv); the identity when there are none."""
        n = len(self.q_rest)
        if A.size == 0:
            return np.eye(n)
        if A.shape[1] != n:
            raise ControlError(f"PassivePostureLaw: task rows must have {n} columns, got {A.shape}")
        _, s, vt, info = lapack.dgesdd(A, compute_uv=1, full_matrices=0)
        if info != 0:
            raise ControlError(f"PassivePostureLaw: SVD of the task rows did not converge (info {info})")
        r = int(np.count_nonzero(s > self.rank_tol * s[0])) if s.size and s[0] > 0 else 0
        V = vt[:r]
        return np.eye(n) - V.T @ V

    def u0(self, model, q, qd, A=None) -> np.ndarray:
        """``M N_E (K_P0 (q_rest − q) − K_D0 q̇)`` (nv,) [N m] for the task rows ``A`` (k, nv)."""
        a0 = self._pd(q, qd)
        if A is not None and A.size:
            a0 = self.projector(A) @ a0
        return model.M @ a0

    def u1(self, model, q, qd, A=None) -> np.ndarray:
        """``u0 + C q̇ + G`` (nv,) [N m]; ``A`` the stacked rows of this tick's tasks (`stacked_rows`)."""
        return self.u0(model, q, qd, A) + model.h


NULL_SPACE_LAWS = {"proposal": PostureLaw, "passive": PassivePostureLaw}


def null_space_law(name: str, q_rest, kp, kd):
    """The null-space law ``name`` ("proposal" or "passive") with rest posture and gains."""
    try:
        cls = NULL_SPACE_LAWS[name]
    except KeyError:
        raise ControlError(f"null-space law {name!r} unknown; expected one of {', '.join(NULL_SPACE_LAWS)}") from None
    return cls(q_rest, kp, kd)
