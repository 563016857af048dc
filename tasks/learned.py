"""A skill's source rewritten with learned values, or for another folder: the layout and comments
of the file are kept."""
from __future__ import annotations

import json
import os
import re

from .errors import Loc, SkillError
from .yamlsrc import parse_yaml

__all__ = ["learned_skill_source", "relocated_skill_source", "skill_file_paths"]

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


_PLAIN_PATH = re.compile(r"[A-Za-z0-9_./\\-]+")


def skill_file_paths(root) -> list:
    """The located string nodes (`Y`) of every file a skill's own text names, relative to the
    skill file: primitives' ``file:``, ``library:`` and ``rhythmic: {shape: {demo: ...}}``, a
    ``scene:`` file, and the ``file:`` of an inline scene's objects (a scene file's own objects
    are relative to the scene file, which stays where it is)."""
    top = root.v if isinstance(root.v, dict) else {}
    out = []

    def string(node):
        if node is not None and isinstance(node.v, str):
            out.append(node)

    prims = top.get("primitives")
    for prim in (prims.v.values() if prims is not None and isinstance(prims.v, dict) else ()):
        if not isinstance(prim.v, dict):
            continue
        string(prim.v.get("file"))
        string(prim.v.get("library"))
        rhythmic = prim.v.get("rhythmic")
        shape = rhythmic.v.get("shape") if rhythmic is not None and isinstance(rhythmic.v, dict) else None
        if shape is not None and isinstance(shape.v, dict):
            string(shape.v.get("demo"))
    scene = top.get("scene")
    if scene is not None and isinstance(scene.v, str):
        string(scene)
    elif scene is not None and isinstance(scene.v, dict):
        objects = scene.v.get("objects")
        for obj in (objects.v.values() if objects is not None and isinstance(objects.v, dict) else ()):
            if isinstance(obj.v, dict):
                string(obj.v.get("file"))
    return out


def relocated_skill_source(source: str, from_dir: str, to_dir: str, file: str = "<string>") -> str:
    """The skill source with every relative path it names (`skill_file_paths`) rewritten so that
    the text, saved in ``to_dir``, names the same files as it did in ``from_dir``: a learned
    skill written beside its learning curve runs where it is written. Absolute and ``~`` paths
    are kept; comments and layout too.

    Raises
    ------
    SkillError
        A path whose text cannot be found where the parser located it (an escaped quoted string).
    """
    lines = source.splitlines(keepends=True)
    root = parse_yaml(source, file)
    edits: list[tuple[int, int, int, str]] = []  # (line, col of the token, its length, new token)
    for node in skill_file_paths(root):
        raw = node.v
        if os.path.isabs(raw) or raw.startswith("~"):
            continue
        target = os.path.normpath(os.path.join(os.path.abspath(from_dir), raw))
        try:
            new = os.path.relpath(target, os.path.abspath(to_dir))
        except ValueError:  # another drive (Windows): no relative path between the two
            new = target
        if new == raw:
            continue
        new = new.replace(os.sep, "/")
        text = new if _PLAIN_PATH.fullmatch(new) else json.dumps(new)
        line = lines[node.loc.line - 1]
        start = node.loc.col - 1
        length = len(raw) + (2 if node.quoted else 0)
        token = line[start:start + length]
        if (token[1:-1] if node.quoted else token) != raw:
            raise SkillError(f"expected the path {raw!r} here to rewrite it, found {token!r}", node.loc)
        edits.append((node.loc.line, start, length, text))
    for line_no, start, length, text in sorted(edits, reverse=True):
        s = lines[line_no - 1]
        lines[line_no - 1] = s[:start] + text + s[start + length:]
    return "".join(lines)
