"""MCAP logs of a run: one channel per Zenoh key, self-describing JSON schemas, zstd, small chunks.

Layout of a motorik log
-----------------------
- Channels (topic = the Zenoh key, message encoding ``json``, schema encoding ``jsonschema``):
  ``motorik/<robot>/state`` (``motorik.State``, plot ``.q[i]``), ``motorik/<robot>/events``
  (``motorik.Event``), ``motorik/<robot>/tf`` (``foxglove.FrameTransforms``, link poses for a 3D
  panel), ``motorik/<robot>/log`` (``foxglove.Log``, each event mirrored for a Log panel). Each
  channel's metadata holds the Zenoh ``encoding`` so a replay can republish it as it was.
- A ``motorik`` metadata record: robot, skill source and path, versions, config (strings;
  structured values as JSON text), and ``urdf``: the name of the attachment that holds the
  robot's URDF (``robot.urdf``, media type ``application/xml``), so a viewer can draw the arm.
- Profile ``ros2`` (``motorik run --log-profile ros2``): every channel is ROS 2 CDR with a
  ``ros2msg`` schema, the layout ``ros2 bag`` and Foxglove's ROS readers expect:
  ``/joint_states`` (``sensor_msgs/msg/JointState``, every non-fixed URDF joint: the catalogue's
  locked ones at their locked value), ``/tf`` (``tf2_msgs/msg/TFMessage``, the URDF's tree: each
  link below a moving joint in its parent link) and ``/tf_static`` (the links below fixed
  joints, once), ``/clock`` (``rosgraph_msgs/msg/Clock``, the simulated time), ``/rosout``
  (``rcl_interfaces/msg/Log``, one line per event), ``/robot_description`` (``std_msgs/msg/
  String``, the URDF, once), and ``/motorik/<robot>/state`` and ``/events`` (``std_msgs/msg/
  String`` holding the ``motorik.State`` / ``motorik.Event`` JSON, so nothing of the record is
  lost). Every channel carries the ``offered_qos_profiles`` rosbag2 records (transient local
  for ``/robot_description`` and ``/tf_static``, so ``ros2 bag play`` latches them), and every
  header stamp is the message's log time (one time axis: `ros2`'s docstring). The bag is
  written like the rosbag2 of one ROS 2 distro (``--ros2-distro``, default jazzy): its message
  definitions, QoS text and type hashes, and a ``rosbag2`` metadata record that names it.
- Times: ``log_time = t0_ns + t * 1e9`` with ``t`` the simulation time of the tick and ``t0_ns``
  the wall clock when the logger was created, so a replay paces the motion in simulated time
  (real time for a real-time run); ``publish_time`` is the wall clock at write.

Crash safety: the chunk in progress is closed and flushed to the OS every ``flush_period``
seconds of wall clock or of log time (default 50 ms) and whenever it exceeds ``chunk_size``,
so a SIGKILL loses at most the last ~50 ms. With ``record_boundaries`` (the I/O process) the
logger never closes a chunk by itself: its writer calls :meth:`end_record` after the last
message of each ring record, so every chunk on disk ends at a record's end and ``flushes``
says exactly which records are there (a replacement I/O process resumes after them: none
lost, none twice). Such a file has no footer: read it with
:func:`read_messages` (a bounded scan that reads killed and damaged logs alike) or rewrite it with
``motorik log recover``. SIGINT/SIGTERM inside :func:`graceful_termination` close it complete.
"""
from __future__ import annotations

import contextlib
import functools
import importlib.metadata
import json
import os
import platform
import signal
import struct
import threading
import time
from pathlib import Path
from typing import IO, Any, Callable, Iterator, Mapping, NamedTuple

import zstandard
from mcap.exceptions import EndOfFile, McapError
from mcap.records import Channel, Message, Schema
from mcap.writer import CompressionType, Writer

from ..errors import WireError
from ..wire.keys import Keys, LogClock
from .mcap_chunks import ChunkWriter
from .mcap_scan import TORN_END_ERRORS  # noqa: F401 - re-exported: the readers catch it
from .metadata import METADATA_NAME
from ..ros2 import messages as ros2
from ..wire.schemas import encode_log, encoding_of, schema_bytes

