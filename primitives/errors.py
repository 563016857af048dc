"""The one error family of :mod:`motorik.primitives`."""

from __future__ import annotations


class PrimitiveError(ValueError):
    """Bad input to a primitive: a demonstration, a parameter, a file.

    The message names the argument/field (and sample, dimension or file) that is wrong and
    what was expected. ``motorik_error = True`` tells the CLI to print it as one line.
    """

    motorik_error = True
