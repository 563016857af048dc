"""Reading a command's JSON body: a field of the expected type, no unknown fields (errors name the verb and field)."""
from __future__ import annotations

from ..io.errors import WireError

__all__ = ["field", "only"]


def field(body: dict, name: str, kind, verb: str, *, required=True):
    if name not in body:
        if required:
            raise WireError(f"cmd/{verb}: field '{name}' is required")
        return None
    value = body[name]
    if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
        names = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
        raise WireError(f"cmd/{verb}: field '{name}' must be {names}, got {type(value).__name__}")
    return value


def only(body: dict, verb: str, *allowed: str) -> None:
    unknown = set(body) - set(allowed)
    if unknown:
        want = ", ".join(repr(a) for a in allowed) if allowed else "no fields"
        raise WireError(f"cmd/{verb}: unknown field(s) {sorted(map(str, unknown))}; expected {want}")
