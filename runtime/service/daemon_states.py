"""The daemon's state machine: what each command does in each state, as data.

=========  ================================================  ==========================
state      the robot                                         left by
=========  ================================================  ==========================
idle       no skill; damped gravity compensation             load
loaded     a skill loaded, not running; gravity compensation  start, load, set
running    the skill ticks                                   pause, stop, done, fault,
                                                             hold, load (another skill)
paused     held where it is (hold torque), phases frozen     resume, start, stop, load
holding    held by the daemon for a reason it gives (e.g.    resume, start, stop, load
           the log stopped and the policy is to hold)
done       the skill reached its final state; gravity comp.  start (runs it again), load,
                                                             stop
fault      safe hold after a fault in the tick (reason in    start (clears it), stop,
           ``fault``)                                        load
=========  ================================================  ==========================

`TRANSITIONS` maps ``(state, verb)`` to the next state; a pair that is not in it is refused
with code ``conflict`` and a message that says what would be accepted. ``done``, ``fault``
and ``hold`` are not verbs: the loop raises them (the tick reached a final state, the
runtime entered its safe hold, the daemon decided to hold). ``load`` of the running skill's
own name is a hot reload and keeps the state; ``status``, ``set`` and ``event`` never change
it (``set`` needs a skill, ``event`` a running, paused or holding one).
"""
from __future__ import annotations

from enum import Enum

from ..io.errors import WireError

__all__ = ["State", "TRANSITIONS", "next_state", "ACTIVE"]


class State(str, Enum):
    IDLE = "idle"
    LOADED = "loaded"
    RUNNING = "running"
    PAUSED = "paused"
    HOLDING = "holding"
    DONE = "done"
    FAULT = "fault"

    def __str__(self) -> str:
        return self.value


I, L, R, P, H, D, F = State
_ALL = tuple(State)
ACTIVE = (R, P, H)  # a skill is in the runtime (ticking or held)

TRANSITIONS: dict[tuple[State, str], State] = {
    **{(s, "load"): L for s in _ALL},  # the running skill's own name: hot reload, state kept (see Daemon)
    **{(s, "start"): R for s in (L, R, P, H, D, F)},
    **{(s, "stop"): L for s in (L, R, P, H, D, F)},
    (I, "stop"): I,
    (R, "pause"): P, (P, "pause"): P,
    (R, "resume"): R, (P, "resume"): R, (H, "resume"): R,
    # raised by the loop, not by a client
    (R, "done"): D,
    (R, "fault"): F, (P, "fault"): F, (H, "fault"): F,
    (R, "hold"): H, (P, "hold"): H, (H, "hold"): H,
}


def next_state(state: State, verb: str) -> State:
    """The state after `verb` in `state`.

    Raises
    ------
    WireError
        Code ``conflict``: the verb does nothing sensible here; the message lists the verbs
        that are accepted in this state.
    """
    nxt = TRANSITIONS.get((state, verb))
    if nxt is None:
        ok = sorted({v for (s, v) in TRANSITIONS if s == state and v not in ("done", "fault", "hold")})
        why = {I: "no skill is loaded", L: "the skill is not running", D: "the skill has finished (start runs it again)",
               F: f"the robot is in its safe hold after a fault (start restarts, stop clears it)"}.get(state, "")
        raise WireError(f"cmd/{verb}: not possible while {state}{': ' + why if why else ''}; "
                        f"in state '{state}' the daemon accepts {', '.join(ok)} (and status, set, event as documented)",
                        code="conflict")
    return nxt
