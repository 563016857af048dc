"""The skill file schema: which keys each section allows, their types, and the checks.

The schema is data (`SECTIONS`) so that FORMAT.md, the error messages and the validator
cannot drift apart. Checking is shallow (type of each value, unknown and missing keys,
with a did-you-mean); the loader checks meaning (names, expressions, shapes) afterwards.
Nothing is ever dropped: every problem is an error with file:line:col.
"""
from __future__ import annotations

import math
from typing import Any, Callable

from . import value_limits as VL
from .errors import Problems, did_you_mean
from .yamlsrc import Y, type_name


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _names(n: Y) -> bool:
    return isinstance(n.v, str) or (isinstance(n.v, list) and all(isinstance(i.v, str) for i in n.v))


def _vec(n: Y) -> bool:
    return isinstance(n.v, list) and len(n.v) > 0 and all(_is_num(i.v) for i in n.v)


def _in(lo: float, hi: float) -> Callable[[Y], bool]:
    """A finite number in [lo, hi] (`value_limits`: finite but absurd values are refused here)."""
    return lambda n: _is_num(n.v) and lo <= n.v <= hi


def _gains(hi: float) -> Callable[[Y], bool]:
    """A number in [0, hi] or a non-empty list of them."""
    ok = _in(0.0, hi)
    return lambda n: ok(n) or (isinstance(n.v, list) and len(n.v) > 0 and all(ok(i) for i in n.v))


# kind -> (test, what the message says was expected)
KINDS: dict[str, tuple[Callable[[Y], bool], str]] = {
    "str": (lambda n: isinstance(n.v, str) and n.v.strip() != "", "a non-empty string"),
    "bool": (lambda n: isinstance(n.v, bool), "true or false"),
    "num": (lambda n: _is_num(n.v), "a finite number"),
    "pos": (lambda n: _is_num(n.v) and n.v > 0, "a positive number"),
    "nonneg": (lambda n: _is_num(n.v) and n.v >= 0, "a number >= 0"),
    "int": (lambda n: type(n.v) is int and n.v >= 0, "an integer >= 0"),
    "count": (lambda n: type(n.v) is int and n.v >= 1, "an integer >= 1"),
    "map": (lambda n: isinstance(n.v, dict), "a mapping"),
    "list": (lambda n: isinstance(n.v, list), "a list"),
    "names": (_names, "a name or a list of names"),
    "vec": (_vec, "a non-empty list of numbers"),
    "vec_or_name": (lambda n: _vec(n) or (isinstance(n.v, str) and n.v.isidentifier()),
                    "a list of numbers or the name of a constant"),
    "gain": (_gains(VL.GAIN_MAX), f"a number {VL.within(None, 'GAIN_MAX')} or a list of them (one per dimension)"),
    "amplitude": (_gains(VL.AMPLITUDE_MAX),
                  f"a number {VL.within(None, 'AMPLITUDE_MAX')} or a list of them (one per dimension)"),
    "duration": (_in(VL.DURATION_MIN, VL.DURATION_MAX), f"a duration {VL.within('DURATION_MIN', 'DURATION_MAX', 's')}"),
    "weight": (_in(VL.WEIGHT_MIN, VL.WEIGHT_MAX), f"a weight {VL.within('WEIGHT_MIN', 'WEIGHT_MAX')}"),
    "priority": (lambda n: type(n.v) is int and 0 <= n.v <= VL.PRIORITY_MAX,
                 f"an integer {VL.within(None, 'PRIORITY_MAX')}"),
    "force_gain": (_in(0.0, VL.GAIN_MAX), f"a number {VL.within(None, 'GAIN_MAX')}"),
    "stiffness": (lambda n: _in(0.0, VL.GAIN_MAX)(n) and n.v > 0, f"a number > 0 {VL.within(None, 'GAIN_MAX')}"),
    "inertia": (_in(VL.MASS_MIN, VL.MASS_MAX), f"a mass {VL.within('MASS_MIN', 'MASS_MAX', 'kg')}"),
    "expr": (lambda n: isinstance(n.v, (str, bool)) or _is_num(n.v), "an expression (text, number or true/false)"),
    "criteria": (lambda n: isinstance(n.v, (str, bool, dict)), "a criterion: an expression or {all: [...]}, {any: [...]}, {phase: 0.99} ..."),
    "base": (lambda n: _names(n), "the name (or list of names) of entries to extend"),
    "arcs": (lambda n: _names(n) or (isinstance(n.v, dict) and all(type(i.v) is int and i.v >= 1 for i in n.v.values())),
             "a place, a list of places, or {place: tokens}"),
    "marking": (lambda n: _names(n) or (isinstance(n.v, dict) and all(type(i.v) is int and i.v >= 0 for i in n.v.values())),
                "a list of places (repeat a name for more tokens) or {place: tokens}"),
    "any": (lambda n: True, "anything"),
    "weights": (lambda n: _vec(n) or (isinstance(n.v, list) and len(n.v) > 0 and all(_vec(i) for i in n.v)),
                "a list of numbers (flat theta) or one list per dimension"),
    "null_or_map": (lambda n: n.v is None or isinstance(n.v, dict), "a mapping (or nothing)"),
    "shape": (lambda n: (isinstance(n.v, str) and n.v.strip() != "") or isinstance(n.v, dict),
              "a shape name (sine, figure_eight) or {demo: file.csv}"),
    "map_or_file": (lambda n: isinstance(n.v, dict) or (isinstance(n.v, str) and n.v.strip() != ""),
                    "a mapping or the name of a file holding one"),
    "triple": (lambda n: isinstance(n.v, list) and len(n.v) == 3 and all(_is_num(i.v) for i in n.v),
               "a list of 3 numbers"),
    "color": (lambda n: isinstance(n.v, list) and len(n.v) in (3, 4) and all(_is_num(i.v) for i in n.v),
              "a list of 3 or 4 numbers (r, g, b[, a] in [0, 1])"),
    "per_joint": (lambda n: _is_num(n.v) or _vec(n) or (isinstance(n.v, dict) and len(n.v) > 0 and all(_is_num(i.v) for i in n.v.values())),
                  "a number, a list with one number per joint, or {joint_name: number}"),
}