__all__ = [
    "McapLogger", "LoggedMessage", "read_messages", "is_complete", "versions",
    "graceful_termination", "METADATA_NAME", "TORN_END_ERRORS", "check_magic", "PROFILES", "URDF_ATTACHMENT",
    "check_profile", "WRITERS", "check_writer",
]

PROFILES = ("motorik", "ros2")  # JSON with JSON schemas (motorik's keys) | ROS 2 CDR with ros2msg schemas
URDF_ATTACHMENT = "robot.urdf"  # the attachment holding the robot's URDF (metadata key ``urdf`` names it)


WRITERS = ("lean", "mcap")  # motorik's chunk builder | the mcap library's Writer (the same records)


def check_writer(writer) -> str:
    """`writer` if it is one of :data:`WRITERS`, else a :class:`WireError`."""
    if writer not in WRITERS:
        raise WireError(f"log writer: {writer!r} is not one; expected one of {', '.join(WRITERS)}", field="writer")
    return writer


def check_profile(profile, *, field: str = "--log-profile") -> str:
    """`profile` if it is one of :data:`PROFILES`, else a :class:`WireError` naming `field`."""
    if profile not in PROFILES:
        raise WireError(f"{field}: {profile!r} is not a log profile; expected one of {', '.join(PROFILES)}", field=field)
    return profile

_VERSIONED = ("motorik", "numpy", "scipy", "eclipse-zenoh", "mcap", "pin", "dartpy", "pyyaml")


@functools.cache  # importlib.metadata parses every package's METADATA: ~45 ms per log otherwise
def _versions() -> tuple[tuple[str, str], ...]:
    return tuple(_read_versions().items())


def versions() -> dict[str, str]:
    """Versions of Python and the packages a run depends on (without importing them; read once
    per process: the code that runs is the code that was imported, whatever is installed later)."""
    return dict(_versions())


def _read_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in _VERSIONED:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue  # not installed (an optional extra): nothing to record
    return out


def _as_str(v: Any) -> str:
    return v if isinstance(v, str) else json.dumps(v, sort_keys=True, default=str)


# Signal handling: raising SystemExit from a handler in the middle of a chunk write would leave
# the writer half-updated, so a signal that lands inside a write of the main thread is deferred
# to the end of that write.
_LOGGERS: "set[McapLogger]" = set()
_get_ident = threading.get_ident
_time_ns = time.time_ns

_PENDING: list[int] = []


