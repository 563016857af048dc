"""Composable completion criteria and guards: ``{all: [...]}`` / ``{any: [...]}`` of leaves.

A criterion is an expression string, ``true``/``false``, or a mapping with one key:

=================  ===========================================  ==========================
key                in ``done_when`` of primitive p               in an edge/transition ``when``
=================  ===========================================  ==========================
``all: [c, ...]``  every c holds                                 same
``any: [c, ...]``  at least one holds                            same
``not: c``         c does not hold                               same
``expr: "..."``    the expression                                same
``phase: x``       ``phase('p') >= x``                           ``phase: {prim: x, ...}``
``error: e``       ``error('p') < e``                            ``error: {prim: e, ...}``
``speed: s``       ``speed() < s`` (joint speed norm)            same
``timeout: T``     ``time_active('p') >= T``                     ``time_in_mode >= T``
``event: name``    ``event('name')``                             same
``done: q``        ``done('q')`` (another primitive, or a list)  same
``reached: true``  p is at its current goal and slow (below)     ``reached: prim`` / ``[a, b]``
                                                                 / ``{prim: true | {tol, ...}}``
``stalled: true``  p stopped short of its goal (below)           ``stalled: prim`` / ``[a, b]``
                                                                 / ``{prim: true | {time, ...}}``
=================  ===========================================  ==========================

``reached`` means arrival: ``goal_dist('p') < tol and speed('p') < speed`` (and
``goal_angle('p') < angle`` for a pose), with the defaults of `REACHED_DEFAULTS` by the
primitive's space (a frame position: 1 mm and 1 cm/s; a pose: also 5 mrad; joints and
orientations: 5 mrad and 0.05 rad/s); ``{reached: {tol: 0.002}}`` overrides some.
Unlike ``error`` (the distance to the moving set-point), it follows the goal itself, also
after a reset or a ``set`` moved it.

``stalled`` is its companion, the motion that is over without arriving (a push that friction
holds short of its goal, a reach into a limit): ``since_progress('p') >= time and speed('p') <
speed`` and not within ``tol`` (and ``angle``) of the goal, with `STALLED_DEFAULTS` (no progress
for 1 s, and the speed and tolerances of ``reached``). ``since_progress('p')`` is the time since
p's goal distance (or angle) last shrank by `PROGRESS_STEPS` of its space (0.1 mm, 0.5 mrad)
below where it was then (moving away is no progress; coming back from an overshoot is),
restarted when p starts or its goal moves; the runtime keeps it for the primitives whose goal
distance a criterion reads (`motorik.runtime.loop.active_skill.ProgressWatch`), and reports each
stall as a ``stalled`` event.

Thresholds (x, e, s, T) are numbers or expressions, e.g. ``phase: "learn(switch_1, 0.9)"``.
Each becomes one expression text; the leaves are returned too so that an error inside a
leaf can be located at the leaf.
"""
from __future__ import annotations

import re

from .errors import Loc, SkillError, did_you_mean
from .schema import CRITERIA_KEYS, KINDS
from .yamlsrc import Y


_ATOM = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*(\([^()]*\))?|[-+]?[0-9.eE+-]+)\s*$")


def _wrap(text: str) -> str:
    """Parenthesize unless the text is a name, a number or a simple call."""
    return text.strip() if _ATOM.match(text) else f"({text.strip()})"


def _thr(node: Y, what: str, leaves: list[tuple[str, Loc, bool]]) -> str:
    if isinstance(node.v, bool) or not (KINDS["num"][0](node) or isinstance(node.v, str)):
        raise SkillError(f"'{what}' threshold must be a number or an expression, got {node.kind}", node.loc)
    if isinstance(node.v, str):
        leaves.append((node.v, node.loc, node.quoted))
        return _wrap(node.v)
    return repr(float(node.v))


# primitive space -> default tolerances of ``reached``: goal distance ``tol`` [m | rad], goal
# angle ``angle`` [rad] (a pose only), speed of the space ``speed`` [m/s | rad/s]
REACHED_DEFAULTS: dict[str, dict[str, float]] = {
    "position": {"tol": 1e-3, "speed": 1e-2},
    "pose": {"tol": 1e-3, "angle": 5e-3, "speed": 1e-2},
    "orientation": {"tol": 5e-3, "speed": 5e-2},
    "joints": {"tol": 5e-3, "speed": 5e-2},
}


