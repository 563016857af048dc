"""A primitive's ``force:`` block: it presses on the world through a force law (plain data, checked).

::

    wipe:
      frame: panda_hand
      rhythmic: {period: 2.0, weights: ...}    # the motion in the surface's plane
      force:
        law: hybrid          # hybrid (4.37-4.40), impedance (4.32-4.33) or push
        sensor: hand         # the scene's force/torque sensor that closes the loop
        normal: [0, 0, 1]    # the surface normal, world axes, pointing away from the surface
        target: 10           # [N] the force the robot presses with, along -normal (or a learnable's name)

``hybrid``: the DMP drives the frame in the surface's plane; along the normal the contact is
a constraint (``HybridForce``) and the commanded force is ``target`` plus an integral of the
force error measured by ``sensor`` (``gain`` [1/s]); ``kp``/``kd`` hold the frame on the
surface point where the primitive started. ``impedance``: the frame behaves like ``mass``,
``damping``, ``stiffness`` (4.32) around the DMP's motion, with the set-point pushed into
the surface so that the steady contact force is ``target``, and the measured force as
``F_C`` (``mass`` must exceed the arm's apparent mass along the normal for that loop to be
stable; default 10 kg).
``push``: the DMP drives the frame in all directions (a stroke that pushes an object) and
pressing with ``target`` along ``-normal`` is superimposed on it (runtime/control/force_binding.py).
Only frame-position primitives can press.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from . import value_limits as VL
from .errors import Loc, Problems, did_you_mean
from .schema import check_map
from .yamlsrc import Y

__all__ = ["ForceSpec", "LAWS", "parse_force"]

LAWS = ("hybrid", "impedance", "push")


@dataclass(frozen=True)
class ForceSpec:
    """The force law of a primitive (see the module docstring); units SI, vectors in world axes."""

    law: str
    sensor: str
    normal: tuple  # unit (3,)
    target: float  # [N]
    target_param: str = ""  # a learnable's name whose value is the target, or ""
    gain: float = 5.0  # [1/s] integral gain of the force loop (hybrid)
    kp: float = 100.0  # [1/s²] hold on the surface (hybrid)
    kd: float = 20.0  # [1/s]
    mass: float = 10.0  # [kg] impedance M_d (above the arm's apparent mass: see force_binding)
    damping: float = 200.0  # [N s/m] impedance D_d
    stiffness: float = 1000.0  # [N/m] impedance P_d
    loc: Loc = field(default_factory=Loc)
    locs: dict = field(default_factory=dict)


def _num(n: Y) -> bool:
    return isinstance(n.v, (int, float)) and not isinstance(n.v, bool) and math.isfinite(n.v)


def parse_force(node: Y, space, env, P: Problems, what: str) -> ForceSpec | None:
    """The ``force:`` block of a primitive with ``space``; problems go to `P` (None if any)."""
    if not check_map(node, "force", f"{what} force", P):
        return None
    v = node.v
    n_err = len(P.errors)
    if space is not None and not (getattr(space, "frame", None) and space.position and not space.orientation):
        P.error(f"{what}: only a frame-position primitive (frame: ..., orientation: false) can press with 'force:'",
                node.loc)
    law = v["law"].v if "law" in v else "hybrid"
    if law not in LAWS:
        P.error(f"{what} force: unknown law '{law}'{did_you_mean(law, LAWS)}; laws: {', '.join(LAWS)}", v["law"].loc)
    sensor = v["sensor"].v if "sensor" in v else ""
    if "sensor" in v:
        scene = env.scene
        sensors = [n for n, k in (scene or {}).items() if k == "sensor"]
        if scene is None:
            P.error(f"{what} force: needs a world with a force sensor: the skill declares no 'scene:'", v["sensor"].loc)
        elif scene and sensor not in sensors:  # an empty dict: the scene is broken and reported
            P.error(f"{what} force: unknown sensor '{sensor}'{did_you_mean(sensor, sensors)}; "
                    f"the scene's sensors: {', '.join(sensors) or 'none'}", v["sensor"].loc)
    normal = (0.0, 0.0, 1.0)
    if "normal" in v:
        nv = [i.v for i in v["normal"].v] if isinstance(v["normal"].v, list) else None
        norm = math.sqrt(sum(x * x for x in nv)) if nv and len(nv) == 3 and all(_num(i) for i in v["normal"].v) else 0.0
        if norm < 1e-9:
            P.error(f"{what} force: 'normal' must be a non-zero list of 3 numbers (world axes)", v["normal"].loc)
        else:
            normal = tuple(x / norm for x in nv)
    target, target_param = 0.0, ""
    t = v.get("target")
    if t is None:
        pass  # required: reported by check_map
    elif isinstance(t.v, str):
        if t.v not in env.params:
            P.error(f"{what} force: 'target' names no learnable parameter '{t.v}'{did_you_mean(t.v, env.params)}; "
                    "give a number [N] or declare it under 'learnable:'", t.loc)
        else:
            target_param, target = t.v, float(env.params[t.v])
            env.params_used.add(t.v)
    elif _num(t) and 0 <= t.v <= VL.FORCE_MAX:
        target = float(t.v)
    else:
        P.error(f"{what} force: 'target' must be a force {VL.within(None, 'FORCE_MAX', 'N')} or a learnable's name, "
                f"got {t.v!r}", t.loc)
    gains = {}
    for key in ("gain", "kp", "kd", "mass", "damping", "stiffness"):
        if key in v:
            gains[key] = float(v[key].v)  # kinds checked by the schema
    if "mass" in gains and gains["mass"] <= 0:
        P.error(f"{what} force: 'mass' must be > 0 [kg] (the desired inertia is inverted)", v["mass"].loc)
    if len(P.errors) > n_err:
        return None
    return ForceSpec(law, sensor, normal, target, target_param, loc=node.loc, locs={k: n.loc for k, n in v.items()},
                     **gains)
