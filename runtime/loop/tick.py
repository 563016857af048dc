"""The tick loop: skill -> primitives -> constraints -> limit-aware Gauss stack -> plant, once per period.

The plant is what the torques act on (``robots/plant.py``): DART in this process by default, or
a real robot (``robots/franka_plant.py``), through the same protocol: ``read`` the state, ``step``
the command. One tick (``Runtime.tick``), in this order and nothing else:

1. read the plant's state ``(q, q̇)`` (a real robot's read waits for its next state) and check
   it is finite;
2. ``model.compute(q, q̇)``: M, C q̇ + G, and the kinematics of every frame, once;
3. the joint limits' bounds for this tick (position/velocity viability and torque,
   runtime/control/limits.py);
4. the active skill (`ActiveSkill.control`): graph step with a snapshot (time, state,
   phases, frame positions, errors, external events) -> the active primitives; started ones
   restart from the current value of their space; every active primitive advances its DMP
   one period and yields its constraint ``(A, b)``;
5. the constraints are stacked by priority (0 highest, equal numbers share a level) and
   solved by the Gauss principle under metric N, with the joint-space law
   ``u1 = C q̇ + G + M (K_P (q_rest − q) − K_D q̇)`` in the remaining null space (Thm 16;
   ``config.null_space="passive"`` projects the PD onto the tasks' null space first,
   runtime/control/nullspace.py), all inside the joint limits (the highest priority); during a hot-swap blend the old skill's
   stack is solved too and the commands are blended;
6. the torques go to the plant; one `TickRecord` is produced (with the torque the plant
   applied when it shapes its commands, as a real robot's torque-rate limit does).

Concurrency: primitives that share a tick are advanced one after another inside that
tick with the same state; "concurrent" means they are solved together in one stack, never
that they run on threads.

A fault inside a tick — NaN state or torque, a constraint stack the solver refuses, a
guard or invariant that raises, a storm of torque clamps — never escapes: the runtime
switches to a *safe hold* (damped gravity compensation ``u = G(q) − K_hold M q̇``, inside
the torque limits; with the last good gravity torque when the model cannot give one),
emits a ``fault`` event with the reason, and keeps ticking until told to start again.
The measured state is watched against the robot's joint limits before every tick
(`safety.LimitWatch`): a violation (a plant the model does not know: an unmodelled payload,
a contact impulse, a force beyond what the torques balance) is such a fault. The hold cannot
run away either: a violation that persists ``config.brake_after`` inside it (a payload beyond
what the motors carry, which no torque inside the limits can hold) closes the plant's brakes
(`Simulation.engage_brakes`, the joints locked where they are, as a real arm's brakes close
on a reflex) and the fault says so; a plant without brakes ends the run (`run` returns,
``ended`` says why). A restart opens the brakes.

Real-time mode paces ticks to the wall clock (``time.perf_counter``) and counts every
overrun; fast mode runs back to back. Both compute exactly the same records: the wall
clock never enters the computation. A plant that owns its clock (a real robot) paces the loop
itself, in either mode: an overrun is then a robot cycle that passed without a command
(`pacing.PlantClock`). A plant that fails (`PlantFault`: the robot's error, a lost connection)
is one ``fault`` event and the end of the run (``ended``); the robot side stops on its own.
"""
from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from motorik.robots.errors import RobotError
from motorik.robots.plant import PlantFault, capabilities_of
from motorik.errors import MotorikError

from ..control import compiled as compiled_core
from ..control.binding import BoundPrimitive
from ..control.nullspace import null_space_law, stacked_rows
from ..control.errors import ControlError, RuntimeSetupError
from ..control.gauss import GaussSolver
from ..control.limits import ORIGIN_NAMES, JointLimits
from .active_skill import ActiveSkill
from .config import RuntimeConfig
from .pacing import Pacer, PlantClock, RealtimeStats, enter_rt_priority, pin_to_cpu
from .record import TickRecord
from .safety import GRACE, LimitWatch, finite
from .threads import limit_blas_threads

# the plant's torque clamp and finite check in one call (runtime/control/core/bind_loop.cpp), when built
_clamp_command = getattr(compiled_core._core, "clamp_command", None)

SAFE_HOLD = "safe_hold"
HOLDING = "holding"  # the safe hold on request (`Runtime.hold`), not after a fault of the tick
IDLE = "idle"
LIMIT_EVENT_QUIET = 0.1  # [s] a limit that was inactive this long is reported again when it binds


