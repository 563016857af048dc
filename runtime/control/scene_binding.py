"""A skill's scene, bound to a robot: the DART world it acts in, and what each tick reads of it.

`build_world` turns the skill's `SceneSpec` (plain data from ``motorik.tasks``) into
``motorik.robots`` objects (same field names) and a `Simulation` holding them. What only
the robot and DART can tell becomes a located `SkillError` at the object's line: a tool or
sensor on a link the robot lacks, a file DART cannot read, a tool the arm cannot carry
(`motorik.robots.payload`), objects (the robot's links among them) that start
interpenetrating deeper than ``PENETRATION_TOLERANCE``.

`SceneReadout` fills the tick's `Snapshot` after each physics step with what the skill's
expressions read (object positions, contacts, forces and torques), and nothing else; it
lives in the tick and allocates only the small arrays it hands over.
"""
from __future__ import annotations

from dataclasses import fields

import numpy as np

PENETRATION_TOLERANCE = 2e-3  # [m] deeper than this at the start is a scene error, not resting contact

__all__ = ["PENETRATION_TOLERANCE", "build_world", "robot_scene", "scene_problems", "SceneReadout"]


def robot_scene(scene):
    """``(objects, sensors)`` for ``motorik.robots`` from a `SceneSpec` (or None: empty lists).

    Raises RobotError (unlocated) for values the robot layer refuses; `build_world` locates them.
    """
    from motorik.robots import ForceTorqueSensorSpec, SceneObject

    if scene is None:
        return [], []
    keys = [f.name for f in fields(SceneObject)]
    objects = [SceneObject(**{k: getattr(o, k) for k in keys}) for o in scene.objects]
    skeys = [f.name for f in fields(ForceTorqueSensorSpec)]
    sensors = [ForceTorqueSensorSpec(**{k: getattr(s, k) for k in skeys}) for s in scene.sensors]
    return objects, sensors


def _locate(skill, exc, scene):
    """The SkillError for a RobotError raised while building ``scene``: at the object it names."""
    from motorik.tasks import Loc, SkillError

    msg = str(exc)
    for item in (*scene.objects, *scene.sensors):
        if f"'{item.name}'" in msg:
            field = "mass" if "cannot carry" in msg else "attach" if "attach link" in msg else ("link" if "is not a link" in msg else "file" if "file" in msg else None)
            return SkillError(msg, item.locs.get(field, item.loc) if field else item.loc)
    return SkillError(msg, scene.loc if scene.loc.file != "<string>" else Loc(skill.file, 1, 1))


def build_world(robot, skill, dt: float, *, joint_damping: bool = False, check_penetration: bool = True):
    """The simulation of ``robot`` holding ``skill``'s scene (the robot alone without one).

    Raises
    ------
    SkillError
        At the scene entry that DART or the robot refuses, or at the later-declared object of
        each pair that starts interpenetrating (the message names both and the depth).
    """
    from motorik.errors import MotorikError
    from motorik.tasks.errors import Problems

    scene = getattr(skill, "scene", None)
    if scene is None:
        return robot.simulation(dt, joint_damping=joint_damping)
    try:
        objects, sensors = robot_scene(scene)
        sim = robot.simulation(dt, joint_damping=joint_damping, scene=objects, sensors=sensors)
        robot.tool_model(objects)  # a tool the arm cannot carry is refused here, at its line
    except MotorikError as exc:
        raise _locate(skill, exc, scene) from None
    if check_penetration:
        P = Problems()
        order = {o.name: i for i, o in enumerate(scene.objects)}
        for a, b, depth in sim.penetrations(PENETRATION_TOLERANCE):
            later = max((a, b), key=lambda n: order.get(n, -1))
            spec = scene.find(later)
            other = b if later == a else a
            P.error(f"scene objects '{a}' and '{b}' interpenetrate by {depth * 1e3:.1f} mm at the start; "
                    f"move '{later}' (or '{other}') apart", spec.loc if spec is not None else scene.loc)
        P.raise_if_errors()
    return sim


def scene_problems(robot, skill) -> list:
    """Every problem `build_world` would raise, as a list of `Problem` (for `motorik check`)."""
    from motorik.tasks import SkillError

    try:
        build_world(robot, skill, 1e-3)
    except SkillError as exc:
        return list(exc.problems)
    return []


class SceneReadout:
    """Copies what a skill's expressions read of the world into the tick's snapshot (lives in the tick).

    Parameters
    ----------
    skill : motorik.tasks.Skill
        Its ``objects_used``, ``forces_used`` and ``contacts_used`` say what to read.
    sim : motorik.robots.Simulation
        The world built by `build_world`.
    """

    def __init__(self, skill, sim):
        self.sim = sim
        self.objects = sorted(skill.objects_used)
        self.forces = sorted(skill.forces_used)
        self.sensors = {n: sim.sensors[n] for n in self.forces if n in sim.sensors}
        self.bodies = {n: sim.objects[n] for n in self.forces if n in sim.objects}
        self.uses_contacts = bool(skill.contacts_used)

    def fill(self, S) -> None:
        """Set ``S.objects``, ``S.contacts``, ``S.forces``, ``S.torques`` from the last step."""
        sim = self.sim
        if self.objects:
            S.objects = {n: sim.object_position(n) for n in self.objects}
        contacts = sim.contacts
        if self.uses_contacts and contacts is not None:
            S.contacts = contacts.pairs
        if self.forces:
            forces, torques = {}, {}
            for n, s in self.sensors.items():
                forces[n], torques[n] = s.force.copy(), s.torque.copy()
            for n, b in self.bodies.items():
                w = contacts.wrench_on((n,), np.array(b.body.getTransform().translation()))
                forces[n], torques[n] = w[:3], w[3:]
            S.forces, S.torques = forces, torques
