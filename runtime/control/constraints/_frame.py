"""Frame kinematics shared by the task-space constraints: rows, errors, targets (`FrameTask`)."""
from __future__ import annotations

import numpy as np

from ..errors import ControlError
from ..so3 import log3
from ._gains import as_vector
from .base import Constraint

MODES = {"position": slice(0, 3), "orientation": slice(3, 6), "pose": slice(0, 6)}


def mode_rows(mode: str, who: str) -> slice:
    """Rows of the (6, nv) ``[linear; angular]`` Jacobian a mode constrains."""
    try:
        return MODES[mode]
    except KeyError:
        raise ControlError(f"{who}.mode: expected one of {', '.join(MODES)}, got {mode!r}") from None


def frame_error(model, frame: str, mode: str, x_d: np.ndarray, R_d: np.ndarray) -> np.ndarray:
    """Task error ``x_d − x`` (k,) from the model's cached kinematics [m, rad].

    For orientation the error is the world-frame rotation vector ``log(R_d Rᵀ)``: the
    rotation that takes the current frame to the desired one, the orientation analogue
    of ``x_d − x`` in (4.22)/(4.25).
    """
    if mode == "position":
        return x_d - model.position(frame)
    e_rot = log3(R_d @ model.rotation(frame).T)
    if mode == "orientation":
        return e_rot
    return np.concatenate((x_d - model.position(frame), e_rot))


def check_frame(model, frame: str, who: str) -> None:
    """ControlError naming the frames that exist, if ``frame`` is not one of the model's."""
    names = getattr(model, "frame_names", None)
    if names is not None and frame not in names:
        raise ControlError(f"{who}: unknown frame {frame!r}; frames: {', '.join(names)}")


class FrameTask(Constraint):
    """What every task on a frame shares: the rows its mode selects, its desired trajectory
    ``(x_d, R_d, ẋ_d, ẍ_d)`` and the frame's kinematics from the model's cached ``compute``.

    Subclasses (`FrameAttractor`, `Impedance`) turn `kinematics` into their ``(A, b)``.
    """

    def __init__(self, frame: str, mode: str, who: str):
        self.frame = frame
        self.mode = mode
        self.who = who
        self.rows = mode_rows(mode, who)
        k = self.k = self.rows.stop - self.rows.start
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
        who = self.who
        if position is not None:
            self.x_d = as_vector(position, 3, f"{who}.position")
        if rotation is not None:
            R = np.array(rotation, dtype=float)
            if R.shape != (3, 3) or not np.all(np.isfinite(R)) or not np.allclose(R @ R.T, np.eye(3), atol=1e-6):
                raise ControlError(f"{who}.rotation: expected a (3, 3) rotation matrix")
            self.R_d = R
        self.xd_d = as_vector(velocity, self.k, f"{who}.velocity")
        self.xdd_d = as_vector(acceleration, self.k, f"{who}.acceleration")

    def kinematics(self, model, qd):
        """``(J (k, nv), ẋ = J q̇ (k,), e = x_d − x (k,), J̇ q̇ (k,))`` of the frame at the cached state."""
        if self._checked is not model:
            check_frame(model, self.frame, f"{self.who}.frame")
            self._checked = model
        J = model.jacobian(self.frame)[self.rows]
        e = self.error = frame_error(model, self.frame, self.mode, self.x_d, self.R_d)
        return J, J @ qd, e, model.jdot_qd(self.frame)[self.rows]
