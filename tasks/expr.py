"""The guard/reset expression language: parsed once, checked, compiled to one closure.

An expression is Python syntax restricted by a whitelist (`ast`), e.g.::

    phase('reach') > 0.95 and dist('panda_hand', goal) < 0.01

Names and functions over the tick's `Snapshot`:

==========================  ====================================================
``t``                       time [s]
``time_in_mode``/``dt_mode``  time since the current mode (place) was entered [s]
``q``, ``qd``, ``q[i]``     joint positions [rad] / velocities [rad/s]
``phase('p')``              phase of primitive p in [0, 1]
``done('p')``               p's completion criterion (its ``done_when``)
``error('p')``              tracking error of p to its *moving set-point* (the DMP's
                            current desired value, not its goal) [m | rad]
``goal('p')``               p's current goal: its DMP's ``g`` after resets and ``set``,
                            a vector of p's dimensions
``goal_dist('p')``          distance from p's space to its current goal: [m] for a frame
                            position (a pose: its position part), [rad] for joints (the
                            norm over p's joints) or an orientation (the angle)
``goal_angle('p')``         rotation angle [rad] to p's goal orientation (p drives a
                            frame orientation, alone or in a pose)
``speed('p')``              speed of p's space: [m/s] frame position (a pose: linear),
                            [rad/s] joints (norm) or orientation
``since_progress('p')``     time [s] since p's goal distance (or angle) last shrank by
                            a progress step (criteria.PROGRESS_STEPS: 0.1 mm, 0.5 mrad);
                            0 while p is inactive, restarted when it starts or its goal
                            moves (what ``stalled`` reads)
``time_active('p')``        time since p was (re)started [s]
``pos('frame')``            frame position (3,) [m] in the base frame; a scene
                            object's name gives the object's position
``dist('frame', v)``        Euclidean distance [m] from the frame (or object) to v (a
                            named constant, a literal list, or another ``pos``/frame)
``contact('a', 'b')``       scene objects (or a sensor: everything beyond its link)
                            a and b touch; ``contact('a')``: a touches anything
``force('s')``              contact force (3,) [N], world axes: measured by sensor s,
                            or the net contact force on object s (what the world
                            exerts on it: pressing down on a table reads +z)
``torque('s')``             the matching torque (3,) [N m] about the sensor's link
                            origin or the object's frame origin
``event('name')``           the event happened this tick (external or internal)
``speed()``                 ``norm(qd)`` [rad/s], all joints
``learn(name, 0.9)``        a learnable parameter with its initial value
``abs min max norm``        as usual (``min``/``max`` of numbers, or of one vector)
==========================  ====================================================

plus arithmetic ``+ - * / ** %``, comparisons, ``and or not``, ``a if c else b``,
numeric literals, literal lists (vectors) and the skill's named constants. Anything else
(attributes, other calls, comprehensions, lambdas, strings outside the calls above) is
refused with a located message.

Evaluation never sees Python builtins: the compiled lambda's globals hold only the few
helpers above. Numeric literals are turned into floats so ``10**10**10`` overflows
instead of computing a huge integer.

``done('p')`` is inlined, so a chain of criteria that each name the next twice would
double at every step (28 primitives: 2^28 copies). The size of the rewritten tree is
counted while it is built and refused past `limits.EXPR_NODES` per expression; the nodes
visited while compiling a whole skill are refused past `limits.SKILL_EXPR_NODES`, so the
work stays bounded by the limits whatever the criteria do.
"""
from __future__ import annotations

import ast
import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from . import input_limits as limits
from .errors import Loc, SkillError, cascade, did_you_mean, known_names

MAX_LEN = 4000  # characters; longer expressions belong in Python, not in a guard

NUM, BOOL, STR = "num", "bool", "str"


@dataclass(frozen=True, slots=True)
class Vec:
    """Static type of a vector-valued expression; n is None when known only at run time."""

    n: int | None = None


_nd = np.ndarray
_mdist, _hypot = math.dist, math.hypot


def _dist(a: Any, b: Any) -> float:
    # math.dist on Python floats is ~5x faster than on numpy arrays or np.linalg.norm
    if type(a) is _nd:
        a = a.tolist()
    if type(b) is _nd:
        b = b.tolist()
    return _mdist(a, b)


def _norm(v: Any) -> float:
    if type(v) is _nd:
        v = v.tolist()
    return _hypot(*v)


_HELPERS: dict[str, Any] = {
    "_dist": _dist,
    "_norm": _norm,
    "_abs": abs,
    "_min": min,
    "_max": max,
    "_inf": math.inf,
    "_vec": np.asarray,
}


