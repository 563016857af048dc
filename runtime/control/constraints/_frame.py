"""Frame kinematics shared by the task-space constraints (rows, errors, velocities)."""
from __future__ import annotations

import numpy as np

from ..errors import ControlError
from ..so3 import log3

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
