"""The ``base:`` merge rule for primitives, modes, places and transitions.

An entry ``b`` with ``base: a`` (or ``base: [a1, a2]``) in the same section is built as

1. start from the fully resolved ``a1``, merge ``a2`` over it, ..., then merge ``b``'s own
   keys over the result;
2. merging ``x`` over ``y``: for each key of ``x`` — if both values are mappings they are
   merged recursively by the same rule; if ``x``'s value is ``null`` the key is removed;
   otherwise (numbers, strings, lists) ``x``'s value replaces ``y``'s. Lists are never
   concatenated. Criteria (``done_when``, ``when``, ``invariant``) are always replaced
   whole: merging ``{all: [...]}`` with ``{timeout: 1}`` would mean neither.
3. ``base`` and ``abstract`` are not inherited: an ``abstract: true`` entry is a template
   that is not itself part of the skill.

Inherited values keep the location of the entry that wrote them, so an error in an
inherited field points at the template. Unknown bases and cycles are errors.
"""
from __future__ import annotations

from .errors import Problems, did_you_mean, known_names
from .yamlsrc import Y


_WHOLE = frozenset({"done_when", "when", "invariant"})


def _merge(over: Y, under: Y) -> Y:
    if not (isinstance(over.v, dict) and isinstance(under.v, dict)):
        return over
    out = dict(under.v)
    kloc = dict(under.kloc)
    for k, v in over.v.items():
        if v.v is None and k in out:
            del out[k]
            kloc.pop(k, None)
        elif k in out and k not in _WHOLE:
            out[k] = _merge(v, out[k])
            kloc[k] = over.kloc.get(k, over.loc)
        else:
            out[k] = v
            kloc[k] = over.kloc.get(k, over.loc)
    return Y(out, over.loc, kloc)


def resolve_bases(section: Y, what: str, P: Problems) -> dict[str, Y]:
    """Resolve ``base:`` in one section (name -> entry); returns the non-abstract entries.

    Entries that are not mappings (e.g. ``hold: null`` for an empty place) are passed
    through as empty mappings when null, or as they are for the schema to report.
    """
    raw: dict[str, Y] = {}
    for name, node in section.v.items():
        if node.v is None:
            node = Y({}, node.loc)
        raw[name] = node
    done: dict[str, Y] = {}

    def resolve(name: str, chain: tuple[str, ...]) -> Y:
        if name in done:
            return done[name]
        node = raw[name]
        if not isinstance(node.v, dict) or "base" not in node.v:
            done[name] = node
            return node
        bnode = node.v["base"]
        bases = [bnode.v] if isinstance(bnode.v, str) else [b.v for b in bnode.v] if isinstance(bnode.v, list) else []
        acc: Y | None = None
        for b in bases:
            if not isinstance(b, str) or b not in raw:
                P.error(f"{what} '{name}': unknown base '{b}'{did_you_mean(str(b), raw)}"
                        f"{known_names(raw, 'the entries')}", bnode.loc)
                continue
            if b in chain or b == name:
                P.error(f"{what} '{name}': 'base' cycle {' -> '.join([*chain, name, b])}", bnode.loc)
                continue
            bres = resolve(b, (*chain, name))
            if not isinstance(bres.v, dict):
                continue
            stripped = Y({k: v for k, v in bres.v.items() if k not in ("base", "abstract")}, bres.loc,
                         {k: l for k, l in bres.kloc.items() if k not in ("base", "abstract")})
            acc = stripped if acc is None else _merge(stripped, acc)
        own = Y({k: v for k, v in node.v.items() if k != "base"}, node.loc,
                {k: l for k, l in node.kloc.items() if k != "base"})
        result = own if acc is None else _merge(own, acc)
        done[name] = result
        return result

    out: dict[str, Y] = {}
    try:
        for name in raw:
            node = resolve(name, ())
            if isinstance(node.v, dict) and isinstance(node.v.get("abstract"), Y) and node.v["abstract"].v is True:
                continue
            out[name] = node
    finally:
        # the recursive closure refers to itself through its cell, a cycle that held the whole
        # YAML tree (18 000 objects of a 3000-place net) for the garbage collector: broken here
        resolve = None  # noqa: F841
    return out
