"""The world a daemon's skill runs in: built off the loop, installed at the safe point.

A skill with a ``scene:`` (or force primitives) acts in its own DART world (objects,
contact, force/torque sensors: `learning.world_runtime.WorldRuntime`); a skill without one
drives the robot alone. The daemon keeps one robot-alone `Runtime` for its whole life and
builds a new world for every *start* of a scene skill:

* `prepare` (on the command's thread: DART, meshes and the compiled core cost tens of
  milliseconds to seconds, never the tick's) builds the world with the scene's objects at
  their declared poses, at rest, and binds the skill to it. A hot reload of the running
  skill with the same scene keeps the world it runs in (only the skill is prepared).
* `install` (at the safe point: assignments and one collision query, ~0.3 ms for
  wipe_table) places the robot in it and `commit` hands the loop over: **the robot carries over** — joint positions and velocities, the simulated time, the
  graph's time origin, pending events and the loop's real-time statistics — exactly as a real
  arm would stand in a rearranged cell; it never jumps to the skill's initial posture. The
  objects are where the scene declares them. If the robot at that moment intersects one of
  them (deeper than `PENETRATION_TOLERANCE`: the hand inside the table) the start is refused
  with a ``conflict`` naming both, and nothing changes: the robot goes on as before (move it
  clear with a skill without a scene, then start again). A swap between two scene skills
  with different scenes is such a start: the robot's state carries, the old world's objects
  vanish, the new ones appear clear of the robot or the swap is refused.

A ``start`` while that very skill object runs (its primitives are in the tick's hands) is
the one start that keeps the world as it is, objects where they are now: its log's
re-simulation rebuilds the declared scene and differs if an object had moved. A world out of
use is released (`WorldRuntime.release`): the daemon freezes what it builds out of the
collector's reach (``loop.gc_guard``), so a cycle left in it would never be freed.

Hostile input: the scene was checked by the loader under `tasks.input_limits` (its object
count `SCENE_OBJECTS`, each mesh under `MESH_BYTES` and confined to the skill directories);
here URDF/SDF objects are refused (the files they name are resolved by DART, outside the
confinement) and any failure of DART while building becomes a located `SkillError` at the
scene, never an exception out of the command.
"""
from __future__ import annotations

from dataclasses import dataclass

from motorik.errors import MotorikError
from motorik.tasks.errors import Loc, SkillError

from ..control.scene_binding import PENETRATION_TOLERANCE, build_world, robot_scene
from ..io.errors import WireError
from ..io.scene_view import scene_config
from ..learning.world_runtime import WorldRuntime, needs_world, scene_key

__all__ = ["PreparedWorld", "commit", "describe", "discard", "install", "prepare", "world_key"]

UNCONFINED_SHAPES = ("urdf", "sdf")  # objects whose files name further files DART opens itself


@dataclass
class PreparedWorld:
    """A skill made ready to run (off the loop).

    runtime : Runtime
        Where it runs: the daemon's robot-alone runtime, the current world (a hot reload), or
        a new `WorldRuntime` (``fresh``) not yet ticked.
    prepared : ActiveSkill
        ``runtime.prepare(skill)``.
    scene : dict or None
        ``scene_view.scene_config`` of its world for the I/O (None: the robot alone).
    """

    skill: object
    runtime: object
    prepared: object
    scene: dict | None
    fresh: bool
    placed_t: float | None = None  # [s] simulated time at which `install` placed the robot in it


def world_key(runtime) -> tuple:
    """The `scene_key` of the world `runtime` simulates (``()``: the robot alone)."""
    return runtime.scene_key if isinstance(runtime, WorldRuntime) else ()


def _where(skill) -> Loc:
    scene = getattr(skill, "scene", None)
    loc = getattr(scene, "loc", None)
    return loc if loc is not None and loc.file != "<string>" else Loc(str(skill.path or skill.name), 1, 1)


