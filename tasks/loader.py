"""YAML skill files -> validated `Skill` objects (the format is in FORMAT.md).

Stages: parse (located YAML) -> schema (keys, types) -> ``base:`` merges -> meaning
(names, expressions, shapes, primitive construction) -> graph -> `check`. Problems are
collected across stages where the loader can go on, and the load fails if there is any
error: nothing is ever dropped with a warning.
"""
from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from .automaton import Edge, HybridAutomaton, Mode
from .criteria import criteria_text
from .errors import Loc, Problems, SkillError, did_you_mean
from .expr import Env, Expr, compile_ast, compile_expr, expr_loc
from .graph_base import Criterion, Reset
from .merge import resolve_bases
from .petri import Place, PetriNet, Transition
from .schema import RESET_PARAMS, check_map
from .skill import Skill
from .spec import FrameSpace, Gains, JointSpace, PrimitiveSpec, as_gain
from .yamlsrc import Y, parse_yaml


def load_skill(path: str | os.PathLike) -> Skill:
    """Load and validate a skill file.

    Raises
    ------
    SkillError
        ``"file:line:col: message"`` for the first problem; ``.problems`` lists all.
    """
    skill, P = load_with_problems(path)
    P.raise_if_errors()
    return skill


def loads_skill(text: str, name: str = "<string>", base_dir: str | None = None) -> Skill:
    """Load a skill from YAML text; `name` is used as the file name in messages.

    Relative ``file:``/``library:`` paths are resolved against `base_dir`
    (default: the directory of `name` if it exists, else the current directory).
    """
    skill, P = loads_with_problems(text, name, base_dir)
    P.raise_if_errors()
    return skill


def load_with_problems(path: str | os.PathLike) -> tuple[Skill | None, Problems]:
    """Like `load_skill` but returns ``(skill or None, problems)`` instead of raising."""
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except (OSError, UnicodeDecodeError) as exc:
        P = Problems()
        P.error(f"cannot read skill file: {exc.strerror if isinstance(exc, OSError) else exc}", Loc(path, 1, 1))
        return None, P
    return loads_with_problems(text, path, os.path.dirname(os.path.abspath(path)), path=path)


def loads_with_problems(text: str, name: str = "<string>", base_dir: str | None = None,
                        path: str | None = None) -> tuple[Skill | None, Problems]:
    P = Problems()
    if not isinstance(text, str):
        P.error(f"skill text must be a string, got {type(text).__name__}", Loc(name, 1, 1))
        return None, P
    if base_dir is None:
        base_dir = os.path.dirname(os.path.abspath(name)) if os.path.exists(name) else os.getcwd()
    try:
        root = parse_yaml(text, name)
    except SkillError as exc:
        P.add(exc)
        return None, P
    skill = build_skill(root, P, file=name, base_dir=base_dir, source=text, path=path)
    return skill, P


# ---------------------------------------------------------------------------------------
def build_skill(root: Y, P: Problems, *, file: str, base_dir: str, source: str, path: str | None) -> Skill | None:
    """Build a skill from a located tree (YAML or builder); problems go to `P`."""
    if not check_map(root, "skill", "skill file", P):
        return None
    top = root.v
    graphs = [k for k in ("automaton", "petri") if k in top]
    if len(graphs) != 1:
        P.error("a skill needs exactly one graph: 'automaton:' (modes and edges) or 'petri:' (places and transitions)"
                + (f", got both" if len(graphs) == 2 else ""), root.loc)
    env = Env()
    constants = _constants(top.get("constants"), env, P)
    _learnables(top.get("learnable"), env, P)
    b = _Builder(env, P, file, base_dir)
    prims = b.primitives(top.get("primitives"))
    criteria = b.criteria(prims)
    graph = None
    if len(graphs) == 1 and prims is not None:
        order = sorted(prims, key=lambda n: (prims[n].priority, list(prims).index(n)))
        if graphs[0] == "automaton":
            graph = b.automaton(top["automaton"], prims, order, criteria)
        else:
            graph = b.petri(top["petri"], prims, order, criteria)
    if P.errors or graph is None:
        if graph is None and not P.errors:  # pragma: no cover - every None path reports
            P.error("no graph could be built", root.loc)
        return None
    skill = Skill(name=top["skill"].v, robot=top["robot"].v, source=source, path=path,
                  description=top["description"].v if "description" in top else "",
                  primitives=prims, graph=graph, env=env, constants=constants, warnings=[], file=file)
    skill._goal_set = b.goal_set  # for check(): discrete primitives whose goal nothing sets
    from .analysis import analyse  # here: analysis imports networkx, only needed once loaded
    P.items.extend(analyse(skill))
    skill.warnings = [p for p in P.items if p.severity == "warning"]
    return skill if not P.errors else None