class McapLogger:
    """Writes one run's MCAP log.

    Parameters
    ----------
    path : str or Path
        Output file (parent folders are created).
    robot : str
        Robot name: channels are ``[prefix/]motorik/<robot>/<key>``.
    metadata : dict, optional
        Extra metadata: ``skill_source`` (YAML text), ``skill_path``, ``config`` (dict), ...
        Non-string values are stored as JSON. ``robot`` and ``versions`` are added.
    chunk_size : int
        Uncompressed bytes after which a chunk is closed [B].
    flush_period : float
        Longest wall-clock or log-time span a chunk stays open [s]; bounds what a SIGKILL loses.
    t0_ns : int, optional
        Log-time origin [ns since the Unix epoch]; default: now.
    prefix : str
        Key prefix of the channels (``""`` for a live run).
    overwrite : bool
        Truncate an existing file (only for a name reserved empty by
        ``storage.reserve_log_path``); by default an existing file is refused: a log never
        overwrites another.
    profile : str
        ``"motorik"`` (JSON channels on motorik's keys) or ``"ros2"`` (CDR channels on ROS 2
        topics; see the module's docstring). In ``ros2``, :meth:`log_tf` takes TFMessage CDR
        and :meth:`log_joint_state` JointState CDR.
    urdf : str, optional
        The robot's URDF text, written as the attachment :data:`URDF_ATTACHMENT` (and, in
        ``ros2``, on ``/robot_description``).
    record_boundaries : bool
        Close chunks only in :meth:`end_record` (the caller marks where its records end), never
        inside a write; default: inside the write that passes ``chunk_size`` or the flush period.
    writer : str
        ``"lean"`` (``mcap_chunks.ChunkWriter``, the default) or ``"mcap"`` (the ``mcap``
        library's Writer: the same records at ~3x the CPU per message; the tests' oracle).
    distro : str
        ``ros2`` only: the ROS 2 distro (``ros2.DISTROS``) whose rosbag2 the bag is written
        like: its message definitions (Humble's ``Log`` constants are ``byte``), the
        channels' QoS text and type hashes, and the ``rosbag2`` metadata record naming it.

    The write methods cost one ``add_message`` plus two clock reads; they are thread-safe (a
    lock), so events may be logged from a command thread. A disk fault raises ``OSError``
    from them: ``storage.GuardedLog`` turns it into a stopped log.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        robot: str,
        metadata: Mapping[str, Any] | None = None,
        chunk_size: int = 256 * 1024,
        flush_period: float = 0.05,
        t0_ns: int | None = None,
        prefix: str = "",
        overwrite: bool = False,
        profile: str = "motorik",
        urdf: str | None = None,
        record_boundaries: bool = False,
        distro: str = ros2.DEFAULT_DISTRO,
        writer: str = "lean",
    ):
        self.profile = check_profile(profile, field="log profile")
        self.writer = check_writer(writer)
        self.distro = ros2.check_distro(distro, field="ROS 2 distro of the log")
        self.record_boundaries = bool(record_boundaries)
        self._chunk_size = int(chunk_size)
        self._chunk_bytes = 0  # payload bytes in the chunk in progress
        self.path = Path(path)
        self.keys = Keys(robot, prefix)
        self.t0_ns = time.time_ns() if t0_ns is None else int(t0_ns)
        self.log_time = LogClock(self.t0_ns)  # [ns] of simulation time t [s]
        self._flush_wall = float(flush_period)
        self._flush_log_ns = int(flush_period * 1e9)
        self._lock = threading.Lock()
        self._writing = 0  # thread ident inside a write (for deferred signals)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file: IO[bytes] = open(self.path, "wb" if overwrite else "xb")
        except FileExistsError:
            raise WireError(f"{self.path}: exists; a log never overwrites another (give a new path)", code="exists") from None
        except OSError as exc:
            raise WireError(f"{self.path}: cannot write the log ({exc.strerror})") from None
        # the chunks are closed here (write/end_record), never by the writer itself: a chunk it
        # closed inside a record would put half a record on disk without `flushes` knowing
        if writer == "lean":
            self._writer = ChunkWriter(self._file, chunk_indexes=_chunk_index_store(self.path.parent))
        else:
            self._writer = Writer(self._file, chunk_size=1 << 62, compression=CompressionType.ZSTD)
            _spill_chunk_indexes(self._writer, self.path.parent)
        self._add = self._writer.add_message  # (channel id, log time, data, publish time, sequence), positional
        self._writer.start(profile="" if profile == "motorik" else "ros2", library=f"motorik {versions().get('motorik', '?')}")
        self._schema_ids: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: dict[int, int] = {}
        self.messages = 0
        self.flushes = 0  # chunks handed to the OS so far: everything written before is on disk
        self.closed = False
        self.joint_states_channel = -1
        self.clock_channel = self.tf_static_channel = -1
        if profile == "ros2":
            self.state_channel = self._ros2_channel("/" + self.keys.state, ros2.STRING)
            self.events_channel = self._ros2_channel("/" + self.keys.events, ros2.STRING)
            self.tf_channel = self._ros2_channel("/tf", ros2.TF_MESSAGE)
            self.tf_static_channel = self._ros2_channel("/tf_static", ros2.TF_MESSAGE, ros2.QOS_LATCHED)
            self.log_channel = self._ros2_channel("/rosout", ros2.LOG, ros2.QOS_ROSOUT)
            self.joint_states_channel = self._ros2_channel("/joint_states", ros2.JOINT_STATE)
            self.clock_channel = self._ros2_channel("/clock", ros2.CLOCK, ros2.QOS_CLOCK)
        else:
            ids = {name: self.channel(topic, schema, published=pub)
                   for name, (topic, schema, pub) in self.keys.channels().items()}
            self.state_channel, self.events_channel = ids["state"], ids["events"]
            self.tf_channel, self.log_channel = ids["tf"], ids["log"]
        if profile == "ros2":
            self._writer.add_metadata(ros2.ROSBAG2_METADATA, ros2.rosbag2_metadata(self.distro, self.path.name))
        meta = {"robot": robot, "versions": versions(), "started_ns": self.t0_ns, "profile": profile,
                **({"ros2_distro": self.distro} if profile == "ros2" else {}),
                **({"urdf": URDF_ATTACHMENT} if urdf is not None else {}), **dict(metadata or {})}
        self._writer.add_metadata(METADATA_NAME, {key: _as_str(v) for key, v in meta.items()})
        self._chunk_log0: int | None = None
        self._chunk_log1 = 0
        self._last_flush = time.monotonic()
        if urdf is not None:
            self._writer.add_attachment(create_time=self.t0_ns, log_time=self.t0_ns, name=URDF_ATTACHMENT,
                                        media_type="application/xml", data=urdf.encode("utf-8"))
            if profile == "ros2":
                self.write(self._ros2_channel("/robot_description", ros2.STRING, ros2.QOS_LATCHED),
                           ros2.encode_string(urdf), self.t0_ns)
        self._writer.flush()  # header, schemas, channels, metadata and the URDF on disk at once
        _LOGGERS.add(self)

    # -- channels --------------------------------------------------------------------
    def channel(self, topic: str, schema: str, *, published: bool = True) -> int:
        """Id of the channel for `topic` with JSON schema `schema` (registered on first use).

        `published` False marks a channel that was never on Zenoh (a mirror for viewers)."""
        with self._lock:
            if topic in self._channels:
                return self._channels[topic]
            if schema not in self._schema_ids:
                self._schema_ids[schema] = self._writer.register_schema(schema, "jsonschema", schema_bytes(schema))
            cid = self._writer.register_channel(
                topic, "json", self._schema_ids[schema], metadata={"encoding": encoding_of(schema), "published": str(published).lower()}
            )
            self._channels[topic] = cid
            self._sequence[cid] = 0
            return cid

    def _ros2_channel(self, topic: str, ros_type: str, qos: tuple = ros2.QOS_VOLATILE) -> int:
        """Id of the CDR channel `topic` of ROS 2 type `ros_type` (``ros2msg`` schema; registered once),
        with the QoS it is offered with as rosbag2 records it (``offered_qos_profiles``: ``ros2 bag
        play`` republishes a transient-local topic latched), all in the log's distro's form."""
        with self._lock:
            if topic in self._channels:
                return self._channels[topic]
            if ros_type not in self._schema_ids:
                self._schema_ids[ros_type] = self._writer.register_schema(
                    ros_type, "ros2msg", ros2.msgdef(ros_type, self.distro).encode())
            cid = self._writer.register_channel(topic, "cdr", self._schema_ids[ros_type],
                                                metadata={"encoding": f"application/cdr;{ros_type}", "published": "false",
                                                          **ros2.channel_metadata(ros_type, qos, self.distro)})
            self._channels[topic] = cid
            self._sequence[cid] = 0
            return cid

    # -- writing ---------------------------------------------------------------------
    def write(self, channel_id: int, payload: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one message (bytes exactly as published) at `log_time_ns` [ns]."""
        with self._lock:
            if self.closed:
                raise WireError(f"{self.path}: write after close")
            self._writing = _get_ident()
            try:
                seq = self._sequence[channel_id] = self._sequence[channel_id] + 1
                self._add(channel_id, log_time_ns, payload, _time_ns() if publish_time_ns is None else publish_time_ns,
                          seq)
                self.messages += 1
                self._chunk_bytes += len(payload)
                if self._chunk_log0 is None:
                    self._chunk_log0 = log_time_ns
                self._chunk_log1 = log_time_ns
                if not self.record_boundaries and self._chunk_full():
                    self._flush_locked()
            finally:
                self._writing = 0
        if _PENDING and threading.current_thread() is threading.main_thread():
            raise _exit_for(_PENDING.pop(0))

    def log_state(self, payload: bytes, t: float) -> None:
        """Log one ``motorik.State`` record (JSON bytes) of simulation time `t` [s] (``ros2``: inside a String)."""
        if self.profile == "ros2":
            payload = ros2.encode_string(bytes(payload).decode("utf-8"))
        self.write(self.state_channel, payload, self.log_time(t))

    def log_tf(self, payload: bytes, t: float) -> None:
        """Log one link-pose message of time `t` [s]: ``foxglove.FrameTransforms`` JSON (``ros2``: TFMessage CDR)."""
        self.write(self.tf_channel, payload, self.log_time(t))

    def log_joint_state(self, payload: bytes, t: float) -> None:
        """Log one ``sensor_msgs/msg/JointState`` (CDR bytes) of time `t` [s]; profile ``ros2`` only."""
        if self.joint_states_channel < 0:
            raise WireError(f"{self.path}: joint states are a channel of the ros2 profile, not of {self.profile!r}")
        self.write(self.joint_states_channel, payload, self.log_time(t))

    def log_clock(self, payload: bytes, t: float) -> None:
        """Log one ``rosgraph_msgs/msg/Clock`` (CDR) of time `t` [s]; profile ``ros2`` only."""
        self.write(self.clock_channel, payload, self.log_time(t))

    def log_tf_static(self, payload: bytes, t: float) -> None:
        """Log the static transforms (``TFMessage`` CDR), once; profile ``ros2`` only."""
        self.write(self.tf_static_channel, payload, self.log_time(t))

    def log_event(self, payload: bytes, t: float, *, kind: str | None = None, message: str | None = None) -> None:
        """Log one ``motorik.Event`` and its ``foxglove.Log`` mirror (needs `kind`/`message`,
        parsed from `payload` when not given)."""
        ns = self.log_time(t)
        if kind is None or message is None:
            doc = json.loads(payload)
            kind, message = doc.get("kind", "?"), doc.get("message", "")
        if self.profile == "ros2":
            self.write(self.events_channel, ros2.encode_string(bytes(payload).decode("utf-8")), ns)
            self.write(self.log_channel, ros2.encode_log(*ros2.stamp(ns), kind, message, self.keys.root), ns)
            return
        self.write(self.events_channel, payload, ns)
        self.write(self.log_channel, encode_log(ns, kind, message, self.keys.root), ns)

    def _chunk_full(self) -> bool:
        """The chunk in progress is over `chunk_size` or open longer than the flush period."""
        return (self._chunk_bytes > self._chunk_size or time.monotonic() - self._last_flush >= self._flush_wall
                or self._chunk_log1 - self._chunk_log0 >= self._flush_log_ns)

    def _flush_locked(self) -> None:
        self._writer.flush()
        self._chunk_log0 = None
        self._chunk_bytes = 0
        self._last_flush = time.monotonic()
        self.flushes += 1

    def end_record(self) -> bool:
        """After the last message of a record (``record_boundaries``): close the chunk if it is
        full or due, so it ends here. Returns whether it did (everything written is on disk)."""
        with self._lock:
            if self.closed or self._chunk_log0 is None or not self._chunk_full():
                return False
            self._flush_locked()
            return True

    def flush(self) -> None:
        """Close the chunk in progress and hand everything to the OS."""
        with self._lock:
            if not self.closed:
                self._flush_locked()

    def flush_due(self) -> bool:
        """Whether the chunk in progress has been open longer than the flush period (wall clock)."""
        return self._chunk_log0 is not None and time.monotonic() - self._last_flush >= self._flush_wall

    def close(self) -> None:
        """Write the summary and footer and close the file. Idempotent."""
        with self._lock:
            if self.closed:
                return
            self.closed = True
            try:
                self._writer.finish()
            finally:
                self._file.close()
                _LOGGERS.discard(self)

    def abandon(self) -> None:
        """Close the file without a footer (after a disk fault: what reached the disk stays as it is)."""
        self.closed = True
        _LOGGERS.discard(self)
        try:
            self._file.close()
        except OSError:
            try:
                os.close(self._file.fileno())
            except (OSError, ValueError):
                pass  # already closed: nothing more to give back

    def __enter__(self) -> "McapLogger":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _SpilledChunkIndexes:
    """The mcap Writer's list of chunk indexes, kept in an unlinked temporary file.

    The summary at the end of a log indexes every chunk; the stock Writer keeps one
    ``ChunkIndex`` object per chunk in memory (~1 KB each), and a log flushed every 50 ms has
    20 chunks a second: 0.8 MiB more per minute, without bound (the 10-minute soak showed it).
    Here each index is serialized as it comes (~125 B) into a file beside the log (unlinked at
    once: nothing is left behind, even after SIGKILL) and read back by ``finish``.
    """

    def __init__(self, directory: Path):
        import tempfile

        self._file = tempfile.TemporaryFile(dir=directory, prefix=".mcap-index-")
        self._n = 0

    def append(self, index) -> None:
        from mcap.data_stream import RecordBuilder

        b = RecordBuilder()
        index.write(b)
        self._file.write(b.end())
        self._n += 1

    def __len__(self) -> int:
        return self._n

    def __iter__(self):
        self._file.flush()
        self._file.seek(0)
        data = self._file.read()
        pos = 0
        while pos < len(data):
            length = struct.unpack_from("<Q", data, pos + 1)[0]
            yield _RawRecord(data[pos:pos + 9 + length])
            pos += 9 + length
        self._file.close()


