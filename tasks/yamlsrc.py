"""YAML text -> a tree of located nodes (`Y`), so every later message can say file:line:col.

PyYAML's composer gives node marks; we build the values ourselves instead of using its
constructor so that duplicate keys are refused (PyYAML keeps the last one silently) and
so that only plain data (mappings with string keys, sequences, scalars) gets through.

Text from the wire is untrusted, so before anything is expanded the composed node graph is
measured against hard limits (`limits`): the text's size, the number of ``*alias``
references, and the number of nodes the aliases expand to (a 600-byte "billion laughs"
file would expand to 10^10 nodes). Composing itself is linear in the text: PyYAML keeps an
alias as a reference to the anchored node. Lone surrogates (which no encoder can write
out again) are refused at their location.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import re
from typing import Any

import yaml

from . import input_limits as limits
from .errors import Loc, SkillError

_SURROGATE = re.compile("[\ud800-\udfff]")
# YAML 1.2's core-schema float (PyYAML resolves YAML 1.1, whose exponent needs a sign: there
# `mass: 1.0e12` is the string "1.0e12" and the error said "got a string"); plain scalars only
_FLOAT_12 = re.compile(r"[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)[eE][-+]?[0-9]+")

@dataclass(slots=True)
class Y:
    """A located YAML value.

    ``v`` is a ``dict[str, Y]`` (mapping), a ``list[Y]`` (sequence) or a Python scalar
    (str, int, float, bool, None). ``loc`` is where the value starts; for mappings
    ``kloc[key]`` is where each key starts. ``quoted`` tells whether a string scalar was
    written in quotes (expressions inside it then start one column later).
    """

    v: Any
    loc: Loc
    kloc: dict[str, Loc] = field(default_factory=dict)
    quoted: bool = False

    @property
    def kind(self) -> str:
        """Human name of the value's type, for messages."""
        return type_name(self.v)

    def plain(self) -> Any:
        """The value as plain Python data (dicts, lists, scalars), locations dropped."""
        if isinstance(self.v, dict):
            return {k: n.plain() for k, n in self.v.items()}
        if isinstance(self.v, list):
            return [n.plain() for n in self.v]
        return self.v


def type_name(v: Any) -> str:
    if isinstance(v, dict):
        return "a mapping"
    if isinstance(v, list):
        return "a list"
    if isinstance(v, bool):
        return "a boolean"
    if v is None:
        return "null"
    if isinstance(v, (int, float)):
        return "a number"
    if isinstance(v, str):
        return "a string"
    return type(v).__name__


def _loc(mark: Any, file: str) -> Loc:
    return Loc(file, mark.line + 1, mark.column + 1)


def parse_yaml(text: str, file: str = "<string>") -> Y:
    """Parse YAML text into a `Y` tree.

    Raises
    ------
    SkillError
        Malformed YAML (with the parser's own location), a non-string key, a duplicate
        key, a tag other than the core schema's, an empty document, a lone surrogate, or a
        text over a limit of `limits` (size, aliases, expanded nodes; the message names it).
    """
    check_text(text, file)
    try:
        node = yaml.compose(text, Loader=_DepthLoader)
    except _TooDeep as exc:
        raise SkillError(f"nested too deeply (more than {MAX_DEPTH} levels)", _loc(exc.mark, file)) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        loc = _loc(mark, file) if mark is not None else Loc(file, 1, 1)
        what = exc.problem or exc.context or "malformed YAML"
        raise SkillError(f"malformed YAML: {what}", loc) from None
    except yaml.YAMLError as exc:  # e.g. ReaderError (control characters)
        raise SkillError(f"malformed YAML: {str(exc).splitlines()[0]}", Loc(file, 1, 1)) from None
    except RecursionError:
        raise SkillError("malformed YAML: nested too deeply", Loc(file, 1, 1)) from None
    if node is None:
        raise SkillError("empty skill file: expected a mapping with 'skill', 'robot', 'primitives' and a graph", Loc(file, 1, 1))
    _check_expansion(node, file)
    try:
        return _convert(node, file, depth=0)
    except RecursionError:
        raise SkillError("malformed YAML: nested too deeply", _loc(node.start_mark, file)) from None


MAX_DEPTH = 64  # levels of nested lists/mappings (a skill needs about 6)


class _TooDeep(Exception):
    def __init__(self, mark):
        super().__init__()
        self.mark = mark