def _constants(node: Y | None, env: Env, P: Problems) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if node is None:
        return out
    for name, v in node.v.items():
        loc = node.kloc.get(name, node.loc)
        if not name.isidentifier():
            P.error(f"constant name '{name}' must be an identifier (letters, digits, _)", loc)
            continue
        if isinstance(v.v, bool) or not (isinstance(v.v, (int, float)) or isinstance(v.v, list)):
            P.error(f"constant '{name}' must be a number or a list of numbers, got {v.kind}", v.loc)
            continue
        if isinstance(v.v, list):
            if not v.v or not all(isinstance(i.v, (int, float)) and not isinstance(i.v, bool) and math.isfinite(i.v)
                                  for i in v.v):
                P.error(f"constant '{name}' must be a non-empty list of finite numbers", v.loc)
                continue
            arr = np.array([float(i.v) for i in v.v])
            arr.setflags(write=False)
            out[name] = arr
        else:
            if not math.isfinite(v.v):
                P.error(f"constant '{name}' must be finite, got {v.v}", v.loc)
                continue
            out[name] = float(v.v)
    env.constants.update(out)
    return out


def _learnables(node: Y | None, env: Env, P: Problems) -> None:
    if node is None:
        return
    for name, v in node.v.items():
        loc = node.kloc.get(name, node.loc)
        if not name.isidentifier():
            P.error(f"learnable name '{name}' must be an identifier", loc)
            continue
        if name in env.constants:
            P.error(f"learnable '{name}' clashes with the constant of the same name", loc)
            continue
        if isinstance(v.v, dict):
            if not check_map(v, "learnable", f"learnable '{name}'", P) or "init" not in v.v:
                continue
            init = float(v.v["init"].v)
            lo = float(v.v["low"].v) if "low" in v.v else -math.inf
            hi = float(v.v["high"].v) if "high" in v.v else math.inf
        elif isinstance(v.v, (int, float)) and not isinstance(v.v, bool) and math.isfinite(v.v):
            init, lo, hi = float(v.v), -math.inf, math.inf
        else:
            P.error(f"learnable '{name}' must be a number or {{init, low, high}}, got {v.kind}", v.loc)
            continue
        if not lo <= init <= hi:
            P.error(f"learnable '{name}': init {init} outside [{lo}, {hi}]", v.loc)
            continue
        env.param_info[name] = {"init": init, "low": lo, "high": hi, "loc": loc}
        env.params[name] = init


def _names(node: Y) -> list[tuple[str, Loc]]:
    if isinstance(node.v, str):
        return [(node.v, node.loc)]
    return [(i.v, i.loc) for i in node.v]


