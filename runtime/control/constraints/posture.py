"""Joint-space stabilization: PD to a rest posture in the null space (Sec. 4.4, Theorem 16)."""
from __future__ import annotations

import numpy as np

from ._gains import apply_gain, as_gain, as_vector


class PostureLaw:
    """``u0 = M (K_P0 (q_rest − q) − K_D0 q̇)`` and ``u1 = u0 + C + G`` (Sec. 4.4).

    Not a constraint: the joint-space law ``u1`` the solver lets act in the null space of
    all levels (Theorem 16). Called once per tick after ``model.compute(q, qd)``.

    Parameters
    ----------
    q_rest : array_like, shape (nv,)
        Rest posture [rad].
    kp, kd : float or array_like
        ``K_P0`` [1/s²], ``K_D0`` [1/s].
    """

    def __init__(self, q_rest, kp, kd):
        self.q_rest = as_vector(q_rest, len(np.ravel(q_rest)), "PostureLaw.q_rest")
        n = len(self.q_rest)
        self.kp = as_gain(kp, n, "PostureLaw.kp")
        self.kd = as_gain(kd, n, "PostureLaw.kd")

    def _pd(self, q, qd) -> np.ndarray:
        """``K_P0 (q_rest − q) − K_D0 q̇`` (nv,) [rad/s²]."""
        return apply_gain(self.kp, self.q_rest - q) - apply_gain(self.kd, qd)

    def u0(self, model, q, qd, A=None) -> np.ndarray:
        """``M (K_P0 (q_rest − q) − K_D0 q̇)`` (nv,) [N m]. ``A`` (the task rows) is not used: the
        solver projects this law with the metric's own projector (see runtime/control/nullspace.py)."""
        return model.M @ self._pd(q, qd)

    def u1(self, model, q, qd, A=None) -> np.ndarray:
        """``u0 + C q̇ + G`` (nv,) [N m]: the Sec. 4.4 joint-space law with compensation."""
        return self.u0(model, q, qd) + model.h