# primitive space -> defaults of ``stalled``: the time without progress ``time`` [s], below the
# speed ``speed`` [m/s | rad/s], farther than ``tol`` [m | rad] (and ``angle`` [rad], a pose) from
# the goal (the speed and tolerances are those of ``reached``)
STALL_TIME = 1.0  # [s]
STALLED_DEFAULTS: dict[str, dict[str, float]] = {space: {"time": STALL_TIME, **d} for space, d in REACHED_DEFAULTS.items()}

# primitive space -> (goal distance [m | rad], goal angle [rad]) by which the distance to the goal must
# shrink to count as progress (``since_progress``): a tenth of ``reached``'s tolerances
PROGRESS_STEPS: dict[str, tuple[float, float]] = {
    space: (d["tol"] / 10, d.get("angle", d["tol"]) / 10) for space, d in REACHED_DEFAULTS.items()}


def criteria_text(node: Y, self_prim: str | None, leaves: list[tuple[str, Loc, bool]] | None = None,
                  spaces: dict[str, str] | None = None) -> str:
    """The expression text of a criterion (see the module table).

    Parameters
    ----------
    node : Y
        The criterion as written.
    self_prim : str or None
        The primitive whose ``done_when`` this is, or None in a guard.
    leaves : list, optional
        Receives ``(text, loc, quoted)`` of every expression leaf.
    spaces : dict, optional
        Primitive -> space kind (``"joints"``, ``"position"``, ``"orientation"``, ``"pose"``):
        picks the defaults of ``reached``; unknown names get those of a frame position.
    """
    leaves = [] if leaves is None else leaves
    return _text(node, self_prim, leaves, spaces or {})


def _reached(prim: str, opts: Y | None, space: str, leaves: list[tuple[str, Loc, bool]],
             key: str = "reached") -> str:
    """``reached``: ``goal_dist(p) < tol [and goal_angle(p) < angle] and speed(p) < speed``;
    ``stalled``: ``since_progress(p) >= time and speed(p) < speed and not (goal_dist(p) < tol [and ...])``."""
    table = REACHED_DEFAULTS if key == "reached" else STALLED_DEFAULTS
    limits = {k: repr(v) for k, v in table[space].items()}
    if opts is not None:
        allowed = table["pose"]
        for name, val in opts.v.items():
            kl = opts.kloc.get(name, opts.loc)
            if name not in allowed:
                extra = "time (without progress), " if key == "stalled" else ""
                raise SkillError(f"{key}: unknown tolerance '{name}'{did_you_mean(name, allowed)}; "
                                 f"allowed: {extra}tol (goal distance), angle (goal angle, a pose), speed", kl)
            if name not in limits:
                raise SkillError(f"{key}: 'angle' applies to a primitive driving a pose; '{prim}' drives "
                                 f"{'joints' if space == 'joints' else 'a frame ' + space} (use tol)", kl)
            if KINDS["num"][0](val) and not val.v > 0:
                raise SkillError(f"{key}: '{name}' must be > 0, got {val.v}", val.loc)
            limits[name] = _thr(val, f"{key} {name}", leaves)
    there = [f"goal_dist({prim!r}) < {limits['tol']}"]
    if "angle" in limits:
        there.append(f"goal_angle({prim!r}) < {limits['angle']}")
    slow = f"speed({prim!r}) < {limits['speed']}"
    if key == "reached":
        return " and ".join([*there, slow])
    arrived = there[0] if len(there) == 1 else f"({' and '.join(there)})"
    return f"since_progress({prim!r}) >= {limits['time']} and {slow} and not {arrived}"


def _reached_opts(node: Y, prim: str, key: str = "reached") -> Y | None:
    """``true`` -> defaults (None); a mapping -> its tolerances; anything else is an error."""
    if node.v is True:
        return None
    if isinstance(node.v, dict):
        return node
    keys = "{tol, angle, speed}" if key == "reached" else "{time, tol, angle, speed}"
    raise SkillError(f"{key}: for '{prim}' expected true or {keys}, got {node.kind}", node.loc)


