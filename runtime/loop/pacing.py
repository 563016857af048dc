"""Real-time pacing: wall-clock statistics of a run and the SCHED_FIFO switch."""
from __future__ import annotations

import os
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..control.errors import RuntimeSetupError

__all__ = ["Pacer", "RealtimeStats", "enter_rt_priority"]


@dataclass
class RealtimeStats:
    """Wall-clock pacing statistics of a real-time run [s]."""

    ticks: int = 0
    overruns: int = 0
    worst_overrun: float = 0.0
    # start lateness of the most recent ticks [s]; bounded so a daemon running for days does not grow
    lateness: deque = field(default_factory=lambda: deque(maxlen=600_000))

    def p99_jitter(self) -> float:
        return float(np.percentile(self.lateness, 99)) if self.lateness else 0.0

    def as_dict(self) -> dict:
        return {"ticks": self.ticks, "overruns": self.overruns, "worst_overrun_s": self.worst_overrun,
                "p99_jitter_s": self.p99_jitter()}


class Pacer:
    """Paces tick ``k`` to start at ``start + k·dt`` on the wall clock (``time.perf_counter``).

    ``wait(k)`` before tick k sleeps to a margin before the deadline and spins the rest;
    ``done(k)`` after it counts an overrun when tick k ended after tick k+1 was due. A stall
    longer than a period re-anchors the clock instead of bursting to catch up.
    """

    __slots__ = ("dt", "stats", "start", "margin")

    def __init__(self, dt: float, stats: RealtimeStats, margin: float = 2e-4):
        self.dt = float(dt)
        self.stats = stats
        self.margin = float(margin)
        self.start = time.perf_counter()

    def wait(self, k: int) -> None:
        due = self.start + k * self.dt
        now = time.perf_counter()
        if now < due:
            time.sleep(max(0.0, due - now - self.margin))
            while time.perf_counter() < due:  # spin the last fraction for precision
                pass
            now = time.perf_counter()
        self.stats.lateness.append(now - due)
        if now - due > self.dt:
            self.start = now - k * self.dt

    def done(self, k: int) -> None:
        stats = self.stats
        stats.ticks += 1
        late = time.perf_counter() - (self.start + k * self.dt)
        if late > 0:
            stats.overruns += 1
            stats.worst_overrun = max(stats.worst_overrun, late)


def enter_rt_priority(priority: int):
    """Switch this thread to SCHED_FIFO at ``priority`` (1-99); return a function that restores
    the previous policy. Refused with a located error without root or CAP_SYS_NICE."""
    previous = (os.sched_getscheduler(0), os.sched_getparam(0))
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError) as exc:
        raise RuntimeSetupError(f"config.rt_priority={priority}: cannot switch to SCHED_FIFO "
                                f"({exc.strerror}); run as root or grant CAP_SYS_NICE, or leave it unset") from None
    return lambda: os.sched_setscheduler(0, *previous)
