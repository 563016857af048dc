"""A `Runtime` whose robot acts in the skill's world: objects, contact, sensors, force tasks.

`WorldRuntime` is the tick of `runtime/loop/tick.py` with four additions, each at a seam the
tick already has (no copy of its loop):

1. the plant is `build_world(robot, skill)` (the scene's objects and sensors in DART) and the
   controller's model knows the tools welded to the arm (`Robot.tool_model`);
2. before the graph step of every tick, the snapshot gets what the skill's expressions read
   of the world — object positions, contacts, forces and torques (`SceneReadout`), as of the
   physics step that ended the previous tick;
3. a contact explosion (a free object's state not finite) is a fault like the robot's own:
   the exploded object is taken out of the simulation (`Simulation.quarantine`), a ``fault``
   event names it, and the robot goes to the safe hold until a restart (a reset puts the
   objects back);
4. primitives with a ``force:`` block act through `Impedance` or `HybridForce`, closing the
   loop on the measured force (`runtime/control/force_binding.py`).

Every record handed to ``on_record`` is a `WorldTickRecord`: the tick's `TickRecord` plus
``objects``, the (k, 13) object states after the step (position, quaternion x y z w, linear
and angular velocity; `Simulation.object_states`) for the state record, tf and the log.

It lives in ``runtime/learning`` because that is the lowest room that may build on the
tick (``loop``) and that both the service (run, daemon, resim) and the learners' episodes
can import; the hooks it uses are listed in its methods.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..control.errors import RuntimeSetupError
from ..control.force_binding import ForcePrimitive
from ..control.scene_binding import SceneReadout, build_world, robot_scene
from ..loop.active_skill import ActiveSkill
from ..loop.config import RuntimeConfig
from ..loop.record import TickRecord
from ..loop.tick import Runtime

__all__ = ["WorldRuntime", "WorldTickRecord", "make_runtime", "scene_key"]

_RECORD_FIELDS = tuple(f.name for f in fields(TickRecord))


@dataclass(slots=True)
class WorldTickRecord(TickRecord):
    """A `TickRecord` with the world: ``objects`` (k, 13) after this tick's physics step, rows
    in the scene's object order (position [m], quaternion x y z w, linear [m/s] and angular
    [rad/s] velocity, world frame)."""

    objects: np.ndarray = None


class _WorldActiveSkill(ActiveSkill):
    """An `ActiveSkill` whose snapshot also carries the world (hook: before the graph step,
    on the reference and on the compiled path). ``readout`` is set by `WorldRuntime._install`."""

    readout: SceneReadout

    def control(self, t, q, qd, model, dt, phase_stop_gain, external, emit):
        self.readout.fill(self._snapshot)  # the snapshot begin() made; control() fills the rest
        return super().control(t, q, qd, model, dt, phase_stop_gain, external, emit)

    def control_compiled(self, t, q, qd, model, external, emit):
        self.readout.fill(self._snapshot)
        return super().control_compiled(t, q, qd, model, external, emit)


def scene_key(scene) -> tuple:
    """What makes two scenes the same world (objects and sensors without source locations)."""
    if scene is None:
        return ()
    objects, sensors = robot_scene(scene)
    return tuple(objects), tuple(sensors)


class WorldRuntime(Runtime):
    """`Runtime` for a skill with a ``scene:`` (see the module docstring).

    Parameters are `Runtime`'s; ``sim`` and ``controller_model`` default to the skill's world
    and the tool model. A hot swap (`swap`) must keep the same scene: the world is built once.
    """

    def __init__(self, skill, robot, *, config: RuntimeConfig | None = None, sim=None, controller_model=None,
                 q0=None, on_record=None, on_event=None):
        config = config or RuntimeConfig()
        self._scene_key = scene_key(getattr(skill, "scene", None))
        if sim is None:
            sim = build_world(robot, skill, config.dt)
        if controller_model is None:
            controller_model = robot.tool_model(list(self._scene_key[0]) if self._scene_key else [])
        self._user_on_record = on_record
        super().__init__(skill, robot, config=config, sim=sim, controller_model=controller_model, q0=q0,
                         on_record=self._record if on_record is not None else None, on_event=on_event)

    # -- binding: force primitives and the one world -------------------------------------
    def bind(self, skill):
        """`Runtime.bind`, then primitives with a ``force:`` block become `ForcePrimitive` s
        reading their sensor; a skill for another scene is refused (RuntimeSetupError)."""
        if scene_key(getattr(skill, "scene", None)) != self._scene_key:
            raise RuntimeSetupError(f"{skill.path or skill.name}: its scene differs from the world this runtime was "
                                    "built for; a world is built once (start a new run for another scene)")
        bound = super().bind(skill)
        for name, spec in skill.primitives.items():
            if getattr(spec, "force", None) is not None:
                bound[name] = ForcePrimitive(spec, self.model, self.sim, skill.parameters)
        return bound

    def prepare(self, skill, bound=None):
        # Runtime.prepare (its choice of the compiled or the reference path kept), then the
        # ActiveSkill it made reads the world too (hook: the ActiveSkill the tick runs)
        act = super().prepare(skill, bound)
        act.__class__ = _WorldActiveSkill
        act.readout = SceneReadout(skill, self.sim)
        return act

    # -- faults and resets -----------------------------------------------------------------
    def tick(self):
        """`Runtime.tick`, after checking the objects: a non-finite one is quarantined and faults."""
        sim = self.sim
        if sim.objects:
            bad = sim.non_finite_objects()
            if bad:
                for name in bad:
                    sim.quarantine(name)
                self._enter_fault(f"non-finite object state ({', '.join(bad)}) at t={sim.t:.4f} s: contact explosion; "
                                  "the object is taken out of the simulation")
        return super().tick()

    def reset(self, q0=None, qd0=None) -> None:
        """`Runtime.reset` and the objects back at their declared poses, at rest (sensors re-seeded)."""
        super().reset(q0, qd0)
        if self.sim.objects or self.sim.sensors:
            self.sim.reset_scene()

    def _record(self, r: TickRecord) -> None:
        rec = WorldTickRecord(*(getattr(r, f) for f in _RECORD_FIELDS), objects=self.sim.object_states())
        self._user_on_record(rec)


def make_runtime(skill, robot, **kwargs) -> Runtime:
    """A `WorldRuntime` for a skill with a scene (or force primitives), else a plain `Runtime`."""
    has_force = any(getattr(s, "force", None) is not None for s in skill.primitives.values())
    if getattr(skill, "scene", None) is not None or has_force:
        return WorldRuntime(skill, robot, **kwargs)
    return Runtime(skill, robot, **kwargs)
