"""The hybrid Petri net of a skill: places hold primitives, tokens mark the active ones.

Fork (one input, several outputs) starts primitives concurrently, join (several inputs)
waits for all of them: concurrency without the product automaton's state explosion
(proposal 2.3.1.1). "Concurrent" means: the primitives of all marked places are active in
the same tick and are solved together by the runtime's priority stack; nothing runs one
after another. A primitive held by several marked places is active once. A skill is done
when the marking equals one of its final markings.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

from .errors import Loc
from .expr import Env, Expr
from .graph_base import Criterion, Reset, TaskGraph, steady
from .snapshot import Snapshot, Step, TransitionEvent


@dataclass(eq=False)
class Place:
    """A place: the primitives it activates while marked, invariant/fallback, entry resets."""

    name: str
    active: tuple[str, ...] = ()
    invariant: Expr | None = None
    on_violation: str | None = None
    resets: list[Reset] = field(default_factory=list)
    capacity: int | None = None
    loc: Loc = field(default_factory=Loc)
    _i: int = -1
    _fb: int = -1


@dataclass(eq=False)
class Transition:
    """Consumes ``inputs`` tokens and produces ``outputs`` tokens when enabled and guarded."""

    name: str
    inputs: dict[str, int]
    outputs: dict[str, int]
    guard: Expr
    resets: list[Reset] = field(default_factory=list)
    restart: tuple[str, ...] = ()
    loc: Loc = field(default_factory=Loc)
    _in: tuple[tuple[int, int], ...] = ()
    _out: tuple[tuple[int, int], ...] = ()
    _in_label: str = ""
    _out_label: str = ""


class PetriNet(TaskGraph):
    """Places, tokens and guarded transitions with the same step interface as the automaton.

    Parameters
    ----------
    places, transitions : sequences in declaration order
    marking : dict str -> int
        The initial marking.
    finals : sequence of dict str -> int
        Final markings (places not named hold 0 tokens).
    order, criteria, env
        See `TaskGraph`.
    """

    kind = "petri"

    def __init__(self, places: Sequence[Place], transitions: Sequence[Transition], marking: dict[str, int],
                 finals: Sequence[dict[str, int]], order: Sequence[str], criteria: dict[str, Criterion], env: Env):
        super().__init__(order, criteria, env)
        self.places = {p.name: p for p in places}
        self._plist = list(self.places.values())
        for i, p in enumerate(self._plist):
            p._i = i
            p.active = self._sorted(p.active)
        for p in self._plist:
            p._fb = self.places[p.on_violation]._i if p.on_violation is not None else -1
        self.transitions = list(transitions)
        for tr in self.transitions:
            tr._in = tuple((self.places[n]._i, w) for n, w in tr.inputs.items())
            tr._out = tuple((self.places[n]._i, w) for n, w in tr.outputs.items())
            tr._in_label = self._arc_label(tr.inputs)
            tr._out_label = self._arc_label(tr.outputs)
        self.initial = self.vector(marking)
        self.finals = frozenset(self.vector(f) for f in finals)
        self._cap = tuple(p.capacity for p in self._plist)
        self._cache: dict[tuple[int, ...], Step] = {}
        self.reset()

    # -- markings --------------------------------------------------------------------
    def vector(self, marking: dict[str, int]) -> tuple[int, ...]:
        """A marking ``{place: tokens}`` as a tuple in place order."""
        v = [0] * len(self._plist)
        for name, k in marking.items():
            v[self.places[name]._i] += int(k)
        return tuple(v)

    def _arc_label(self, arcs: dict[str, int]) -> str:
        return "+".join(n if w == 1 else f"{n}*{w}" for n, w in arcs.items())

    def marking_label(self, m: Sequence[int]) -> str:
        parts = [p.name if k == 1 else f"{p.name}*{k}" for p, k in zip(self._plist, m) if k]
        return "+".join(parts) if parts else "(empty)"

    def active_of(self, m: Sequence[int]) -> tuple[str, ...]:
        names: set[str] = set()
        for p, k in zip(self._plist, m):
            if k:
                names.update(p.active)
        return self._sorted(names)

    def enabled(self, m: Sequence[int], tr: Transition) -> bool:
        """Token-enabled (guards aside): enough input tokens, output capacities respected."""
        for i, w in tr._in:
            if m[i] < w:
                return False
        cap = self._cap
        for i, w in tr._out:
            c = cap[i]
            if c is not None:
                consumed = sum(wi for j, wi in tr._in if j == i)
                if m[i] - consumed + w > c:
                    return False
        return True

    def _steady(self, key: tuple[int, ...]) -> Step:
        return self._info(key)[0]

    def _info(self, key: tuple[int, ...]) -> tuple[Step, tuple[Transition, ...], tuple[Place, ...], Step | None]:
        """Per marking, computed once: its steady Step (not complete), the token-enabled
        transitions (guards aside), the marked places that have invariants, and for a final
        marking its complete steady Step (else None). Keeps the tick free of scans."""
        info = self._cache.get(key)
        if info is None:
            if len(self._cache) > 4096:  # unbounded nets: keep the cache bounded
                self._cache.clear()
            active, label = self.active_of(key), self.marking_label(key)
            st = steady(active, False, label)
            st_done = steady(active, True, label) if key in self.finals else None
            enabled = tuple(tr for tr in self.transitions if self.enabled(key, tr))
            guarded = tuple(p for p in self._plist if key[p._i] and p.invariant is not None)
            info = self._cache[key] = (st, enabled, guarded, st_done)
        return info

    def warm(self, successors: int = 16) -> None:
        """Compute now (off the tick) what the first steps look up per marking: the initial
        marking's and those of up to `successors` markings one firing away (guards ignored).
        Each costs O(places + transitions): ~6 ms for a 3000-place fork, once per load, which
        the tick paid at its first step and at the fork before (issue 24)."""
        _, enabled, _, _ = self._info(self.initial)
        for tr in enabled[:successors]:
            m = list(self.initial)
            for i, w in tr._in:
                m[i] -= w
            for i, w in tr._out:
                m[i] += w
            self._info(tuple(m))

    # -- interface -------------------------------------------------------------------
    def reset(self) -> None:
        self._m = list(self.initial)
        self._key = self.initial
        self._entered = [0.0] * len(self._plist)
        self._fresh = True
        self._done_now = False
        self._ST.clear()
        self._was_done.clear()

    @property
    def marking(self) -> dict[str, int]:
        return {p.name: k for p, k in zip(self._plist, self._m) if k}

    @property
    def label(self) -> str:
        return self.marking_label(self._key)

    @property
    def done(self) -> bool:
        """The last step completed the skill (a final marking whose primitives are done)."""
        return self._done_now

    def step(self, S: Snapshot) -> Step:
        """One tick: criteria -> place invariants -> all enabled, guarded transitions.

        Lives inside the 1 ms tick: per marking, the steady `Step` and the token-enabled
        transitions are computed once and cached; raises like `HybridAutomaton.step`.
        """
        try:
            if self._fresh:
                return self._enter_start(S)
            before, enabled, guarded, before_done = self._info(self._key)
            events: list[str] = []
            if S.events:
                events.extend(sorted(S.events))
            n_ext = len(events)
            self._internal_events(S, before.active, events)
            E = S.events if len(events) == n_ext else S.events.union(events[n_ext:])
            m, ent, t = self._m, self._entered, S.t
            avail = None  # tokens present at the start of the tick, made lazily
            fired: list[Transition] = []
            switches: list[tuple[str, str, str, str]] = []  # (name, from, to, guard) in firing order
            resets: dict = {}
            marked_now: list[Place] = []
            for p in guarded:
                if m[p._i]:  # still marked (an earlier fallback may have moved its tokens)
                    self._expr = p.invariant
                    if not p.invariant.fn(S, ent[p._i], E):
                        if p._fb < 0:
                            raise self._violation(S, f"place '{p.name}'", p.invariant)
                        events.append(p.name + ".violated")
                        k, m[p._i] = m[p._i], 0
                        m[p._fb] += k
                        ent[p._fb] = t
                        marked_now.append(self._plist[p._fb])
                        switches.append((p.name + ".violated", p.name, self._plist[p._fb].name,
                                         f"not ({p.invariant.text})"))
            if not marked_now:
                for tr in enabled:  # token-enabled at the start of the tick
                    if avail is not None and not self._enabled_avail(m, avail, tr):
                        continue
                    ins = tr._in
                    if len(ins) == 1:
                        M = ent[ins[0][0]]
                    else:
                        M = self.t_start
                        for i, _ in ins:
                            if ent[i] > M:
                                M = ent[i]
                    self._expr = tr.guard
                    if not tr.guard.fn(S, M, E):
                        continue
                    if avail is None:
                        avail = list(m)
                    self._eval_resets(S, M, E, tr.resets, resets)
                    for i, w in tr._in:
                        m[i] -= w
                        avail[i] -= w
                    for i, w in tr._out:
                        m[i] += w
                        ent[i] = t
                        marked_now.append(self._plist[i])
                    fired.append(tr)
                    switches.append((tr.name, tr._in_label, tr._out_label, tr.guard.text))
            if not marked_now and not fired:
                done = self._done_now = before_done is not None and self._complete(S, before.active)
                if events:
                    return steady(before.active, done, before.label, tuple(events))
                return before_done if done else before
            key = tuple(m)
            self._key = key
            after, _, _, after_done = self._info(key)
            entry: dict = {}
            for p in marked_now:
                self._eval_resets(S, t, E, p.resets, entry)
            for p, d in resets.items():  # a transition's own resets win over entry resets
                entry.setdefault(p, {}).update(d)
            old, new = set(before.active), set(after.active)
            restart = {r for tr in fired for r in tr.restart if r in new}
            started = self._sorted((new - old) | restart)
            stopped = self._sorted(old - new)
            self._on_started(S, started)
            for p in stopped:
                self._was_done.pop(p, None)
            done = self._done_now = after_done is not None and self._complete(S, after.active)
            label = after.label
            switched = tuple(TransitionEvent(t, n, a, b, g, label) for n, a, b, g in switches)
            return Step(after.active, started, stopped, tuple(events), done, label, entry, switched)
        except Exception as exc:  # noqa: BLE001 - located, one error type
            raise self._fail(S, exc) from None

    def _enabled_avail(self, m: list[int], avail: list[int], tr: Transition) -> bool:
        # inputs must come from tokens that were there at the start of the tick
        for i, w in tr._in:
            if avail[i] < w:
                return False
        return self.enabled(m, tr) if any(c is not None for c in self._cap) else True

    def _enter_start(self, S: Snapshot) -> Step:
        self._fresh = False
        self.t_start = S.t
        self._entered = [S.t] * len(self._plist)
        s = self._steady(self._key)
        self._on_started(S, s.active)
        resets: dict = {}
        for p, k in zip(self._plist, self._m):
            if k:
                self._eval_resets(S, S.t, S.events, p.resets, resets)
        done = self._done_now = self._key in self.finals and self._complete(S, s.active)
        return Step(s.active, s.active, (), tuple(sorted(S.events)), done, s.label, resets,
                    self._started_event(S, s.label))