# section -> {key: (kind, required, one-line doc)}
SECTIONS: dict[str, dict[str, tuple[str, bool, str]]] = {
    "skill": {
        "skill": ("str", True, "the skill's name"),
        "robot": ("str", True, "robot name (checked by the runtime against its catalogue)"),
        "description": ("str", False, "free text"),
        "constants": ("map", False, "name -> number or list of numbers, usable in expressions and goals"),
        "learnable": ("map", False, "name -> initial value or {init, low, high}: parameters a learner may tune"),
        "primitives": ("map", True, "name -> primitive"),
        "automaton": ("map", False, "the graph as a hybrid automaton (exactly one of automaton / petri)"),
        "petri": ("map", False, "the graph as a Petri net"),
        "scene": ("map_or_file", False, "the world: {objects, sensors}, or a scene file holding that mapping"),
        "learning": ("map", False, "how `motorik learn` refines the skill in its world: {reward, weights, start, ...}"),
        "limits": ("map", False, "joint limits tighter than the robot's URDF: position {lower, upper}, velocity, torque, braking"),
    },
    "limits": {
        "position": ("map", False, "{lower, upper} [rad or m] per joint"),
        "velocity": ("per_joint", False, "|qd| bound [rad/s or m/s] per joint"),
        "torque": ("per_joint", False, "|u| bound [N m or N] per joint"),
        "braking": ("per_joint", False, "deceleration [rad/s² or m/s²] the position limits assume for stopping"),
    },
    "position_limits": {
        "lower": ("per_joint", False, "lower position bound per joint"),
        "upper": ("per_joint", False, "upper position bound per joint"),
    },
    "learning": {
        "reward": ("map", True, "what an episode scores: {kind: ball_distance|tumble, ...} (tasks/learning_spec.py)"),
        "weights": ("names", False, "also learn these primitives' DMP weights"),
        "weight_span": ("pos", False, "each weight explores within +- this of its value in the file (default 0.5)"),
        "start": ("vec_or_name", False, "episodes start at rest in this posture (a constant's name or a list)"),
        "max_duration": ("pos", False, "simulated time limit of an episode [s] (default 5)"),
    },
    "scene": {
        "objects": ("map", False, "name -> object (ground, table, box, ball, tee, a tool attached to a link)"),
        "sensors": ("map", False, "name -> wrist force/torque sensor"),
    },
    "object": {
        "shape": ("str", False, "box, sphere, cylinder, capsule, plane, mesh, urdf or sdf (default: from the file's extension)"),
        "size": ("any", False, "a box's edge lengths [x, y, z] [m]"),
        "radius": ("any", False, "a sphere's, cylinder's or capsule's radius [m]"),
        "length": ("any", False, "a cylinder's or capsule's length along its z axis [m]"),
        "scale": ("any", False, "a mesh's scale factors [sx, sy, sz] (default 1)"),
        "file": ("str", False, "mesh (.stl .obj .dae .ply .off), URDF or SDF file, relative to the file declaring it"),
        "mass": ("any", False, "[kg], > 0 for an object that moves (not for planes and URDF/SDF files)"),
        "position": ("triple", False, "[m] of the object's frame (centre of a primitive), in the world or the attach link"),
        "rpy": ("triple", False, "roll, pitch, yaw [rad] about fixed x, y, z (URDF convention)"),
        "friction": ("any", False, "Coulomb coefficient >= 0 (default 1; two shapes combine by the minimum)"),
        "restitution": ("any", False, "in [0, 1] (default 0; two shapes combine by the product)"),
        "fixed": ("bool", False, "welded to the world (default: true for a plane, else false)"),
        "attach": ("str", False, "robot link the object is welded to (a tool such as a bat or a sponge)"),
        "color": ("color", False, "[r, g, b] or [r, g, b, a] in [0, 1], for viewers"),
    },
    "sensor": {
        "link": ("str", True, "robot link the sensor sits on; it measures the contacts of everything beyond it"),
        "noise_force": ("nonneg", False, "standard deviation of the force noise per axis [N] (default 0)"),
        "noise_torque": ("nonneg", False, "standard deviation of the torque noise per axis [N m] (default 0)"),
        "seed": ("int", False, "seed of the noise generator (default 0)"),
    },
    "learnable": {
        "init": ("num", True, "initial value"),
        "low": ("num", False, "lower bound (default -inf)"),
        "high": ("num", False, "upper bound (default +inf)"),
    },
    "primitive": {
        "base": ("base", False, "extend these primitives (merge rule in FORMAT.md)"),
        "abstract": ("bool", False, "a template only: not part of the skill"),
        "discrete": ("null_or_map", False, "inline discrete DMP {goal, duration, n_basis, weights}"),
        "rhythmic": ("null_or_map", False, "inline rhythmic DMP {period, amplitude, anchor, n_basis, weights}"),
        "file": ("str", False, "a saved primitive (path relative to the skill file)"),
        "library": ("str", False, "a primitive library directory (relative to the skill file), with 'name'"),
        "name": ("str", False, "the primitive's name in 'library'"),
        "dmp": ("any", False, "a saved primitive inline {format: motorik-primitive, ...} (what SkillBuilder writes "
                              "for a fitted DMP), or from the Python builder a DMP instance"),
        "goal": ("vec_or_name", False, "override the goal of a 'file'/'library' primitive"),
        "duration": ("duration", False, "override tau [s] of a 'file'/'library' primitive"),
        "joints": ("any", False, "joint indices the primitive drives (model q order)"),
        "frame": ("str", False, "frame the primitive drives (with position/orientation)"),
        "position": ("bool", False, "drive the frame position (default true)"),
        "orientation": ("bool", False, "drive the frame orientation (default false)"),
        "gains": ("map", False, "{kp, kd} of the attractor (default kp 100, kd = 2 sqrt(kp))"),
        "priority": ("priority", False, "0 = highest (default 0); larger = lower, in the null space of higher"),
        "weight": ("weight", False, "weight within its priority level (default 1)"),
        "done_when": ("criteria", False, "completion criterion (default {phase: 1.0})"),
        "force": ("map", False, "press on the world: {law, sensor, normal, target, ...} (tasks/force_spec.py)"),
        "on_limits": ("str", False, "what gives way when the joint limits bind: stretch (its time, default), "
                                    "keep_orientation, trade (its path)"),
    },
    "force": {
        "law": ("str", False, "hybrid (4.37-4.40, default), impedance (4.32-4.33) or push (a stroke with a force on it)"),
        "sensor": ("str", True, "the scene's force/torque sensor whose measurement closes the loop"),
        "normal": ("any", False, "surface normal [x, y, z], world axes, away from the surface (default [0, 0, 1])"),
        "target": ("any", True, "force [N] pressed along -normal, or the name of a learnable"),
        "gain": ("force_gain", False, "hybrid: integral gain of the measured force error [1/s] (default 5)"),
        "kp": ("force_gain", False, "hybrid: stiffness holding the frame on its surface point [1/s²] (default 100)"),
        "kd": ("force_gain", False, "hybrid: damping of that hold [1/s] (default 20)"),
        "mass": ("inertia", False, "impedance: desired inertia M_d [kg], above the arm's apparent mass (default 10)"),
        "damping": ("force_gain", False, "impedance: desired damping D_d [N s/m] (default 200)"),
        "stiffness": ("stiffness", False, "impedance: desired stiffness P_d [N/m] (default 1000)"),
    },
    "discrete": {
        "goal": ("vec_or_name", False, "goal in the primitive's space (default zeros; often set by a reset)"),
        "duration": ("duration", False, "tau [s], the nominal duration (default 1)"),
        "n_basis": ("count", False, "number of basis functions (default 10)"),
        "weights": ("weights", False, "forcing weights; omitted = zero forcing (a smooth point-to-point move)"),
    },
    "rhythmic": {
        "period": ("duration", False, "period [s] (default 1; with a demo shape: the demonstration's)"),
        "amplitude": ("amplitude", False, "amplitude [m | rad] of a shape, one number or one per dimension "
                                     "(required by sine/figure_eight; a scale of a demo or of weights, default 1)"),
        "anchor": ("vec_or_name", False, "the centre the oscillation is about (default zeros; a demo: its mean)"),
        "n_basis": ("count", False, "number of basis functions (default 10; 30 with a shape)"),
        "shape": ("shape", False, "sine, figure_eight or {demo: file.csv[, period: T]}: the waveform, "
                                  "so that no weights need computing"),
        "weights": ("weights", False, "forcing weights (or a shape; without either the primitive does not move)"),
    },
    "gains": {
        "kp": ("gain", False, "stiffness [1/s²] (default 100)"),
        "kd": ("gain", False, "damping [1/s] (default 2 sqrt(kp): critically damped)"),
    },
    "automaton": {
        "start": ("str", False, "start mode (default: the first one)"),
        "modes": ("map", True, "name -> mode"),
    },
    "mode": {
        "base": ("base", False, "extend these modes (merge rule in FORMAT.md)"),
        "abstract": ("bool", False, "a template only: not part of the graph"),
        "active": ("names", False, "primitives active in this mode (default none)"),
        "invariant": ("expr", False, "must hold while in this mode"),
        "on_violation": ("str", False, "mode to switch to when the invariant fails (else: error)"),
        "reset": ("map", False, "entry resets {primitive: {param: expression}}"),
        "final": ("bool", False, "reaching this mode completes the skill"),
        "exits": ("list", False, "outgoing edges, tried in order"),
    },
    "edge": {
        "to": ("str", True, "target mode"),
        "when": ("criteria", False, "guard (default true: switch at once)"),
        "reset": ("map", False, "resets {primitive: {param: expression}} applied on the switch"),
        "restart": ("names", False, "primitives to restart even if they stay active"),
        "name": ("str", False, "a name for messages and drawings"),
    },
    "petri": {
        "places": ("map", True, "name -> place"),
        "transitions": ("map", True, "name -> transition"),
        "marking": ("marking", True, "initial marking"),
        "final": ("list", True, "final markings: each a place name, a list of places or {place: tokens}"),
    },
    "place": {
        "base": ("base", False, "extend these places"),
        "abstract": ("bool", False, "a template only"),
        "active": ("names", False, "primitives active while the place is marked"),
        "invariant": ("expr", False, "must hold while marked"),
        "on_violation": ("str", False, "place that receives the tokens when the invariant fails"),
        "reset": ("map", False, "entry resets {primitive: {param: expression}}"),
        "capacity": ("count", False, "at most this many tokens (a transition that would exceed it is not enabled)"),
    },
    "transition": {
        "base": ("base", False, "extend these transitions"),
        "abstract": ("bool", False, "a template only"),
        "in": ("arcs", False, "input places (consumed tokens)"),
        "out": ("arcs", False, "output places (produced tokens)"),
        "when": ("criteria", False, "guard (default true)"),
        "reset": ("map", False, "resets applied when it fires"),
        "restart": ("names", False, "primitives to restart even if they stay active"),
    },
}

