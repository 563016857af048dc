"""Replay an MCAP log on Zenoh with its original timing, under a replay prefix by default.

Every message is republished byte for byte, with the encoding it was published with, on
``<prefix>/<topic>`` (``replay/motorik/<robot>/state`` by default), so replayed data is never
taken for live. The pacing follows log time: message ``i`` goes out at
``wall0 + (log_time_i - log_time_0) / rate``; a pause shifts ``wall0`` by its length.
Mirror channels that were never on the wire (the ``foxglove.Log`` copy of events, channel
metadata ``published: false``) are not republished.

Control while running (queries, same reply format as ``cmd/<verb>``):
``<control>/pause``, ``<control>/resume``, ``<control>/status``, ``<control>/stop`` where
``<control>`` is ``<prefix>/control`` (``replay/control`` when the prefix is empty).
"""
from __future__ import annotations

import os
import re
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import zenoh

from .keys import REPLAY_PREFIX
from .rpc import answer
from .mcap_log import LoggedMessage, read_messages
from .errors import WireError
from .schemas import LOG

__all__ = ["ControlKeys", "Replayer", "ReplayStats", "load_log", "replay_key", "control_key"]


def replay_key(topic: str, prefix: str) -> str:
    """Zenoh key a logged `topic` is replayed on."""
    return f"{prefix}/{topic}" if prefix else topic


def control_key(prefix: str) -> str:
    """Key expression prefix of the replay's control queryable."""
    return f"{prefix or REPLAY_PREFIX}/control"


def load_log(
    path: str | os.PathLike,
    *,
    topics: str | None = None,
    start_offset: float = 0.0,
    duration: float | None = None,
) -> list[LoggedMessage]:
    """The messages of a log to replay, in log-time order, filtered.

    Parameters
    ----------
    topics : str, optional
        Regular expression; keeps topics it matches anywhere (``re.search``).
    start_offset : float
        Skip the first `start_offset` seconds of the log (from its first message) [s].
    duration : float, optional
        Keep only `duration` seconds from there [s].

    Raises
    ------
    WireError
        On a bad regex, a negative offset/duration, or an unreadable file.
    """
    if start_offset < 0:
        raise WireError(f"--start-offset: {start_offset}; expected >= 0 seconds")
    if duration is not None and duration <= 0:
        raise WireError(f"--duration: {duration}; expected > 0 seconds")
    try:
        pattern = re.compile(topics) if topics else None
    except re.error as exc:
        raise WireError(f"--topics: {topics!r} is not a regular expression ({exc})") from None
    messages = list(read_messages(path))
    if not messages:
        raise WireError(f"{path}: the log holds no messages")
    messages.sort(key=lambda m: m.log_time)  # a killed log is in file order; stable per channel
    t0 = messages[0].log_time + int(round(start_offset * 1e9))
    t1 = None if duration is None else t0 + int(round(duration * 1e9))
    return [
        m
        for m in messages
        if m.log_time >= t0 and (t1 is None or m.log_time < t1) and (pattern is None or pattern.search(m.topic))
    ]


@dataclass
class ReplayStats:
    """What a replay did."""

    published: int = 0
    loops: int = 0
    wall_time: float = 0.0  # [s]
    per_key: dict[str, int] = field(default_factory=dict)
    stopped: bool = False


class ControlKeys:
    """Keys of a replay's control queryable, usable with :func:`motorik.runtime.io.rpc.call`."""

    def __init__(self, prefix: str = REPLAY_PREFIX):
        self.root = control_key(prefix)

    def cmd(self, verb: str) -> str:
        return f"{self.root}/{verb}"


