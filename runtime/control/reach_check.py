"""Goals a robot cannot reach: `motorik check`'s warnings before a run stops at a limit.

A skill file can be valid and still ask for what the robot cannot do: the runtime keeps the
joints inside their limits above every task, so a goal outside them is never reached and the
primitive ends short of it (a ``reached`` criterion then never fires). Told where it is cheap:

* a joint-space goal outside the joint's position limits: the URDF's, tightened by the
  skill's ``limits:`` (`limits.JointLimits.for_robot`), given in the primitive (``goal:``, a
  rhythmic ``anchor:``) or by a constant reset of ``g``;
* a frame position goal farther from the chain's first joint than the chain can stretch:
  the sum of the distances between successive joint origins up to the frame (at the rest
  posture; rigid links keep them), plus the travel of prismatic joints. It is an upper bound
  on the reach, so only goals that are out of reach for certain are reported.

Orientation goals and goals that depend on the state (``pos('box') + ...``) are not judged.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["goal_problems", "chain_reach"]


def chain_reach(model, frame: str) -> tuple[np.ndarray, float]:
    """``(origin (3,) [m], reach [m])``: where the chain that moves ``frame`` starts (the
    origin of its first joint, in the base frame) and an upper bound on how far from there
    ``frame``'s origin can get. ``model`` is a `motorik.robots.RobotModel`; inf when a
    prismatic joint on the chain has no finite travel."""
    import pinocchio as pin

    pm = model.pin_model
    data = pm.createData()
    pin.forwardKinematics(pm, data, np.asarray(model.q_rest, dtype=float))
    pin.updateFramePlacements(pm, data)
    fid = pm.getFrameId(frame)
    joint = pm.frames[fid].parentJoint
    chain = []
    while joint > 0:
        chain.append(joint)
        joint = pm.parents[joint]
    chain.reverse()
    if not chain:  # a frame on the base: it does not move
        return np.asarray(data.oMf[fid].translation, dtype=float).copy(), 0.0
    points = [np.asarray(data.oMi[j].translation, dtype=float) for j in chain]
    points.append(np.asarray(data.oMf[fid].translation, dtype=float))
    reach = sum(float(np.linalg.norm(b - a)) for a, b in zip(points, points[1:]))
    for j in chain:
        kind = pm.joints[j].shortname()
        if "Prismatic" in kind or kind.startswith("JointModelP"):
            i = pm.joints[j].idx_q
            travel = float(model.q_upper[i] - model.q_lower[i])
            reach += travel if math.isfinite(travel) and abs(travel) < 1e100 else math.inf
    return points[0].copy(), reach


def _joint_goals(spec, skill):
    """``(goal vector, loc, how)`` of every fixed goal of a joint or frame primitive: the one the
    entry writes, and every constant reset of its ``g``."""
    out = []
    if getattr(spec, "goal_loc", None) is not None:
        g = getattr(spec.dmp, "anchor", None) if spec.kind == "rhythmic" else spec.dmp.g
        if g is not None:
            out.append((np.asarray(g, dtype=float), spec.goal_loc, "its goal" if spec.kind != "rhythmic" else "its anchor"))
    for r in _resets(getattr(skill, "graph", None)):
        if r.prim == spec.name and r.param == "g" and r.expr.const is not None:
            out.append((np.asarray(r.expr.const, dtype=float).reshape(-1), r.expr.loc, "the goal a reset sets"))
    return out


def _resets(graph):
    """Every `Reset` of an automaton (modes, edges) or a Petri net (places, transitions)."""
    holders = []
    if graph is None:
        return holders
    for m in getattr(graph, "modes", {}).values():
        holders.append(m)
        holders.extend(getattr(m, "exits", ()) or getattr(m, "edges", ()))
    holders.extend(getattr(graph, "edges", ()) or ())
    holders.extend(getattr(graph, "places", {}).values())
    holders.extend(getattr(graph, "transitions", ()) or ())
    seen, out = set(), []
    for h in holders:
        for r in getattr(h, "resets", ()) or ():
            if id(r) not in seen:
                seen.add(id(r))
                out.append(r)
    return out


def goal_problems(robot, skill) -> list:
    """Warnings (`motorik.tasks.Problem`) for the fixed goals of ``skill`` that ``robot`` (a
    `motorik.robots.Robot`) cannot reach (see the module doc); [] when there is nothing to say.
    ``skill``: a `Skill`, or what the loader declared of one that failed (`loader.Declared`:
    its primitives, no graph)."""
    from motorik.errors import MotorikError
    from motorik.tasks import Problem

    from .limits import JointLimits

    model = robot.model
    urdf, _ = JointLimits.for_robot(model)
    try:
        limits, _ = JointLimits.for_robot(model, getattr(skill, "limits", None), where=str(skill.path or skill.name))
    except MotorikError:  # a limits: block the robot refuses has its own error when the skill runs
        limits = urdf
    frames = set(model.frame_names)
    out = []
    reach_cache: dict = {}
    for name, spec in skill.primitives.items():
        goals = _joint_goals(spec, skill)
        if not goals:
            continue
        kinds = getattr(spec.dmp, "channel_kinds", None) or ("position",) * spec.dmp.n_dims
        pos = [i for i, k in enumerate(kinds) if k == "position"]
        indices = getattr(spec.space, "indices", None)
        for g, loc, how in goals:
            if len(g) != len(kinds) and len(g) != len(pos):
                continue  # a vector of the wrong length has its own error
            g = g[pos] if len(g) == len(kinds) else g
            if indices is not None:
                for value, j in zip(g.tolist(), indices):
                    if not 0 <= j < model.nv:
                        continue
                    lo, hi = float(limits.q_lower[j]), float(limits.q_upper[j])
                    tightened = lo != float(urdf.q_lower[j]) or hi != float(urdf.q_upper[j])
                    limits_from = "the skill's limits:" if tightened else "the URDF"
                    if not lo <= value <= hi:
                        out.append(Problem("warning", f"primitive '{name}': {how} {value:g} rad for "
                                                      f"{model.joint_names[j]} (joint {j}) is outside its position limits "
                                                      f"[{lo:.5g}, {hi:.5g}] ({limits_from}): the joint stops at the "
                                                      f"limit and the goal is never reached", loc))
            elif getattr(spec.space, "position", False) and spec.space.frame in frames:
                frame = spec.space.frame
                if frame not in reach_cache:
                    reach_cache[frame] = chain_reach(model, frame)
                origin, reach = reach_cache[frame]
                d = float(np.linalg.norm(g[:3] - origin))
                if d > reach:
                    out.append(Problem("warning", f"primitive '{name}': {how} [{', '.join(f'{x:g}' for x in g[:3])}] is "
                                                  f"{d:.3f} m from where {frame}'s chain starts ([{', '.join(f'{x:.3g}' for x in origin)}]); "
                                                  f"{model.name if hasattr(model, 'name') else 'the robot'} reaches at most "
                                                  f"{reach:.3f} m: the goal is out of reach", loc))
    return out
