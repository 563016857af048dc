"""Replay an MCAP log on Zenoh with its original timing, like ``ros2 bag play``.

Every message is republished byte for byte, with the encoding it was published with, on
``<prefix>/<topic>`` (``replay/motorik/<robot>/state`` by default), so replayed data is never
taken for live. ``prefix=""`` (``--no-prefix``) republishes on the original keys and is refused
while a live robot of that name answers (its ``motorik/<robot>/alive`` token).

Pacing follows log time: message ``i`` goes out at ``wall0 + (log_time_i - log_time_0) / rate``;
a pause shifts ``wall0`` by its length. Before the first message the player can wait for
subscribers (``wait_for_subscribers``: that many other Zenoh sessions subscribed to one of
the replayed keys, counted in the session's admin space) and then ``delay`` seconds, so that
nothing is published before anyone listens.

Every channel can be replayed: the ``foxglove.Log`` channel (the log's copy of the events,
never on the wire itself) is republished *as events* (``motorik.Event`` on the events key)
when the filter keeps it without the events channel; with both, its lines are the events'
copies and are not sent twice.

The log is read in one bounded pass (`mcap_scan.LogScan`: chunk and data-section CRCs
checked, the limits of `log_limits`). A killed log (no footer) is replayed up to its torn end
(the record being written when the writer died); damage anywhere else (a bad CRC, an
undecodable chunk, a record that does not parse while the file goes on, a file over a limit)
is a `WireError` naming the byte offset and what is lost, never a replay of part of the file
that exits as if it were whole.

Control while running (queries, same reply format as ``cmd/<verb>``):
``<control>/pause``, ``<control>/resume``, ``<control>/status``, ``<control>/stop`` where
``<control>`` is ``<prefix>/control`` (``replay/control`` when the prefix is empty).
"""
from __future__ import annotations

import json
import os
import re
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import zenoh
from mcap.records import Channel, DataEnd, Message, Metadata, Schema

from ..errors import WireError
from ..wire.keys import REPLAY_PREFIX
from .mcap_log import LoggedMessage
from .mcap_scan import LogScan
from .metadata import METADATA_NAME
from ..wire.rpc import answer
from ..wire.schemas import EVENT, LOG, encode_event, encoding_of

__all__ = ["ControlKeys", "Replayer", "ReplayStats", "LogContents", "load_log", "read_log", "replay_key",
           "control_key", "enable_admin_space", "admin_subscribers"]

_LOG_LINE = re.compile(r"^\[([^\]]*)\] (.*)$", re.S)


def replay_key(topic: str, prefix: str) -> str:
    """Zenoh key a logged `topic` is replayed on."""
    return f"{prefix}/{topic}" if prefix else topic


def control_key(prefix: str) -> str:
    """Key expression prefix of the replay's control queryable."""
    return f"{prefix or REPLAY_PREFIX}/control"


def admin_subscribers(session: zenoh.Session, keys, zid: str = "*", timeout: float = 1.0) -> set[str] | None:
    """Ids of the sessions that subscribe to at least one of `keys` (key expressions), as the
    admin space of session `zid` lists them (``@/<zid>/<whatami>/subscriber/<key expr>``: the
    subscriptions its peers declared to it). `zid` ``"*"`` asks every session `session` reaches
    whose admin space is readable (`enable_admin_space`), e.g. the one it connected to. The
    answering sessions themselves are left out. None when no admin space answered."""
    wanted = [zenoh.KeyExpr(k) for k in keys]
    found: set[str] = set()
    answering: set[str] = set()
    answered = False
    for reply in session.get(f"@/{zid}/**", timeout=timeout):
        ok = reply.ok
        if ok is None:
            continue
        answered = True
        parts = str(ok.key_expr).split("/", 4)  # @ / zid / whatami / subscriber / <key expr>
        if len(parts) < 5 or parts[3] != "subscriber":
            continue
        answering.add(parts[1])
        sub = zenoh.KeyExpr(parts[4])
        if not any(sub.intersects(k) for k in wanted):
            continue
        try:
            who = json.loads(ok.payload.to_bytes())
        except ValueError:
            continue
        for group in ("peers", "clients", "routers"):
            found.update(str(z) for z in who.get(group, ()))
    return (found - answering - {str(session.zid())}) if answered else None


def enable_admin_space(config: zenoh.Config) -> zenoh.Config:
    """Let a session read its own admin space (read only), which `Replayer.subscribers` needs.

    The admin space lists the session's links and the key expressions its peers subscribe
    to; remote sessions can read it too, so turn it on only for a player that waits for
    subscribers (``--wait-for-subscribers``)."""
    config.insert_json5("adminspace", json.dumps({"enabled": True, "permissions": {"read": True, "write": False}}))
    return config


