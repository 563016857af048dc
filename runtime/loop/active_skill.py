"""One skill running on the robot: its graph, its bound primitives, what its guards see.

An `ActiveSkill` lives inside the tick. `begin()` starts the graph (called at the first tick
after a load, a restart or a hot swap); `control(t, q, qd)` is one tick of the skill after
the runtime's ``model.compute(q, qd)``: step the graph with a snapshot of the previous
tick's phases/done flags/errors and this tick's state and frame positions, (re)start the
primitives the graph started (from the robot's current position and velocity: a continuous
start), advance every active primitive one period and return its constraint rows grouped
by priority. It must be fast (a few microseconds of Python plus the primitives' work) and
never blocks.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["ActiveSkill", "SkillStep", "ProgressWatch"]


class ProgressWatch:
    """How far one primitive has come towards its goal, for ``since_progress('p')`` and its
    ``stalled`` event (the criterion is `motorik.tasks.criteria`'s; this is its memory).

    Progress is a goal distance (or angle) ``step`` [m | rad] (``step_angle`` [rad]) below the
    mark ``mark`` (``mark_angle``) set at the last progress; ``t_mark`` [s] is when that was.
    A primitive that moves away from its goal (an overshoot, a push back) raises the mark
    with it (by more than a step, so that noise does not count), and coming back counts as
    progress again; moving away is not progress. Everything restarts when the primitive
    starts or its goal moves (its DMP's ``param_version``). ``stalled``: the stall was
    reported (until the next progress)."""

    __slots__ = ("name", "dmp", "step", "step_angle", "tol", "angle", "speed", "time", "unit",
                 "mark", "mark_angle", "t_mark", "version", "stalled")

    def __init__(self, name: str, space: str, dmp=None):
        from motorik.tasks.criteria import PROGRESS_STEPS, STALLED_DEFAULTS

        self.name = name
        self.dmp = dmp  # whose param_version says the primitive restarted or its goal moved
        self.step, self.step_angle = PROGRESS_STEPS[space]
        d = STALLED_DEFAULTS[space]
        self.tol, self.angle, self.speed, self.time = d["tol"], d.get("angle", math.inf), d["speed"], d["time"]
        self.unit = "m" if space in ("position", "pose") else "rad"
        self.mark = self.mark_angle = math.inf
        self.t_mark = 0.0
        self.version = -1
        self.stalled = False

    def restart(self, t: float, version: int) -> None:
        self.mark = self.mark_angle = math.inf
        self.t_mark = t
        self.version = version
        self.stalled = False

    def message(self, dist: float, angle: float, speed: float, t: float) -> str:
        """``"push stalled 33.5 mm short of its goal at t=7.104 s: ..."`` (the ``stalled`` event)."""
        short = f"{dist * 1e3:.1f} mm" if self.unit == "m" else f"{dist:.4g} rad"
        if math.isfinite(angle) and self.unit == "m":
            short += f" and {angle:.4g} rad"
        v = f"{speed * 1e3:.2g} mm/s" if self.unit == "m" else f"{speed:.2g} rad/s"
        return (f"{self.name} stalled {short} short of its goal at t={t:.3f} s: no progress for "
                f"{t - self.t_mark:.2f} s at {v}")


class SkillStep:
    """What `ActiveSkill.control` answers for one tick.

    ``levels``: list of lists of ``(A, b)`` by priority (0 first); ``active``: the active
    primitives' names, highest priority first; ``events``: graph events of this tick.
    """

    __slots__ = ("levels", "active", "events")

    def __init__(self, levels, active, events):
        self.levels, self.active, self.events = levels, active, events


class ActiveSkill:
    """A bound skill's running state (one per loaded skill; a hot swap makes a new one).

    Parameters
    ----------
    skill : motorik.tasks.Skill
    bound : dict name -> BoundPrimitive
        From ``Runtime.bind``.
    limits : JointLimits
        This skill's joint limits (the robot's, tightened by the skill's ``limits:``).
    compiled : (CompiledModel, CompiledSkill), optional
        The compiled core's model and skill (None: the reference path).
    readout : object with ``fill(snapshot)``, optional
        The world's readouts (``control.scene_binding.SceneReadout``: object positions,
        contacts, forces) copied into the guards' snapshot before every graph step, on both
        paths: the hook a runtime with a world sets (None: a robot alone).
    """

    def __init__(self, skill, bound, limits, compiled=None, readout=None):
        self.skill = skill
        self.bound = bound
        self.limits = limits
        self.frames = sorted(getattr(skill, "frames_used", ()) or ())
        self.label = ""
        self.marking: dict | None = None  # a Petri net's {place: tokens}, made when the label changes
        self.done = False
        self.errors: dict[str, float] = {}
        self.phase: dict[str, float] = {}
        self.compiled = compiled  # (CompiledModel, CompiledSkill), or None for the reference path
        self.readout = readout
        self.core_reason = ""  # why it runs on the reference path although the core is built ("" if it does not)
        self._index_cache: dict = {}
        # the primitives whose arrival the skill's criteria read: their progress towards the goal
        from motorik.tasks.spec import space_kind

        self.progress = {n: ProgressWatch(n, space_kind(bound[n].spec.space), bound[n].dmp)
                         for n in sorted(getattr(skill, "arrival_used", ()) or ()) if n in bound}

    def begin(self) -> None:
        """Start the graph from its initial mode/marking (the primitives start at the next step)."""
        from motorik.tasks import Snapshot  # the runtime wires tasks in; imported once per start

        self.skill.graph.reset()
        self._snapshot = Snapshot()
        self.phase = {n: 0.0 for n in self.bound}
        self._done = {n: False for n in self.bound}
        self.errors = {}
        self._positions: dict[str, np.ndarray] = {}
        self.label = ""
        self.marking = None
        self.done = False
        self._snapshot.goals.update((n, bp.goal) for n, bp in self.bound.items())  # goal('p') before p ran
        for w in self.progress.values():
            w.version = -1  # restarted at its primitive's first tick

    def _graph(self, t: float, q, qd, frames, external: frozenset, emit, model, core=None):
        """What a tick of either path does before the numeric work: the snapshot (the world's
        readouts, state, the previous tick's phases/done flags/errors, frame positions,
        external events), the graph step, the done flag, the (re)start of the primitives the
        graph started (from the robot's current position and velocity) and the resets, the
        events and transitions said. ``core``: the compiled skill, told of every start and
        reset (None: the reference path). Returns the graph's step."""
        S = self._snapshot
        if self.readout is not None:
            self.readout.fill(S)
        S.t = t
        S.q, S.qd = q, qd
        # phases/done flags change only for active primitives: they are refreshed after each
        # advance, so this snapshot holds the values after the previous tick
        S.phase, S.done, S.errors = self.phase, self._done, self.errors
        S.frames = frames
        S.events = external
        graph = self.skill.graph
        step = graph.step(S)
        if step.label is not self.label:  # the steady steps of a mode/marking share one label object
            self.label = step.label
            self.marking = graph.marking if graph.kind == "petri" else None
        bound = self.bound
        # a final mode/marking ends the skill once its own primitives have finished (a final
        # "hold" mode still holds for its duration)
        if core is None:
            self.done = step.done and all(bound[n].dmp.done for n in step.active)
        else:
            index, done_flags = core.index, core.done
            self.done = step.done and all(done_flags[index[n]] for n in step.active)
        resets = step.resets
        if step.started:
            if core is not None:  # the compiled path computes the Python model only where a primitive starts
                model.compute(q, qd)
            for name in step.started:
                bound[name].start(model, q, qd, resets.get(name))
                if core is not None:
                    core.start(name)
        for name, r in resets.items():
            if name not in step.started and name in bound:
                bound[name].apply(r)
                if core is not None:
                    core.sync(name)
        for name in step.events:
            emit("event", name)
        for tr in step.transitions:  # mode/place switches: from, to, the guard that fired, time
            emit("transition", tr.message)
        return step

    def _retract(self, step, core=None) -> None:
        """The primitives the graph stopped this tick leave the guards' snapshot (and the core)."""
        S = self._snapshot
        for name in step.stopped:
            self.errors.pop(name, None)
            self.bound[name].retract(S)
            S.since_progress.pop(name, None)
            if core is not None:
                core.stop(name)

    def _track_progress(self, t: float, active, emit) -> None:
        """After this tick's arrival report: the progress of the watched active primitives
        (``Snapshot.since_progress``) and a ``stalled`` event when one stops short by the
        defaults of ``stalled`` (once, until it makes progress again). Floats only."""
        progress = self.progress
        if not progress:
            return
        S = self._snapshot
        dist, angles, speeds, since = S.goal_dist, S.goal_angle, S.speeds, S.since_progress
        for n in active:
            w = progress.get(n)
            if w is None:
                continue
            version = w.dmp.param_version
            if version != w.version:  # started, or its goal (or duration) set: progress counts anew
                w.restart(t, version)
            d, a = dist[n], angles[n]
            if d < w.mark - w.step or a < w.mark_angle - w.step_angle:
                w.mark, w.mark_angle, w.t_mark = d, a, t
                w.stalled = False
            else:  # moving away (beyond a step) raises the mark: coming back is progress again
                if d > w.mark + w.step:
                    w.mark = d
                if a > w.mark_angle + w.step_angle:
                    w.mark_angle = a
            waited = t - w.t_mark
            since[n] = waited
            if (waited >= w.time and not w.stalled and speeds[n] < w.speed
                    and not (d < w.tol and a <= w.angle)):  # angle: inf without one
                w.stalled = True
                emit("stalled", w.message(d, a, speeds[n], t))

    def control(self, t: float, q, qd, model, dt: float, phase_stop_gain: float, external: frozenset,
                emit) -> SkillStep:
        """One tick of the skill at skill time ``t`` [s] on the reference path (see the module
        docstring): the graph (`_graph`), then every active primitive advances its DMP one
        period in Python and yields its constraint rows, grouped by priority."""
        pos = self._positions
        for f in self.frames:
            pos[f] = model.position(f).copy()
        step = self._graph(t, q, qd, pos, external, emit, model)
        S = self._snapshot
        bound = self.bound
        levels: list[list] = []
        last_priority = None
        gain = phase_stop_gain
        active = step.active
        for name in active:
            bp = bound[name]
            coupling = gain * bp.error * bp.error if (gain and math.isfinite(bp.error)) else None
            Ab = bp.advance(dt, model, q, qd, coupling)
            self.errors[name] = bp.error
            bp.report(S)  # goal, goal distance/angle, speed for the guards
            self.phase[name] = bp.dmp.phase
            self._done[name] = bp.dmp.done
            if bp.priority != last_priority:
                levels.append([])
                last_priority = bp.priority
            levels[-1].append(Ab)
        self._track_progress(t, active, emit)
        self._retract(step)
        return SkillStep(levels, active, step.events)

    def control_compiled(self, t: float, q, qd, model, external: frozenset, emit):
        """`control` through the compiled core: the same graph step (`_graph`), then the
        numeric work (DMP steps, rows, limits, null-space law, solve) is one call. Returns
        ``(u, active, events)`` with ``u`` (m,) a view the next tick overwrites. The runtime
        has called ``cmodel.compute(q, qd)``; ``model`` (the Python model) is computed only on
        a tick where a primitive starts (its current value comes from the Python kinematics)."""
        cmodel, core = self.compiled
        step = self._graph(t, q, qd, cmodel.positions, external, emit, model, core)
        S = self._snapshot
        bound = self.bound
        active = step.active
        core.sync_changed(active)
        idx = self._index_cache.get(active)
        if idx is None:
            index = core.index
            idx = self._index_cache[active] = [index[n] for n in active]
        u = core.tick(idx, q, qd)
        phase, err, done_flags = core.phase, core.error, core.done
        for n, i in zip(active, idx):
            self.phase[n] = float(phase[i])
            self._done[n] = bool(done_flags[i])
            self.errors[n] = float(err[i])
        core.report(active, idx, S)  # goal, goal distance/angle, speed: computed in the core
        self._track_progress(t, active, emit)
        self._retract(step, core)
        return u, active, step.events
