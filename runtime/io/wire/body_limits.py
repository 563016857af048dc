"""Command bodies bounded by structure as well as bytes: what a query may make a process build.

A byte limit alone lets a 3.8 MB body carry 330 000 keys (or a 1.9 M-element list), and
every one of them became a Python object that the service then walked, in the tick's
process (the loop fell from ~960 to 315 Hz per such query). So a body is bounded twice, in
the process that receives it (the I/O process of a daemon), before it goes anywhere:

- bytes, before it is decoded, per verb: a ``load`` carries skill text and may use
  `rpc.BODY_BYTES`; every other verb's body is a few fields (`CONTROL_BODY_BYTES`);
- strings, before decoding, by counting quotes (`check_raw`: C speed, never wrong);
- structure, after decoding, in one walk that stops at the first excess (so its cost is
  bounded by the limits, not by the body): nesting depth, items per object or list, items
  in all, the length of a key or of a string other than a load's text, the size of a number.

Every refusal is a `WireError` with code ``too_large`` naming the field path, the value
found and the limit's name (``motorik.runtime.io.wire.body_limits.<NAME> = <value>``).
"""
from __future__ import annotations

import math

from ..errors import WireError

__all__ = ["check_raw", "CONTROL_BODY_BYTES", "MAX_DEPTH", "MAX_ITEMS", "MAX_TOTAL_ITEMS", "MAX_KEY_CHARS", "MAX_STRING_CHARS",
           "MAX_INT", "TEXT_FIELDS", "body_bytes_limit", "check_structure"]

CONTROL_BODY_BYTES = 64 << 10  # [B] a body of any verb but load (a goal vector is ~200 B)
MAX_DEPTH = 4  # objects/lists nested in the body (a set's goal list is depth 2)
MAX_ITEMS = 256  # keys of one object, elements of one list
MAX_TOTAL_ITEMS = 1024  # keys and elements in the whole body
MAX_KEY_CHARS = 256
MAX_STRING_CHARS = 4096  # a string value (a path, a name); the text fields below excepted
MAX_INT = 2 ** 53  # |integer| (beyond it a float would not hold it exactly)
TEXT_FIELDS = {"load": frozenset({"yaml"})}  # top-level string fields bounded by the byte limit only


def _limit(name: str) -> str:
    return f"motorik.runtime.io.wire.body_limits.{name} = {globals()[name]}"


def body_bytes_limit(verb: str, load_bytes: int) -> int:
    """The byte limit of a `verb`'s body: `load_bytes` for ``load``, `CONTROL_BODY_BYTES` else."""
    return load_bytes if verb == "load" else min(CONTROL_BODY_BYTES, load_bytes)


def check_raw(raw: bytes, what: str) -> None:
    """Refuse, before decoding, a body that certainly holds more than a body within
    `MAX_TOTAL_ITEMS` can: decoding the campaign's 330 000 keys took the I/O process
    80-470 ms and its 1.9 M-element list 40-70 ms, holding the GIL that every other client's
    status needs; counting here costs 1-10 ms for 4 MB, at C speed. Two bounds, neither ever refusing a
    body the structure allows:

    - strings: a quote is a delimiter unless escaped, and ``count('"') - count('\\"')`` never
      exceeds the delimiters (an escaped backslash before a closing quote only lowers it); a
      body within the limits holds at most a key and a string value per item;
    - separators outside strings: every ``,`` separates two items of one container and every
      ``[``/``{`` opens a container that is itself an item, so a body within the limits has at
      most ``2 MAX_TOTAL_ITEMS + 1`` of them. All of them are counted first; only when that
      count is over the bound are the ones inside string literals (a load's skill text has
      many) left out: with every escape pair (``\\\\``, ``\\"``) blanked, the quotes left
      are the delimiters, and the even pieces between them are outside strings (at most
      ``4 (2 MAX_TOTAL_ITEMS + 1)`` delimiters pass the first bound: an opening quote never
      follows a backslash, so at most half of them are the ones it did not count).
    """
    strings_at_least = (raw.count(b'"') - raw.count(b'\\"')) // 2
    if strings_at_least > 2 * MAX_TOTAL_ITEMS + 1:
        raise WireError(f"{what}: body: at least {strings_at_least} strings, over what "
                        f"{_limit('MAX_TOTAL_ITEMS')} keys and elements can hold", code="too_large")
    bound = 2 * MAX_TOTAL_ITEMS + 1
    separators = raw.count(b",") + raw.count(b"[") + raw.count(b"{")
    if separators <= bound:
        return
    outside = raw.replace(b"\\\\", b"__").replace(b'\\"', b"__").split(b'"')[0::2]
    separators = sum(p.count(b",") + p.count(b"[") + p.count(b"{") for p in outside)
    if separators > bound:
        raise WireError(f"{what}: body: {separators} separators outside strings, over what "
                        f"{_limit('MAX_TOTAL_ITEMS')} keys and elements can hold", code="too_large")


def check_structure(body, verb: str, what: str) -> None:
    """Raise `WireError` (code ``too_large``) if the decoded `body` of `verb` exceeds a
    structural limit; `what` prefixes the message (e.g. the query's key). Iterative: no
    recursion limit can be reached, and it stops at the first excess."""
    text_fields = TEXT_FIELDS.get(verb, frozenset())
    total = 0
    stack = [(body, "body", 0, False)]  # (value, field path, depth, a text field)
    while stack:
        value, path, depth, text = stack.pop()
        if isinstance(value, (dict, list)):
            if depth >= MAX_DEPTH:
                raise WireError(f"{what}: {path}: nested {depth + 1} deep, over the limit ({_limit('MAX_DEPTH')})",
                                code="too_large")
            n = len(value)
            kind = "keys" if isinstance(value, dict) else "elements"
            if n > MAX_ITEMS:
                raise WireError(f"{what}: {path}: {n} {kind}, over the limit ({_limit('MAX_ITEMS')})", code="too_large")
            total += n
            if total > MAX_TOTAL_ITEMS:
                raise WireError(f"{what}: {path}: more than {MAX_TOTAL_ITEMS} keys and elements in the body "
                                f"({_limit('MAX_TOTAL_ITEMS')})", code="too_large")
            if isinstance(value, dict):
                for k, v in value.items():
                    if len(k) > MAX_KEY_CHARS:
                        raise WireError(f"{what}: {path}: a key of {len(k)} characters, over the limit "
                                        f"({_limit('MAX_KEY_CHARS')})", code="too_large")
                    stack.append((v, f"{path}.{k}" if path != "body" else f"field '{k}'", depth + 1,
                                  depth == 0 and k in text_fields))
            else:
                stack.extend((v, f"{path}[{i}]", depth + 1, False) for i, v in enumerate(value))
        elif isinstance(value, str):
            if len(value) > MAX_STRING_CHARS and not text:
                raise WireError(f"{what}: {path}: a string of {len(value)} characters, over the limit "
                                f"({_limit('MAX_STRING_CHARS')})", code="too_large")
        elif isinstance(value, bool) or value is None:
            pass
        elif isinstance(value, int):
            if abs(value) > MAX_INT:
                raise WireError(f"{what}: {path}: integer of {value.bit_length()} bits, over the limit "
                                f"({_limit('MAX_INT')})", code="too_large")
        elif isinstance(value, float):
            if not math.isfinite(value):
                raise WireError(f"{what}: {path}: {value!r}; expected a finite number")