class _RawRecord:
    """A record already serialized: ``write`` copies its bytes."""

    __slots__ = ("data",)

    def __init__(self, data: bytes):
        self.data = data

    def write(self, stream) -> None:
        stream.write(self.data)


def _chunk_index_store(directory: Path):
    """A :class:`_SpilledChunkIndexes` beside the log, or a list when no temporary file can be made there."""
    try:
        return _SpilledChunkIndexes(directory)
    except OSError:
        return []  # no temporary file beside the log: keep the indexes in memory


def _spill_chunk_indexes(writer: Writer, directory: Path) -> None:
    """Give `writer` a :class:`_SpilledChunkIndexes` (its private list, checked: with another
    mcap version that lacks it, the stock in-memory list stays)."""
    name = "_Writer__chunk_indices"
    if isinstance(getattr(writer, name, None), list):
        try:
            setattr(writer, name, _SpilledChunkIndexes(directory))
        except OSError:
            pass  # no temporary file beside the log: keep the indexes in memory


def _exit_for(signum: int) -> BaseException:
    return KeyboardInterrupt() if signum == signal.SIGINT else SystemExit(128 + signum)


@contextlib.contextmanager
def graceful_termination(
    signals: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP),
) -> Iterator[None]:
    """Turn `signals` into exceptions in the main thread while inside (SIGINT:
    KeyboardInterrupt, others: ``SystemExit(128 + signum)``), so ``with McapLogger(...)``
    blocks unwind and close their logs complete.

    A signal that arrives while the main thread is inside a log write is deferred to the end
    of that write: raising in the middle of a chunk would corrupt the file. Must be entered
    from the main thread. (A runtime that polls a stop flag instead needs none of this.)
    """
    me = threading.get_ident()

    def handler(signum: int, frame: Any) -> None:
        if any(lg._writing == me for lg in list(_LOGGERS)):
            _PENDING.append(signum)  # raised by McapLogger.write when it is done
            return
        raise _exit_for(signum)

    old = {s: signal.signal(s, handler) for s in signals}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        _PENDING.clear()