@dataclass
class Env:
    """Compile-time knowledge an expression is checked against (one per skill).

    primitives maps name -> n_dims (None if unknown); constants maps name -> float or
    (n,) array; params is the skill's shared, mutable learnable-parameter dict (learn()
    adds to it); done_src maps primitive name -> (expression text, Loc) of its completion
    criterion, inlined wherever ``done('p')`` appears.
    """

    primitives: dict[str, int | None] = field(default_factory=dict)
    constants: dict[str, Any] = field(default_factory=dict)
    params: dict[str, float] = field(default_factory=dict)
    param_info: dict[str, dict] = field(default_factory=dict)
    done_src: dict[str, tuple[Any, Loc]] = field(default_factory=dict)
    start_times: dict[str, float] = field(default_factory=dict)
    frames_used: dict[str, Loc] = field(default_factory=dict)
    places_used: set[str] = field(default_factory=set)  # frames named where a scene object would do too (pos, dist)
    joints_used: list[tuple[int, Loc]] = field(default_factory=list)
    events_used: dict[str, Loc] = field(default_factory=dict)
    params_used: set[str] = field(default_factory=set)
    spaces: dict[str, str] = field(default_factory=dict)  # primitive -> "joints" | "position" | "orientation" | "pose"
    # primitives whose arrival a criterion reads (goal_dist, goal_angle, since_progress): the
    # runtime tracks their progress towards the goal (since_progress) and reports their stalls
    arrival_used: dict[str, Loc] = field(default_factory=dict)
    failed: dict[str, Loc] = field(default_factory=dict)  # names whose declaration has its own error
    scene: dict[str, str] | None = None  # scene name -> "object" | "sensor"; None: the skill has no scene
    objects_used: dict[str, Loc] = field(default_factory=dict)
    forces_used: dict[str, Loc] = field(default_factory=dict)
    contacts_used: dict[str, Loc] = field(default_factory=dict)
    expr_work: int = 0  # syntax-tree nodes visited so far, inlining included (limits.SKILL_EXPR_NODES)
    oversize: set = field(default_factory=set)  # primitives whose inlined criterion alone is over limits.EXPR_NODES

    def __post_init__(self) -> None:
        self._globals: dict[str, Any] = {"__builtins__": {}, **_HELPERS,
                                         "_P": self.params, "_ST": self.start_times}
        self._const_ids: dict[Any, str] = {}
        self._parsed: dict[str, ast.expr] = {}  # criteria are inlined many times: parse each text once

    def hoist(self, value: Any) -> str:
        """Put a constant into the compiled code's globals; returns its global name."""
        key = id(value) if not isinstance(value, tuple) else ("t", value)
        if key in self._const_ids:
            return self._const_ids[key]
        name = f"_c{len(self._const_ids)}"
        self._const_ids[key] = name
        self._globals[name] = value
        return name


@dataclass(eq=False)
class Expr:
    """A compiled expression.

    ``fn(S, M, E)`` evaluates it: S the `Snapshot`, M the entry time [s] of the current
    mode/place, E the set of event names this tick. ``const`` is the value when the
    expression does not depend on the state (e.g. ``true``), else None. ``kind`` is its
    static type (NUM, BOOL or a `Vec`).
    """

    text: str
    loc: Loc
    fn: Callable[[Any, float, Any], Any]
    kind: Any
    const: Any = None
    uses_params: frozenset = frozenset()

    def __call__(self, S: Any, M: float = 0.0, E: Any = None) -> Any:
        """Evaluate with located errors (the hot path calls ``fn`` directly instead).

        E defaults to the snapshot's own events.
        """
        try:
            return self.fn(S, M, S.events if E is None else E)
        except Exception as exc:  # noqa: BLE001 - turned into one located error
            raise eval_error(self, S, exc) from None

    def __repr__(self) -> str:
        return f"Expr({self.text!r} at {self.loc})"


def eval_error(expr: Expr, S: Any, exc: Exception) -> SkillError:
    """The located error for an expression that failed on a snapshot."""
    detail = f"{type(exc).__name__}: {exc}"
    if isinstance(exc, KeyError):
        detail = f"the snapshot has no entry {exc} (frames, phases and errors it must carry: see Skill.frames_used)"
    t = getattr(S, "t", float("nan"))
    return SkillError(f"evaluating {expr.text!r} at t={t:.4f} s failed: {detail}", expr.loc)


_S = ast.Name("S", ast.Load())
_M = ast.Name("M", ast.Load())
_E = ast.Name("E", ast.Load())

_CALLS = ("phase", "done", "error", "goal", "goal_dist", "goal_angle", "since_progress", "time_active", "pos", "dist", "event", "speed",
          "learn", "abs", "min", "max", "norm", "contact", "force", "torque")
_NAMES = ("t", "time_in_mode", "dt_mode", "q", "qd", "inf", "pi")