class _Builder:
    """The meaning stage: one instance per load, sharing the environment and problems."""

    def __init__(self, env: Env, P: Problems, file: str, base_dir: str):
        self.env, self.P, self.file, self.base_dir = env, P, file, base_dir
        self.kinds: dict[str, str] = {}
        self.goal_set: dict[str, bool] = {}
        self.failed: set[str] = set()

    # -- expressions ---------------------------------------------------------------------
    def expr(self, node: Y, want: str = "bool", context: str = "guard", vec_len: int | None = None) -> Expr | None:
        try:
            return compile_expr(node.v, expr_loc(node.loc, node.quoted), self.env, want, context, vec_len)
        except SkillError as exc:
            self.P.add(exc)
            return None

    def crit(self, node: Y, self_prim: str | None, context: str) -> Expr | None:
        if isinstance(node.v, (str, bool)) or (isinstance(node.v, (int, float)) and not isinstance(node.v, bool)):
            return self.expr(node, "bool", context)
        leaves: list = []
        try:
            text = criteria_text(node, self_prim, leaves)
            for leaf, loc, quoted in leaves:  # locate errors at the leaf that has them
                compile_ast(leaf, expr_loc(loc, quoted), self.env, context)
            return compile_expr(text, node.loc, self.env, "bool", context)
        except SkillError as exc:
            self.P.add(exc)
            return None

    # -- primitives ----------------------------------------------------------------------
    def primitives(self, node: Y | None) -> dict[str, PrimitiveSpec] | None:
        if node is None:
            return None
        if not node.v:
            self.P.error("'primitives' is empty: a skill needs at least one primitive", node.loc)
            return None
        entries = resolve_bases(node, "primitive", self.P)
        out: dict[str, PrimitiveSpec] = {}
        for name, e in entries.items():
            loc = node.kloc.get(name, e.loc)
            spec = self.primitive(name, e, loc)
            if spec is not None:
                out[name] = spec
                self.env.primitives[name] = spec.dims
            else:  # reported already; known by name so that uses of it do not cascade
                self.failed.add(name)
                self.env.primitives[name] = None
        # names are known only now: done('other') may refer to any primitive
        for name, e in entries.items():
            if name in out and "done_when" in e.v:
                dw = e.v["done_when"]
                if isinstance(dw.v, dict) or isinstance(dw.v, bool):
                    try:
                        text = criteria_text(dw, name)
                    except SkillError as exc:
                        self.P.add(exc)
                        continue
                    self.env.done_src[name] = (text, dw.loc)
                else:
                    self.env.done_src[name] = (dw.v, expr_loc(dw.loc, dw.quoted))
                out[name].done_when = self.env.done_src[name][0]
            elif name in out:
                out[name].done_when = f"done({name!r})"
        return out

    def criteria(self, prims: dict[str, PrimitiveSpec] | None) -> dict[str, Criterion]:
        out: dict[str, Criterion] = {}
        if prims is None:
            return out
        for name in prims:
            src = self.env.done_src.get(name)
            try:
                if src is None:  # the DMP's own end flag
                    ex = compile_expr(f"done({name!r})", prims[name].loc, self.env, "bool", "done_when")
                else:
                    ex = compile_expr(f"done({name!r})", src[1], self.env, "bool", "done_when")
                out[name] = Criterion(name, ex)
            except SkillError as exc:
                self.P.add(exc)
        return out

    def primitive(self, name: str, e: Y, loc: Loc) -> PrimitiveSpec | None:
        P = self.P
        what = f"primitive '{name}'"
        n_err = len(P.errors)
        if not check_map(e, "primitive", what, P):
            return None
        v = e.v
        # space
        spaces = [k for k in ("joints", "frame") if k in v]
        space = None
        if len(spaces) != 1:
            P.error(f"{what}: give exactly one space: 'joints: [0, 1, ...]' or 'frame: <name>'"
                    + (" (got both)" if len(spaces) == 2 else ""), e.loc)
        elif spaces[0] == "joints":
            j = v["joints"]
            idx = j.v if isinstance(j.v, list) else None
            bad = next((i for i in idx if not (type(i.v) is int and i.v >= 0)), None) if idx else None
            if not idx or bad is not None:
                got = f"{bad.v!r}" if bad is not None else j.kind
                P.error(f"{what}: 'joints' must be a non-empty list of joint indices (integers >= 0), got {got}",
                        bad.loc if bad is not None else j.loc)
            elif len({i.v for i in idx}) != len(idx):
                P.error(f"{what}: 'joints' lists an index twice", j.loc)
            else:
                space = JointSpace(tuple(i.v for i in idx))
                for i in idx:
                    self.env.joints_used.append((i.v, i.loc))
            for k in ("position", "orientation"):
                if k in v:
                    P.error(f"{what}: '{k}' only applies to a 'frame' primitive", e.kloc.get(k, e.loc))
        else:
            pos = v["position"].v if "position" in v else True
            ori = v["orientation"].v if "orientation" in v else False
            if not (pos or ori):
                P.error(f"{what}: a frame primitive drives its position, its orientation, or both", e.loc)
            else:
                space = FrameSpace(v["frame"].v, pos, ori)
                self.env.frames_used.setdefault(v["frame"].v, v["frame"].loc)
        # gains, priority, weight
        gains = Gains()
        if "gains" in v and check_map(v["gains"], "gains", f"{what} gains", P):
            g = v["gains"].v
            kp = g["kp"].plain() if "kp" in g else 100.0
            kd = g["kd"].plain() if "kd" in g else None
            dims = space.dims if space is not None else None
            for key, val in (("kp", kp), ("kd", kd)):
                if isinstance(val, list) and dims is not None and len(val) != dims:
                    P.error(f"{what}: gains '{key}' has {len(val)} values for {dims} dimensions", g[key].loc)
            if kd is None:
                kd = (2.0 * np.sqrt(np.asarray(kp, dtype=float))).tolist()
            if dims is not None:
                gains = Gains(as_gain(kp, dims), as_gain(kd, dims))
        priority = v["priority"].v if "priority" in v else 0
        weight = float(v["weight"].v) if "weight" in v else 1.0
        # the DMP
        dmp, kind = None, None
        if space is not None:
            dmp, kind = self.dmp(name, e, space.dims)
        if len(P.errors) > n_err or dmp is None:
            return None
        self.kinds[name] = kind
        return PrimitiveSpec(name, dmp, space, gains, priority, weight, kind, loc)

    def _vector(self, node: Y, n: int, what: str) -> np.ndarray | None:
        if isinstance(node.v, str):
            c = self.env.constants.get(node.v)
            if c is None:
                self.P.error(f"{what}: unknown constant '{node.v}'{did_you_mean(node.v, self.env.constants)}", node.loc)
                return None
            if not isinstance(c, np.ndarray):
                self.P.error(f"{what}: constant '{node.v}' is a number, expected a vector of length {n}", node.loc)
                return None
            arr = np.array(c)
        else:
            arr = np.array([float(i.v) for i in node.v])
        if arr.shape != (n,):
            self.P.error(f"{what}: expected {n} values (the primitive's space has {n} dimensions), got {arr.size}", node.loc)
            return None
        return arr

    def _weights(self, node: Y, n: int, nb: int, what: str) -> np.ndarray | None:
        w = node.plain()
        arr = np.array(w, dtype=float) if all(isinstance(r, list) for r in w) and len({len(r) for r in w}) == 1 \
            else (np.array(w, dtype=float) if not any(isinstance(r, list) for r in w) else None)
        if arr is None:
            self.P.error(f"{what}: 'weights' rows must all have the same length", node.loc)
            return None
        if arr.size != n * nb:
            self.P.error(f"{what}: 'weights' needs n_dims x n_basis = {n} x {nb} = {n * nb} values "
                         f"(one row per dimension), got {arr.size}", node.loc)
            return None
        return arr.reshape(-1)

    def dmp(self, name: str, e: Y, dims: int) -> tuple[Any, str | None]:
        P, v, what = self.P, e.v, f"primitive '{name}'"
        sources = [k for k in ("discrete", "rhythmic", "file", "library", "dmp") if k in v]
        if len(sources) != 1:
            P.error(f"{what}: give exactly one source: 'discrete: {{...}}', 'rhythmic: {{...}}', 'file: x.json' "
                    f"or 'library: dir' with 'name: ...'" + (f" (got {', '.join(sources)})" if sources else ""), e.loc)
            return None, None
        src = sources[0]
        if src != "library" and "name" in v:
            P.error(f"{what}: 'name' only goes with 'library'", e.kloc.get("name", e.loc))
        if src in ("discrete", "rhythmic"):
            for k in ("goal", "duration"):
                if k in v:
                    P.error(f"{what}: top-level '{k}' overrides a 'file'/'library' primitive; "
                            f"for an inline one put it inside '{src}:'", e.kloc.get(k, e.loc))
        try:
            from motorik import primitives as mp
        except ImportError as exc:  # pragma: no cover - the package is part of motorik
            P.error(f"{what}: motorik.primitives is not importable ({exc})", e.loc)
            return None, None
        try:
            if src == "dmp":  # the builder hands over an instance
                dmp = v["dmp"].v
                if not (hasattr(dmp, "step") and hasattr(dmp, "phase") and hasattr(dmp, "n_dims")):
                    P.error(f"{what}: 'dmp' must be a DiscreteDMP/RhythmicDMP instance (Python builder only), "
                            f"got {type(dmp).__name__}", e.kloc.get("dmp", e.loc))
                    return None, None
                kind = "rhythmic" if dmp.__class__.__name__ == "RhythmicDMP" else "discrete"
                self.goal_set[name] = True
            elif src == "discrete":
                d = v["discrete"] if v["discrete"].v is not None else Y({}, v["discrete"].loc)
                if not check_map(d, "discrete", f"{what} discrete", P):
                    return None, None
                dv = d.v
                nb = dv["n_basis"].v if "n_basis" in dv else 10
                goal = self._vector(dv["goal"], dims, f"{what} goal") if "goal" in dv else np.zeros(dims)
                theta = self._weights(dv["weights"], dims, nb, what) if "weights" in dv else None
                if goal is None or ("weights" in dv and theta is None):
                    return None, None
                dmp = mp.DiscreteDMP(dims, nb, tau=float(dv["duration"].v) if "duration" in dv else 1.0, g=goal,
                                     **({"theta": theta} if theta is not None else {}))
                kind = "discrete"
                self.goal_set[name] = "goal" in dv
            elif src == "rhythmic":
                d = v["rhythmic"] if v["rhythmic"].v is not None else Y({}, v["rhythmic"].loc)
                if not check_map(d, "rhythmic", f"{what} rhythmic", P):
                    return None, None
                dv = d.v
                nb = dv["n_basis"].v if "n_basis" in dv else 10
                anchor = self._vector(dv["anchor"], dims, f"{what} anchor") if "anchor" in dv else np.zeros(dims)
                theta = self._weights(dv["weights"], dims, nb, what) if "weights" in dv else None
                if anchor is None or ("weights" in dv and theta is None):
                    return None, None
                dmp = mp.RhythmicDMP(dims, nb, period=float(dv["period"].v) if "period" in dv else 1.0,
                                     amplitude=float(dv["amplitude"].v) if "amplitude" in dv else 1.0, g=anchor)
                if theta is not None:
                    dmp.theta = theta
                kind = "rhythmic"
                self.goal_set[name] = True
            else:
                if src == "file":
                    p = os.path.join(self.base_dir, os.path.expanduser(v["file"].v))
                    where = v["file"].loc
                    if not os.path.isfile(p):
                        P.error(f"{what}: primitive file '{v['file'].v}' not found (looked in {self.base_dir})", where)
                        return None, None
                    dmp = mp.load_primitive(p)
                else:
                    where = v["library"].loc
                    if "name" not in v:
                        P.error(f"{what}: 'library' needs 'name: <primitive in the library>'", where)
                        return None, None
                    d = os.path.join(self.base_dir, os.path.expanduser(v["library"].v))
                    if not os.path.isdir(d):
                        P.error(f"{what}: primitive library directory '{v['library'].v}' not found", where)
                        return None, None
                    lib = mp.PrimitiveLibrary(d)
                    nm = v["name"].v
                    names = list(lib.names())
                    if nm not in names:
                        P.error(f"{what}: library '{v['library'].v}' has no primitive '{nm}'{did_you_mean(nm, names)}",
                                v["name"].loc)
                        return None, None
                    dmp = lib.get(nm)
                kind = "rhythmic" if dmp.__class__.__name__ == "RhythmicDMP" else "discrete"
                if "goal" in v:
                    g = self._vector(v["goal"], dims, f"{what} goal")
                    if g is None:
                        return None, None
                    dmp.g = g
                if "duration" in v:
                    if kind == "rhythmic":
                        dmp.period = float(v["duration"].v)
                    else:
                        dmp.tau = float(v["duration"].v)
                self.goal_set[name] = True
        except Exception as exc:  # noqa: BLE001 - PrimitiveError and file format errors, located here
            if isinstance(exc, SkillError):
                P.add(exc)
            else:
                P.error(f"{what}: {type(exc).__name__}: {exc}", e.kloc.get(src, e.loc))
            return None, None
        # the space takes the kinematic ("position") dimensions; force/stiffness/damping channels
        # (proposal 1.2) ride along and the runtime turns them into impedance/force terms
        kinds = getattr(dmp, "channel_kinds", None) or ("position",) * getattr(dmp, "n_dims", dims)
        n_pos = sum(1 for k in kinds if k == "position")
        if n_pos != dims:
            extra = f" ({dmp.n_dims} in all, {dmp.n_dims - n_pos} of them force/stiffness channels)" if n_pos != len(kinds) else ""
            P.error(f"{what}: the primitive has {n_pos} position dimensions{extra} but its space has {dims}",
                    e.kloc.get(src, e.loc))
            return None, None
        return dmp, kind

    # -- resets ------------------------------------------------------------------------------
    def resets(self, node: Y | None, prims: dict[str, PrimitiveSpec], where: str) -> list[Reset]:
        out: list[Reset] = []
        if node is None:
            return out
        for pname, params in node.v.items():
            ploc = node.kloc.get(pname, node.loc)
            if pname in self.failed:
                continue
            if pname not in prims:
                self.P.error(f"{where}: reset of unknown primitive '{pname}'{did_you_mean(pname, prims)}", ploc)
                continue
            if not isinstance(params.v, dict) or not params.v:
                self.P.error(f"{where}: reset of '{pname}' must be a mapping {{param: expression}}, e.g. {{g: goal_b}}", params.loc)
                continue
            allowed = RESET_PARAMS[self.kinds.get(pname, "discrete")]
            for param, ex in params.v.items():
                kl = params.kloc.get(param, params.loc)
                if param not in allowed:
                    hint = {"goal": " (did you mean 'g'?)", "duration": " (did you mean 'tau'?)"}.get(
                        param, did_you_mean(param, allowed))
                    self.P.error(f"{where}: '{pname}' has no resettable parameter '{param}'{hint}; "
                                 f"allowed: {', '.join(allowed)}", kl)
                    continue
                if not isinstance(ex.v, (str, int, float)) or isinstance(ex.v, bool):
                    self.P.error(f"{where}: reset {pname}.{param} must be an expression, got {ex.kind}", ex.loc)
                    continue
                want = allowed[param]
                c = self.expr(ex, want, "reset", prims[pname].dims if want == "vec" else None)
                if c is not None:
                    out.append(Reset(pname, param, c))
                    if param == "g":
                        self.goal_set[pname] = True
        return out

    def _active(self, node: Y | None, prims: dict[str, PrimitiveSpec], where: str) -> tuple[str, ...]:
        if node is None:
            return ()
        out = []
        for n, loc in _names(node):
            if n in self.failed:
                continue
            if n not in prims:
                self.P.error(f"{where}: unknown primitive '{n}'{did_you_mean(n, prims)}", loc)
            elif n in out:
                self.P.error(f"{where}: primitive '{n}' listed twice", loc)
            else:
                out.append(n)
        return tuple(out)

    # -- automaton -------------------------------------------------------------------------------
    def automaton(self, node: Y, prims, order, criteria) -> HybridAutomaton | None:
        P = self.P
        if not check_map(node, "automaton", "automaton", P) or "modes" not in node.v:
            return None
        mnode = node.v["modes"]
        if not mnode.v:
            P.error("automaton: 'modes' is empty", mnode.loc)
            return None
        entries = resolve_bases(mnode, "mode", P)
        modes: list[Mode] = []
        raw_exits: list[tuple[Mode, Y]] = []
        for name, e in entries.items():
            what = f"mode '{name}'"
            loc = mnode.kloc.get(name, e.loc)
            if not check_map(e, "mode", what, P):
                continue
            v = e.v
            m = Mode(name, self._active(v.get("active"), prims, what), loc=loc,
                     final=bool(v["final"].v) if "final" in v else False)
            if "invariant" in v:
                m.invariant = self.expr(v["invariant"], "bool", "invariant")
            if "on_violation" in v:
                if "invariant" not in v:
                    P.error(f"{what}: 'on_violation' without an 'invariant'", v["on_violation"].loc)
                m.on_violation = v["on_violation"].v
            m.resets = self.resets(v.get("reset"), prims, what)
            modes.append(m)
            if "exits" in v:
                raw_exits.append((m, v["exits"]))
        names = {m.name for m in modes}
        for m in modes:
            if m.on_violation is not None and m.on_violation not in entries:
                P.error(f"mode '{m.name}': on_violation mode '{m.on_violation}' does not exist"
                        f"{did_you_mean(m.on_violation, entries)}", entries[m.name].v["on_violation"].loc)
        for m, ex in raw_exits:
            for i, en in enumerate(ex.v):
                what = f"mode '{m.name}' exit {i + 1}"
                if not check_map(en, "edge", what, P) or "to" not in en.v:
                    continue
                ev = en.v
                tgt = ev["to"].v
                if tgt not in entries:
                    P.error(f"{what}: unknown target mode '{tgt}'{did_you_mean(tgt, entries)}", ev["to"].loc)
                    continue
                guard = self.crit(ev["when"], None, "guard") if "when" in ev else _true(self.env, en.loc)
                restart = self._active(ev.get("restart"), prims, f"{what} restart")
                if guard is None:
                    continue
                m.exits.append(Edge(m.name, tgt, guard, self.resets(ev.get("reset"), prims, what), restart, en.loc,
                                    ev["name"].v if "name" in ev else f"{m.name}->{tgt}"))
        start = node.v["start"].v if "start" in node.v else next(iter(entries))
        if start not in entries:
            P.error(f"automaton: start mode '{start}' does not exist{did_you_mean(start, entries)}", node.v["start"].loc)
        elif start not in names:
            return None
        if not any(m.final for m in modes):
            P.error("automaton: no mode is 'final: true', so the skill never completes", mnode.loc)
        if P.errors:
            return None
        return HybridAutomaton(modes, start, order, criteria, self.env)

    # -- Petri net ---------------------------------------------------------------------------------
    def _arcs(self, node: Y | None, places: dict, what: str) -> dict[str, int]:
        out: dict[str, int] = {}
        if node is None:
            return out
        items = [(k, node.v[k].v, node.kloc.get(k, node.loc)) for k in node.v] if isinstance(node.v, dict) \
            else [(n, 1, loc) for n, loc in _names(node)]
        for n, w, loc in items:
            if n not in places:
                self.P.error(f"{what}: unknown place '{n}'{did_you_mean(n, places)}", loc)
                continue
            out[n] = out.get(n, 0) + int(w)
        return out

    def _marking(self, node: Y, places: dict, what: str) -> dict[str, int] | None:
        if isinstance(node.v, (str, list, dict)):
            if isinstance(node.v, list) and not all(isinstance(i.v, str) for i in node.v):
                self.P.error(f"{what}: a marking lists place names", node.loc)
                return None
            return self._arcs(node, places, what)
        self.P.error(f"{what}: expected a place, a list of places or {{place: tokens}}, got {node.kind}", node.loc)
        return None

    def petri(self, node: Y, prims, order, criteria) -> PetriNet | None:
        P = self.P
        if not check_map(node, "petri", "petri", P) or not {"places", "transitions", "marking", "final"} <= set(node.v):
            return None
        pnode, tnode = node.v["places"], node.v["transitions"]
        pentries = resolve_bases(pnode, "place", P) if pnode.v else {}
        if not pentries:
            P.error("petri: 'places' is empty", pnode.loc)
            return None
        places: list[Place] = []
        for name, e in pentries.items():
            what = f"place '{name}'"
            if not check_map(e, "place", what, P):
                continue
            v = e.v
            pl = Place(name, self._active(v.get("active"), prims, what), loc=pnode.kloc.get(name, e.loc),
                       capacity=v["capacity"].v if "capacity" in v else None)
            if "invariant" in v:
                pl.invariant = self.expr(v["invariant"], "bool", "invariant")
            if "on_violation" in v:
                if "invariant" not in v:
                    P.error(f"{what}: 'on_violation' without an 'invariant'", v["on_violation"].loc)
                pl.on_violation = v["on_violation"].v
                if pl.on_violation not in pentries:
                    P.error(f"{what}: on_violation place '{pl.on_violation}' does not exist"
                            f"{did_you_mean(pl.on_violation, pentries)}", v["on_violation"].loc)
            pl.resets = self.resets(v.get("reset"), prims, what)
            places.append(pl)
        pmap = {p.name: p for p in places}
        transitions: list[Transition] = []
        tentries = resolve_bases(tnode, "transition", P) if tnode.v else {}
        if not tentries:
            P.error("petri: 'transitions' is empty", tnode.loc)
        for name, e in tentries.items():
            what = f"transition '{name}'"
            if not check_map(e, "transition", what, P):
                continue
            v = e.v
            ins = self._arcs(v.get("in"), pentries, what)
            outs = self._arcs(v.get("out"), pentries, what)
            if not ins and "in" not in v:
                P.error(f"{what}: no input places ('in: [...]'): it would fire every tick and create tokens", e.loc)
            guard = self.crit(v["when"], None, "guard") if "when" in v else _true(self.env, e.loc)
            restart = self._active(v.get("restart"), prims, f"{what} restart")
            if guard is None:
                continue
            transitions.append(Transition(name, ins, outs, guard, self.resets(v.get("reset"), prims, what), restart,
                                          tnode.kloc.get(name, e.loc)))
        marking = self._marking(node.v["marking"], pentries, "petri marking")
        if marking is not None and not any(marking.values()):
            P.error("petri: the initial marking is empty", node.v["marking"].loc)
        finals = []
        fnode = node.v["final"]
        if not fnode.v:
            P.error("petri: 'final' lists no marking, so the skill never completes", fnode.loc)
        for f in fnode.v:
            fm = self._marking(f, pentries, "petri final marking")
            if fm is not None:
                finals.append(fm)
        for p in places:
            if p.capacity is not None and marking is not None and marking.get(p.name, 0) > p.capacity:
                P.error(f"place '{p.name}': initial marking {marking[p.name]} exceeds its capacity {p.capacity}", p.loc)
        if P.errors or marking is None or len(places) != len(pentries):
            return None
        return PetriNet(places, transitions, marking, finals, order, criteria, self.env)


def _true(env: Env, loc: Loc) -> Expr:
    return compile_expr(True, loc, env, "bool", "guard")
