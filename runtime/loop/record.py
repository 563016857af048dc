"""The state record of one tick: what the tick hands to publishing and logging."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TickRecord"]


@dataclass(slots=True)
class TickRecord:
    """The state record of one tick (what is published and logged).

    t [s]; label: mode or marking; active: ((name, phase), ...), highest priority first;
    q, qd, u: (nv,) [rad, rad/s, N m]; errors: {primitive: tracking error [m or rad]};
    damping: largest pseudo-inverse damping of the stack (0 = exact); clamped: number of
    clamped joints; overruns: real-time overruns so far; fault: reason or "";
    events: events of this tick; done: the skill reached a final mode/marking;
    limits: the joint limits that bound the command this tick, e.g.
    ``("panda_joint6 velocity upper",)`` (empty when none did); blend: fraction of the new
    skill's command during a hot-swap blend (1.0 outside one); marking: a Petri net's marking
    ``{place: tokens}`` (the same dict while it holds; None for an automaton, or in a hold),
    the structured form of ``label`` (``"reaching+posing"``).
    """

    t: float
    label: str
    active: tuple
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    errors: dict
    damping: float
    clamped: int
    overruns: int
    fault: str = ""
    events: tuple = ()
    done: bool = False
    limits: tuple = ()
    blend: float = 1.0
    marking: dict | None = None
