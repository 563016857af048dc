"""The error family of the runtime's I/O: wire payloads, endpoints, keys, log files, commands."""
from __future__ import annotations

from motorik.errors import MotorikError

__all__ = ["WireError", "CommandError"]


class WireError(MotorikError):
    """Bad input on the wire or on disk: a payload, an endpoint, a key, a log file.

    The message names the field (or file/key) and what was expected; ``code`` is the
    error reply's code on the wire.
    """

    def __init__(self, message: str, *, code: str = "bad_request", **fields):
        super().__init__(message, **fields)
        self.code = code


class CommandError(WireError):
    """A command got an error reply ``{code, message}`` (or no reply: code ``timeout``)."""
