"""A skill's source rewritten with learned values: the layout and comments of the file are kept."""
from __future__ import annotations

import re

from .errors import Loc, SkillError
from .yamlsrc import parse_yaml

__all__ = ["learned_skill_source"]

_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def learned_skill_source(source: str, values: dict[str, float], file: str = "<string>") -> str:
    """The skill source with the learnable parameters' initial values replaced.

    Rewrites the number in place (comments and layout are kept): ``name: 0.9`` and
    ``name: {init: 0.9, ...}`` in the ``learnable:`` block, and the initial value of inline
    ``learn(name, 0.9, ...)`` calls. ``values``: {name: new initial value}.

    Raises
    ------
    SkillError
        A name that is not a learnable of this source.
    """
    lines = source.splitlines(keepends=True)
    root = parse_yaml(source, file)
    block = root.v.get("learnable") if isinstance(root.v, dict) else None
    todo = dict(values)
    # (line, col) -> new text, applied right to left so earlier columns stay valid
    edits: list[tuple[int, int, str]] = []
    if block is not None and isinstance(block.v, dict):
        for name, node in block.v.items():
            if name not in todo:
                continue
            target = node.v.get("init") if isinstance(node.v, dict) else node
            edits.append((target.loc.line, target.loc.col, repr(float(todo.pop(name)))))
    for line, col, text in sorted(edits, reverse=True):
        s = lines[line - 1]
        m = _NUMBER.match(s, col - 1)
        if m is None:
            raise SkillError(f"expected a number to rewrite, found {s[col - 1:].strip()!r}", Loc(file, line, col))
        lines[line - 1] = s[: m.start()] + text + s[m.end():]
    out = "".join(lines)
    for name in list(todo):
        pat = re.compile(r"(learn\(\s*['\"]?" + re.escape(name) + r"['\"]?\s*,\s*)(" + _NUMBER.pattern + ")")
        out, n = pat.subn(lambda m, v=repr(float(todo[name])): m.group(1) + v, out)
        if n:
            todo.pop(name)
    if todo:
        raise SkillError(f"{file}: no learnable parameter {', '.join(map(repr, todo))} to rewrite")
    return out