_FORBIDDEN = {
    ast.Attribute: "attribute access", ast.Lambda: "lambda", ast.ListComp: "comprehensions",
    ast.SetComp: "comprehensions", ast.DictComp: "comprehensions", ast.GeneratorExp: "comprehensions",
    ast.Dict: "mappings", ast.Set: "sets", ast.Starred: "'*' unpacking", ast.JoinedStr: "f-strings",
    ast.NamedExpr: "':=' assignment", ast.Await: "await", ast.Yield: "yield", ast.YieldFrom: "yield",
    ast.Slice: "slices",
}


def _g(name: str) -> ast.Name:
    return ast.Name(name, ast.Load())


def _call(fname: str, *args: ast.expr) -> ast.Call:
    return ast.Call(_g(fname), list(args), [])


def _getitem(obj: ast.expr, attr: str, key: Any) -> ast.Subscript:
    return ast.Subscript(ast.Attribute(obj, attr, ast.Load()), ast.Constant(key), ast.Load())


def _get(obj: ast.expr, attr: str, key: str, default: ast.expr) -> ast.Call:
    return ast.Call(ast.Attribute(ast.Attribute(obj, attr, ast.Load()), "get", ast.Load()),
                    [ast.Constant(key), default], [])


class _Compiler:
    """Checks a parsed expression against the whitelist and the skill and rewrites it."""

    def __init__(self, env: Env, text: str, loc: Loc, context: str, inline_stack: tuple[str, ...]):
        self.env, self.text, self.loc, self.context = env, text, loc, context
        self.stack = inline_stack
        self.depends = False  # reads the state (S, M, E, parameters or start times)
        self.params: set[str] = set()
        self.size = 0  # nodes of the rewritten tree so far, inlined criteria included

    def grow(self, node: ast.AST, n: int) -> None:
        self.size += n
        if self.size > limits.EXPR_NODES:
            raise self._too_large(node)

    def _too_large(self, node: ast.AST) -> SkillError:
        exc = self.fail(node, f"expression too large after inlining the done() criteria it names: more than "
                              f"{limits.EXPR_NODES} nodes ({limits.named('EXPR_NODES')})")
        exc.too_large = True
        return exc

    # -- helpers -------------------------------------------------------------------
    def where(self, node: ast.AST) -> Loc:
        return self.loc.shifted(getattr(node, "col_offset", 0))

    def fail(self, node: ast.AST, message: str) -> SkillError:
        return SkillError(f"{message} in expression {self.text!r}", self.where(node))

    def str_arg(self, node: ast.Call, i: int, what: str) -> str:
        a = node.args[i]
        if not (isinstance(a, ast.Constant) and isinstance(a.value, str)):
            raise self.fail(a, f"{node.func.id}() expects {what} as a quoted name, e.g. {node.func.id}('reach')")
        return a.value

    def prim_arg(self, node: ast.Call) -> str:
        self.nargs(node, 1, 1)
        name = self.str_arg(node, 0, "a primitive name")
        if name not in self.env.primitives:
            exc = self.fail(node.args[0], f"unknown primitive '{name}'{did_you_mean(name, self.env.primitives)}")
            raise SkillError(exc.reason + known_names(self.env.primitives, "the primitives"), exc.loc)
        return name

    def nargs(self, node: ast.Call, lo: int, hi: int) -> None:
        n = len(node.args)
        if node.keywords:
            raise self.fail(node, f"{node.func.id}() takes no keyword arguments")
        if not lo <= n <= hi:
            want = str(lo) if lo == hi else f"{lo} to {hi}"
            raise self.fail(node, f"{node.func.id}() takes {want} argument{'s' if hi != 1 else ''}, got {n}")

    def scalar(self, node: ast.AST, kind: Any, what: str) -> None:
        if isinstance(kind, Vec) or kind == STR:
            raise self.fail(node, f"{what} needs a number, got a {'vector' if isinstance(kind, Vec) else 'string'}")

    # -- the visitor -----------------------------------------------------------------
    def visit(self, node: ast.AST) -> tuple[ast.expr, Any]:
        self.grow(node, 1)
        self.env.expr_work += 1
        if self.env.expr_work > limits.SKILL_EXPR_NODES:
            raise self.fail(node, f"the skill's expressions are too large in all after inlining the done() criteria "
                                  f"they name: more than {limits.SKILL_EXPR_NODES} nodes ({limits.named('SKILL_EXPR_NODES')})")
        for cls, what in _FORBIDDEN.items():
            if isinstance(node, cls):
                raise self.fail(node, f"{what} not allowed")
        method = getattr(self, "v_" + type(node).__name__, None)
        if method is None:
            raise self.fail(node, f"'{type(node).__name__}' not allowed")
        return method(node)

    def v_Constant(self, node: ast.Constant) -> tuple[ast.expr, Any]:
        v = node.value
        if isinstance(v, bool):
            return ast.Constant(v), BOOL
        if isinstance(v, (int, float)):
            return ast.Constant(float(v)), NUM
        if isinstance(v, str):
            raise self.fail(node, f"a string ({v!r}) can only name a primitive, frame or event inside phase(), pos(), event() ...")
        raise self.fail(node, f"constant {v!r} not allowed")

    def v_Name(self, node: ast.Name) -> tuple[ast.expr, Any]:
        n = node.id
        if n == "t":
            self.depends = True
            return ast.Attribute(_S, "t", ast.Load()), NUM
        if n in ("time_in_mode", "dt_mode"):
            self.depends = True
            return ast.BinOp(ast.Attribute(_S, "t", ast.Load()), ast.Sub(), _M), NUM
        if n in ("q", "qd"):
            self.depends = True
            return ast.Attribute(_S, n, ast.Load()), Vec(None)
        if n == "inf":
            return ast.Constant(math.inf), NUM
        if n == "pi":
            return ast.Constant(math.pi), NUM
        if n in self.env.constants:
            v = self.env.constants[n]
            if isinstance(v, np.ndarray):
                return _g(self.env.hoist(v)), Vec(len(v))
            return ast.Constant(float(v)), NUM
        if n in self.env.params:
            self.depends = True
            self.params.add(n)
            return ast.Subscript(_g("_P"), ast.Constant(n), ast.Load()), NUM
        if n in _CALLS:
            raise self.fail(node, f"'{n}' is a function: call it, e.g. {n}(...)")
        if n in self.env.failed:
            raise cascade(n, self.where(node))
        known = [*_NAMES, *self.env.constants, *self.env.params]
        raise self.fail(node, f"unknown name '{n}'{did_you_mean(n, known, self.env.failed)}; known: t, time_in_mode, q, qd, "
                              "the skill's constants and learnable parameters")

    def v_BoolOp(self, node: ast.BoolOp) -> tuple[ast.expr, Any]:
        vals = []
        for v in node.values:
            a, k = self.visit(v)
            self.scalar(v, k, "'and'/'or'")
            vals.append(a)
        return ast.BoolOp(node.op, vals), BOOL

    def v_UnaryOp(self, node: ast.UnaryOp) -> tuple[ast.expr, Any]:
        a, k = self.visit(node.operand)
        if isinstance(node.op, ast.Not):
            self.scalar(node.operand, k, "'not'")
            return ast.UnaryOp(ast.Not(), a), BOOL
        if isinstance(node.op, (ast.USub, ast.UAdd)):
            self.scalar(node.operand, k if not isinstance(k, Vec) else NUM, "unary minus")
            return ast.UnaryOp(node.op, a), (k if isinstance(k, Vec) else NUM)
        raise self.fail(node, "'~' not allowed")

    def v_BinOp(self, node: ast.BinOp) -> tuple[ast.expr, Any]:
        if not isinstance(node.op, (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow, ast.Mod)):
            raise self.fail(node, "only + - * / ** % are allowed")
        a, ka = self.visit(node.left)
        b, kb = self.visit(node.right)
        for sub, k in ((node.left, ka), (node.right, kb)):
            if k == STR:
                raise self.fail(sub, "arithmetic on a string")
        va, vb = isinstance(ka, Vec), isinstance(kb, Vec)
        if va and vb:
            if not isinstance(node.op, (ast.Add, ast.Sub)):
                raise self.fail(node, "vectors can only be added or subtracted (use norm() or index them)")
            if ka.n is not None and kb.n is not None and ka.n != kb.n:
                raise self.fail(node, f"vector lengths differ ({ka.n} and {kb.n})")
            kind: Any = Vec(ka.n if ka.n is not None else kb.n)
        elif va or vb:
            ok = isinstance(node.op, ast.Mult) or (va and isinstance(node.op, ast.Div))
            if not ok:
                raise self.fail(node, "a vector can only be scaled by a number (v * k, k * v, v / k)")
            kind = ka if va else kb
        else:
            kind = NUM
        return ast.BinOp(a, node.op, b), kind

    def v_Compare(self, node: ast.Compare) -> tuple[ast.expr, Any]:
        ops = (ast.Lt, ast.LtE, ast.Gt, ast.GtE, ast.Eq, ast.NotEq)
        for op in node.ops:
            if not isinstance(op, ops):
                raise self.fail(node, "only < <= > >= == != comparisons are allowed")
        parts = [node.left, *node.comparators]
        out = []
        for p in parts:
            a, k = self.visit(p)
            self.scalar(p, k, "a comparison")
            out.append(a)
        return ast.Compare(out[0], list(node.ops), out[1:]), BOOL

    def v_IfExp(self, node: ast.IfExp) -> tuple[ast.expr, Any]:
        c, kc = self.visit(node.test)
        self.scalar(node.test, kc, "the condition of 'if'")
        a, ka = self.visit(node.body)
        b, kb = self.visit(node.orelse)
        if isinstance(ka, Vec) != isinstance(kb, Vec):
            raise self.fail(node, "both branches of 'if ... else' must be numbers or both vectors")
        return ast.IfExp(c, a, b), ka

    def v_List(self, node: ast.List | ast.Tuple) -> tuple[ast.expr, Any]:
        if not node.elts:
            raise self.fail(node, "empty vector")
        items = []
        for e in node.elts:
            a, k = self.visit(e)
            self.scalar(e, k, "a vector element")
            items.append(a)
        if all(isinstance(a, ast.Constant) for a in items):
            value = np.array([a.value for a in items], dtype=float)
            value.setflags(write=False)
            return _g(self.env.hoist(value)), Vec(len(items))
        return _call("_vec", ast.Tuple(items, ast.Load())), Vec(len(items))

    v_Tuple = v_List

    def v_Subscript(self, node: ast.Subscript) -> tuple[ast.expr, Any]:
        a, k = self.visit(node.value)
        if not isinstance(k, Vec):
            raise self.fail(node, "only vectors (q, qd, pos(...), vector constants) can be indexed")
        idx = node.slice
        neg = isinstance(idx, ast.UnaryOp) and isinstance(idx.op, ast.USub)
        lit = idx.operand if neg else idx
        if not (isinstance(lit, ast.Constant) and type(lit.value) is int):
            raise self.fail(idx, "an index must be a literal integer, e.g. q[3]")
        i = -lit.value if neg else lit.value
        if k.n is not None and not -k.n <= i < k.n:
            raise self.fail(idx, f"index {i} out of range for a vector of length {k.n}")
        if isinstance(node.value, ast.Name) and node.value.id in ("q", "qd"):
            if i < 0:
                raise self.fail(idx, "joint indices must be >= 0")
            self.env.joints_used.append((i, self.where(idx)))
        return ast.Subscript(a, ast.Constant(i), ast.Load()), NUM

    def v_Call(self, node: ast.Call) -> tuple[ast.expr, Any]:
        if isinstance(node.func, ast.Attribute):
            raise self.fail(node, "attribute access not allowed (no methods)")
        if not isinstance(node.func, ast.Name):
            raise self.fail(node, "only the functions " + ", ".join(_CALLS) + " can be called")
        f = node.func.id
        if f not in _CALLS:
            raise self.fail(node, f"unknown function '{f}'{did_you_mean(f, _CALLS)}")
        return getattr(self, "f_" + f)(node)

    # -- functions -------------------------------------------------------------------
    def f_phase(self, node: ast.Call) -> tuple[ast.expr, Any]:
        p = self.prim_arg(node)
        self.depends = True
        return _get(_S, "phase", p, ast.Constant(0.0)), NUM

    def f_error(self, node: ast.Call) -> tuple[ast.expr, Any]:
        p = self.prim_arg(node)
        self.depends = True
        return _get(_S, "errors", p, _g("_inf")), NUM

    def f_goal(self, node: ast.Call) -> tuple[ast.expr, Any]:
        p = self.prim_arg(node)
        self.depends = True
        return _getitem(_S, "goals", p), Vec(self.env.primitives.get(p))

    def f_goal_dist(self, node: ast.Call) -> tuple[ast.expr, Any]:
        p = self.prim_arg(node)
        self.depends = True
        self.env.arrival_used.setdefault(p, self.where(node.args[0]))
        return _get(_S, "goal_dist", p, _g("_inf")), NUM

    def f_since_progress(self, node: ast.Call) -> tuple[ast.expr, Any]:
        p = self.prim_arg(node)
        self.depends = True
        self.env.arrival_used.setdefault(p, self.where(node.args[0]))
        return _get(_S, "since_progress", p, ast.Constant(0.0)), NUM

    def f_goal_angle(self, node: ast.Call) -> tuple[ast.expr, Any]:
        p = self.prim_arg(node)
        space = self.env.spaces.get(p)
        if space is not None and space not in ("orientation", "pose"):
            raise self.fail(node.args[0], f"goal_angle('{p}'): '{p}' drives {'joints' if space == 'joints' else 'a frame position'}, "
                                          "not an orientation; use goal_dist()")
        self.depends = True
        self.env.arrival_used.setdefault(p, self.where(node.args[0]))
        return _get(_S, "goal_angle", p, _g("_inf")), NUM

    def f_time_active(self, node: ast.Call) -> tuple[ast.expr, Any]:
        p = self.prim_arg(node)
        self.depends = True
        t = ast.Attribute(_S, "t", ast.Load())
        return ast.BinOp(t, ast.Sub(), ast.Call(ast.Attribute(_g("_ST"), "get", ast.Load()), [ast.Constant(p), t], [])), NUM

    def f_done(self, node: ast.Call) -> tuple[ast.expr, Any]:
        p = self.prim_arg(node)
        if p in self.stack:
            chain = " -> ".join([*self.stack, p])
            raise self.fail(node, f"completion criteria refer to each other in a cycle ({chain})")
        src = self.env.done_src.get(p)
        self.depends = True
        if src is None:  # no criterion declared: the primitive's own flag (phase >= 1)
            return _get(_S, "done", p, ast.Constant(False)), BOOL
        text, loc = src
        if p in self.env.oversize:  # its criterion alone is over the limit: do not inline it again
            raise self._too_large(node)
        try:
            sub = compile_ast(text, loc, self.env, "done_when", (*self.stack, p))
        except SkillError as exc:
            if getattr(exc, "too_large", False):  # raised while building p's own tree: p alone is too large
                self.env.oversize.add(p)
            raise
        self.grow(node, sub.size)
        self.params |= sub.params
        return sub.tree, BOOL

    def place(self, name: str, where: Loc) -> ast.expr:
        """The position of a frame, or of a scene object (``Snapshot.objects``) of that name."""
        scene = self.env.scene
        if scene is not None and scene.get(name) == "object":
            self.env.objects_used.setdefault(name, where)
            return _getitem(_S, "objects", name)
        self.env.frames_used.setdefault(name, where)
        self.env.places_used.add(name)
        return _getitem(_S, "frames", name)

    def scene_arg(self, node: ast.Call, i: int, kinds: tuple[str, ...]) -> str:
        """A quoted scene name of one of ``kinds`` ("object", "sensor") as argument ``i``."""
        what = " or ".join(f"a scene {k}" for k in kinds)
        name = self.str_arg(node, i, what)
        scene = self.env.scene
        if scene is None:
            raise self.fail(node, f"{node.func.id}() needs a world: the skill declares no 'scene:'")
        if scene.get(name) not in kinds:
            known = [n for n, k in scene.items() if k in kinds]
            if not scene:  # the scene itself is broken (reported): do not cascade
                return name
            raise self.fail(node.args[i], f"unknown {what.replace('a scene ', '')} '{name}'{did_you_mean(name, known)}; "
                                          f"the scene has: {', '.join(known) or 'none'}")
        return name

    def f_pos(self, node: ast.Call) -> tuple[ast.expr, Any]:
        self.nargs(node, 1, 1)
        fr = self.str_arg(node, 0, "a frame name")
        self.depends = True
        return self.place(fr, self.where(node.args[0])), Vec(3)

    def f_contact(self, node: ast.Call) -> tuple[ast.expr, Any]:
        self.nargs(node, 1, 2)
        names = [self.scene_arg(node, i, ("object", "sensor")) for i in range(len(node.args))]
        for i, n in enumerate(names):
            self.env.contacts_used.setdefault(n, self.where(node.args[i]))
        self.depends = True
        if len(names) == 2:
            a, b = sorted(names)
            if a == b:
                raise self.fail(node, f"contact('{a}', '{b}'): an object does not touch itself")
            key: ast.expr = _g(self.env.hoist((a, b)))
        else:
            key = ast.Constant(names[0])
        return ast.Compare(key, [ast.In()], [ast.Attribute(_S, "contacts", ast.Load())]), BOOL

    def _wrench(self, node: ast.Call, attr: str) -> tuple[ast.expr, Any]:
        self.nargs(node, 1, 1)
        name = self.scene_arg(node, 0, ("sensor", "object"))
        self.env.forces_used.setdefault(name, self.where(node.args[0]))
        self.depends = True
        return _getitem(_S, attr, name), Vec(3)

    def f_force(self, node: ast.Call) -> tuple[ast.expr, Any]:
        return self._wrench(node, "forces")

    def f_torque(self, node: ast.Call) -> tuple[ast.expr, Any]:
        return self._wrench(node, "torques")

    def f_dist(self, node: ast.Call) -> tuple[ast.expr, Any]:
        self.nargs(node, 2, 2)
        fr = self.str_arg(node, 0, "a frame name")
        first = self.place(fr, self.where(node.args[0]))
        self.depends = True
        other = node.args[1]
        if isinstance(other, ast.Constant) and isinstance(other.value, str):
            b: ast.expr = self.place(other.value, self.where(other))
        else:
            b, k = self.visit(other)
            if not (isinstance(k, Vec) and k.n in (3, None)):
                raise self.fail(other, "dist() needs a 3-vector goal (a named constant, [x, y, z] or pos('frame'))")
            if isinstance(b, ast.Name) and isinstance(self.env._globals.get(b.id), np.ndarray):
                b = _g(self.env.hoist(tuple(self.env._globals[b.id].tolist())))  # a constant goal
        return _call("_dist", first, b), NUM

    def f_event(self, node: ast.Call) -> tuple[ast.expr, Any]:
        self.nargs(node, 1, 1)
        ev = self.str_arg(node, 0, "an event name")
        self.env.events_used.setdefault(ev, self.where(node.args[0]))
        self.depends = True
        return ast.Compare(ast.Constant(ev), [ast.In()], [_E]), BOOL

    def f_speed(self, node: ast.Call) -> tuple[ast.expr, Any]:
        self.nargs(node, 0, 1)
        self.depends = True
        if node.args:  # the speed of one primitive's space
            return _get(_S, "speeds", self.prim_arg(node), _g("_inf")), NUM
        return _call("_norm", ast.Attribute(_S, "qd", ast.Load())), NUM

    def f_learn(self, node: ast.Call) -> tuple[ast.expr, Any]:
        self.nargs(node, 2, 4)
        a0 = node.args[0]
        if isinstance(a0, ast.Name):
            name = a0.id
        elif isinstance(a0, ast.Constant) and isinstance(a0.value, str):
            name = a0.value
        else:
            raise self.fail(a0, "learn() expects a parameter name first, e.g. learn(switch_1, 0.9)")
        if not name.isidentifier():
            raise self.fail(a0, f"parameter name {name!r} must be an identifier")
        nums = []
        for a in node.args[1:]:
            neg = isinstance(a, ast.UnaryOp) and isinstance(a.op, ast.USub)
            lit = a.operand if neg else a
            if not (isinstance(lit, ast.Constant) and type(lit.value) in (int, float)):
                raise self.fail(a, "learn(name, initial[, low, high]) takes literal numbers")
            nums.append(-float(lit.value) if neg else float(lit.value))
        init = nums[0]
        lo = nums[1] if len(nums) > 1 else -math.inf
        hi = nums[2] if len(nums) > 2 else math.inf
        if not lo <= init <= hi:
            raise self.fail(node, f"initial value {init} of '{name}' outside [{lo}, {hi}]")
        if name in self.env.constants or name in _NAMES:
            raise self.fail(a0, f"parameter '{name}' clashes with a constant or built-in name")
        info = self.env.param_info.get(name)
        where = self.where(node)
        if info is not None and info["loc"] != where and (info["init"], info["low"], info["high"]) != (init, lo, hi):
            raise self.fail(node, f"learnable '{name}' already declared with initial value {info['init']} at {info['loc']}")
        if info is None:
            self.env.param_info[name] = {"init": init, "low": lo, "high": hi, "loc": where}
            self.env.params[name] = init
        self.depends = True
        self.params.add(name)
        return ast.Subscript(_g("_P"), ast.Constant(name), ast.Load()), NUM

    def f_abs(self, node: ast.Call) -> tuple[ast.expr, Any]:
        self.nargs(node, 1, 1)
        a, k = self.visit(node.args[0])
        if isinstance(k, Vec):
            raise self.fail(node, "abs() of a vector: use norm()")
        return _call("_abs", a), NUM

    def f_norm(self, node: ast.Call) -> tuple[ast.expr, Any]:
        self.nargs(node, 1, 1)
        a, k = self.visit(node.args[0])
        if not isinstance(k, Vec):
            raise self.fail(node, "norm() needs a vector; for a number use abs()")
        if isinstance(a, ast.BinOp) and isinstance(a.op, ast.Sub):
            return _call("_dist", a.left, a.right), NUM  # norm(x - y) without a numpy temporary
        return _call("_norm", a), NUM

    def _minmax(self, node: ast.Call) -> tuple[ast.expr, Any]:
        self.nargs(node, 1, 16)
        items = [self.visit(a) for a in node.args]
        if len(items) == 1:
            if not isinstance(items[0][1], Vec):
                raise self.fail(node, f"{node.func.id}() of one argument needs a vector")
        else:
            for a, (_, k) in zip(node.args, items):
                self.scalar(a, k, f"{node.func.id}() of several arguments")
        return _call("_" + node.func.id, *[a for a, _ in items]), NUM

    f_min = f_max = _minmax


