"""A skill's ``limits:`` block: joint limits tighter than the robot's, as a plain located spec.

The task layer knows no robot: it checks the block's shape and values (finite numbers,
positive bounds, ``lower < upper``) and keeps each value with its source location. The
runtime then merges the spec with the robot's URDF limits, refusing a value wider than the
URDF's or a joint name the robot does not have, at the value's file:line:col.

Each field is a number (every joint), a list (one number per joint, model order) or a
mapping ``{joint_name: number}`` (only those joints)::

    limits:
      position: {lower: [-2.8, -1.7, -2.8, -3.0, -2.8, 0.0, -2.8], upper: {panda_joint4: -0.1}}
      velocity: 1.5            # [rad/s] every joint
      torque: {panda_joint1: 60}
      braking: 10              # [rad/s²] the deceleration the position limits assume
"""
from __future__ import annotations

from dataclasses import dataclass, field

from .errors import Loc, Problems
from .schema import check_map
from .yamlsrc import Y

__all__ = ["LimitValue", "LimitsSpec", "parse_limits"]


@dataclass(frozen=True)
class LimitValue:
    """One field of the block: ``value`` is a float, a tuple of floats, or a dict name -> float;
    ``loc`` is where it was written (``locs`` per list entry or joint name, when given so)."""

    value: object
    loc: Loc
    locs: dict = field(default_factory=dict)


@dataclass(frozen=True)
class LimitsSpec:
    """The validated ``limits:`` block; fields not given are None."""

    lower: LimitValue | None = None  # [rad or m]
    upper: LimitValue | None = None
    velocity: LimitValue | None = None  # [rad/s or m/s], > 0
    torque: LimitValue | None = None  # [N m or N], > 0
    braking: LimitValue | None = None  # [rad/s² or m/s²], > 0
    loc: Loc = field(default_factory=Loc)


def _value(node: Y, what: str, positive: bool, P: Problems) -> LimitValue | None:
    if isinstance(node.v, dict):
        out, locs = {}, {}
        for name, v in node.v.items():
            out[name], locs[name] = float(v.v), node.kloc.get(name, v.loc)
        value = out
        items = [(locs[n], x) for n, x in out.items()]
    elif isinstance(node.v, list):
        value = tuple(float(i.v) for i in node.v)
        locs = {i: n.loc for i, n in enumerate(node.v)}
        items = [(n.loc, float(n.v)) for n in node.v]
    else:
        value, locs, items = float(node.v), {}, [(node.loc, float(node.v))]
    if positive:
        for loc, x in items:
            if not x > 0:
                P.error(f"{what}: expected a positive bound, got {x:g}", loc)
                return None
    return LimitValue(value, node.loc, locs)


def parse_limits(node: Y | None, P: Problems) -> LimitsSpec | None:
    """The ``limits:`` block of a skill file (None when absent); problems go to ``P``."""
    if node is None:
        return None
    if not check_map(node, "limits", "limits", P):
        return None
    v = node.v
    fields = {}
    for key in ("velocity", "torque", "braking"):
        if key in v:
            fields[key] = _value(v[key], f"limits {key}", True, P)
    if "position" in v and check_map(v["position"], "position_limits", "limits position", P):
        pv = v["position"].v
        for key in ("lower", "upper"):
            if key in pv:
                fields[key] = _value(pv[key], f"limits position {key}", False, P)
        lo, hi = fields.get("lower"), fields.get("upper")
        if lo is not None and hi is not None and not isinstance(lo.value, dict) and not isinstance(hi.value, dict):
            los = lo.value if isinstance(lo.value, tuple) else (lo.value,)
            his = hi.value if isinstance(hi.value, tuple) else (hi.value,)
            n = max(len(los), len(his))
            for i in range(n):
                a, b = los[min(i, len(los) - 1)], his[min(i, len(his) - 1)]
                if not a < b:
                    P.error(f"limits position: lower {a:g} is not below upper {b:g} (joint {i})", hi.locs.get(i, hi.loc))
                    break
    return LimitsSpec(loc=node.loc, **{k: x for k, x in fields.items() if x is not None})
