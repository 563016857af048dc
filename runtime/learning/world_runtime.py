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
and angular velocity; `Simulation.object_states`) for the state record, tf and the log, and
``wrenches``, the (s, 6) readings of the force/torque sensors after the step (the wrench
channels of the log, ``io.scene_view``). Both are the tick's own hooks, not a copy of its
code: the world's readouts reach the guards through ``ActiveSkill``'s ``readout`` and the
record is made by ``Runtime._make_record``. Without an ``on_record``, or with ``world_records``
False, no world record is made (learning reads the simulation directly and pays nothing for it).

It lives in ``runtime/learning`` because that is the lowest room that may build on the
tick (``loop``) and that both the service (run, daemon, resim) and the learners' episodes
can import; the hooks it uses are listed in its methods.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.errors import RuntimeSetupError
from ..control.force_binding import ForcePrimitive
from ..control.scene_binding import SceneReadout, build_world, robot_scene
from ..loop.config import RuntimeConfig
from ..loop.record import TickRecord
from ..loop.tick import Runtime

__all__ = ["WorldRuntime", "WorldTickRecord", "make_runtime", "needs_world", "scene_key"]

@dataclass(slots=True)
class WorldTickRecord(TickRecord):
    """A `TickRecord` with the world after this tick's physics step: ``objects`` (k, 13), rows
    in the scene's object order (position [m], quaternion x y z w, linear [m/s] and angular
    [rad/s] velocity, world frame); ``wrenches`` (s, 6), rows in the scene's sensor order
    (measured force [N] and torque [N m], world-aligned axes at the sensor's link)."""

    objects: np.ndarray = None
    wrenches: np.ndarray = None


def scene_key(scene) -> tuple:
    """What makes two scenes the same world (objects and sensors without source locations)."""
    if scene is None:
        return ()
    objects, sensors = robot_scene(scene)
    return tuple(objects), tuple(sensors)


def needs_world(skill) -> bool:
    """The skill acts in a world: it declares a ``scene:`` or has primitives with a ``force:`` block."""
    return getattr(skill, "scene", None) is not None or any(getattr(s, "force", None) is not None
                                                            for s in skill.primitives.values())


class WorldRuntime(Runtime):
    """`Runtime` for a skill with a ``scene:`` (see the module docstring).

    Parameters are `Runtime`'s; ``sim`` and ``controller_model`` default to the skill's world
    and the tool model. A hot swap (`swap`) must keep the same scene: the world is built once.
    ``load=False`` builds the skill's world without loading the skill (the daemon prepares it
    off the loop and installs it at a safe point: `Runtime.load` with the `prepare` d skill).
    """

    def __init__(self, skill, robot, *, config: RuntimeConfig | None = None, sim=None, controller_model=None,
                 q0=None, on_record=None, on_event=None, load: bool = True):
        config = config or RuntimeConfig()
        self._scene_key = scene_key(getattr(skill, "scene", None))
        if sim is None:
            sim = build_world(robot, skill, config.dt)
        from motorik.robots.plant import capabilities_of

        if not capabilities_of(sim).world:
            raise RuntimeSetupError(f"{skill.path or skill.name}: its scene or force primitives need a plant with a world "
                                    f"(objects, sensors); {type(sim).__name__} has none")
        if controller_model is None:
            controller_model = robot.tool_model(list(self._scene_key[0]) if self._scene_key else [])
        super().__init__(skill if load else None, robot, config=config, sim=sim, controller_model=controller_model,
                         q0=q0, on_record=on_record, on_event=on_event)
        self._sensor_list = list(self.sim.sensors.values())
        self._make_record = self._world_record
        # whether the records carry the world (objects, wrenches): a caller whose records are
        # neither published nor logged (`motorik run --fast --no-log --no-bus`) turns it off
        self.world_records = True

    def release(self) -> None:
        """Break the one reference cycle a world runtime has (its record hook is its own bound
        method), so that it is freed by reference counting once out of use: a daemon freezes
        what it builds out of the collector's reach (``loop.gc_guard``), and a frozen cycle is
        never collected. Its records are plain `TickRecord` s afterwards."""
        self._make_record = TickRecord

    @property
    def scene_key(self) -> tuple:
        """The `scene_key` of the world this runtime was built for."""
        return self._scene_key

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

    def _readout(self, skill) -> SceneReadout:
        """The hook of `Runtime._install`: the skill's guards read this world every tick."""
        return SceneReadout(skill, self.sim)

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

    def _world_record(self, *fields) -> TickRecord:
        """The tick's record with the world's readouts (`Runtime._make_record`'s hook); a plain
        `TickRecord` when nobody takes records (``on_record`` None: learning)."""
        if self.on_record is None or not self.world_records:
            return TickRecord(*fields)
        sensors = self._sensor_list
        wrenches = np.array([s.wrench for s in sensors]) if sensors else np.zeros((0, 6))
        return WorldTickRecord(*fields, self.sim.object_states(), wrenches)


def make_runtime(skill, robot, **kwargs) -> Runtime:
    """A `WorldRuntime` for a skill with a scene (or force primitives), else a plain `Runtime`."""
    if needs_world(skill):
        return WorldRuntime(skill, robot, **kwargs)
    return Runtime(skill, robot, **kwargs)