class _DepthLoader(yaml.SafeLoader):
    """The safe loader, refusing a document nested deeper than `MAX_DEPTH` while it composes:
    PyYAML's scanner keeps one possible key per open flow collection and scans them all at
    every token, so 10^5 nested brackets took 9.4 s (over the checker's time limit) before
    the composer's recursion failed; refused at level 65 it takes microseconds."""

    _depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _TooDeep(self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def check_text(text: str, file: str = "<string>") -> None:
    """The checks before parsing, linear in the text: its size and lone surrogates.

    Raises
    ------
    SkillError
        Over `limits.SKILL_CHARS` (named in the message), or a surrogate (located).
    """
    if len(text) > limits.SKILL_CHARS:
        raise SkillError(f"skill text of {len(text)} characters is too long ({limits.named('SKILL_CHARS')})",
                         Loc(file, 1, 1))
    bad = _SURROGATE.search(text)
    if bad is not None:
        line = text.count("\n", 0, bad.start()) + 1
        col = bad.start() - (text.rfind("\n", 0, bad.start()) + 1) + 1
        raise SkillError(f"lone surrogate U+{ord(bad.group()):04X} in the text: not valid Unicode", Loc(file, line, col))


_CORE_TAGS = {
    "tag:yaml.org,2002:str", "tag:yaml.org,2002:int", "tag:yaml.org,2002:float",
    "tag:yaml.org,2002:bool", "tag:yaml.org,2002:null",
}


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return node.value
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def _check_expansion(root: yaml.Node, file: str) -> None:
    """Refuse a node graph whose aliases are too many, recursive, or expand too far.

    A node reached a second time is an alias (the composer makes a fresh node for
    everything else). One depth-first pass over the distinct nodes (iterative: no
    recursion on hostile depth) counts the aliases and finds cycles; the expanded size of
    every node is then summed bottom-up, O(distinct nodes), without expanding anything.
    """
    GRAY, BLACK = 1, 2
    color: dict[int, int] = {id(root): GRAY}
    order: list[yaml.Node] = []
    stack = [(root, iter(_children(root)))]
    aliases = 0
    while stack:
        node, it = stack[-1]
        child = next(it, None)
        if child is None:
            color[id(node)] = BLACK
            order.append(node)
            stack.pop()
            continue
        c = color.get(id(child))
        if c is None:
            color[id(child)] = GRAY
            stack.append((child, iter(_children(child))))
        elif c == GRAY:
            raise SkillError("recursive YAML alias: a node contains itself", _loc(child.start_mark, file))
        else:
            aliases += 1
            if aliases > limits.YAML_ALIASES:
                raise SkillError(f"more than {limits.YAML_ALIASES} YAML aliases ({limits.named('YAML_ALIASES')})",
                                 _loc(child.start_mark, file))
    size: dict[int, int] = {}
    for node in order:  # post-order: children before parents
        n = 1 + sum(size[id(c)] for c in _children(node))
        if n > limits.YAML_NODES:
            raise SkillError(f"the YAML expands to more than {limits.YAML_NODES} nodes"
                             f"{' through its aliases' if aliases else ''} ({limits.named('YAML_NODES')})",
                             _loc(node.start_mark, file))
        size[id(node)] = n


def _scalar(node: yaml.ScalarNode, loc: Loc) -> Any:
    tag = node.tag
    if tag not in _CORE_TAGS:
        raise SkillError(f"unsupported YAML tag {tag!r}: only strings, numbers, booleans, null, lists and mappings", loc)
    if tag == "tag:yaml.org,2002:str":
        bad = _SURROGATE.search(node.value)
        if bad is not None:  # from an escape such as "\ud800"
            raise SkillError(f"lone surrogate U+{ord(bad.group()):04X} in a string: not valid Unicode", loc)
        if node.style is None and _FLOAT_12.fullmatch(node.value):
            return float(node.value)  # 1.0e12, 1e-3: a number in YAML 1.2 (inf when over the range: refused later)
        return node.value
    try:
        return yaml.constructor.SafeConstructor().construct_object(node)
    except (yaml.YAMLError, ValueError, OverflowError):
        text = node.value if len(node.value) <= 40 else f"{node.value[:20]}... ({len(node.value)} characters)"
        raise SkillError(f"cannot read scalar {text!r} as {tag.rsplit(':', 1)[-1]}"
                         + (" (Python reads integers of at most 4300 digits)" if tag.endswith(":int") else ""),
                         loc) from None


def _convert(node: yaml.Node, file: str, depth: int) -> Y:
    loc = _loc(node.start_mark, file)
    if depth > MAX_DEPTH:
        raise SkillError(f"nested too deeply (more than {MAX_DEPTH} levels)", loc)
    if isinstance(node, yaml.ScalarNode):
        return Y(_scalar(node, loc), loc, quoted=node.style in ("'", '"'))
    if isinstance(node, yaml.SequenceNode):
        if node.tag != "tag:yaml.org,2002:seq":
            raise SkillError(f"unsupported YAML tag {node.tag!r} on a list", loc)
        return Y([_convert(n, file, depth + 1) for n in node.value], loc)
    if isinstance(node, yaml.MappingNode):
        if node.tag != "tag:yaml.org,2002:map":
            raise SkillError(f"unsupported YAML tag {node.tag!r} on a mapping", loc)
        out: dict[str, Y] = {}
        kloc: dict[str, Loc] = {}
        for knode, vnode in node.value:
            kl = _loc(knode.start_mark, file)
            if not isinstance(knode, yaml.ScalarNode):
                raise SkillError("mapping keys must be plain names, not lists or mappings", kl)
            if knode.tag == "tag:yaml.org,2002:merge":
                raise SkillError("YAML merge keys '<<' are not supported: use 'base:' (see tasks/FORMAT.md)", kl)
            key = _scalar(knode, kl)
            if not isinstance(key, str):
                key = knode.value  # `1: x` or `true: x`: keep the text; names are strings
            if key in out:
                raise SkillError(f"duplicate key '{key}' (first at line {kloc[key].line})", kl)
            out[key] = _convert(vnode, file, depth + 1)
            kloc[key] = kl
        return Y(out, loc, kloc)
    raise SkillError("unsupported YAML node", loc)  # pragma: no cover - composer yields only the three


def from_python(value: Any, loc: Loc, depth: int = 0) -> Y:
    """Wrap plain Python data (from the builder) as a `Y` tree, every node at `loc`.

    Objects that are not plain data (e.g. a DMP instance) are kept as scalars.
    """
    if depth > 64:
        raise SkillError("nested too deeply (more than 64 levels)", loc)
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise SkillError(f"keys must be strings, got {k!r}", loc)
            out[k] = from_python(v, loc, depth + 1)
        return Y(out, loc, {k: loc for k in out})
    if isinstance(value, (list, tuple)):
        return Y([from_python(v, loc, depth + 1) for v in value], loc)
    if hasattr(value, "tolist") and getattr(value, "ndim", None) is not None and not hasattr(value, "step"):
        return from_python(value.tolist(), loc, depth)  # numpy arrays and scalars
    return Y(value, loc)
