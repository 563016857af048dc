"""motorik.errors: the one root of every error a user can cause.

Each package keeps its own family (``PrimitiveError``, ``RobotError``, ``LearnerError``,
``SkillError``, ``ControlError``, ``WireError``, ...), and every family derives from
`MotorikError`. The CLI, the daemon's replies and the tests branch on ``isinstance(exc,
MotorikError)``: such an error is the user's (bad input), anything else is a bug and
surfaces as one.

A `MotorikError` prints as one located line. Where a caller would branch on *where* or
*what*, the error carries it as typed fields rather than only inside its text:

``file``, ``line``, ``column``  the source location (1-based), when there is one;
``field``                        the argument / key / YAML path that is wrong;
``joint``                        the joint (name or index) a limit or state concerns;
``value``                        the offending value (kept short: never file contents);
``expected``                     what would have been accepted.

This module imports nothing from motorik: every package may import it.
"""
from __future__ import annotations

from typing import Any

__all__ = ["MotorikError"]


class MotorikError(ValueError):
    """Bad input of any kind (a ``ValueError``, so ``except ValueError`` keeps working).

    Parameters
    ----------
    message : str
        The whole located line, e.g. ``skills/x.yaml:3:5: unknown key 'gian'``.
    file, line, column, field, joint, value, expected : optional
        Typed copies of what the message names (see the module docstring).
    """

    def __init__(self, message: str = "", *, file: str | None = None, line: int | None = None,
                 column: int | None = None, field: str | None = None, joint: Any = None, value: Any = None,
                 expected: str | None = None):
        super().__init__(message)
        self.file = file
        self.line = line
        self.column = column
        self.field = field
        self.joint = joint
        self.value = value
        self.expected = expected
