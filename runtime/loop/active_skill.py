"""One skill running on the robot: its graph, its bound primitives, what its guards see.

An `ActiveSkill` lives inside the tick. `begin()` starts the graph (called at the first tick
after a load, a restart or a hot swap); `control(t, q, qd)` is one tick of the skill after
the runtime's ``model.compute(q, qd)``: step the graph with a snapshot of the previous
tick's phases/done flags/errors and this tick's state and frame positions, (re)start the
primitives the graph started (from the robot's current position and velocity: a continuous
start), advance every active primitive one period and return its constraint rows grouped
by priority. It must be fast (a few microseconds of Python plus the primitives' work) and
never blocks.

Time, not the path, gives way (issue 23). When the joint limits (or a torque bound) keep a
primitive from following its DMP, its phase slows (phase stopping, Ijspeert et al. 2013):
``τ ṡ = −α_s s / (1 + c)`` (the canonical system of primitives/FORMULATION.md) with

    c = phase_stop_gain · ê² + time_scale_gain · min(ρ, μ)

ê the tracking error of all the primitive's own rows (a pose: position [m] and orientation
[rad] together), ρ = max(0, ‖A q̈ − b‖ − ‖A q̈_free − b‖) [m/s² | rad/s²] the acceleration the
binding bounds took from its rows in the last solve (q̈_free: the solve without the bounds; 0
when no bound binds), μ = ‖ẍ_d + K_D ẋ_d‖ the demand of its reference's own motion (what a
slower phase can take off: a goal beyond a joint's range is not waited for once the reference
has stopped), all of the previous tick. So the path is kept and the movement takes
longer; a ``time_scaled`` event says by how much when the primitive's phase completes (or it
stops first). Within one pose primitive the bounded solve meets the position rows first and
the orientation rows in what they leave (`GaussSolver.solve`'s ``yields``), so a turn that
the limits slow never moves the hand away: the stretch keeps the orientation on its path
(the primitive's ``on_limits``: ``stretch`` (default), ``keep_orientation`` (the orientation
first, the position yields), ``trade`` (the behaviour before: one level traded in the metric,
the phase on time)).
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


TIME_SCALED_MIN = 1.01  # the stretch (time taken over the phase's own) from which a time_scaled event is said
# a primitive's ``on_limits`` (tasks PrimitiveSpec.on_limits) -> (whose rows yield in a pose, phase stretched)
ON_LIMITS = {"stretch": ("orientation", True), "keep_orientation": ("position", True), "trade": (None, False)}


class SkillStep:
    """What `ActiveSkill.control` answers for one tick.

    ``levels``: list of lists of ``(A, b)`` by priority (0 first); ``yields``: per level, how
    many of its last rows give way first when the bounds bind (`GaussSolver.solve`);
    ``active``: the active primitives' names, highest priority first; ``events``: graph events
    of this tick; ``rows``: ``[(name, ((lo, hi), ...))]`` where each active primitive's rows
    sit in the stacked levels (for `ActiveSkill.limited_by`).
    """

    __slots__ = ("levels", "yields", "active", "events", "rows")

    def __init__(self, levels, active, events, yields=None, rows=()):
        self.levels, self.active, self.events = levels, active, events
        self.yields = yields
        self.rows = rows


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
        # the reference path's phase stopping state per primitive (the core keeps its own): ρ of
        # the last solve [m/s² | rad/s²], the time its phase lost since its start [s]
        self._residual: dict[str, float] = {}
        self.time_lost: dict[str, float] = {}
        self._started_at: dict[str, float] = {}
        self._on_limits = {n: ON_LIMITS[getattr(bp.spec, "on_limits", "stretch")] for n, bp in bound.items()}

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
        self._residual = {n: 0.0 for n in self.bound}
        self.time_lost = {n: 0.0 for n in self.bound}
        self._started_at = {}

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
            # where a primitive starts: on the compiled path the compiled model's terms of this
            # tick (no second computeAllTerms), on the reference path the model this tick computed
            terms = core.start_model if core is not None else model
            for name in step.started:
                bound[name].start(terms, q, qd, resets.get(name))
                self._residual[name] = 0.0  # a start is on time: the phase stopping begins afresh
                self.time_lost[name] = 0.0
                self._started_at[name] = t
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

    def _time_scaled(self, t: float, dt: float, name: str, emit, stopped: bool = False) -> None:
        """The ``time_scaled`` event of a primitive whose phase the limits slowed (its phase
        completed this tick, or it stopped first): its time active against its phase's."""
        lost = self.time_lost.get(name, 0.0)
        t0 = self._started_at.get(name)
        if t0 is None or not lost > 0.5 * dt:
            return
        took = t - t0 + dt  # the tick that started it stepped it once already
        nominal = took - lost
        if took < TIME_SCALED_MIN * nominal:  # a tick or two while a limit grazed it: not worth an event
            return
        what = (f"stopped at phase {self.phase[name]:.3f} after {took:.3f} s, {lost:.3f} s of it waiting for the limits"
                if stopped else f"took {took:.3f} s for its {nominal:.3f} s (x{took / nominal:.2f})")
        emit("time_scaled", f"{name}: {what}: its phase slowed while the limits held it back (t={t:.3f} s)")

    def _retract(self, step, core=None, t: float = 0.0, dt: float = 0.0, emit=None) -> None:
        """The primitives the graph stopped this tick leave the guards' snapshot (and the core)."""
        S = self._snapshot
        for name in step.stopped:
            if emit is not None and not self._done.get(name, True):
                self._time_scaled(t, dt, name, emit, stopped=True)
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
                emit, time_scale_gain: float = 0.0) -> SkillStep:
        """One tick of the skill at skill time ``t`` [s] on the reference path (see the module
        docstring): the graph (`_graph`), then every active primitive advances its DMP one
        period in Python (its phase slowed by the coupling of the module docstring) and yields
        its constraint rows, grouped by priority; a pose's rows that yield when the bounds bind
        go to the end of its level (`SkillStep.yields`). The caller solves and hands the
        solution to `limited_by`."""
        pos = self._positions
        for f in self.frames:
            pos[f] = model.position(f).copy()
        step = self._graph(t, q, qd, pos, external, emit, model)
        S = self._snapshot
        bound = self.bound
        levels: list[list] = []
        yields: list[int] = []
        rows: list = []
        tail: list = []  # the current level's rows that yield, and whose they are
        row = 0
        last_priority = None
        gain = phase_stop_gain
        residual, lost, modes = self._residual, self.time_lost, self._on_limits
        active = step.active

        def close_level(row):
            at = row
            for i, A, b in tail:
                levels[-1].append((A, b))
                n, spans = rows[i]
                rows[i] = (n, spans + ((at, at + len(b)),))
                at += len(b)
            yields.append(at - row)
            tail.clear()
            return at

        for name in active:
            bp = bound[name]
            yielding, stretched = modes[name]
            e = getattr(bp, "stop_error", bp.error)
            coupling = gain * e * e if (gain and math.isfinite(e)) else 0.0
            if stretched and time_scale_gain:
                coupling += time_scale_gain * min(residual[name], getattr(bp, "motion", math.inf))
            if coupling:
                lost[name] += dt * coupling / (1.0 + coupling)  # the time the phase did not advance
            A, b = bp.advance(dt, model, q, qd, coupling or None)
            self.errors[name] = bp.error
            bp.report(S)  # goal, goal distance/angle, speed for the guards
            self.phase[name] = bp.dmp.phase
            was_done = self._done[name]
            self._done[name] = bp.dmp.done
            if bp.dmp.done and not was_done:
                self._time_scaled(t, dt, name, emit)
            if bp.priority != last_priority:
                if levels:
                    row = close_level(row)
                levels.append([])
                last_priority = bp.priority
            if yielding is not None and getattr(bp, "orientation", False) and getattr(bp, "position", False) \
                    and not hasattr(bp, "law"):
                keep, give = (slice(0, 3), slice(3, 6)) if yielding == "orientation" else (slice(3, 6), slice(0, 3))
                levels[-1].append((A[keep], b[keep]))
                rows.append((name, ((row, row + 3),)))
                tail.append((len(rows) - 1, A[give], b[give]))
                row += 3
            else:
                levels[-1].append((A, b))
                rows.append((name, ((row, row + len(b)),)))
                row += len(b)
        if levels:
            close_level(row)
        self._track_progress(t, active, emit)
        self._retract(step, None, t, dt, emit)
        return SkillStep(levels, active, step.events, yields, rows)

    def limited_by(self, step: SkillStep, sol) -> None:
        """After the reference path's solve of this tick's ``step``: each active primitive's ρ
        (the module docstring) for the next tick's phase, from ``sol`` (a `GaussSolution`)."""
        residual = self._residual
        free = sol.free_residual
        res = sol.row_residual
        for name, spans in step.rows:
            if free is None:
                residual[name] = 0.0
                continue
            r2 = f2 = 0.0
            for lo, hi in spans:
                r, f = res[lo:hi], free[lo:hi]
                r2 += float(r @ r)
                f2 += float(f @ f)
            rho = math.sqrt(r2) - math.sqrt(f2)
            residual[name] = rho if rho > 0.0 else 0.0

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
        cached = self._index_cache.get(active)
        if cached is None:
            index = core.index
            cached = self._index_cache[active] = ([index[n] for n in active], [bound[n] for n in active])
        idx, bps = cached
        u = core.tick(idx, q, qd)
        # the core fills what the guards and the record read (phases, done flags, errors; goal,
        # goal distance/angle, speed: CompiledSkill.report's values) into their dicts in one call
        completed = core.core.report(idx, active, bps, self.phase, self._done, self.errors, S.goals, S.goal_dist,
                                     S.goal_angle, S.speeds)
        for n in completed:  # its phase completed this tick: slowed by the limits on the way?
            self.time_lost[n] = float(core.time_lost[core.index[n]])
            self._time_scaled(t, core.dt, n, emit)
        self._track_progress(t, active, emit)
        for n in step.stopped:
            self.time_lost[n] = float(core.time_lost[core.index[n]])
        self._retract(step, core, t, core.dt, emit)
        return u, active, step.events
