"""The one error family of `motorik.robots`."""
from __future__ import annotations


class RobotError(ValueError):
    """A robot name, URDF file, frame or state that cannot be used.

    The message names the input (robot name, file path, frame or field) and what exists
    or was expected, e.g. ``unknown frame 'hand' of robot 'panda'; frames: ...``.
    """

    motorik_error = True
