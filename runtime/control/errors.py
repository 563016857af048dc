"""The error family of the control room: solver inputs, constraint parameters, binding a skill to a robot."""
from __future__ import annotations

from motorik.errors import MotorikError

__all__ = ["ControlError", "RuntimeSetupError"]


class ControlError(MotorikError):
    """A controller input that cannot be used: names the input (``M``, ``F``, ``u1``,
    ``levels[k][i].A``, a gain, a limit, ...) and what was expected."""


class RuntimeSetupError(MotorikError):
    """A skill that cannot run on a robot (unknown frame, joint index, DOF mismatch), or a bad
    runtime option. The message names the skill file/field and what the robot has."""