# -- reading, with damage reported ------------------------------------------------------------
@dataclass
class LogContents:
    """A log read in one pass: its messages in file order and what the end looked like.

    ``torn_bytes`` > 0: a killed log whose last record was cut off (that many bytes at the end
    were not readable); ``complete``: it has its footer. ``t0_ns``: the run's log-time origin
    (metadata ``started_ns``; the first message's log time when absent)."""

    messages: list[LoggedMessage]
    complete: bool
    torn_bytes: int
    size: int
    t0_ns: int | None


def _encoding(channel: Channel, schema: Schema | None) -> str:
    enc = channel.metadata.get("encoding") if channel.metadata else None
    if enc:
        return enc
    if schema is not None and channel.message_encoding == "json":
        return f"application/json;{schema.name}"
    return channel.message_encoding


def read_log(path: str | os.PathLike) -> LogContents:
    """Every message of a log, CRCs checked; a torn end of a killed log is allowed, other damage is not.

    One bounded pass of `LogScan` (the limits of `log_limits`: a file over one is damage too).
    Damage in the summary section (after the data end record) costs no message and is passed over.

    Raises
    ------
    WireError
        Missing or non-MCAP file; damage before the end: ``"<path>: damaged at byte N of M
        (<what>): K messages readable before it; try `motorik log recover`"``.
    """
    path = Path(path)
    scan = LogScan(path)
    size = scan.size
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    out: list[LoggedMessage] = []
    started: int | None = None
    data_end = False
    for rec in scan.records():
        if scan.damage and not data_end:
            break
        if isinstance(rec, Message):
            ch = channels.get(rec.channel_id)
            if ch is None:
                raise WireError(f"{path}: a message at log time {rec.log_time} ns is on channel {rec.channel_id}, "
                                "which no channel record before it declares; try `motorik log recover`")
            sc = schemas.get(ch.schema_id)
            out.append(LoggedMessage(ch.topic, sc.name if sc is not None else "", _encoding(ch, sc),
                                     rec.log_time, rec.publish_time, rec.sequence, rec.data))
        elif isinstance(rec, Schema):
            schemas.setdefault(rec.id, rec)
        elif isinstance(rec, Channel):
            channels.setdefault(rec.id, rec)
        elif isinstance(rec, Metadata) and rec.name == METADATA_NAME and "started_ns" in rec.metadata:
            try:
                started = int(rec.metadata["started_ns"])
            except ValueError:
                raise WireError(f"{path}: metadata '{METADATA_NAME}' started_ns: {rec.metadata['started_ns'][:40]!r}; "
                                "expected an integer [ns]", field="started_ns") from None
        elif isinstance(rec, DataEnd):
            data_end = True  # the data section was read whole (its CRC checked): the rest is an index
    if scan.damage and not data_end:
        d = scan.damage[0]
        raise WireError(f"{path}: damaged at byte {d.offset} of {size} ({d.reason}): {len(out)} messages are "
                        f"readable before it, {size - d.offset} bytes from there on are not; replaying part of it "
                        f"would look whole: try `motorik log recover {path}`")
    return LogContents(out, scan.complete, scan.torn_tail, size, started)


def _span(messages: list[LoggedMessage]) -> str:
    return f"{(messages[-1].log_time - messages[0].log_time) / 1e9:.3f} s" if messages else "0 s"


