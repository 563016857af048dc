"""The one error family of :mod:`motorik.primitives`."""

from __future__ import annotations

from motorik.errors import MotorikError


class PrimitiveError(MotorikError):
    """Bad input to a primitive: a demonstration, a parameter, a file.

    The message names the argument/field (and sample, dimension or file) that is wrong and
    what was expected. The CLI prints it as one line.
    """
