"""Real-time pacing: wall-clock statistics of a run and the SCHED_FIFO switch."""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np

from ..control.errors import RuntimeSetupError

__all__ = ["Pacer", "PlantClock", "RealtimeStats", "SampleRing", "enter_rt_priority", "pin_to_cpu"]

SAMPLES = 600_000  # per statistic: the last 10 min at 1 kHz


class SampleRing:
    """The most recent `capacity` samples [s] in one preallocated float64 array.

    A deque of Python floats grew the loop's memory by ~24 MB (+12 % RSS in a 10-minute soak)
    until it filled; this holds its 4.8 MB from `reserve` on and never allocates in ``append``.
    `reserve` is the pacer's, when a paced run begins: a runtime that only runs fast (every
    learning rollout makes one) never pays the 4.8 MB and the ~2.7 ms of touching them.
    ``np.asarray(ring)`` gives the samples oldest first (a copy)."""

    __slots__ = ("_buf", "_n", "capacity")

    def __init__(self, capacity: int = SAMPLES):
        self.capacity = int(capacity)
        if self.capacity < 1:
            raise ValueError(f"SampleRing: capacity must be at least 1, got {capacity!r}")
        self._buf = None
        self._n = 0  # samples appended in all

    def reserve(self) -> None:
        """Allocate the samples' memory and touch every page of it (np.zeros' calloc would grow
        the RSS as the ring fills), once; before a loop, not in it."""
        if self._buf is None:
            buf = np.empty(self.capacity)
            buf.fill(0.0)
            self._buf = buf

    def append(self, x: float) -> None:
        buf = self._buf
        if buf is None:  # appended to without a pacer's reserve (a caller's own use)
            self.reserve()
            buf = self._buf
        buf[self._n % self.capacity] = x
        self._n += 1

    def __len__(self) -> int:
        return min(self._n, self.capacity)

    def __array__(self, dtype=None, copy=None):
        if self._buf is None:
            return np.empty(0) if dtype is None else np.empty(0, dtype=dtype)
        buf, n, cap = self._buf, self._n, self.capacity
        out = buf[:n].copy() if n <= cap else np.concatenate((buf[n % cap:], buf[:n % cap]))
        return out if dtype is None else out.astype(dtype)


@dataclass
class RealtimeStats:
    """Wall-clock pacing statistics of a real-time run [s]."""

    ticks: int = 0
    overruns: int = 0
    worst_overrun: float = 0.0
    # start lateness and compute time of the most recent ticks [s]; bounded so a daemon
    # running for days does not grow (both come from the clock reads pacing needs anyway)
    lateness: SampleRing = field(default_factory=SampleRing)
    compute: SampleRing = field(default_factory=SampleRing)

    def reserve(self) -> None:
        """The sample rings' memory, allocated and touched before a paced loop starts."""
        self.lateness.reserve()
        self.compute.reserve()

    def p99_jitter(self) -> float:
        return float(np.percentile(np.asarray(self.lateness), 99)) if len(self.lateness) else 0.0

    def compute_percentiles(self, *ps) -> tuple:
        """Percentiles [s] of the tick's compute time (start to end of a tick)."""
        if not len(self.compute):
            return tuple(0.0 for _ in ps)
        return tuple(float(x) for x in np.percentile(np.asarray(self.compute), ps))

    def lateness_percentiles(self, *ps) -> tuple:
        """Percentiles [s] of the start lateness (with a plant's clock: period minus dt)."""
        if not len(self.lateness):
            return tuple(0.0 for _ in ps)
        return tuple(float(x) for x in np.percentile(np.asarray(self.lateness), ps))

    def as_dict(self) -> dict:
        p10, p50, p90, p99 = self.compute_percentiles(10, 50, 90, 99)
        l10, l50, l90, l100 = self.lateness_percentiles(10, 50, 90, 100)
        return {"ticks": self.ticks, "overruns": self.overruns, "worst_overrun_s": self.worst_overrun,
                "p99_jitter_s": self.p99_jitter(), "compute_p50_s": p50, "compute_p99_s": p99,
                "compute_p10_s": p10, "compute_p90_s": p90,
                "lateness_p10_s": l10, "lateness_p50_s": l50, "lateness_p90_s": l90, "lateness_max_s": l100}


class Pacer:
    """Paces tick ``k`` to start at ``start + k·dt`` on the wall clock (``time.perf_counter``).

    ``wait(k)`` before tick k sleeps to a margin before the deadline and spins the rest;
    ``done(k)`` after it counts an overrun when tick k ended after tick k+1 was due. A stall
    longer than a period re-anchors the clock instead of bursting to catch up.
    """

    __slots__ = ("dt", "stats", "start", "margin", "_began")

    def __init__(self, dt: float, stats: RealtimeStats, margin: float = 2e-4):
        self.dt = float(dt)
        self.stats = stats
        self.margin = float(margin)
        stats.reserve()
        self.start = time.perf_counter()
        self._began = self.start

    def wait(self, k: int) -> None:
        due = self.start + k * self.dt
        now = time.perf_counter()
        if now < due:
            time.sleep(max(0.0, due - now - self.margin))
            while time.perf_counter() < due:  # spin the last fraction for precision
                pass
            now = time.perf_counter()
        self.stats.lateness.append(now - due)
        self._began = now
        if now - due > self.dt:
            self.start = now - k * self.dt

    def done(self, k: int) -> None:
        stats = self.stats
        stats.ticks += 1
        end = time.perf_counter()
        stats.compute.append(end - self._began)
        late = end - (self.start + k * self.dt)
        if late > 0:
            stats.overruns += 1
            stats.worst_overrun = max(stats.worst_overrun, late)


class PlantClock:
    """The statistics of a run paced by a plant that owns the clock (a real robot: its ``read``
    blocks until the next state arrives, so there is nothing to wait for here).

    An overrun is a missed robot cycle: the plant counts the cycles that passed without a
    command (``missed_cycles``). ``lateness`` holds each cycle's period minus the nominal one
    (wall clock between tick starts), ``compute`` the time from the state's arrival (the plant's
    ``read_at``, `time.perf_counter`) to the end of the tick, which must stay under one cycle;
    same interface as `Pacer`."""

    __slots__ = ("plant", "stats", "dt", "_began", "_last")

    def __init__(self, plant, stats: RealtimeStats):
        self.plant = plant
        self.stats = stats
        self.dt = float(plant.dt)
        stats.reserve()
        self._began = 0.0
        self._last = None

    def wait(self, k: int) -> None:
        now = time.perf_counter()
        if self._last is not None:
            self.stats.lateness.append(now - self._last - self.dt)
        self._last = self._began = now

    def done(self, k: int) -> None:
        stats = self.stats
        stats.ticks += 1
        stats.compute.append(time.perf_counter() - getattr(self.plant, "read_at", self._began))
        missed = int(getattr(self.plant, "missed_cycles", 0))
        if missed > stats.overruns:
            stats.worst_overrun = max(stats.worst_overrun, (missed - stats.overruns) * self.dt)
            stats.overruns = missed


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


def pin_to_cpu(cpu: int):
    """Run this thread on ``cpu`` only (its caches stay warm, no migration between ticks);
    return a function that restores the previous affinity."""
    previous = os.sched_getaffinity(0)
    try:
        os.sched_setaffinity(0, {int(cpu)})
    except (OSError, ValueError) as exc:
        raise RuntimeSetupError(f"config.cpu={cpu}: cannot pin the loop to that CPU ({exc}); "
                                f"this machine has CPUs {sorted(previous)}", field="cpu") from None
    return lambda: os.sched_setaffinity(0, previous)
