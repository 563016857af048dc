"""The hybrid automaton of a skill, H = (Q, X, θ0, f, Γ, E, G, R) (proposal eq. 2.3).

Q are the modes; X the robot state read through the `Snapshot`; θ0 the start mode (its
primitives start from whatever the current state is, so the start *set* is Q0 × X);
f, the flow in a mode, is the set of active primitives (several superimpose);
Γ the mode invariants; E the edges; G their guards; R their resets (applied on entry).
Eq. (2.3) in the proposal lists E in the text but not in the tuple; we follow the
standard form of Henzinger (1996) with E included.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

from .errors import Loc
from .expr import Env, Expr
from .graph_base import Criterion, Reset, TaskGraph, steady
from .snapshot import Snapshot, Step, TransitionEvent


@dataclass(eq=False)
class Edge:
    """A guarded switch ``source -> target`` with resets and explicit restarts."""

    source: str
    target: str
    guard: Expr
    resets: list[Reset] = field(default_factory=list)
    restart: tuple[str, ...] = ()
    loc: Loc = field(default_factory=Loc)
    name: str = ""
    # filled by HybridAutomaton
    _started: tuple[str, ...] = ()
    _stopped: tuple[str, ...] = ()
    _guard_text: str = ""


@dataclass(eq=False)
class Mode:
    """A discrete state: active primitives, invariant with optional fallback, entry resets."""

    name: str
    active: tuple[str, ...]
    exits: list[Edge] = field(default_factory=list)
    invariant: Expr | None = None
    on_violation: str | None = None
    resets: list[Reset] = field(default_factory=list)
    final: bool = False
    loc: Loc = field(default_factory=Loc)
    _fallback: Edge | None = None
    _steady: Step | None = None  # this mode's Step of a tick without a switch (not complete)
    _steady_done: Step | None = None  # the same, complete (a final mode whose primitives are done)


class HybridAutomaton(TaskGraph):
    """Modes with superimposed primitives, switched by guarded edges (see `graph_base`).

    Parameters
    ----------
    modes : sequence of Mode
        In declaration order; each mode's ``exits`` are its outgoing edges, tried in order.
    start : str
        The start mode.
    order, criteria, env
        See `TaskGraph`.
    """

    kind = "automaton"

    def __init__(self, modes: Sequence[Mode], start: str, order: Sequence[str],
                 criteria: dict[str, Criterion], env: Env):
        super().__init__(order, criteria, env)
        self.modes = {m.name: m for m in modes}
        self.start = start
        for m in self.modes.values():
            m.active = self._sorted(m.active)
            m._steady = steady(m.active, False, m.name)
            m._steady_done = steady(m.active, True, m.name) if m.final else m._steady
            edges = list(m.exits)
            for e in edges:
                e._guard_text = e.guard.text
            if m.on_violation is not None:
                m._fallback = Edge(m.name, m.on_violation, m.invariant, [], (), m.loc, f"{m.name}.violated")
                m._fallback._guard_text = f"not ({m.invariant.text})"
                edges.append(m._fallback)
            for e in edges:
                tgt = self.modes[e.target]
                new = set(tgt.active)
                e._started = self._sorted((new - set(m.active)) | set(e.restart))
                e._stopped = self._sorted(set(m.active) - new)
        self.reset()

    @property
    def edges(self) -> list[Edge]:
        return [e for m in self.modes.values() for e in m.exits]

    def reset(self) -> None:
        self._mode = self.modes[self.start]
        self._entered = 0.0
        self._fresh = True
        self._done_now = False
        self._ST.clear()
        self._was_done.clear()

    @property
    def label(self) -> str:
        return self._mode.name

    @property
    def mode(self) -> Mode:
        return self._mode

    @property
    def done(self) -> bool:
        """The last step completed the skill (a final mode whose primitives are done)."""
        return self._done_now

    def step(self, S: Snapshot) -> Step:
        """One tick: criteria -> invariant -> first true guard (see `graph_base`).

        Lives inside the 1 ms tick: a few µs for small graphs, no allocation unless
        something switches or an event happens (the steady `Step` of each mode is cached).

        Raises
        ------
        SkillError
            An expression failed on this snapshot (located at the expression);
            `InvariantViolation` for an invariant without fallback.
        """
        try:
            if self._fresh:
                return self._enter_start(S)
            m = self._mode
            events: list[str] = []
            if S.events:
                events.extend(sorted(S.events))
            n_ext = len(events)
            self._internal_events(S, m.active, events)
            E = S.events if len(events) == n_ext else S.events.union(events[n_ext:])
            M = self._entered
            if m.invariant is not None:
                self._expr = m.invariant
                if not m.invariant.fn(S, M, E):
                    if m._fallback is None:
                        raise self._violation(S, f"mode '{m.name}'", m.invariant)
                    events.append(m.name + ".violated")
                    return self._take(m._fallback, S, M, E, events)
            for e in m.exits:
                self._expr = e.guard
                if e.guard.fn(S, M, E):
                    return self._take(e, S, M, E, events)
            done = self._done_now = m.final and self._complete(S, m.active)
            if events:
                return steady(m.active, done, m.name, tuple(events))
            return m._steady_done if done else m._steady
        except Exception as exc:  # noqa: BLE001 - located, one error type
            raise self._fail(S, exc) from None

    def _enter_start(self, S: Snapshot) -> Step:
        self._fresh = False
        m = self._mode
        self._entered = S.t
        self.t_start = S.t
        self._on_started(S, m.active)
        resets: dict = {}
        self._eval_resets(S, S.t, S.events, m.resets, resets)
        events = tuple(sorted(S.events))
        done = self._done_now = m.final and self._complete(S, m.active)
        return Step(m.active, m.active, (), events, done, m.name, resets, self._started_event(S, m.name))

    def _take(self, e: Edge, S: Snapshot, M: float, E, events: list[str]) -> Step:
        tgt = self.modes[e.target]
        resets: dict = {}
        # entry resets of the target first, then the edge's own (the more specific wins)
        self._eval_resets(S, M, E, tgt.resets, resets)
        self._eval_resets(S, M, E, e.resets, resets)
        self._mode = tgt
        self._entered = S.t
        self._on_started(S, e._started)
        for p in e._stopped:
            self._was_done.pop(p, None)
        done = self._done_now = tgt.final and self._complete(S, tgt.active)
        fired = (TransitionEvent(S.t, e.name, e.source, e.target, e._guard_text, tgt.name),)
        return Step(tgt.active, e._started, e._stopped, tuple(events), done, tgt.name, resets, fired)
