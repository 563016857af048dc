"""What the hybrid automaton and the Petri net share: one step interface and its helpers.

Semantics common to both (the contract the runtime relies on):

* ``reset()`` then ``step(snapshot)`` once per tick. The first step after a reset enters
  the start mode / initial marking: its primitives are reported as ``started`` and no
  guard is evaluated in that tick (the runtime has not run them yet).
* Every later step, in this order: (1) completion criteria of the active primitives are
  evaluated; a criterion that becomes true emits the internal event ``'<p>.done'``;
  (2) invariants of the current mode / marked places are checked; a violation moves to the
  declared fallback (event ``'<mode>.violated'``) or raises `InvariantViolation`;
  (3) guards are evaluated in declaration order. An automaton takes at most one edge per
  tick; a Petri net fires every enabled transition whose guard holds, in declaration
  order, each consuming tokens that were there at the start of the tick (tokens produced
  in this tick are not consumed in it). So a token moves at most one hop per tick in both.
* A primitive is ``started`` when it becomes active, or when the edge/transition lists it
  under ``restart``; one that stays active across a switch keeps running (a posture
  primitive spanning several modes is not restarted). ``stopped`` = active before, not now.
* Completion: ``Step.done`` is true while a final mode / final marking is reached and
  every primitive active in it is done (its completion criterion; without ``done_when``
  the DMP's own end). A final mode thus holds until its primitives finish; one without
  primitives completes on entry.
* Every switch (an edge, a fired transition, a fallback, entering the start) is reported
  in ``Step.transitions`` as a `TransitionEvent` (from, to, the guard that fired, time).
* ``time_in_mode`` in a guard is the time since the edge's source mode (the transition's
  most recently marked input place) was entered; in an invariant, since that mode/place
  was entered; in a completion criterion, since the primitive started.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .errors import InvariantViolation, SkillError
from .expr import Env, Expr, eval_error
from .snapshot import NO_RESETS, NO_TRANSITIONS, Snapshot, Step, TransitionEvent


@dataclass(eq=False)
class Reset:
    """``prim.param = expr`` evaluated when an edge fires or a mode/place is entered."""

    prim: str
    param: str
    expr: Expr


@dataclass(eq=False)
class Criterion:
    """A primitive's compiled completion criterion (``done_when``)."""

    prim: str
    expr: Expr


class TaskGraph:
    """Base of `HybridAutomaton` and `PetriNet`.

    Parameters
    ----------
    order : sequence of str
        Every primitive name, sorted by (priority, declaration order): the order of
        ``Step.active``.
    criteria : dict str -> Criterion
        Completion criteria by primitive.
    env : Env
        The expression environment (its start-time table is written by the graph).
    """

    kind = "graph"

    def __init__(self, order: Sequence[str], criteria: dict[str, Criterion], env: Env):
        self._rank = {name: i for i, name in enumerate(order)}
        self._criteria = criteria
        self._env = env
        self._ST = env.start_times  # primitive -> start time, read by time_active()
        self._was_done: dict[str, bool] = {}
        self._expr: Expr | None = None  # the expression being evaluated, for error messages
        self.t_start = 0.0

    # -- shared helpers --------------------------------------------------------------
    def _sorted(self, names: set[str] | Sequence[str]) -> tuple[str, ...]:
        rank = self._rank
        return tuple(sorted(set(names), key=rank.__getitem__))

    def _internal_events(self, S: Snapshot, active: tuple[str, ...], events: list[str]) -> None:
        """Append ``'<p>.done'`` for each active primitive whose criterion just became true."""
        E = S.events
        crit, was, ST = self._criteria, self._was_done, self._ST
        for p in active:
            c = crit.get(p)
            if c is None:
                continue
            self._expr = c.expr
            now = bool(c.expr.fn(S, ST.get(p, S.t), E))
            if now and not was.get(p, False):
                events.append(p + ".done")
            was[p] = now

    def _complete(self, S: Snapshot, active: Sequence[str]) -> bool:
        """Whether every primitive in `active` is done: its criterion as evaluated this tick
        (False for one started this tick), else the DMP's own end flag."""
        crit, was = self._criteria, self._was_done
        for p in active:
            if p in crit:
                if not was.get(p, False):
                    return False
            elif not S.done.get(p, False):
                return False
        return True

    @staticmethod
    def _started_event(S: Snapshot, label: str) -> tuple[TransitionEvent, ...]:
        return (TransitionEvent(S.t, "start", "", label, "start", label),)

    def _on_started(self, S: Snapshot, started: Sequence[str]) -> None:
        for p in started:
            self._ST[p] = S.t
            self._was_done[p] = False

    def _eval_resets(self, S: Snapshot, M: float, E: Any, resets: Sequence[Reset],
                     out: dict[str, dict[str, Any]]) -> None:
        for r in resets:
            self._expr = r.expr
            v = r.expr.fn(S, M, E)
            # copy: the snapshot's arrays may be overwritten in place next tick
            v = np.array(v, dtype=float) if not isinstance(v, (int, float)) else float(v)
            out.setdefault(r.prim, {})[r.param] = v

    def _fail(self, S: Snapshot, exc: Exception) -> SkillError:
        if isinstance(exc, SkillError):
            return exc
        if self._expr is None:  # pragma: no cover - a bug in the graph itself
            raise exc
        return eval_error(self._expr, S, exc)

    @staticmethod
    def _violation(S: Snapshot, what: str, expr: Expr) -> InvariantViolation:
        return InvariantViolation(f"invariant {expr.text!r} of {what} violated at t={S.t:.4f} s "
                                  "and no 'on_violation' fallback is declared", expr.loc)

    # -- the interface ---------------------------------------------------------------
    def reset(self) -> None:
        """Back to the start mode / initial marking; the next step starts it. Not in the tick."""
        raise NotImplementedError

    def step(self, snapshot: Snapshot) -> Step:
        """Advance the discrete state by one tick (called every 1 ms: tens of µs at most)."""
        raise NotImplementedError

    @property
    def label(self) -> str:
        """The current mode name or marking."""
        raise NotImplementedError

    @property
    def done(self) -> bool:
        raise NotImplementedError


def steady(active: tuple[str, ...], done: bool, label: str, events: tuple[str, ...] = ()) -> Step:
    return Step(active, (), (), events, done, label, NO_RESETS, NO_TRANSITIONS)
