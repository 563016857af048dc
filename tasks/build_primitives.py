"""The ``primitives:`` section -> `PrimitiveSpec` objects: space, gains, priority, the DMP and its completion.

A DMP comes from exactly one source: inline (``discrete:`` / ``rhythmic:``, built from the
table `INLINE_KINDS`), a primitive file (``file:``), a library entry (``library:`` +
``name:``), or ``dmp:``: the saved form of a primitive (the JSON object `primitives.save_primitive`
writes, inline; what `SkillBuilder.source` renders a fitted DMP as) or, from the Python
builder, the instance itself.

Files and libraries are found through the build's `paths.SkillPaths` (confined to the
daemon's skill directories for a skill from the wire). The forcing weights of all
primitives together are bounded (`limits.N_BASIS` per primitive, `limits.PRIMITIVE_PARAMS`
in all) before anything is allocated.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from motorik import primitives as mp
from motorik.errors import MotorikError
from motorik.primitives.serialization import FORMAT as SAVED_FORMAT, primitive_from_dict

from . import input_limits as limits
from .build_context import BuildContext
from .criteria import criteria_text
from .errors import Loc, SkillError, did_you_mean, known_names
from .expr import compile_ast, compile_expr, expr_loc
from .force_spec import parse_force
from .graph_base import Criterion
from .merge import resolve_bases
from .rhythmic_shapes import SHAPES, demo_dmp, figure_eight_axes, shaped_dmp
from .schema import KINDS, check_map
from .spec import ON_LIMITS, FrameSpace, Gains, JointSpace, PrimitiveSpec, as_gain, space_kind
from .yamlsrc import Y

__all__ = ["PrimitiveBuilder", "INLINE_KINDS", "InlineKind"]


@dataclass(frozen=True)
class InlineKind:
    """How an inline primitive of one kind is built from its YAML block.

    ``target``: the key of its (dims,) target (a discrete goal, a rhythmic anchor);
    ``make(dims, n_basis, block, target)`` builds the DMP; ``goal_given(block)``: whether the
    block itself sets the goal (else a reset must, or `check` warns)."""

    cls: type
    target: str
    make: Callable[[int, int, dict, np.ndarray], Any]
    goal_given: Callable[[dict], bool]


def _number(block: dict, key: str, default: float) -> float:
    return float(block[key].v) if key in block else default


INLINE_KINDS: dict[str, InlineKind] = {
    "discrete": InlineKind(mp.DiscreteDMP, "goal",
                           lambda dims, nb, b, g: mp.DiscreteDMP(dims, nb, tau=_number(b, "duration", 1.0), g=g),
                           lambda b: "goal" in b),
    "rhythmic": InlineKind(mp.RhythmicDMP, "anchor",
                           lambda dims, nb, b, g: mp.RhythmicDMP(dims, nb, period=_number(b, "period", 1.0),
                                                                 amplitude=b["amplitude"].plain() if "amplitude" in b else 1.0, g=g),
                           lambda b: True),
}


class PrimitiveBuilder:
    """Builds the primitives of one skill into the shared `BuildContext`."""

    def __init__(self, ctx: BuildContext):
        self.ctx = ctx
        self.env, self.P, self.base_dir = ctx.env, ctx.P, ctx.base_dir
        self.kinds, self.failed = ctx.kinds, ctx.failed
        self._orientation_space = False  # the primitive being built drives an orientation
        self.paths = ctx.paths
        self.n_params = 0  # forcing weights (n_dims x n_basis) of the primitives built so far

    def _budget(self, n: int, what: str, loc: Loc) -> bool:
        """Count `n` more forcing weights; False (reported) when the skill's total is over the limit."""
        self.n_params += n
        if self.n_params > limits.PRIMITIVE_PARAMS:
            self.P.error(f"{what}: the primitives need {self.n_params} forcing weights (n_dims x n_basis) in all so far, "
                         f"more than {limits.PRIMITIVE_PARAMS} ({limits.named('PRIMITIVE_PARAMS')})", loc)
            return False
        return True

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
                self.env.spaces[name] = space_kind(spec.space)
            else:  # reported already; known by name so that uses of it do not cascade
                self.failed[name] = loc
                self.env.primitives[name] = None
        # names are known only now: done('other') may refer to any primitive
        for name, e in entries.items():
            if name in out and "done_when" in e.v:
                dw = e.v["done_when"]
                if isinstance(dw.v, dict) or isinstance(dw.v, bool):
                    leaves: list = []
                    try:
                        text = criteria_text(dw, name, leaves, self.env.spaces)
                        for leaf, lloc, quoted in leaves:  # locate an error at the leaf that has it
                            compile_ast(leaf, expr_loc(lloc, quoted), self.env, "done_when")
                    except SkillError as exc:
                        self.P.add(exc)
                        self.env.done_src[name] = (False, dw.loc)  # reported once: its uses stay quiet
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
                # reported here once; a guard's done('name') must not report it again
                self.env.done_src[name] = (False, src[1] if src is not None else prims[name].loc)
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
        # a goal one value too long for an orientation space is most likely a quaternion (the hint in _vector)
        self._orientation_space = space is not None and bool(getattr(space, "orientation", False))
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
        force = parse_force(v["force"], space, self.env, P, what) if "force" in v else None
        on_limits = v["on_limits"].v if "on_limits" in v else "stretch"
        if on_limits not in ON_LIMITS:
            P.error(f"{what}: on_limits '{on_limits}' unknown{did_you_mean(str(on_limits), ON_LIMITS)}; expected one of "
                    f"{', '.join(ON_LIMITS)}", v["on_limits"].loc)
        # the DMP
        dmp, kind, goal_set = None, None, False
        if space is not None:
            dmp, kind, goal_set = self.dmp(name, e, space.dims)
        if len(P.errors) > n_err or dmp is None:
            return None
        self.kinds[name] = kind
        return PrimitiveSpec(name, dmp, space, gains, priority, weight, kind, loc, goal_set=goal_set, force=force,
                             goal_loc=_goal_loc(e), on_limits=on_limits)

    def _vector(self, node: Y, n: int, what: str) -> np.ndarray | None:
        if isinstance(node.v, str):
            c = self.env.constants.get(node.v)
            if c is None:
                if node.v not in self.env.failed:  # else reported at the constant already
                    self.P.error(f"{what}: unknown constant '{node.v}'"
                                 f"{did_you_mean(node.v, self.env.constants, self.env.failed)}"
                                 f"{known_names(self.env.constants, 'the constants')}", node.loc)
                return None
            if not isinstance(c, np.ndarray):
                self.P.error(f"{what}: constant '{node.v}' is a number, expected a vector of length {n}", node.loc)
                return None
            arr = np.array(c)
        else:
            arr = np.array([float(i.v) for i in node.v])
        if arr.shape != (n,):
            hint = ""
            if self._orientation_space and arr.size == n + 1:
                hint = ("; an orientation is given as a rotation vector (3 values: axis times angle [rad], after "
                        "the position if both), not as a quaternion")
            self.P.error(f"{what}: expected {n} values (the primitive's space has {n} dimensions), got {arr.size}{hint}",
                         node.loc)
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

    def dmp(self, name: str, e: Y, dims: int) -> tuple[Any, str | None, bool]:
        """The primitive's DMP, its kind, and whether its goal is set by the file."""
        P, v, what = self.P, e.v, f"primitive '{name}'"
        sources = [k for k in (*INLINE_KINDS, "file", "library", "dmp") if k in v]
        if len(sources) != 1:
            P.error(f"{what}: give exactly one source: 'discrete: {{...}}', 'rhythmic: {{...}}', 'file: x.json' "
                    f"or 'library: dir' with 'name: ...'" + (f" (got {', '.join(sources)})" if sources else ""), e.loc)
            return None, None, False
        src = sources[0]
        if src != "library" and "name" in v:
            P.error(f"{what}: 'name' only goes with 'library'", e.kloc.get("name", e.loc))
        if src in INLINE_KINDS:
            for k in ("goal", "duration"):
                if k in v:
                    P.error(f"{what}: top-level '{k}' overrides a 'file'/'library' primitive; "
                            f"for an inline one put it inside '{src}:'", e.kloc.get(k, e.loc))
        try:
            if src == "dmp":  # a saved primitive inline, or the builder's instance
                dmp = v["dmp"].v
                if isinstance(dmp, dict):
                    dmp = self._saved(v["dmp"], what)
                    if dmp is None:
                        return None, None, False
                elif not isinstance(dmp, (mp.DiscreteDMP, mp.RhythmicDMP)):
                    P.error(f"{what}: 'dmp' must be a saved primitive {{format: {SAVED_FORMAT}, ...}} or, from "
                            f"the Python builder, a DiscreteDMP/RhythmicDMP instance; got {type(dmp).__name__}",
                            e.kloc.get("dmp", e.loc))
                    return None, None, False
                goal_set = True
            elif src in INLINE_KINDS:
                dmp, goal_set = self._inline(src, v[src], dims, what)
                if dmp is None:
                    return None, None, False
            else:
                dmp = self._stored(src, v, what)
                if dmp is None or not self._budget(dmp.n_dims * dmp.n_basis, what, e.kloc.get(src, e.loc)):
                    return None, None, False
                if "goal" in v:
                    g = self._vector(v["goal"], dims, f"{what} goal")
                    if g is None:
                        return None, None, False
                    dmp.g = g
                if "duration" in v:
                    if isinstance(dmp, mp.RhythmicDMP):
                        dmp.period = float(v["duration"].v)
                    else:
                        dmp.tau = float(v["duration"].v)
                goal_set = True
        except MotorikError as exc:  # PrimitiveError (bad parameter, bad file), located at the source key
            if isinstance(exc, SkillError):
                P.add(exc)
            else:
                P.error(f"{what}: {exc}", e.kloc.get(src, e.loc))
            return None, None, False
        kind = "rhythmic" if isinstance(dmp, mp.RhythmicDMP) else "discrete"
        # the space takes the kinematic ("position") dimensions; force/stiffness/damping channels
        # (proposal 1.2) ride along and the runtime turns them into impedance/force terms
        kinds = getattr(dmp, "channel_kinds", None) or ("position",) * dmp.n_dims
        n_pos = sum(1 for k in kinds if k == "position")
        if n_pos != dims:
            extra = f" ({dmp.n_dims} in all, {dmp.n_dims - n_pos} of them force/stiffness channels)" if n_pos != len(kinds) else ""
            P.error(f"{what}: the primitive has {n_pos} position dimensions{extra} but its space has {dims}",
                    e.kloc.get(src, e.loc))
            return None, None, False
        return dmp, kind, goal_set

    def _inline(self, src: str, node: Y, dims: int, what: str):
        """An inline ``discrete:``/``rhythmic:`` block -> (DMP, goal set by the file) or (None, False)."""
        spec = INLINE_KINDS[src]
        d = node if node.v is not None else Y({}, node.loc)
        if not check_map(d, src, f"{what} {src}", self.P):
            return None, False
        dv = d.v
        if "shape" in dv:
            return self._shaped(dv, dims, what), True
        nb = dv["n_basis"].v if "n_basis" in dv else 10
        if isinstance(nb, int) and not isinstance(nb, bool):
            where = dv["n_basis"].loc if "n_basis" in dv else d.loc
            if nb > limits.N_BASIS:
                self.P.error(f"{what} {src}: n_basis {nb} is more than {limits.N_BASIS} ({limits.named('N_BASIS')})", where)
                return None, False
            if not self._budget(dims * nb, what, where):
                return None, False
        target = self._vector(dv[spec.target], dims, f"{what} {spec.target}") if spec.target in dv else np.zeros(dims)
        theta = self._weights(dv["weights"], dims, nb, what) if "weights" in dv else None
        if target is None or ("weights" in dv and theta is None):
            return None, False
        dmp = spec.make(dims, nb, dv, target)
        if theta is not None:
            dmp.theta = theta
        return dmp, spec.goal_given(dv)

    def _shaped(self, dv: dict, dims: int, what: str):
        """A ``rhythmic:`` block with ``shape:`` (see `rhythmic_shapes`) -> its DMP, or None after reporting."""
        P, node = self.P, dv["shape"]
        if "weights" in dv:
            P.error(f"{what}: give 'shape' or 'weights', not both", dv["weights"].loc)
            return None
        nb = dv["n_basis"].v if "n_basis" in dv else 30
        anchor = self._vector(dv["anchor"], dims, f"{what} anchor") if "anchor" in dv else None
        if "anchor" in dv and anchor is None:
            return None
        amp = np.array(dv["amplitude"].plain(), dtype=float) if "amplitude" in dv else None
        if amp is not None and amp.ndim == 0:
            amp = np.full(dims, float(amp))
        if amp is not None and amp.shape != (dims,):
            P.error(f"{what}: 'amplitude' has {amp.size} values for {dims} dimensions", dv["amplitude"].loc)
            return None
        if isinstance(node.v, dict):
            return self._demo_shape(node, dv, dims, nb, anchor, amp, what)
        shape = node.v
        if shape not in SHAPES:
            P.error(f"{what}: unknown shape '{shape}'{did_you_mean(shape, SHAPES)}; "
                    f"expected {', '.join(SHAPES)} or {{demo: file.csv}}", node.loc)
            return None
        if amp is None:
            P.error(f"{what}: shape '{shape}' needs 'amplitude' (its size in the primitive's space, "
                    "[m] or [rad]; one number or one per dimension)", node.loc)
            return None
        if shape == "figure_eight" and figure_eight_axes(amp) is None:
            P.error(f"{what}: figure_eight draws in two dimensions: give 'amplitude' a list with exactly two "
                    "non-zero entries, e.g. [0, 0.1, 0.05] (y = 0.1 sin 2φ, z = 0.05 sin φ)", dv["amplitude"].loc)
            return None
        period = float(dv["period"].v) if "period" in dv else 1.0
        return shaped_dmp(shape, dims, nb, period=period, amplitude=amp,
                          anchor=anchor if anchor is not None else np.zeros(dims))

    def _demo_shape(self, node: Y, dv: dict, dims: int, nb: int, anchor, amp, what: str):
        """``shape: {demo: file[, period: T]}``: fitted to the recorded cycles (PrimitiveErrors located at the shape)."""
        P, sv = self.P, node.v
        unknown = [k for k in sv if k not in ("demo", "period")]
        if unknown or "demo" not in sv:
            where = node.kloc.get(unknown[0], node.loc) if unknown else node.loc
            P.error(f"{what}: a demonstrated shape is {{demo: file.csv}} or {{demo: file.csv, period: T}}"
                    + (f"; unknown key '{unknown[0]}'{did_you_mean(unknown[0], ('demo', 'period'))}" if unknown else ""),
                    where)
            return None
        demo, period = sv["demo"], sv.get("period")
        if not (isinstance(demo.v, str) and demo.v.strip()):
            P.error(f"{what}: 'demo' must be a file name (CSV or NPZ, relative to the skill file)", demo.loc)
            return None
        if period is not None and not KINDS["pos"][0](period):
            P.error(f"{what}: the demonstration's 'period' must be a positive number [s], got {period.v!r}", period.loc)
            return None
        try:  # through the build's resolver: confined to the skill directories for a skill from the wire
            path = self.paths.resolve(demo.v, self.base_dir, what=f"{what}: demonstration", loc=demo.loc)
        except SkillError as exc:
            P.add(exc)
            return None
        try:
            dmp = demo_dmp(path, dims, nb, period=None if period is None else float(period.v))
        except MotorikError as exc:  # confined: the file's contents are never echoed
            P.add(self.paths.content_error(f"{what}: shape demo", demo.v, str(exc), demo.loc))
            return None
        if "period" in dv:
            dmp.period = float(dv["period"].v)
        if anchor is not None:
            dmp.g, dmp.y0 = anchor, anchor
        if amp is not None:
            dmp.amplitude = amp
        return dmp

    def _saved(self, node: Y, what: str):
        """A DMP from its saved form inline (``dmp: {format: motorik-primitive, ...}``), its forcing
        weights counted against the budgets before anything is allocated; None after reporting."""
        n_dims, n_basis = node.v.get("n_dims"), node.v.get("n_basis")
        n_dims, n_basis = getattr(n_dims, "v", None), getattr(n_basis, "v", None)
        if type(n_dims) is int and type(n_basis) is int:  # else primitive_from_dict names the field
            if n_basis > limits.N_BASIS:
                self.P.error(f"{what}: dmp: n_basis {n_basis} is more than {limits.N_BASIS} "
                             f"({limits.named('N_BASIS')})", node.kloc.get("n_basis", node.loc))
                return None
            if not self._budget(max(n_dims, 0) * max(n_basis, 0), what, node.loc):
                return None
        try:
            return primitive_from_dict(node.plain(), where=f"{what}: dmp")
        except MotorikError as exc:
            self.P.error(str(exc), node.loc)
            return None

    def _stored(self, src: str, v: dict, what: str):
        """A DMP from a primitive file or a library entry (None after reporting a problem)."""
        P, paths = self.P, self.paths
        try:
            if src == "file":
                raw, loc = v["file"].v, v["file"].loc
                p = paths.resolve(raw, self.base_dir, what=f"{what}: primitive file", loc=loc)
                return self._read(p, raw, what, loc)
            where = v["library"].loc
            if "name" not in v:
                P.error(f"{what}: 'library' needs 'name: <primitive in the library>'", where)
                return None
            raw = v["library"].v
            d = paths.resolve(raw, self.base_dir, what=f"{what}: primitive library directory", loc=where,
                              kind="directory")
            lib = mp.PrimitiveLibrary(d)
            nm = v["name"].v
            names = list(lib.names())
            if nm not in names:
                P.error(f"{what}: library '{raw}' has no primitive '{nm}'{did_you_mean(nm, names)}"
                        f"{known_names(names, 'it has')}", v["name"].loc)
                return None
            # the entry itself may be a symlink out of the library: it goes through the resolver too
            entry = paths.resolve(f"{nm}.json", d, what=f"{what}: library entry", loc=v["name"].loc)
            return self._read(entry, f"{raw}/{nm}.json", what, v["name"].loc)
        except SkillError as exc:
            P.add(exc)
            return None

    def _read(self, path: str, raw: str, what: str, loc: Loc):
        try:
            return mp.load_primitive(path)
        except MotorikError as exc:  # confined: the file's contents are never echoed
            raise self.paths.content_error(what, raw, str(exc), loc) from None


def _goal_loc(e: Y) -> Loc | None:
    """Where a primitive's entry writes its goal (a discrete ``goal``, a rhythmic ``anchor``, a
    file's or library's top-level ``goal``), None when it does not (a reset sets it)."""
    v = e.v
    for src, key in (("discrete", "goal"), ("rhythmic", "anchor")):
        block = v.get(src)
        if block is not None and isinstance(block.v, dict) and key in block.v:
            return block.v[key].loc
    return v["goal"].loc if "goal" in v else None