@dataclass
class _Compiled:
    tree: ast.expr
    kind: Any
    depends: bool
    params: set[str]
    size: int = 1


def _parse(text: str, loc: Loc) -> ast.expr:
    if len(text) > MAX_LEN:
        raise SkillError(f"expression longer than {MAX_LEN} characters", loc)
    flat = text.replace("\r", " ").replace("\n", " ").replace("\t", " ")
    if not flat.strip():
        raise SkillError("empty expression", loc)
    try:
        with warnings.catch_warnings():  # e.g. "invalid decimal literal": we report errors ourselves
            warnings.simplefilter("ignore")
            tree = ast.parse(flat.strip(), mode="eval")
    except SyntaxError as exc:
        col = (exc.offset or 1) - 1 + (len(flat) - len(flat.lstrip()))
        raise SkillError(f"bad expression {text!r}: {exc.msg}", loc.shifted(max(col, 0))) from None
    except (RecursionError, MemoryError, ValueError):
        raise SkillError(f"bad expression {text[:60]!r}: nested too deeply or not text", loc) from None
    offset = len(flat) - len(flat.lstrip())
    if offset:
        for n in ast.walk(tree):
            if hasattr(n, "col_offset"):
                n.col_offset += offset
    return tree.body


def compile_ast(source: Any, loc: Loc, env: Env, context: str, stack: tuple[str, ...] = ()) -> _Compiled:
    """Parse and check one expression (text, or a YAML bool/number); returns the rewritten tree."""
    if isinstance(source, bool):
        return _Compiled(ast.Constant(source), BOOL, False, set())
    if isinstance(source, (int, float)):
        return _Compiled(ast.Constant(float(source)), NUM, False, set())
    if not isinstance(source, str):
        raise SkillError(f"expected an expression (text, a number or true/false), got {type(source).__name__}", loc)
    tree = env._parsed.get(source)
    if tree is None:
        tree = env._parsed[source] = _parse(source, loc)
    c = _Compiler(env, source.strip(), loc, context, stack)
    try:
        out, kind = c.visit(tree)
    except RecursionError:
        raise SkillError(f"expression {source[:60]!r} nested too deeply", loc) from None
    if kind == STR:
        raise c.fail(tree, "an expression cannot be just a string")
    return _Compiled(out, kind, c.depends, c.params, c.size)


