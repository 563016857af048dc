"""What the torque limits cannot produce: `motorik check`'s warnings about force targets and payloads.

A skill can ask for more than the motors have. Two cases are caught before it runs (as
warnings at the entry's line; the runtime's limit watch faults if it happens anyway):

* a ``force:`` target ``f`` [N] pressed along ``−n`` at the primitive's frame needs the joint
  torques ``τ = G(q) + J_v(q)ᵀ (−f n)`` (the static balance of 4.1 with an external wrench,
  ``J_v`` the frame Jacobian's linear rows); at the robot's rest posture (the one posture a
  skill file fixes) a joint whose ``|τ_i|`` exceeds its limit cannot produce it. A target
  given by a learnable is checked at its upper bound (what the learner may reach);
* the tools welded to the arm (`motorik.robots.payload.payload_reach`): in which fraction of
  the joint box the torque limits cannot hold the arm and its tools (a tool that cannot be
  held even at the rest posture is an error of the scene, from `build_world`).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["capacity_problems", "force_torque"]


def force_torque(model, frame: str, normal, target: float, q) -> np.ndarray:
    """``G(q) + J_v(q)ᵀ (−target · normal)`` (nv,) [N m]: the static torque that presses ``target``
    [N] along ``−normal`` (3,) at ``frame``'s origin in posture ``q`` (nv,)."""
    n = np.asarray(normal, dtype=float)
    J = model.frame_jacobian(q, frame)[:3]
    return model.gravity(q) + J.T @ (-float(target) * n)


def _target(spec, skill) -> tuple[float, str]:
    f = spec.force
    if f.target_param:
        low, high = skill.parameter_bounds.get(f.target_param, (f.target, f.target))
        value = high if math.isfinite(high) else skill.parameters.get(f.target_param, f.target)
        return float(value), f" (learnable '{f.target_param}' at its upper bound)"
    return float(f.target), ""


def capacity_problems(robot, skill) -> list:
    """Warnings (`motorik.tasks.Problem`) for force targets and payloads ``robot``'s torque
    limits cannot produce; [] when there is nothing to say. ``robot`` is a `motorik.robots.Robot`."""
    from motorik.errors import MotorikError
    from motorik.robots.payload import payload_reach
    from motorik.tasks import Problem

    from .scene_binding import robot_scene

    out = []
    try:
        objects, _ = robot_scene(getattr(skill, "scene", None))
        model = robot.tool_model(objects)
    except MotorikError:
        return []  # the scene's own errors come from scene_problems
    q = model.q_rest
    tau_max = np.where(np.asarray(model.tau_max) > 0, model.tau_max, np.inf)
    for name, spec in skill.primitives.items():
        f = getattr(spec, "force", None)
        frame = getattr(spec.space, "frame", None)
        if f is None or frame is None or frame not in model.frame_names:
            continue
        target, how = _target(spec, skill)
        tau = np.abs(force_torque(model, frame, f.normal, target, q))
        ratio = tau / tau_max
        i = int(np.argmax(ratio))
        if ratio[i] > 1.0:
            out.append(Problem("warning",
                               f"primitive '{name}': force target {target:g} N{how} at {frame} needs {tau[i]:.4g} N m "
                               f"at {model.joint_names[i]} at the rest posture, beyond its torque limit "
                               f"{tau_max[i]:.4g} N m: the arm cannot press that hard",
                               f.locs.get("target", f.loc)))
    tools = [o for o in objects if o.attach]
    if tools:
        fraction, where = payload_reach(model)
        if fraction > 0:
            names = ", ".join(f"'{t.name}' ({t.mass:g} kg)" for t in tools)
            scene = skill.scene
            loc = next((o.loc for o in scene.objects if o.name == tools[0].name), scene.loc)
            out.append(Problem("warning",
                               f"tools {names}: the torque limits cannot hold the arm with them in "
                               f"{fraction:.0%} of its joint box (worst sampled posture: {where}); a run that goes "
                               f"there faults and holds", loc))
    return out
