"""The tick loop: skill -> primitives -> constraints -> Gauss stack -> DART, once per period.

One tick (``Runtime.tick``), in this order and nothing else:

1. read the simulated state ``(q, q̇)`` and check it is finite;
2. ``model.compute(q, q̇)``: M, C q̇ + G, and the kinematics of every frame, once;
3. step the task graph with a snapshot (time, state, phases, frame positions, errors,
   external events): it answers the active primitives, which started, the resets;
4. every started primitive restarts its DMP from the current value of its space; every
   active primitive advances its DMP one period and yields its constraint ``(A, b)``;
5. constraints are stacked by priority (0 highest, equal numbers share a level) and solved
   by the Gauss principle under metric N, with the joint-space law
   ``u1 = C q̇ + G + M (K_P (q_rest − q) − K_D q̇)`` in the remaining null space (Thm 16);
6. the torques go to DART, clamped to the limits; one `TickRecord` is produced.

Concurrency: primitives that share a tick are advanced one after another inside that
tick with the same state; "concurrent" means they are solved together in one stack, never
that they run on threads.

A fault inside a tick — NaN state or torque, a constraint stack the solver refuses, a
guard or invariant that raises, a storm of torque clamps — never escapes: the runtime
switches to a *safe hold* (damped gravity compensation ``u = G(q) − K_hold M q̇``), emits a
``fault`` event with the reason, and keeps ticking until told to start again.

Real-time mode paces ticks to the wall clock (``time.perf_counter``) and counts every
overrun; fast mode runs back to back. Both compute exactly the same records: the wall
clock never enters the computation.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from ..control.binding import BoundPrimitive
from ..control.constraints.posture import PostureLaw
from ..control.errors import ControlError, RuntimeSetupError
from ..control.gauss import GaussSolver
from .config import RuntimeConfig
from .pacing import Pacer, RealtimeStats, enter_rt_priority
from .record import TickRecord
from .safety import finite

SAFE_HOLD = "safe_hold"
IDLE = "idle"


class Runtime:
    """Runs one skill on one robot's simulation.

    Parameters
    ----------
    skill : motorik.tasks.Skill
        A loaded skill (``load_skill``).
    robot : motorik.robots.Robot
        Its ``model`` is the controller's model unless ``controller_model`` is given.
    config : RuntimeConfig, optional
    sim : motorik.robots.Simulation, optional
        The plant (default: ``robot.simulation(config.dt)``).
    controller_model : RobotModel, optional
        A deliberately different model for the controller (model-error studies).
    q0 : (nv,) array, optional
        Initial joint positions (default: the robot's rest posture), at rest.
    on_record : callable(TickRecord), optional
        Called after every tick (publishing, logging).
    on_event : callable(t, kind, message), optional
        Called for every event (graph events, faults, overruns, commands).
    """

    def __init__(self, skill, robot, *, config: RuntimeConfig | None = None, sim=None, controller_model=None,
                 q0=None, on_record: Callable | None = None, on_event: Callable | None = None):
        self.config = config or RuntimeConfig()
        self.robot = robot
        self.model = controller_model or robot.model
        self.sim = sim or robot.simulation(self.config.dt)
        if abs(self.sim.dt - self.config.dt) > 1e-15:
            raise RuntimeSetupError(f"simulation dt {self.sim.dt} differs from config.dt {self.config.dt}")
        nv = self.model.nv
        self.solver = GaussSolver(nv, self.config.metric, tau_max=self.model.tau_max)
        self.on_record = on_record
        self.on_event = on_event
        self.q_rest = np.asarray(self.model.q_rest, dtype=float).copy()
        self.posture = PostureLaw(self.q_rest, self.config.posture_kp, self.config.posture_kd)
        self._q0 = self.q_rest.copy() if q0 is None else np.asarray(q0, dtype=float).copy()
        self.realtime = RealtimeStats()
        self._skill_done = False
        self._label = IDLE
        self._errors: dict[str, float] = {}
        self._external: set[str] = set()
        self._pending_skill = None
        self.fault = ""
        self.paused = False
        self.load(skill)
        self.reset(self._q0)

    # -- skills ------------------------------------------------------------------------
    def bind(self, skill) -> dict[str, BoundPrimitive]:
        """Validate ``skill`` against this robot and bind its primitives (not in the tick).

        Raises RuntimeSetupError or the skill's SkillError (file:line:col) for a skill made
        for another robot, an unknown frame or a joint index out of range; changes nothing.
        """
        model = self.model
        if getattr(skill, "robot", model.name) not in (model.name, self.robot.name):
            raise RuntimeSetupError(f"{skill.path or skill.name}: skill is for robot {skill.robot!r}, "
                                    f"this runtime drives {self.robot.name!r}")
        if hasattr(skill, "validate_against"):  # joint indices and every frame the skill names
            skill.validate_against(model.nv, model.frame_names)
        bound = {}
        for name, spec in skill.primitives.items():
            try:
                bound[name] = BoundPrimitive(spec, model)
            except ControlError as exc:
                raise RuntimeSetupError(f"{skill.path or skill.name}: primitive {name!r}: {exc}") from None
        return bound

    def load(self, skill) -> None:
        """Make ``skill`` the current skill (binds it to the robot; restarts it at the next tick).

        ``None`` unloads: the robot idles in damped gravity compensation."""
        if skill is None:
            self.skill, self._bound, self._frames = None, {}, []
            self._restart = False
            return
        self._install(skill, self.bind(skill))

    def _install(self, skill, bound) -> None:
        self.skill, self._bound = skill, bound
        self._frames = sorted(getattr(skill, "frames_used", ()) or ())
        self._restart = True

    def swap(self, skill, bound=None) -> None:
        """Hot reload: replace the skill at the next tick boundary without stopping the robot.

        The new skill is bound (and so validated) now; an error raises here and the running
        skill goes on untouched. At the next tick the new graph starts and its primitives
        start from the robot's current state, so the desired trajectory is continuous.
        """
        bound = self.bind(skill) if bound is None else bound
        self._pending_skill = (skill, bound)

    def reset(self, q0=None, qd0=None) -> None:
        """Put the robot at ``q0`` (default: the initial posture) at rest and restart the skill."""
        q0 = self._q0 if q0 is None else np.asarray(q0, dtype=float)
        self.sim.set_state(q0, np.zeros(self.model.nv) if qd0 is None else qd0)
        self.restart()
        self.t0 = self.sim.t

    def restart(self) -> None:
        """Restart the current skill from the robot's current state (clears a fault)."""
        self.fault = ""
        self._restart = True
        self._clamp_run = 0

    @property
    def skill_done(self) -> bool:
        """The current skill reached a final mode/marking and its primitives finished."""
        return self._skill_done and self.skill is not None

    @property
    def label(self) -> str:
        """The current mode/marking ("idle", "paused" or "safe_hold" outside a skill)."""
        if self.fault:
            return SAFE_HOLD
        if self.paused:
            return "paused"
        return self._label if self.skill is not None else IDLE

    def post_event(self, name: str) -> None:
        """Queue an external event for the next tick's snapshot (thread-safe enough: a set add)."""
        self._external.add(str(name))

    def emit(self, kind: str, message: str) -> None:
        if self.on_event is not None:
            self.on_event(self.sim.t, kind, message)

    # -- the tick ----------------------------------------------------------------------
    def _begin_skill(self) -> None:
        from motorik.tasks import Snapshot  # the runtime wires tasks in; imported once here

        self.skill.graph.reset()
        self._snapshot = Snapshot()
        self._snapshot.goals.update((n, bp.goal) for n, bp in self._bound.items())  # goal('p') before p ran
        self._phase = {n: 0.0 for n in self._bound}
        self._done = {n: False for n in self._bound}
        self._errors: dict[str, float] = {}
        self._positions: dict[str, np.ndarray] = {}
        self._active: tuple[str, ...] = ()
        self._label = ""
        self._skill_done = False
        self._restart = False

    def _hold_torque(self, q, qd) -> np.ndarray:
        m = self.model
        try:
            m.compute(q, qd)
            return m.g - self.config.hold_kd * (m.M @ qd)
        except Exception:  # noqa: BLE001 - the hold must produce a torque whatever the model says
            return np.zeros(m.nv)

    def _enter_fault(self, reason: str) -> None:
        if not self.fault:
            self.fault = reason
            self.emit("fault", reason)

    def tick(self) -> TickRecord:
        """Advance by one period. Never raises for a fault in the skill or the state."""
        cfg, model, sim = self.config, self.model, self.sim
        if self._pending_skill is not None:
            self._install(*self._pending_skill)
            self._pending_skill = None
            self.emit("reload", f"skill {self.skill.name!r} swapped in at t={sim.t:.3f} s")
        if self._restart and not self.fault and self.skill is not None:
            self._begin_skill()
        q, qd = sim.state()
        events: tuple = ()
        damping = 0.0
        t = sim.t
        state_ok = finite(q, qd)
        if self.fault or self.paused or self.skill is None or not state_ok:
            if not state_ok:
                self._enter_fault(f"non-finite state at t={t:.4f} s")
            # a NaN state cannot be held: command zero torque until the state is reset
            u = self._hold_torque(q, qd) if state_ok else np.zeros(model.nv)
            label = SAFE_HOLD if self.fault else ("paused" if self.paused else IDLE)
            active: tuple = ()
        else:
            try:
                u, active, events, damping = self._control(t, q, qd)
                label = self._label
            except Exception as exc:  # noqa: BLE001 - any fault in the skill -> safe hold, loop lives
                self._enter_fault(f"{type(exc).__name__}: {exc}")
                u = self._hold_torque(q, qd)
                label, active = SAFE_HOLD, ()
        if not finite(u):
            self._enter_fault(f"non-finite torque at t={t:.4f} s")
            u = self._hold_torque(q, qd)
            label, active = SAFE_HOLD, ()
        clamped = sim.step(u)
        n_clamped = int(clamped.sum())
        self._clamp_run = self._clamp_run + 1 if n_clamped else 0
        if self._clamp_run >= cfg.clamp_storm and not self.fault:
            self._enter_fault(f"torque clamp storm: {self._clamp_run} consecutive clamped ticks")
        record = TickRecord(t, label, active, q, qd, u, dict(self._errors) if active else {}, damping, n_clamped,
                            self.realtime.overruns, self.fault, events, self._skill_done)
        if self.on_record is not None:
            self.on_record(record)
        return record

    def _control(self, t, q, qd):
        cfg, model = self.config, self.model
        model.compute(q, qd)
        S = self._snapshot
        S.t = t - self.t0
        S.q, S.qd = q, qd
        bound = self._bound
        # phases/done flags change only for active primitives: they are refreshed after each
        # advance below, so this snapshot holds the values after the previous tick
        S.phase, S.done, S.errors = self._phase, self._done, self._errors
        pos = self._positions
        for f in self._frames:
            pos[f] = model.position(f).copy()
        S.frames = pos
        if self._external:
            S.events, self._external = frozenset(self._external), set()
        else:
            S.events = frozenset()
        step = self.skill.graph.step(S)
        self._label = step.label
        # a final mode/marking ends the skill once its own primitives have finished (a final
        # "hold" mode still holds for its duration)
        self._skill_done = step.done and all(bound[n].dmp.done for n in step.active)
        resets = step.resets
        for name in step.started:
            bound[name].start(model, q, qd, resets.get(name))
        for name, r in resets.items():
            if name not in step.started and name in bound:
                bound[name].apply(r)
        for name in step.events:
            self.emit("event", name)
        for tr in step.transitions:  # mode/place switches: from, to, the guard that fired, time
            self.emit("transition", tr.message)
        levels: list[list] = []
        last_priority = None
        gain = cfg.phase_stop_gain
        active = step.active
        for name in active:
            bp = bound[name]
            coupling = gain * bp.error * bp.error if (gain and math.isfinite(bp.error)) else None
            Ab = bp.advance(cfg.dt, model, q, qd, coupling)
            self._errors[name] = bp.error
            S.goals[name], S.goal_dist[name], S.goal_angle[name], S.speeds[name] = bp.goal, bp.goal_dist, bp.goal_angle, bp.speed
            self._phase[name] = bp.dmp.phase
            self._done[name] = bp.dmp.done
            if bp.priority != last_priority:
                levels.append([])
                last_priority = bp.priority
            levels[-1].append(Ab)
        for name in step.stopped:
            self._errors.pop(name, None)
            for arrival in (S.goal_dist, S.goal_angle, S.speeds):
                arrival.pop(name, None)
        u1 = self.posture.u1(model, q, qd)  # (Thm 16) joint-space law in the remaining null space
        sol = self.solver.solve(model.M, -model.h, levels, u1=u1)
        damping = max(sol.damping) if sol.damping else 0.0
        phase = self._phase
        return sol.u, tuple((n, phase[n]) for n in active), step.events, damping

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
        pacer = Pacer(cfg.dt, self.realtime) if cfg.realtime else None
        restore = enter_rt_priority(cfg.rt_priority) if pacer is not None and cfg.rt_priority else None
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
                if should_stop is not None and should_stop():
                    break
        finally:
            if bar is not None:
                bar.close()
            if restore is not None:
                restore()
        return k
