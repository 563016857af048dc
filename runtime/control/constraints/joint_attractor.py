"""Joint-space trajectory attractor, (4.14)-(4.16)."""
from __future__ import annotations

import numpy as np

from ..errors import ControlError
from ._gains import apply_gain, as_gain, as_vector
from .base import Constraint


class JointAttractor(Constraint):
    """``(q̈ − q̈_d) + K_D (q̇ − q̇_d) + K_P (q − q_d) = 0`` on some or all joints (4.14).

    ``A = S`` (the selection of ``joints``; ``I`` for all joints, 4.15) and
    ``b = q̈_d + K_D (q̇_d − q̇) + K_P (q_d − q)`` (4.16; the proposal prints ``− K_P`` in
    (4.16), a sign typo: (4.14) and the controller (4.17) it yields have ``+ K_P``).
    Under any metric the solver then returns the inverse-dynamics law (4.17).

    Parameters
    ----------
    nv : int
        Number of joints of the model.
    kp : float or array_like
        Stiffness ``K_P`` [1/s²]: scalar, (k,) diagonal or (k, k).
    kd : float or array_like
        Damping ``K_D`` [1/s], same forms.
    joints : sequence of int, optional
        Indices of the constrained joints (default: all).
    """

    def __init__(self, nv: int, kp, kd, joints=None):
        self.nv = int(nv)
        idx = np.arange(self.nv) if joints is None else np.asarray(joints, dtype=int)
        if idx.ndim != 1 or len(idx) == 0 or idx.min() < 0 or idx.max() >= self.nv or len(set(idx.tolist())) != len(idx):
            raise ControlError(f"JointAttractor.joints: expected distinct indices in [0, {self.nv}), got {joints!r}")
        self.joints = idx
        k = len(idx)
        self.kp = as_gain(kp, k, "JointAttractor.kp")
        self.kd = as_gain(kd, k, "JointAttractor.kd")
        self._A = np.eye(self.nv)[idx]  # (4.15): A = I restricted to the selected joints
        self.q_d = np.zeros(k)  # [rad]
        self.qd_d = np.zeros(k)  # [rad/s]
        self.qdd_d = np.zeros(k)  # [rad/s²]
        self.error = np.zeros(k)  # q_d − q of the last compute [rad]

    def set_target(self, q_d, qd_d=0.0, qdd_d=0.0, *, check: bool = True) -> None:
        """Desired joint position (k,) [rad], velocity [rad/s], acceleration [rad/s²].

        ``check=False`` is the tick's fast path: (k,) float arrays taken as they are.
        """
        if not check:
            self.q_d, self.qd_d, self.qdd_d = q_d, qd_d, qdd_d
            return
        k = len(self.joints)
        self.q_d = as_vector(q_d, k, "JointAttractor.q_d")
        self.qd_d = as_vector(qd_d, k, "JointAttractor.qd_d")
        self.qdd_d = as_vector(qdd_d, k, "JointAttractor.qdd_d")

    def compute(self, model, q, qd):
        """``A`` (k, nv), ``b`` (k,) of (4.15)-(4.16) at the state ``(q, qd)``."""
        j = self.joints
        e = self.error = self.q_d - q[j]  # kept for the caller
        b = self.qdd_d + apply_gain(self.kd, self.qd_d - qd[j]) + apply_gain(self.kp, e)  # (4.16)
        return self._A, b
