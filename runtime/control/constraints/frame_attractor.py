"""End-effector (frame) trajectory attractor: position and/or orientation, (4.22)-(4.27)."""
from __future__ import annotations

from ._frame import FrameTask
from ._gains import apply_gain, as_gain


class FrameAttractor(FrameTask):
    """``(ẍ − ẍ_d) + K_D (ẋ − ẋ_d) + K_P (x − x_d) = 0`` for a frame of the robot (4.22).

    With ``ẍ = J q̈ + J̇ q̇`` (4.24) this is ``A = J`` (4.26) and
    ``b = ẍ_d + K_D (ẋ_d − ẋ) + K_P (x_d − x) − J̇ q̇`` (4.27), using the rows of the
    world-aligned frame Jacobian that the mode selects. For orientation, ``x_d − x`` is the
    rotation vector ``log(R_d Rᵀ)`` and ``ẋ`` the angular velocity.

    Parameters
    ----------
    frame : str
        Frame name of the model (e.g. ``"panda_hand"``).
    kp, kd : float or array_like
        ``K_P`` [1/s²] and ``K_D`` [1/s]: scalar, (k,) diagonal or (k, k); k = 3 or 6.
    mode : {"position", "orientation", "pose"}
        Which rows: linear (3), angular (3) or both (6, linear first).
    """

    def __init__(self, frame: str, kp, kd, mode: str = "position"):
        super().__init__(frame, mode, "FrameAttractor")
        self.kp = as_gain(kp, self.k, "FrameAttractor.kp")
        self.kd = as_gain(kd, self.k, "FrameAttractor.kd")

    def compute(self, model, q, qd):
        """``A = J`` (k, nv) (4.26) and ``b`` (k,) (4.27) from the model's cached ``compute``."""
        J, xd, e, jdqd = self.kinematics(model, qd)  # ẋ = J q̇ (4.23)
        return J, self.xdd_d + apply_gain(self.kd, self.xd_d - xd) + apply_gain(self.kp, e) - jdqd  # (4.27)