def load_log(
    path: str | os.PathLike,
    *,
    topics: str | None = None,
    start_offset: float = 0.0,
    duration: float | None = None,
    contents: LogContents | None = None,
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
    contents : LogContents, optional
        The log already read by `read_log`.

    Raises
    ------
    WireError
        On a bad regex, a negative offset/duration, an unreadable or damaged file, and when
        the filter leaves nothing (naming the log's topics, or its length).
    """
    if start_offset < 0:
        raise WireError(f"--start-offset: {start_offset}; expected >= 0 seconds")
    if duration is not None and duration <= 0:
        raise WireError(f"--duration: {duration}; expected > 0 seconds")
    try:
        pattern = re.compile(topics) if topics else None
    except re.error as exc:
        raise WireError(f"--topics: {topics!r} is not a regular expression ({exc})") from None
    messages = list((contents or read_log(path)).messages)
    if not messages:
        raise WireError(f"{path}: the log holds no messages")
    messages.sort(key=lambda m: m.log_time)  # file order is chunk order; stable per channel
    present = sorted({m.topic for m in messages})
    if any(t.startswith("/") for t in present):  # ROS 2 topic names are no Zenoh keys
        raise WireError(f"{path}: a ROS 2 log (topics {', '.join(present[:4])}...: the ros2 log profile); "
                        "play it with `ros2 bag play`; `motorik replay` republishes logs of the motorik profile")
    if pattern is not None:
        messages = [m for m in messages if pattern.search(m.topic)]
        if not messages:
            raise WireError(f"--topics {topics!r} matches none of the log's topics: {', '.join(present)}")
    t0 = messages[0].log_time + int(round(start_offset * 1e9))
    t1 = None if duration is None else t0 + int(round(duration * 1e9))
    window = [m for m in messages if m.log_time >= t0 and (t1 is None or m.log_time < t1)]
    if not window:
        raise WireError(f"--start-offset {start_offset:g} s is past the end: the selected messages span "
                        f"{_span(messages)}")
    return window


def _log_lines_as_events(messages: list[LoggedMessage], t0_ns: int) -> list[LoggedMessage]:
    """``foxglove.Log`` lines -> ``motorik.Event`` messages on the events key beside the log topic."""
    out = []
    enc = encoding_of(EVENT)
    for m in messages:
        try:
            doc = json.loads(m.data)
            text = doc["message"]
        except (ValueError, KeyError, TypeError):
            raise WireError(f"{m.topic}: a foxglove.Log message at log time {m.log_time} is not a Log line") from None
        hit = _LOG_LINE.match(text)
        kind, message = (hit[1], hit[2]) if hit and hit[1] else ("log", text)
        topic = m.topic[: -len("/log")] + "/events" if m.topic.endswith("/log") else m.topic + "/events"
        data = encode_event((m.log_time - t0_ns) / 1e9, kind, message, replayed_from=m.topic)
        out.append(LoggedMessage(topic, EVENT, enc, m.log_time, m.publish_time, m.sequence, data))
    return out


# -- playing ------------------------------------------------------------------------------------
@dataclass
class ReplayStats:
    """What a replay did."""

    published: int = 0
    loops: int = 0
    wall_time: float = 0.0  # [s] from run() to its end
    paused_time: float = 0.0  # [s] of wall_time spent paused
    waited_time: float = 0.0  # [s] of wall_time spent waiting for subscribers and the delay
    per_key: dict[str, int] = field(default_factory=dict)
    stopped: bool = False


class ControlKeys:
    """Keys of a replay's control queryable, usable with :func:`motorik.runtime.io.wire.rpc.call`."""

    def __init__(self, prefix: str = REPLAY_PREFIX):
        self.root = control_key(prefix)

    def cmd(self, verb: str) -> str:
        return f"{self.root}/{verb}"


class Replayer:
    """Republish a log on a Zenoh session.

    Parameters
    ----------
    path : str or Path
        The MCAP log (complete or killed; a damaged one is refused, see `read_log`).
    session : zenoh.Session
        From :func:`motorik.runtime.io.wire.session.open_session`; owned by the caller. For
        ``wait_for_subscribers`` its admin space must be readable (`enable_admin_space`).
    prefix : str
        Key prefix (default ``"replay"``; ``""`` republishes on the original keys: refused
        while a robot of the log answers on ``motorik/<robot>/alive``).
    rate : float
        Playback speed factor (> 0; 2 = twice as fast).
    loop : bool
        Start over at the end until stopped.
    start_offset, duration, topics
        See :func:`load_log`.
    start_paused : bool
        Wait for :meth:`resume` (or the ``resume`` control query) before the first message.
    delay : float
        Seconds to wait before the first message (after the subscribers, before a pause ends).
    wait_for_subscribers : int
        Publish nothing until this many other sessions subscribe to a replayed key.
    live_check_timeout : float
        How long [s] the liveliness query of a no-prefix replay waits for an answer.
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
        delay: float = 0.0,
        wait_for_subscribers: int = 0,
        live_check_timeout: float = 1.0,
        on_publish: Callable[[str, LoggedMessage], None] | None = None,
    ):
        if not rate > 0:
            raise WireError(f"--rate: {rate}; expected a speed factor > 0")
        if not delay >= 0:
            raise WireError(f"--delay: {delay}; expected >= 0 seconds")
        if isinstance(wait_for_subscribers, bool) or not isinstance(wait_for_subscribers, int) or wait_for_subscribers < 0:
            raise WireError(f"--wait-for-subscribers: {wait_for_subscribers!r}; expected a count >= 0")
        self.path = Path(path)
        self.session = session
        self.prefix = prefix.strip("/")
        self.rate = float(rate)
        self.loop = loop
        self.delay = float(delay)
        self.min_subscribers = wait_for_subscribers
        self.on_publish = on_publish
        self.contents = read_log(path)
        selected = load_log(path, topics=topics, start_offset=start_offset, duration=duration, contents=self.contents)
        self.messages, self.skipped = self._resolve_mirrors(selected)
        if not self.prefix:
            self._refuse_live_robots(live_check_timeout)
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

    def _resolve_mirrors(self, selected: list[LoggedMessage]) -> tuple[list[LoggedMessage], dict[str, int]]:
        """Log lines become events unless their events channel is replayed too (then they are its copies)."""
        topics = {m.topic for m in selected}
        keep, lines, skipped = [], [], {}
        for m in selected:
            if m.schema != LOG:
                keep.append(m)
            elif m.topic.endswith("/log") and m.topic[:-4] + "/events" in topics:
                skipped[m.topic] = skipped.get(m.topic, 0) + 1
            else:
                lines.append(m)
        if lines:
            t0 = self.contents.t0_ns if self.contents.t0_ns is not None else selected[0].log_time
            keep = sorted(keep + _log_lines_as_events(lines, t0), key=lambda m: m.log_time)
        return keep, skipped

    def _refuse_live_robots(self, timeout: float) -> None:
        robots = sorted({m.topic.split("/")[1] for m in self.messages if m.topic.startswith("motorik/")
                         and m.topic.count("/") >= 2})
        for robot in robots:
            key = f"motorik/{robot}/alive"
            for reply in self.session.liveliness().get(key, timeout=timeout):
                if reply.ok is not None:
                    raise WireError(f"--no-prefix: robot {robot!r} is live ({key} answers); replaying on its keys "
                                    "would mix recorded and live data: stop it, or replay under a prefix", code="conflict")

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

    # -- subscribers -----------------------------------------------------------------
    def subscribers(self, timeout: float = 1.0) -> set[str]:
        """Ids of the other sessions that subscribe to at least one replayed key.

        Read from this session's admin space (``@/<zid>/*/subscriber/**``), which lists every
        subscription its peers declared to it.

        Raises
        ------
        WireError
            When the admin space does not answer (the session was opened without
            `enable_admin_space`).
        """
        me = str(self.session.zid())
        keys = [replay_key(t, self.prefix) for t in self._publishers]
        found = admin_subscribers(self.session, keys, me, timeout)
        if found is None:
            raise WireError("--wait-for-subscribers needs the session's admin space "
                            "(open it with motorik.runtime.io.log.replay.enable_admin_space(config))")
        return found

    def wait_for_subscribers(self, n: int, poll: float = 0.05) -> float:
        """Block until `n` other sessions subscribe to a replayed key (or :meth:`stop`); the seconds waited."""
        t = time.monotonic()
        while not self._stop.is_set() and len(self.subscribers()) < n:
            self._stop.wait(poll)
        return time.monotonic() - t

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
        st = self.stats
        if self.min_subscribers:
            st.waited_time += self.wait_for_subscribers(self.min_subscribers)
        if self.delay:
            t = time.monotonic()
            st.paused_time += self._wait_until(t + self.delay)
            st.waited_time += time.monotonic() - t
        st.paused_time += self._wait_until(time.monotonic())  # start paused: wait for resume
        while not self._stop.is_set():
            wall0 = time.monotonic()
            log0 = self.messages[0].log_time
            for i, m in enumerate(self.messages):
                paused = self._wait_until(wall0 + (m.log_time - log0) / 1e9 / self.rate)
                wall0 += paused
                st.paused_time += paused
                if self._stop.is_set():
                    break
                self._publishers[m.topic].put(m.data)
                self._position = i + 1
                st.published += 1
                key = replay_key(m.topic, self.prefix)
                st.per_key[key] = st.per_key.get(key, 0) + 1
                if self.on_publish is not None:
                    self.on_publish(key, m)
            else:
                st.loops += 1
                if self.loop:
                    continue
            break
        st.stopped = self._stop.is_set()
        st.wall_time = time.monotonic() - start
        return st

    def close(self) -> None:
        """Undeclare the publishers and the control queryable."""
        for ent in [*self._publishers.values(), self._control]:
            if ent is not None:
                try:
                    ent.undeclare()
                except zenoh.ZError:
                    continue  # the session closed under it: nothing left to undeclare
        self._publishers.clear()
        self._control = None

    def __enter__(self) -> "Replayer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