RESET_PARAMS = {
    "discrete": {"g": "vec", "tau": "num"},
    "rhythmic": {"g": "vec", "tau": "num", "period": "num", "amplitude": "num"},
}

CRITERIA_KEYS = ("all", "any", "not", "expr", "phase", "error", "speed", "timeout", "event", "done", "reached", "stalled")


def check_map(node: Y, section: str, what: str, P: Problems) -> bool:
    """Check a mapping against `SECTIONS[section]`; report problems; True if it is a mapping.

    Values whose type is wrong are reported and removed from `node` so that later stages
    never see them (the load fails anyway: nothing runs with a partly valid file).
    """
    spec = SECTIONS[section]
    bad: set[str] = set()
    if not isinstance(node.v, dict):
        P.error(f"{what}: expected a mapping, got {type_name(node.v)}", node.loc)
        return False
    for key in list(node.v):
        if key not in spec:
            allowed = ", ".join(spec)
            P.error(f"{what}: unknown key '{key}'{did_you_mean(key, spec)}; allowed: {allowed}", node.kloc.get(key, node.loc))
            del node.v[key]
            continue
        kind = spec[key][0]
        test, expected = KINDS[kind]
        val = node.v[key]
        if not test(val):
            P.error(f"{what}: '{key}' must be {expected}, got {type_name(val.v)}"
                    + (f" {val.v!r}" if not isinstance(val.v, (dict, list)) else ""), val.loc)
            del node.v[key]
            bad.add(key)
    for key, (_, required, doc) in spec.items():
        if required and key not in node.v and key not in bad and not node.v.get("abstract", Y(False, node.loc)).v:
            P.error(f"{what}: missing required key '{key}' ({doc})", node.loc)
    return True
