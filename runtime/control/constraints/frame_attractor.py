"""End-effector (frame) trajectory attractor: position and/or orientation, (4.22)-(4.27)."""
from __future__ import annotations

import numpy as np

from ..errors import ControlError
from ._frame import check_frame, frame_error, mode_rows
from ._gains import apply_gain, as_gain, as_vector
from .base import Constraint


class FrameAttractor(Constraint):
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
        self.frame = frame
        self.mode = mode
        self.rows = mode_rows(mode, "FrameAttractor")
        k = self.rows.stop - self.rows.start
        self.k = k
        self.kp = as_gain(kp, k, "FrameAttractor.kp")
        self.kd = as_gain(kd, k, "FrameAttractor.kd")
        self.x_d = np.zeros(3)  # [m]
        self.R_d = np.eye(3)
        self.xd_d = np.zeros(k)  # [m/s, rad/s]
        self.xdd_d = np.zeros(k)  # [m/s², rad/s²]
        self.error = np.zeros(k)  # x_d − x of the last compute [m, rad]
        self._checked = None

    def set_target(self, position=None, rotation=None, velocity=0.0, acceleration=0.0, *, check: bool = True) -> None:
        """Desired position (3,) [m], rotation (3, 3), velocity (k,) and acceleration (k,).

        ``check=False`` is the tick's fast path: the arrays are taken as they are (float
        arrays of the right shapes, not modified afterwards by the caller, e.g. a DMP's
        fresh outputs); a NaN in them still shows up as a non-finite torque, which the
        runtime turns into a safe hold.
        """
        if not check:
            if position is not None:
                self.x_d = position
            if rotation is not None:
                self.R_d = rotation
            self.xd_d, self.xdd_d = velocity, acceleration
            return
        if position is not None:
            self.x_d = as_vector(position, 3, "FrameAttractor.position")
        if rotation is not None:
            R = np.array(rotation, dtype=float)
            if R.shape != (3, 3) or not np.all(np.isfinite(R)) or not np.allclose(R @ R.T, np.eye(3), atol=1e-6):
                raise ControlError("FrameAttractor.rotation: expected a (3, 3) rotation matrix")
            self.R_d = R
        self.xd_d = as_vector(velocity, self.k, "FrameAttractor.velocity")
        self.xdd_d = as_vector(acceleration, self.k, "FrameAttractor.acceleration")

    def compute(self, model, q, qd):
        """``A = J`` (k, nv) (4.26) and ``b`` (k,) (4.27) from the model's cached ``compute``."""
        if self._checked is not model:
            check_frame(model, self.frame, "FrameAttractor.frame")
            self._checked = model
        J = model.jacobian(self.frame)[self.rows]
        xd = J @ qd  # (4.23)
        e = self.error = frame_error(model, self.frame, self.mode, self.x_d, self.R_d)  # kept for the caller
        b = self.xdd_d + apply_gain(self.kd, self.xd_d - xd) + apply_gain(self.kp, e) - model.jdot_qd(self.frame)[self.rows]  # (4.27)
        return J, b