def compile_expr(source: Any, loc: Loc, env: Env, want: str = "bool", context: str = "guard",
                 vec_len: int | None = None) -> Expr:
    """Compile one expression for evaluation with ``fn(S, M, E)``.

    Parameters
    ----------
    source : str | bool | float
        The expression text as written in the skill (or a YAML literal).
    loc : Loc
        Where the text starts in the skill file (columns inside the text are added).
    env : Env
        The skill's names; frames, joints, events and learnables used are recorded in it.
    want : {"bool", "num", "vec", "any"}
        Guards and invariants want a truth value (a number is accepted, a vector is not);
        resets want a number or a vector of length `vec_len`.

    Raises
    ------
    SkillError
        Syntax errors, forbidden constructs, unknown names/primitives, type errors.
    """
    c = compile_ast(source, loc, env, context)
    env.params_used |= c.params
    text = source.strip() if isinstance(source, str) else str(source).lower()
    if want == "bool" and isinstance(c.kind, Vec):
        raise SkillError(f"{context} {text!r} is a vector, expected a condition (compare it, or use norm())", loc)
    if want == "num" and isinstance(c.kind, Vec):
        raise SkillError(f"{context} {text!r} is a vector, expected a number", loc)
    if want == "vec":
        if not isinstance(c.kind, Vec):
            raise SkillError(f"{context} {text!r} is a number, expected a vector of length {vec_len}", loc)
        if vec_len is not None and c.kind.n is not None and c.kind.n != vec_len:
            raise SkillError(f"{context} {text!r} has length {c.kind.n}, expected {vec_len}", loc)
    lam = ast.Expression(ast.Lambda(
        ast.arguments(posonlyargs=[], args=[ast.arg("S"), ast.arg("M"), ast.arg("E")], kwonlyargs=[],
                      kw_defaults=[], defaults=[]), c.tree))
    ast.fix_missing_locations(lam)
    code = compile(lam, str(loc), "eval")
    fn = eval(code, env._globals)  # noqa: S307 - whitelisted tree, globals without builtins
    const = None
    if not c.depends:
        try:
            const = fn(None, 0.0, frozenset())
        except Exception as exc:  # noqa: BLE001 - e.g. 1/0 in a constant expression
            raise SkillError(f"{context} {text!r} cannot be evaluated: {type(exc).__name__}: {exc}", loc) from None
    return Expr(text, loc, fn, c.kind, const, frozenset(c.params))


def expr_loc(node_loc: Loc, quoted: bool) -> Loc:
    """Where the expression text starts, given its YAML scalar's location and quoting."""
    return node_loc.shifted(1) if quoted else node_loc