def _text(node: Y, self_prim: str | None, leaves: list[tuple[str, Loc, bool]], spaces: dict[str, str]) -> str:
    # children are wrapped by their parent (_wrap) so the top level has no outer parens
    v = node.v
    if isinstance(v, bool):
        return "True" if v else "False"
    if isinstance(v, str):
        leaves.append((v, node.loc, node.quoted))
        return v.strip()
    if not isinstance(v, dict):
        raise SkillError(f"a criterion must be an expression or a mapping like {{all: [...]}}, got {node.kind}", node.loc)
    if len(v) != 1:
        keys = ", ".join(v) or "nothing"
        raise SkillError(f"a criterion mapping has exactly one key ({', '.join(CRITERIA_KEYS)}), got {keys}; "
                         "combine several with all: [...]", node.loc)
    (key, arg), = v.items()
    kl = node.kloc.get(key, node.loc)
    if key not in CRITERIA_KEYS:
        raise SkillError(f"unknown criterion '{key}'{did_you_mean(key, CRITERIA_KEYS)}; "
                         f"allowed: {', '.join(CRITERIA_KEYS)}", kl)
    if key in ("all", "any"):
        if not isinstance(arg.v, list) or not arg.v:
            raise SkillError(f"'{key}' needs a non-empty list of criteria", arg.loc)
        joiner = " and " if key == "all" else " or "
        return joiner.join(_wrap(_text(c, self_prim, leaves, spaces)) for c in arg.v)
    if key == "not":
        return f"not {_wrap(_text(arg, self_prim, leaves, spaces))}"
    if key == "expr":
        if not isinstance(arg.v, str):
            raise SkillError(f"'expr' needs an expression string, got {arg.kind}", arg.loc)
        leaves.append((arg.v, arg.loc, arg.quoted))
        return arg.v.strip()
    if key == "event" or key == "done":
        names = arg.v if isinstance(arg.v, list) else [arg]
        if not names or not all(isinstance(n.v, str) and n.v for n in names):
            raise SkillError(f"'{key}' needs a name or a list of names", arg.loc)
        return " and ".join(f"{key}({n.v!r})" for n in names)
    if key == "speed":
        return f"speed() < {_thr(arg, key, leaves)}"
    if key in ("reached", "stalled"):
        space = lambda p: spaces.get(p, "position")  # noqa: E731
        if isinstance(arg.v, str) or (isinstance(arg.v, list) and arg.v):  # named primitives
            names = [arg] if isinstance(arg.v, str) else arg.v
            if not all(isinstance(n.v, str) and n.v for n in names):
                raise SkillError(f"'{key}' needs a primitive name or a list of them", arg.loc)
            parts = [_reached(n.v, None, space(n.v), leaves, key) for n in names]
            return parts[0] if len(parts) == 1 else " and ".join(f"({p})" for p in parts)
        if self_prim is not None:  # done_when: true or this primitive's tolerances
            return _reached(self_prim, _reached_opts(arg, self_prim, key), space(self_prim), leaves, key)
        if not isinstance(arg.v, dict) or not arg.v:
            example = "{tol: 0.002}" if key == "reached" else "{time: 1.0}"
            raise SkillError(f"in a guard, '{key}' names its primitive: {{{key}: reach}}, {{{key}: [a, b]}} "
                             f"or {{{key}: {{reach: {example}}}}}", arg.loc)
        parts = [_reached(p, _reached_opts(o, p, key), space(p), leaves, key) for p, o in arg.v.items()]
        return parts[0] if len(parts) == 1 else " and ".join(f"({p})" for p in parts)
    if key == "timeout":
        lhs = f"time_active({self_prim!r})" if self_prim is not None else "time_in_mode"
        return f"{lhs} >= {_thr(arg, key, leaves)}"
    # phase / error
    op, fn = (">=", "phase") if key == "phase" else ("<", "error")
    if self_prim is not None and not isinstance(arg.v, dict):
        return f"{fn}({self_prim!r}) {op} {_thr(arg, key, leaves)}"
    if not isinstance(arg.v, dict) or not arg.v:
        raise SkillError(f"in a guard, '{key}' names its primitive: {{{key}: {{reach: 0.9}}}}", arg.loc)
    parts = [f"{fn}({p!r}) {op} {_thr(t, key, leaves)}" for p, t in arg.v.items()]
    return " and ".join(parts)
