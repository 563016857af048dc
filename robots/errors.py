"""The one error family of `motorik.robots`."""
from __future__ import annotations

from motorik.errors import MotorikError


class RobotError(MotorikError):
    """A robot name, URDF file, frame or state that cannot be used.

    The message names the input (robot name, file path, frame or field) and what exists
    or was expected, e.g. ``unknown frame 'hand' of robot 'panda'; frames: ...``.
    """
