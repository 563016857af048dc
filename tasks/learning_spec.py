"""The ``learning:`` section: how `motorik learn` refines a skill that acts in a world (plain data).

::

    learning:
      reward:                          # what an episode scores (runtime/learning/world_rewards.py)
        kind: ball_distance            # ball_distance | tumble | tour
        object: ball
        direction: [0.0, 1.0]          # score the flight along this horizontal direction
        effort: 1.0e-6                 # minus effort * integral |u|^2 dt
        contacts: [[bat, ground], [bat, tee]]   # minus contact_penalty per second these touch
        contact_penalty: 5.0
        limit_penalty: 0.5             # minus this per second a joint limit binds
      weights: [swing]                 # also learn these primitives' DMP weights
      weight_span: 0.6                 # each weight explores within +- this of its value here
      start: windup                    # episodes start at rest in this posture (a constant or a list)
      max_duration: 4.0                # [s] simulated, per episode

The reward vocabulary (`REWARD_KINDS`) is data so that the loader can refuse a misspelt key
or an object the scene lacks with a located error, as for the rest of the file.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import Loc, Problems, did_you_mean
from .schema import check_map
from .yamlsrc import Y

__all__ = ["LearningSpec", "REWARD_KINDS", "parse_learning"]

_COMMON = {
    "effort": ("nonneg", "weight of the integral of |u|^2 dt [1/(N^2 m^2 s)]"),
    "contacts": ("pairs", "pairs of scene names whose contact is penalized, [[a, b], ...]"),
    "contact_penalty": ("nonneg", "cost per second a listed pair touches [1/s]"),
    "limit_penalty": ("nonneg", "cost per second a joint limit binds [1/s]"),
}
# kind -> key -> (value kind, doc); "object" keys must name a scene object
REWARD_KINDS: dict[str, dict[str, tuple[str, str]]] = {
    "ball_distance": {
        "object": ("object", "the ball (a scene object)"),
        "direction": ("vec2", "horizontal direction the flight is scored along (default: any, the distance)"),
        "weight": ("nonneg", "reward per metre of flight (default 1)"),
        **_COMMON,
    },
    "tumble": {
        "object": ("object", "the box (a scene object)"),
        "angle": ("pos", "tip angle [rad] that counts as tumbled onto the next face (default pi/2)"),
        "axis": ("vec3", "world axis the box should turn about (default: any)"),
        "weight": ("nonneg", "reward per radian of tip towards the angle (default 1)"),
        "success_bonus": ("nonneg", "reward for a box that ends tumbled and at rest (default 1)"),
        "time": ("nonneg", "cost per second until the skill is done"),
        **_COMMON,
    },
}
REWARD_KINDS["tour"] = {
    "frame": ("frame", "the robot frame that visits the points (e.g. panda_hand)"),
    "points": ("points", "the points to pass, [[x, y, z], ...] or constants' names [m]"),
    "time": ("nonneg", "cost per second until the skill is done [1/s]"),
    "jerk": ("nonneg", "weight of the integral of |d³q/dt³|² dt [s⁵/rad²]"),
    "via": ("nonneg", "cost per m² of each point's closest approach squared [1/m²]"),
    **_COMMON,
}
_REQUIRED = {"ball_distance": ("object",), "tumble": ("object",), "tour": ("frame", "points")}


@dataclass(frozen=True)
class LearningSpec:
    """``learning:`` as plain data. ``reward``: {"kind": ..., option: value}; ``start``: (nv,) or None."""

    reward: dict
    weights: tuple = ()
    weight_span: float = 0.5
    start: tuple | None = None
    max_duration: float = 5.0
    loc: Loc = field(default_factory=Loc)


def _num(n: Y) -> bool:
    return isinstance(n.v, (int, float)) and not isinstance(n.v, bool) and math.isfinite(n.v)


def parse_learning(node: Y | None, env, P: Problems) -> LearningSpec | None:
    """The ``learning:`` block -> `LearningSpec` (None without one or on errors, reported in `P`)."""
    if node is None:
        return None
    if not check_map(node, "learning", "learning", P):
        return None
    v = node.v
    n_err = len(P.errors)
    reward = _reward(v["reward"], env, P) if "reward" in v else None
    weights = tuple(i.v for i in v["weights"].v) if "weights" in v and isinstance(v["weights"].v, list) else (
        (v["weights"].v,) if "weights" in v else ())
    start = None
    if "start" in v:
        s = v["start"]
        if isinstance(s.v, str):
            c = env.constants.get(s.v)
            if not isinstance(c, np.ndarray):
                P.error(f"learning: 'start' names no vector constant '{s.v}'{did_you_mean(s.v, env.constants)}", s.loc)
            else:
                start = tuple(float(x) for x in c)
        else:
            start = tuple(float(i.v) for i in s.v)
    span = float(v["weight_span"].v) if "weight_span" in v else 0.5
    max_duration = float(v["max_duration"].v) if "max_duration" in v else 5.0
    if len(P.errors) > n_err or reward is None:
        return None
    return LearningSpec(reward, weights, span, start, max_duration, node.loc)


def _reward(node: Y, env, P: Problems) -> dict | None:
    if not isinstance(node.v, dict):
        P.error(f"learning: 'reward' must be a mapping with a 'kind', got {node.kind}", node.loc)
        return None
    v = node.v
    if "kind" not in v:
        P.error(f"learning reward: missing 'kind' ({', '.join(REWARD_KINDS)})", node.loc)
        return None
    kind = v["kind"].v
    if kind not in REWARD_KINDS:
        P.error(f"learning reward: unknown kind {kind!r}{did_you_mean(str(kind), REWARD_KINDS)}; "
                f"kinds: {', '.join(REWARD_KINDS)}", v["kind"].loc)
        return None
    keys = REWARD_KINDS[kind]
    out: dict = {"kind": kind}
    scene = env.scene or {}
    objects = [n for n, k in scene.items() if k == "object"]
    for key, val in v.items():
        if key == "kind":
            continue
        if key not in keys:
            P.error(f"learning reward: a {kind} reward takes no '{key}'{did_you_mean(key, keys)}; "
                    f"it takes: {', '.join(keys)}", node.kloc.get(key, val.loc))
            continue
        vk, doc = keys[key]
        if vk == "object":
            if not isinstance(val.v, str) or (scene and val.v not in objects) or env.scene is None:
                P.error(f"learning reward: '{key}' must be a scene object ({doc})"
                        + (f"{did_you_mean(str(val.v), objects)}; objects: {', '.join(objects) or 'none'}"
                           if env.scene is not None else ": the skill declares no 'scene:'"), val.loc)
                continue
            out[key] = val.v
        elif vk in ("nonneg", "pos"):
            if not _num(val) or val.v < 0 or (vk == "pos" and val.v == 0):
                P.error(f"learning reward: '{key}' must be a number {'> 0' if vk == 'pos' else '>= 0'} ({doc})", val.loc)
                continue
            out[key] = float(val.v)
        elif vk in ("vec2", "vec3"):
            n = int(vk[-1])
            items = val.v if isinstance(val.v, list) else None
            if not items or len(items) != n or not all(_num(i) for i in items) or \
                    math.sqrt(sum(float(i.v) ** 2 for i in items)) < 1e-9:
                P.error(f"learning reward: '{key}' must be a non-zero list of {n} numbers ({doc})", val.loc)
                continue
            out[key] = tuple(float(i.v) for i in items)
        elif vk == "frame":
            if not isinstance(val.v, str) or not val.v:
                P.error(f"learning reward: '{key}' must be a frame name ({doc})", val.loc)
                continue
            env.frames_used.setdefault(val.v, val.loc)  # checked against the robot like every frame
            out[key] = val.v
        elif vk == "points":
            pts = []
            for p in val.v if isinstance(val.v, list) else ():
                if isinstance(p.v, str):
                    c = env.constants.get(p.v)
                    if not isinstance(c, np.ndarray) or c.shape != (3,):
                        P.error(f"learning reward: '{p.v}' is not a 3-vector constant{did_you_mean(p.v, env.constants)}",
                                p.loc)
                        continue
                    pts.append(tuple(float(x) for x in c))
                elif isinstance(p.v, list) and len(p.v) == 3 and all(_num(i) for i in p.v):
                    pts.append(tuple(float(i.v) for i in p.v))
                else:
                    P.error(f"learning reward: each of '{key}' must be [x, y, z] or a constant's name", p.loc)
            if not isinstance(val.v, list) or not val.v:
                P.error(f"learning reward: '{key}' must be a non-empty list of points ({doc})", val.loc)
            elif len(pts) == len(val.v):
                out[key] = tuple(pts)
        elif vk == "pairs":
            pairs = []
            ok = isinstance(val.v, list)
            for p in val.v if ok else ():
                names = [i.v for i in p.v] if isinstance(p.v, list) else None
                if not names or len(names) != 2 or not all(isinstance(n, str) for n in names):
                    P.error(f"learning reward: each of '{key}' must be a pair [a, b] of scene names", p.loc)
                    ok = False
                    continue
                for n in names:
                    if scene and n not in scene:
                        P.error(f"learning reward: '{key}' names '{n}', which the scene lacks"
                                f"{did_you_mean(n, scene)}", p.loc)
                        ok = False
                pairs.append(tuple(sorted(names)))
            if not isinstance(val.v, list):
                P.error(f"learning reward: '{key}' must be a list of pairs [[a, b], ...]", val.loc)
            if ok:
                out[key] = tuple(pairs)
    for key in _REQUIRED[kind]:
        if key not in v:
            P.error(f"learning reward: a {kind} reward needs '{key}' ({keys[key][1]})", node.loc)
    return out