class LoggedMessage(NamedTuple):
    """One message read back from a log."""

    topic: str
    schema: str  # schema name, "" if none
    encoding: str  # the Zenoh encoding it was published with
    log_time: int  # [ns]
    publish_time: int  # [ns]
    sequence: int
    data: bytes


def is_complete(path: str | os.PathLike) -> bool:
    """Whether `path` ends with a footer and the closing magic, and nothing outside its chunks is
    damaged (one bounded pass that decompresses no chunk: `mcap_scan.LogScan(chunks=False)`)."""
    from .mcap_scan import LogScan

    try:
        scan = LogScan(path, chunks=False)
    except WireError:
        return False
    for _ in scan.records():
        pass
    return scan.complete and not scan.damage


def _channel_encoding(channel: Any, schema: Any) -> str:
    enc = channel.metadata.get("encoding") if channel.metadata else None
    if enc:
        return enc
    return f"application/json;{schema.name}" if schema is not None and channel.message_encoding == "json" else channel.message_encoding


def read_messages(path: str | os.PathLike, *, topics: list[str] | None = None,
                  on_damage: Callable[[Any], None] | None = None) -> Iterator[LoggedMessage]:
    """Iterate the messages of a log, complete, killed or damaged, in file order.

    One bounded pass of :class:`~motorik.runtime.io.log.mcap_scan.LogScan` (chunk CRCs checked,
    the limits of `log_limits`), up to the torn end of a killed log. Chunks are flushed in
    time order, so file order is log-time order per channel (the order the logger wrote).

    Damage (a chunk whose CRC fails, a record that does not parse, a file over a limit)
    raises :class:`WireError` naming where, unless `on_damage` is given: then the scan skips
    every damaged stretch, calls ``on_damage(damage)`` for each (a ``mcap_scan.Damage``:
    offset, reason, messages lost) and goes on with the next intact chunk.

    Raises
    ------
    WireError
        If `path` is missing, empty or not an MCAP file, or damaged (without `on_damage`).
    """
    for schema, channel, msg in read_records(path, topics=topics, on_damage=on_damage):
        yield _logged(schema, channel, msg)