class Replayer:
    """Republish a log on a Zenoh session.

    Parameters
    ----------
    path : str or Path
        The MCAP log (complete or killed).
    session : zenoh.Session
        From :func:`motorik.runtime.io.session.open_session`; owned by the caller.
    prefix : str
        Key prefix (default ``"replay"``; ``""`` republishes on the live keys: opt-in).
    rate : float
        Playback speed factor (> 0; 2 = twice as fast).
    loop : bool
        Start over at the end until stopped.
    start_offset, duration, topics
        See :func:`load_log`.
    start_paused : bool
        Wait for :meth:`resume` (or the ``resume`` control query) before the first message.
    on_publish : callable(key, message), optional
        Called after each message is put (progress display).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        session: zenoh.Session,
        *,
        prefix: str = REPLAY_PREFIX,
        rate: float = 1.0,
        loop: bool = False,
        start_offset: float = 0.0,
        duration: float | None = None,
        topics: str | None = None,
        start_paused: bool = False,
        on_publish: Callable[[str, LoggedMessage], None] | None = None,
    ):
        if not rate > 0:
            raise WireError(f"--rate: {rate}; expected a speed factor > 0")
        self.path = Path(path)
        self.session = session
        self.prefix = prefix.strip("/")
        self.rate = float(rate)
        self.loop = loop
        self.on_publish = on_publish
        self.messages = load_log(path, topics=topics, start_offset=start_offset, duration=duration)
        self.messages = [m for m in self.messages if m.schema != LOG]  # mirrors, never on the wire
        if not self.messages:
            raise WireError(f"{path}: no message left to replay after --topics/--start-offset/--duration")
        self._publishers: dict[str, zenoh.Publisher] = {}
        for m in self.messages:
            if m.topic not in self._publishers:
                # BLOCK: a replay is not a control loop; better late than lost
                self._publishers[m.topic] = session.declare_publisher(
                    replay_key(m.topic, self.prefix),
                    encoding=zenoh.Encoding(m.encoding),
                    congestion_control=zenoh.CongestionControl.BLOCK,
                    reliability=zenoh.Reliability.RELIABLE,
                )
        self._running = threading.Event()
        if not start_paused:
            self._running.set()
        self._stop = threading.Event()
        self._control: zenoh.Queryable | None = None
        self.stats = ReplayStats()
        self._position = 0

    # -- control ---------------------------------------------------------------------
    @property
    def paused(self) -> bool:
        return not self._running.is_set()

    def pause(self) -> None:
        self._running.clear()

    def resume(self) -> None:
        self._running.set()

    def stop(self) -> None:
        self._stop.set()
        self._running.set()  # wake a paused wait

    def status(self) -> dict:
        matched = sorted(replay_key(t, self.prefix) for t, p in self._publishers.items() if p.matching_status.matching)
        return {"paused": self.paused, "published": self.stats.published, "position": self._position,
                "messages": len(self.messages), "loops": self.stats.loops, "rate": self.rate,
                "subscribed": matched}

    def serve_control(self) -> str:
        """Declare the control queryable (``pause``, ``resume``, ``status``, ``stop``); return its key."""
        key = control_key(self.prefix)

        def handle(verb: str, body: dict) -> dict:
            {"pause": self.pause, "resume": self.resume, "stop": self.stop, "status": lambda: None}[verb]()
            return self.status()

        self._control = self.session.declare_queryable(
            f"{key}/*", lambda q: answer(q, handle, ("pause", "resume", "status", "stop"))
        )
        return key

    # -- running ---------------------------------------------------------------------
    def _wait_until(self, target: float) -> float:
        """Sleep until monotonic `target`, honouring pause/stop; return the time paused."""
        paused_for = 0.0
        while not self._stop.is_set():
            if not self._running.is_set():
                t = time.monotonic()
                self._running.wait()
                paused_for += time.monotonic() - t
                target += time.monotonic() - t
                continue
            dt = target - time.monotonic()
            if dt <= 0:
                break
            # short slices so pause/stop take effect within ~50 ms
            self._stop.wait(min(dt, 0.05))
        return paused_for

    def run(self) -> ReplayStats:
        """Publish the log (blocking) until its end, or :meth:`stop` (e.g. from another thread)."""
        start = time.monotonic()
        self._wait_until(start)  # start paused: wait for resume
        while not self._stop.is_set():
            wall0 = time.monotonic()
            log0 = self.messages[0].log_time
            for i, m in enumerate(self.messages):
                wall0 += self._wait_until(wall0 + (m.log_time - log0) / 1e9 / self.rate)
                if self._stop.is_set():
                    break
                self._publishers[m.topic].put(m.data)
                self._position = i + 1
                self.stats.published += 1
                key = replay_key(m.topic, self.prefix)
                self.stats.per_key[key] = self.stats.per_key.get(key, 0) + 1
                if self.on_publish is not None:
                    self.on_publish(key, m)
            else:
                self.stats.loops += 1
                if self.loop:
                    continue
            break
        self.stats.stopped = self._stop.is_set()
        self.stats.wall_time = time.monotonic() - start
        return self.stats

    def close(self) -> None:
        """Undeclare the publishers and the control queryable."""
        for ent in [*self._publishers.values(), self._control]:
            if ent is not None:
                try:
                    ent.undeclare()
                except zenoh.ZError:
                    pass
        self._publishers.clear()
        self._control = None

    def __enter__(self) -> "Replayer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
