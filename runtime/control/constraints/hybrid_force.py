"""Hybrid position/force control: a motion constraint plus a force in its null space, (4.37)-(4.40)."""
from __future__ import annotations

import numpy as np

from ..errors import ControlError
from ._frame import check_frame
from ._gains import as_vector
from .base import Constraint


class HybridForce(Constraint):
    """A holonomic contact constraint ``Φ(q) = S (x(q) − x_s) = 0`` and a desired force ``F_d``.

    The constraint in acceleration form is ``A_Φ q̈ = b_Φ`` (4.37) with ``A_Φ = J_Φ = S J``
    and ``b_Φ = −J̇_Φ q̇`` (scleronomic, holonomic case after (4.37)); ``kp``/``kd`` add the
    attractor (4.9) ``Φ̈ + kd Φ̇ + kp Φ = 0`` against drift (0 = the proposal's form). The
    force enters through the joint-space law ``u1 = C + G + J_Φᵀ F_d`` (4.38), see
    ``joint_law``; the solver then returns (4.39), whose expanded form is (4.40).

    Parameters
    ----------
    frame : str
        Frame in contact.
    axes : array_like, shape (k, 3)
        World directions (rows of ``S``) of the constrained motion / exerted force.
    force : array_like, shape (k,)
        Desired force ``F_d`` along ``axes`` [N].
    surface : array_like, shape (3,), optional
        A point ``x_s`` of the constraint surface [m] (needed only with ``kp > 0``).
    kp, kd : float
        Drift stabilization gains [1/s², 1/s].
    """

    def __init__(self, frame: str, axes, force, surface=None, kp: float = 0.0, kd: float = 0.0):
        self.frame = frame
        S = np.atleast_2d(np.asarray(axes, dtype=float))
        if S.ndim != 2 or S.shape[1] != 3 or not np.all(np.isfinite(S)) or np.linalg.matrix_rank(S) < S.shape[0]:
            raise ControlError(f"HybridForce.axes: expected (k, 3) independent world directions, got {np.shape(axes)}")
        self.S = S
        self.k = S.shape[0]
        self.F_d = as_vector(force, self.k, "HybridForce.force")
        self.x_s = np.zeros(3) if surface is None else as_vector(surface, 3, "HybridForce.surface")
        self.kp = float(kp)
        self.kd = float(kd)
        self._checked = None

    def set_force(self, force) -> None:
        """Desired force ``F_d`` (k,) [N] along ``axes``."""
        self.F_d = as_vector(force, self.k, "HybridForce.force")

    def constraint_jacobian(self, model) -> np.ndarray:
        """``J_Φ = S J_lin`` (k, nv) from the cached model terms."""
        if self._checked is not model:
            check_frame(model, self.frame, "HybridForce.frame")
            self._checked = model
        return self.S @ model.jacobian(self.frame)[:3]

    def compute(self, model, q, qd):
        """``A_Φ = J_Φ`` (k, nv), ``b_Φ = −J̇_Φ q̇ − kd Φ̇ − kp Φ`` (k,) (4.37)."""
        JP = self.constraint_jacobian(model)
        b = -(self.S @ model.jdot_qd(self.frame)[:3])
        if self.kd:
            b -= self.kd * (JP @ qd)
        if self.kp:
            b -= self.kp * (self.S @ (model.position(self.frame) - self.x_s))
        return JP, b

    def joint_law(self, model, u0=None) -> np.ndarray:
        """``u1 = C + G + J_Φᵀ F_d`` (4.38) (+ ``u0`` if given), shape (nv,) [N m]."""
        u1 = model.h + self.constraint_jacobian(model).T @ self.F_d
        return u1 if u0 is None else u1 + u0