def read_records(path: str | os.PathLike, *, topics: list[str] | None = None,
                 on_damage: Callable[[Any], None] | None = None) -> Iterator[tuple[Any, Any, Any]]:
    """`read_messages`'s bounded pass, as the file's own records: ``(schema or None, channel,
    message)`` per message (mcap.records types), for readers that decode them (demonstrations
    from foreign logs: runtime/io/log/demo_mcap.py)."""
    from .mcap_scan import LogScan, check_mcap_file

    path = check_mcap_file(path)
    scan = LogScan(path)
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    reported = 0
    wanted = None if topics is None else set(topics)

    def report(d) -> None:
        if on_damage is None:
            raise WireError(f"{path}: damaged log: {d.line()}; `motorik log recover {path}` keeps every undamaged "
                            "chunk")
        on_damage(d)

    for rec in scan.records():
        while reported < len(scan.damage):
            reported += 1
            report(scan.damage[reported - 1])
        if isinstance(rec, Message):
            ch = channels.get(rec.channel_id)
            if ch is None or (wanted is not None and ch.topic not in wanted):
                continue
            yield schemas.get(ch.schema_id), ch, rec
        elif isinstance(rec, Schema):
            schemas.setdefault(rec.id, rec)
        elif isinstance(rec, Channel):
            channels.setdefault(rec.id, rec)
    for d in scan.damage[reported:]:
        report(d)


def _logged(schema: Any, channel: Any, msg: Any) -> LoggedMessage:
    return LoggedMessage(channel.topic, schema.name if schema is not None else "", _channel_encoding(channel, schema),
                         msg.log_time, msg.publish_time, msg.sequence, bytes(msg.data))


def check_magic(path: str | os.PathLike) -> None:
    """Raise :class:`WireError` unless `path` exists and is a (non-empty) MCAP file."""
    from .mcap_scan import check_mcap_file

    check_mcap_file(path)