def prepare(skill, *, alone, current, robot, on_record, on_event, plant=None, reuse_current: bool = False) -> PreparedWorld:
    """Make `skill` ready to run, on the calling (command) thread.

    Parameters
    ----------
    alone : Runtime
        The daemon's robot-alone runtime (skills without a scene run there).
    current : Runtime
        The runtime ticking now (its robot state seeds the new world's collision check).
    reuse_current : bool
        A hot reload: when `current` already simulates the skill's scene, bind the skill to
        it instead of building a new world.

    Raises SkillError at the scene (a URDF/SDF object, DART refusing it, objects that start
    interpenetrating, the robot where it stands inside an object) or whatever
    `Runtime.prepare` raises; nothing changes then.
    """
    if not needs_world(skill):
        return PreparedWorld(skill, alone, alone.prepare(skill), None, False)
    if plant is not None:
        raise SkillError("the skill declares a scene or force primitives; the daemon drives a real robot, whose world "
                         "is not modelled: run it in simulation", _where(skill))
    key = scene_key(getattr(skill, "scene", None))
    objects, sensors = robot_scene(getattr(skill, "scene", None))
    cfg = scene_config(objects, sensors) if getattr(skill, "scene", None) is not None else None
    if reuse_current and world_key(current) == key and isinstance(current, WorldRuntime):
        return PreparedWorld(skill, current, current.prepare(skill), cfg, False)
    scene = getattr(skill, "scene", None)
    for o in getattr(scene, "objects", ()):
        if o.shape in UNCONFINED_SHAPES:
            raise SkillError(f"scene object '{o.name}': a {o.shape} object names further files (meshes) that DART opens "
                             "itself, outside the skill directories; the daemon builds primitive shapes and meshes only "
                             "(run this skill with `motorik run`)", o.loc)
    q, _ = current.sim.state()
    config = current.config
    try:
        # the scene as `motorik run` checks it (objects and the robot's links at the world's
        # initial posture, located at the later object); the robot where it really stands is
        # checked against the objects when the world is installed (`install`)
        sim = build_world(robot, skill, config.dt)
        rt = WorldRuntime(skill, robot, config=config, sim=sim, q0=q, on_record=on_record, on_event=on_event,
                          load=False)
        # one set of real-time statistics runs on across worlds (overruns, jitter); the new
        # runtime's own buffers are freed here, not at the safe point (~0.2 ms of munmap)
        rt.realtime = current.realtime
    except MotorikError:
        raise
    except Exception as exc:  # noqa: BLE001 - whatever DART raises for a hostile scene is the load's error
        raise SkillError(f"the scene cannot be built: {type(exc).__name__}: {exc}", _where(skill)) from None
    return PreparedWorld(skill, rt, rt.prepare(skill), cfg, True)


def install(world: PreparedWorld, current):
    """At the safe point, first step: place the robot of `current` (positions, velocities,
    simulated time) into the runtime `world` runs in and check it against that world's
    objects; `current` itself when they are the same. Raises WireError (``conflict``) when
    the robot where it is now would intersect one of the new world's objects. Changes nothing
    of `current` (a later step may still fail: `commit` makes the move)."""
    rt = world.runtime
    if rt is current or world.placed_t == current.sim.t:  # the same, or placed at this safe point already
        return rt
    q, qd = current.sim.state()
    rt.sim.set_state(q, qd)
    rt.sim.set_time(current.sim.t)
    if world.fresh:
        problems = rt.sim.penetrations(PENETRATION_TOLERANCE)
        if problems:
            a, b, depth = problems[0]
            raise WireError(f"cmd/start: skill {world.skill.name!r}: '{a}' and '{b}' of its world would interpenetrate by "
                            f"{depth * 1e3:.1f} mm where the robot stands now; nothing started: move the robot clear "
                            "(a skill without a scene) and start again", code="conflict")
    # a fresh world's objects are where the scene declares them, at rest, its sensors seeded
    # (WorldRuntime's reset when it was built), as a re-simulation of the log builds it
    rt.t0 = current.t0
    world.placed_t = current.sim.t
    return rt


def commit(rt, current):
    """At the same safe point, last step: `rt` (from `install`) takes over from `current`: the
    loop's real-time statistics and the events posted but not yet seen move over, `current`
    is emptied (a robot-alone runtime is kept for the next skill without a scene). Returns
    `current` when it is a world now out of use (released: the caller lets go of it off the
    loop, since freeing a DART world takes ~1 ms), else None."""
    if rt is current:
        return None
    rt.realtime = current.realtime  # overruns and jitter run on across worlds (already so for a prepared world)
    for name in current._take_external():  # events posted but not yet seen reach the skill's first tick
        rt.post_event(name)
    rt.paused = False
    current.load(None)
    current.paused = False
    current.restart()
    if isinstance(current, WorldRuntime):
        current.release()
        return current
    return None


def discard(world, current) -> None:
    """A `PreparedWorld` that was not installed (a load without start, a refused start): its new
    world is released (`WorldRuntime.release`) so that dropping it frees it."""
    if world is not None and world.fresh and world.runtime is not current:
        world.runtime.release()


def describe(runtime) -> dict:
    """What status says of the world `runtime` simulates: ``{objects: [names], sensors: [names]}``
    (empty lists for the robot alone)."""
    if not isinstance(runtime, WorldRuntime):
        return {"objects": [], "sensors": []}
    return {"objects": list(runtime.sim.object_names), "sensors": list(runtime.sim.sensors)}