class Runtime:
    """Runs one skill on one robot's simulation.

    Parameters
    ----------
    skill : motorik.tasks.Skill
        A loaded skill (``load_skill``).
    robot : motorik.robots.Robot
        Its ``model`` is the controller's model unless ``controller_model`` is given.
    config : RuntimeConfig, optional
    plant : motorik.robots.Plant, optional
        What the torques act on (``robots/plant.py``; default: ``robot.simulation(config.dt)``,
        DART in this process). A plant that cannot reset starts from where it is (``q0`` is
        ignored); one that owns its clock paces `run` (the tick runs when its state arrives).
        ``sim`` is the same argument under its old name; ``Runtime.sim`` is the plant.
    controller_model : RobotModel, optional
        A deliberately different model for the controller (model-error studies).
    q0 : (nv,) array, optional
        Initial joint positions (default: the robot's rest posture), at rest.
    on_record : callable(TickRecord), optional
        Called after every tick (publishing, logging).
    on_event : callable(t, kind, message), optional
        Called for every event (graph events, faults, limits, overruns, commands).
    """

    def __init__(self, skill, robot, *, config: RuntimeConfig | None = None, sim=None, controller_model=None,
                 q0=None, on_record: Callable | None = None, on_event: Callable | None = None, plant=None):
        self.config = config or RuntimeConfig()
        if self.config.blas_threads is not None:
            limit_blas_threads(self.config.blas_threads)
        self.robot = robot
        self.model = controller_model or robot.model
        self.sim = plant or sim or robot.simulation(self.config.dt)
        if abs(self.sim.dt - self.config.dt) > 1e-15:
            raise RuntimeSetupError(f"plant dt {self.sim.dt} differs from config.dt {self.config.dt}")
        self.capabilities = capabilities_of(self.sim)
        # a plant that shapes its command (a torque-rate limit): the record keeps what it applied
        self._record_applied = self.capabilities.shapes_command
        # DART in this process takes a command clamped and checked by the compiled core
        # (`Simulation.step_clamped`): one call where its own `step` makes ~7 numpy calls
        self._step_clamped = getattr(self.sim, "step_clamped", None) if _clamp_command is not None else None
        nv = self.model.nv
        self._u_plant = np.zeros(nv)  # the command clamped for the plant (step_clamped's buffers)
        self._u_mask = np.zeros(nv, dtype=bool)
        self.solver = GaussSolver(nv, self.config.metric, tau_max=self.model.tau_max)
        self.on_record = on_record
        self.on_event = on_event
        self.q_rest = np.asarray(self.model.q_rest, dtype=float).copy()
        self.posture = null_space_law(self.config.null_space, self.q_rest, self.config.posture_kp, self.config.posture_kd)
        self._rows_for_posture = self.config.null_space == "passive"  # the passive law projects with the task rows
        if not self.capabilities.reset:  # a real arm starts where it stands
            q0 = self.sim.state()[0]
        self._q0 = self.q_rest.copy() if q0 is None else np.asarray(q0, dtype=float).copy()
        self.realtime = RealtimeStats()
        if self.config.core == "compiled" and not compiled_core.available():
            raise RuntimeSetupError(f"config.core='compiled': the compiled core is not available "
                                    f"({compiled_core.import_error()}); rebuild with make, or use core='reference'")
        self.compiled = self.config.core != "reference" and compiled_core.available()
        # why the current skill runs on the reference path although the core is built (a
        # config the core cannot compute, or a skill whose constraints it cannot): kept in
        # `reference_reason` and said once, as a "core" event at the next tick
        self._config_reason = ""
        self._core_notes = [self._config_reason] if self._config_reason else []
        self.reference_reason = self._config_reason
        # the path actually taken goes into the config (and so into a log's metadata: --resim
        # takes the same one and reproduces the run exactly)
        self.config = dataclasses.replace(self.config, core="compiled" if self.compiled else "reference")
        self.robot_limits, notes = JointLimits.for_robot(self.model, braking=self.model.qdd_brake, where=robot.name)
        self._limit_notes = notes  # URDF joints without limits: said once, at the first tick
        self.watch = (LimitWatch(self.robot_limits, grace=max(1, int(round(GRACE / self.config.dt))))
                      if (self.config.limits if self.config.watch_limits is None else self.config.watch_limits) else None)
        self._violation_run = 0  # consecutive ticks of a limit violation inside a fault's hold
        self._brake_n = max(1, int(round(self.config.brake_after / self.config.dt)))
        self.braked = False  # the plant's brakes closed after a hold that could not keep the limits
        self.ended = ""  # why the run ended (a hold that could not keep the limits on a plant without brakes)
        self._external: set[str] = set()
        self._pending_skill = None
        self._active: ActiveSkill | None = None
        self._fading: ActiveSkill | None = None  # the old skill during a hot-swap blend
        self._blend_k = 0
        self._blend_n = 0
        self._last_gravity = np.zeros(nv)  # the hold's fallback when the model cannot give gravity
        self._have_gravity = False
        self._limit_seen: dict = {}  # (joint, kind, side) -> last tick it bound
        self._outside_reported = np.zeros(nv, dtype=bool)
        self._k = 0
        # what a tick's record is made by: TickRecord's fields in order; a runtime with a world
        # appends its readouts (learning/world_runtime.py: the one hook for records)
        self._make_record = TickRecord
        self.fault = ""
        self.held = False  # the fault is a hold asked for from outside (`hold`), not one of the tick
        self.paused = False
        self.load(skill)
        self.reset(self._q0)

    # -- skills ------------------------------------------------------------------------
    @property
    def skill(self):
        """The current skill (None when unloaded)."""
        return None if self._active is None else self._active.skill

    @property
    def _bound(self) -> dict:
        """The current skill's bound primitives (name -> BoundPrimitive)."""
        return {} if self._active is None else self._active.bound

    def bind(self, skill) -> dict[str, BoundPrimitive]:
        """Validate ``skill`` against this robot and bind its primitives (not in the tick).

        Raises RuntimeSetupError or the skill's SkillError (file:line:col) for a skill made
        for another robot, an unknown frame, a joint index out of range, or limits wider
        than the robot's; changes nothing.
        """
        model = self.model
        if getattr(skill, "robot", model.name) not in (model.name, self.robot.name):
            raise RuntimeSetupError(f"{skill.path or skill.name}: skill is for robot {skill.robot!r}, "
                                    f"this runtime drives {self.robot.name!r}")
        if hasattr(skill, "validate_against"):  # joint indices and every frame the skill names
            skill.validate_against(model.nv, model.frame_names)
        self._skill_limits(skill)  # limits wider than the robot's are refused here
        bound = {}
        for name, spec in skill.primitives.items():
            try:
                bound[name] = BoundPrimitive(spec, model)
            except ControlError as exc:
                raise RuntimeSetupError(f"{skill.path or skill.name}: primitive {name!r}: {exc}") from None
        return bound

    def _skill_limits(self, skill) -> JointLimits:
        spec = getattr(skill, "limits", None)
        if spec is None:
            return self.robot_limits
        limits, _ = JointLimits.for_robot(self.model, spec, braking=self.robot_limits.braking,
                                          where=str(skill.path or skill.name))
        return limits

    def load(self, skill, prepared: ActiveSkill | None = None) -> None:
        """Make ``skill`` the current skill (binds it to the robot; restarts it at the next tick).

        ``None`` unloads: the robot idles in damped gravity compensation. Either way a hot
        swap not yet done (`swap`) is dropped: the last load wins. ``prepared``: what
        `prepare` made of ``skill`` beforehand (off the loop's thread), else it is made here."""
        self._pending_skill = None
        if skill is None:
            self._active = None
            self._fading = None
            self._restart = False
            return
        self._install(prepared if prepared is not None else self.prepare(skill))

    def prepare(self, skill, bound: dict | None = None) -> ActiveSkill:
        """Everything the tick needs to run ``skill``, built now and not in the tick: the bound
        primitives (`bind`), the skill's joint limits and, on the compiled path, its core.

        Reads the runtime's configuration only, so a command thread can call it while the
        loop ticks (a hot swap then installs the finished object at a tick boundary). Raises
        RuntimeSetupError or the skill's SkillError/PrimitiveError naming what is wrong (a
        value the core cannot take included: the error says so); nothing changes then."""
        bound = self.bind(skill) if bound is None else bound
        limits = self._skill_limits(skill)
        compiled = None
        reason = ""
        if self.compiled:
            unsupported = sorted(name for name, bp in bound.items() if not compiled_core.supports(bp))
            if unsupported:
                reason = (f"skill {skill.name!r}: primitive(s) {', '.join(unsupported)} use constraints the compiled "
                          f"core does not compute; this skill runs on the reference path")
            elif self.config.limits and not compiled_core.bounded():
                reason = (f"skill {skill.name!r}: the compiled core does not enforce joint limits; this skill runs "
                          f"on the reference path")
            else:
                cfg = self.config
                frames = [bp.frame for bp in bound.values() if bp.frame is not None] + sorted(getattr(skill, "frames_used", ()))
                try:
                    cmodel = compiled_core.CompiledModel(self.model, frames)
                    compiled = (cmodel, compiled_core.CompiledSkill(bound, cmodel, self.solver, self.posture, cfg.dt,
                                                                    cfg.phase_stop_gain, limits if cfg.limits else None,
                                                                    cfg.time_scale_gain))
                except MotorikError:
                    raise
                except (ArithmeticError, ValueError, TypeError) as exc:
                    # a value that passed every check but not the core's arithmetic: the load is
                    # refused, never the tick's problem (issue 24: an OverflowError here killed it)
                    raise RuntimeSetupError(f"{skill.path or skill.name}: the compiled core cannot take this skill "
                                            f"({type(exc).__name__}: {exc})") from None
        warm = getattr(getattr(skill, "graph", None), "warm", None)
        if warm is not None:  # a Petri net's per-marking tables, built here rather than at its first ticks
            warm()
        act = ActiveSkill(skill, bound, limits, compiled, self._readout(skill))
        act.core_reason = reason
        return act

    def _readout(self, skill):
        """What the skill's guards read of the world, filled into their snapshot every tick
        (`ActiveSkill`'s ``readout`` hook): None for a robot alone."""
        return None

    def _install(self, act: ActiveSkill) -> None:
        """Make the prepared ``act`` the running skill (at a tick boundary: assignments only)."""
        if act.core_reason:
            self._core_notes.append(act.core_reason)
        self.reference_reason = self._config_reason or act.core_reason
        self._active = act
        self._restart = True

    def swap(self, skill, bound=None, prepared: ActiveSkill | None = None) -> None:
        """Hot reload: replace the skill at the next tick boundary without stopping the robot.

        The new skill is prepared (bound, validated, its compiled core built: `prepare`) now,
        unless ``prepared`` is given; an error raises here and the running skill goes on
        untouched. At the next tick the new graph starts and its primitives start from the
        robot's current position and velocity; for ``config.blend_time`` the commanded torque
        blends linearly from the old skill's stack to the new one's, so the acceleration does
        not jump.
        """
        self._pending_skill = prepared if prepared is not None else self.prepare(skill, bound)

    def reset(self, q0=None, qd0=None) -> None:
        """Put the robot at ``q0`` (default: the initial posture) at rest and restart the skill."""
        q0 = self._q0 if q0 is None else np.asarray(q0, dtype=float)
        if self.capabilities.reset:  # a plant that cannot (a real arm) restarts from where it is
            self.sim.set_state(q0, np.zeros(self.model.nv) if qd0 is None else qd0)
        self.restart()
        self.t0 = self.sim.t

    def restart(self) -> None:
        """Restart the current skill from the robot's current state (clears a fault or a hold)."""
        self.fault = ""
        self.held = False
        self._restart = True
        self._fading = None
        self._clamp_run = 0
        self._violation_run = 0
        self.ended = ""
        if self.braked:
            self.sim.release_brakes()
            self.braked = False
        if self.watch is not None:
            self.watch.rebase(self.sim.state()[0])  # a restart outside the box is brought back, not faulted

    @property
    def skill_done(self) -> bool:
        """The current skill reached a final mode/marking and its primitives finished."""
        return self._active is not None and not self._restart and self._active.done

    @property
    def label(self) -> str:
        """The current mode/marking ("idle", "paused", "holding" or "safe_hold" outside a skill)."""
        if self.fault:
            return HOLDING if self.held else SAFE_HOLD
        if self.paused:
            return "paused"
        return self._active.label if self._active is not None else IDLE

    def post_event(self, name: str) -> None:
        """Queue an external event for the next tick's snapshot (thread-safe enough: a set add)."""
        self._external.add(str(name))

    @property
    def pending_events(self) -> tuple[str, ...]:
        """External events posted but not yet seen by a tick (sorted): a run's log records them."""
        return tuple(sorted(self._external))

    def emit(self, kind: str, message: str) -> None:
        if self.on_event is not None:
            self.on_event(self.sim.t, kind, message)

    # -- safety ------------------------------------------------------------------------
    def _hold_torque(self, q, qd) -> np.ndarray:
        """Damped gravity compensation inside the torque limits; the last good gravity torque
        (and a fault event saying why) when the model cannot compute one."""
        m = self.model
        tau = self.robot_limits.tau_max
        reason = ""
        if finite(q, qd):
            try:
                m.compute(q, qd)
                g = m.g
                if finite(g):
                    np.copyto(self._last_gravity, g)
                    self._have_gravity = True
                    u = g - self.config.hold_kd * (m.M @ qd)
                    if finite(u):
                        self._hold_reason = ""
                        return np.clip(u, -tau, tau)
                    reason = "non-finite damping torque"
                else:
                    reason = "non-finite gravity torque"
            except Exception as exc:  # noqa: BLE001 - the hold must command something whatever the model does
                reason = f"{type(exc).__name__}: {exc}"
        else:
            reason = "non-finite state"
        if self._hold_reason != reason:
            self._hold_reason = reason
            self.emit("fault", f"safe hold: the model gives no gravity torque ({reason}); holding the last good "
                               f"gravity torque" if self._have_gravity else
                      f"safe hold: the model gives no gravity torque ({reason}) and none was computed before; zero torque")
        return np.clip(self._last_gravity, -tau, tau)

    _hold_reason = ""

    def hold(self, reason: str) -> None:
        """Hold the robot in the safe hold for `reason`, decided outside the tick (the log
        stopped and the policy is to hold; an operator): from the next tick damped gravity
        compensation inside the torque limits, ``fault`` = `reason` (in every record), one
        ``fault`` event, label ``holding``; the skill's phases stay where they are.

        `restart` ends it like any fault, `release` ends only a hold (the skill goes on). A
        fault of the tick during a hold replaces it (label ``safe_hold``). Nothing happens
        while a fault or a hold is already set. Call it at a safe point (between ticks)."""
        if not self.fault:
            self.fault = str(reason)
            self.held = True
            self.emit("fault", self.fault)

    def release(self) -> bool:
        """End a `hold` (not a fault of the tick); whether there was one."""
        if not self.held:
            return False
        self.fault = ""
        self.held = False
        return True

    def _enter_fault(self, reason: str) -> None:
        if not self.fault or self.held:
            self.fault = reason
            self.held = False
            self.emit("fault", reason)

    def _watch(self, code: int, q, qd, t) -> None:
        """The measured state against the limits (``code``: `LimitWatch.state` of it, >= 0): a
        violation is a fault (safe hold from this tick on); one that lasts ``brake_after``
        inside the hold closes the brakes."""
        if not code:
            self._violation_run = 0
            return
        violation = self.watch.message(code, q, qd)
        if not self.fault or self.held:
            self._enter_fault(f"limit violation at t={t:.4f} s: {violation}")
            self.watch.rebase(q, grace=False)  # inside the hold: a violation is one that does not come back
            self._violation_run = 0
            return
        self._violation_run += 1
        if self._violation_run < self._brake_n or self.braked or self.ended:
            return
        brakes = getattr(self.sim, "engage_brakes", None)
        what = (f"the safe hold cannot keep the joints inside their limits ({violation}, "
                f"{self._violation_run} ticks at t={t:.4f} s)")
        if brakes is not None:
            brakes()
            self.braked = True
            self.fault = f"brakes engaged: {what}"
        else:
            self.ended = f"run ended: {what}; the plant has no brakes"
            self.fault = self.ended
        self.emit("fault", self.fault)

    # -- the tick ----------------------------------------------------------------------
    def tick(self) -> TickRecord:
        """Advance by one period. Never raises for a fault in the skill or the state."""
        cfg, sim = self.config, self.sim
        if self._k == 0 and self._limit_notes:
            for note in self._limit_notes:
                self.emit("limit", note)
        if self._pending_skill is not None:
            pending, self._pending_skill = self._pending_skill, None
            try:
                self._swap_in(pending)
            except Exception as exc:  # noqa: BLE001 - whatever a skill carries: a fault and the safe hold, never the loop
                self._enter_fault(f"hot swap of skill {pending.skill.name!r} failed: {type(exc).__name__}: {exc}")
        if self._core_notes:
            for note in self._core_notes:
                self.emit("core", note)
            self._core_notes = []
        if self._restart and not self.fault and self._active is not None:
            self._restart = False
            try:
                self._active.begin()
            except Exception as exc:  # noqa: BLE001 - a graph that cannot start faults; the loop lives
                self._enter_fault(f"skill {self._active.skill.name!r} could not start: {type(exc).__name__}: {exc}")
        try:
            q, qd = sim.read()  # an own-clock plant blocks here until the robot's next state
        except PlantFault as exc:
            return self._plant_lost(exc)
        events: tuple = ()
        damping = 0.0
        limits: tuple = ()
        t = sim.t
        active: tuple = ()
        marking = None
        watch = self.watch
        if watch is not None:  # the finite check and the limit watch in one call
            code = watch.state(q, qd)
            state_ok = code >= 0
            if state_ok:
                self._watch(code, q, qd, t)
        else:
            state_ok = finite(q, qd)
        if self.fault or self.paused or self._active is None or not state_ok:
            if not state_ok:
                self._enter_fault(f"non-finite state at t={t:.4f} s")
            u = self._hold_torque(q, qd)
            label = self.label
        else:
            try:
                u, active, events, damping, limits = self._control(t, q, qd)
                label, marking = self._active.label, self._active.marking
            except Exception as exc:  # noqa: BLE001 - any fault in the skill -> safe hold, loop lives
                self._enter_fault(f"{type(exc).__name__}: {exc}")
                u = self._hold_torque(q, qd)
                label, active, marking = SAFE_HOLD, (), None
        step_clamped = self._step_clamped
        if step_clamped is not None:
            # the plant's clamp and finite check of the command in one compiled call, then the
            # plant steps with the clamped command as it is (`Simulation.step_clamped`)
            n_clamped = _clamp_command(u, sim.tau_max, self._u_plant, self._u_mask)
            if n_clamped >= 0:
                step_clamped(self._u_plant, n_clamped)
            else:
                u = self._nonfinite_command(q, qd, t)
                label, active, marking = SAFE_HOLD, (), None
                n_clamped = int(np.count_nonzero(sim.step(u)))
        else:
            try:
                clamped = sim.step(u)  # the plant's finite check is the tick's one check of its command
            except PlantFault as exc:
                return self._plant_lost(exc, q, qd, u)
            except RobotError:
                if finite(u):  # not a NaN command: a fault of the plant itself, not the skill's
                    raise
                u = self._nonfinite_command(q, qd, t)
                label, active, marking = SAFE_HOLD, (), None
                clamped = sim.step(u)
            n_clamped = int(np.count_nonzero(clamped))
        if self._record_applied:
            u = sim.applied.copy()  # what the robot got (shaped), not what the solver asked for
        self._clamp_run = self._clamp_run + 1 if n_clamped else 0
        if self._clamp_run >= cfg.clamp_storm and not self.fault:
            self._enter_fault(f"torque clamp storm: {self._clamp_run} consecutive clamped ticks")
        self._k += 1
        skill_done = self.skill_done
        errors = dict(self._active.errors) if (active and self._active is not None) else {}
        blend = self._blend_k / self._blend_n if self._fading is not None else 1.0
        record = self._make_record(t, label, active, q, qd, u, errors, damping, n_clamped, self.realtime.overruns,
                                   self.fault, events, skill_done, limits, blend, marking)
        if self.on_record is not None:
            self.on_record(record)
        return record

    def _nonfinite_command(self, q, qd, t: float) -> np.ndarray:
        """The skill's command was not finite: a fault, and the safe hold's torque instead."""
        self._enter_fault(f"non-finite torque at t={t:.4f} s")
        return self._hold_torque(q, qd)

    def _plant_lost(self, exc: PlantFault, q=None, qd=None, u=None) -> TickRecord:
        """The plant failed (the robot reported an error, its connection was lost): a ``fault``
        event, and the run ends (``ended``); the robot side stops on its own. The record of this
        tick carries the last state and, if one was computed, the command that was not sent."""
        reason = f"plant fault: {exc}"
        self.fault = reason
        self.held = False
        self.ended = reason
        self.emit("fault", reason)
        if q is None:
            q, qd = self.sim.state()
        u = np.zeros(self.model.nv) if u is None else u
        record = self._make_record(self.sim.t, SAFE_HOLD, (), q, qd, u, {}, 0.0, 0, self.realtime.overruns,
                                   self.fault, (), False, (), 1.0)
        if self.on_record is not None:
            self.on_record(record)
        return record

    def _swap_in(self, act: ActiveSkill) -> None:
        old = self._active
        skill = act.skill
        self._install(act)
        n = int(round(self.config.blend_time / self.config.dt))
        if n > 0 and old is not None and not self.fault and not self.paused:
            self._fading, self._blend_k, self._blend_n = old, 0, n
            if old.compiled is not None and self.config.limits:
                lim = self._active.limits  # the old skill's command is solved inside the new skill's limits
                old.compiled[1].core.set_limits(lim.q_lower, lim.q_upper, lim.qd_max, lim.tau_max, lim.braking)
        self.emit("reload", f"skill {skill.name!r} swapped in at t={self.sim.t:.3f} s"
                  + (f", blending over {n * self.config.dt * 1e3:.0f} ms" if self._fading is not None else ""))

    def _control(self, t, q, qd):
        if self._active.compiled is not None:
            return self._control_compiled(t, q, qd)
        cfg, model = self.config, self.model
        model.compute(q, qd)
        np.copyto(self._last_gravity, model.g)  # what a hold falls back on if the model fails later
        self._have_gravity = True
        act = self._active
        bounds = act.limits.bounds(q, qd, cfg.dt) if cfg.limits else None
        if cfg.limits and bounds.outside.any():
            self._report_outside(q, act.limits)
        step = act.control(t - self.t0, q, qd, model, cfg.dt, cfg.phase_stop_gain, self._take_external(), self.emit,
                           cfg.time_scale_gain)
        # (Thm 16) joint-space law in the remaining null space
        u1 = self.posture.u1(model, q, qd, stacked_rows(step.levels) if self._rows_for_posture else None)
        F = -model.h
        sol = self.solver.solve(model.M, F, step.levels, u1=u1, bounds=bounds, yields=step.yields)
        act.limited_by(step, sol)  # what the bounds took from each primitive: its phase next tick
        u = sol.u
        fading = self._fading
        if fading is not None:
            # the old skill keeps running (silently) until the blend is over; its command is
            # solved inside the new skill's limits, so every blended command stays inside too
            old = fading.control(t - self.t0, q, qd, model, cfg.dt, cfg.phase_stop_gain, frozenset(), _quiet,
                                 cfg.time_scale_gain)
            u1_old = self.posture.u1(model, q, qd, stacked_rows(old.levels)) if self._rows_for_posture else u1
            sol_old = self.solver.solve(model.M, F, old.levels, u1=u1_old, bounds=bounds, yields=old.yields)
            fading.limited_by(old, sol_old)
            u = self._blend(sol_old.u, u)
        damping = max(sol.damping) if sol.damping else 0.0
        limits = self._limit_report(sol, act.limits) if sol.limited else ()
        phase = act.phase
        return u, tuple((n, phase[n]) for n in step.active), step.events, damping, limits

    def _control_compiled(self, t, q, qd):
        cfg = self.config
        act = self._active
        cmodel, core = act.compiled
        cmodel.compute(q, qd)
        np.copyto(self._last_gravity, cmodel.g)  # what a hold falls back on if the model fails later
        self._have_gravity = True
        u, active, events = act.control_compiled(t - self.t0, q, qd, self.model, self._take_external(), self.emit)
        u = u.copy()  # the core's buffer is overwritten by the next tick; the record keeps this one
        fading = self._fading
        if fading is not None:
            fading.compiled[0].compute(q, qd)
            u_old, _, _ = fading.control_compiled(t - self.t0, q, qd, self.model, frozenset(), _quiet)
            u = self._blend(u_old, u)
        limits = ()
        if cfg.limits:
            flags = core.flags  # of this tick (CompiledSkill.tick): outside its box, a bound held
            if flags & 1:
                self._report_outside(q, act.limits)
            if flags & 2:
                limits = self._limit_report(_CoreSolution(core), act.limits, core)
        phase = act.phase
        return u, tuple([(n, phase[n]) for n in active]), events, core.damping, limits

    def _take_external(self) -> frozenset:
        """The external events posted since the last tick (both paths' graph steps see them once)."""
        if not self._external:
            return frozenset()
        external, self._external = frozenset(self._external), set()
        return external

    def _blend(self, u_old, u_new):
        """One step of a hot-swap blend (both paths): ``(1 − β) u_old + β u_new`` with β rising
        linearly to 1 over ``config.blend_time``; the old skill is dropped when β reaches 1."""
        self._blend_k += 1
        beta = self._blend_k / self._blend_n
        if self._blend_k >= self._blend_n:
            self._fading = None
        return (1.0 - beta) * u_old + beta * u_new

    def _limit_report(self, sol, lim: JointLimits, core=None) -> tuple:
        """Names of the bounds that bind (``"panda_joint6 velocity upper"``); a ``limit`` event
        for each that was not binding in the last ``LIMIT_EVENT_QUIET`` seconds."""
        bounds = lim._bounds
        out = []
        quiet = int(LIMIT_EVENT_QUIET / self.config.dt)
        for kind, joint, side in sol.active:
            if kind == "torque":
                text = f"{lim.joint_names[joint]} torque {side}"
            else:
                if core is not None:
                    origin = core.bound_origin(joint, side)
                else:
                    origin = bounds.origin_hi[joint] if side == "upper" else bounds.origin_lo[joint]
                text = f"{lim.joint_names[joint]} {ORIGIN_NAMES.get(int(origin), 'position')} {side}"
            out.append(text)
            last = self._limit_seen.get(text)
            if last is None or self._k - last > quiet:
                self.emit("limit", f"{text} limit active at t={self.sim.t:.3f} s"
                          + (" (acceleration bounds relaxed: the torques cannot brake in time)" if sol.relaxed else ""))
            self._limit_seen[text] = self._k
        return tuple(out)

    def _report_outside(self, q, lim: JointLimits) -> None:
        outside = lim.outside(q)
        for i in np.flatnonzero(outside & ~self._outside_reported):
            d = q[i] - lim.q_upper[i] if q[i] > lim.q_upper[i] else lim.q_lower[i] - q[i]
            self.emit("limit", f"{lim.joint_names[i]} is {d:.4g} outside its position limits "
                               f"[{lim.q_lower[i]:.4g}, {lim.q_upper[i]:.4g}]: brought back at its braking rate")
        self._outside_reported = outside.copy()

    # -- running -----------------------------------------------------------------------
    def run(self, duration: float | None = None, *, until_done: bool = True, progress: bool = False,
            should_stop: Callable[[], bool] | None = None, between_ticks: Callable[[], None] | None = None) -> int:
        """Tick for ``duration`` seconds of simulated time, or until the skill is done.

        In real-time mode each tick starts at ``start + k·dt`` on the wall clock; a tick that
        ends after the next start is an overrun (counted, worst kept, lateness recorded for
        the p99 jitter). ``between_ticks`` is called at the safe point after each tick
        (command handling); ``should_stop`` ends the run when it returns True.
        Returns the number of ticks run; records go to ``on_record``.
        """
        cfg = self.config
        n_max = None if duration is None else int(round(duration / cfg.dt))
        if n_max is None and not until_done:
            raise RuntimeSetupError("run: give a duration or until_done=True")
        bar = None
        if progress and n_max:
            from tqdm import tqdm

            # until_done: the duration is only a cap, so the bar counts ticks without a total
            bar = tqdm(total=None if until_done else n_max, unit="tick", mininterval=0.5, leave=False)
        if self.capabilities.owns_clock:  # the robot paces: the tick runs when its state arrives
            pacer = PlantClock(self.sim, self.realtime)
        else:
            pacer = Pacer(cfg.dt, self.realtime, cfg.spin_margin) if cfg.realtime else None
        restore = enter_rt_priority(cfg.rt_priority) if pacer is not None and cfg.rt_priority else None
        unpin = pin_to_cpu(cfg.cpu) if pacer is not None and cfg.cpu is not None else None
        k = 0
        try:
            while n_max is None or k < n_max:
                if pacer is not None:
                    pacer.wait(k)
                record = self.tick()
                k += 1
                if pacer is not None:
                    pacer.done(k)
                if bar is not None and k % 100 == 0:
                    bar.update(100)
                if between_ticks is not None:
                    between_ticks()
                if until_done and record.done:
                    break
                if self.ended:
                    break
                if should_stop is not None and should_stop():
                    break
        finally:
            if bar is not None:
                bar.close()
            if restore is not None:
                restore()
            if unpin is not None:
                unpin()
        return k


class _CoreSolution:
    """The compiled core's last solve as `_limit_report` reads a GaussSolution."""

    __slots__ = ("active", "relaxed")

    def __init__(self, core):
        self.active = core.active_bounds()
        self.relaxed = core.relaxed


def _quiet(kind: str, message: str) -> None:
    """The fading skill's events during a blend go nowhere: it is no longer the skill that runs."""
