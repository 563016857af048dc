"""Where logs go and what a disk fault does to them: unique names, free space, a log that stops instead of failing.

- :func:`unique_log_path` names a run's log ``<stem>-<YYYYmmdd-HHMMSS.ffffff>-<pid>-<n>.mcap``
  and reserves it with an exclusive create, so two runs never write the same file (three
  starts within one second get three files).
- :func:`check_free_space` refuses to start a log on a disk with less than ``min_free``
  bytes free; :class:`GuardedLog` watches the free space while it writes.
- :class:`GuardedLog` is an :class:`~motorik.runtime.io.log.mcap_log.McapLogger` whose disk
  faults (ENOSPC, EIO, EFBIG past a file-size limit, a vanished directory) stop the log and
  never reach the caller: the log's ``stopped`` says why, ``on_stop`` is told, and the part
  already written stays readable (complete when the stop was a free-space watch, a torn tail
  that ``motorik log recover`` reads when the disk failed mid-write).
"""
from __future__ import annotations

import errno
import itertools
import os
import threading
import time
from pathlib import Path
from typing import Any, Callable, Mapping

from ..errors import WireError
from .mcap_log import McapLogger
from ..wire.schemas import encode_event

__all__ = ["MIN_FREE", "free_bytes", "check_free_space", "unique_log_path", "reserve_log_path", "GuardedLog"]

MIN_FREE = 32 * 1024 * 1024  # [B] free space a log needs to start and to go on (~5 min of a 1 kHz log)
WATCH_PERIOD = 1.0  # [s] between two free-space checks while writing

_counter = itertools.count(1)
_counter_lock = threading.Lock()


def free_bytes(path: str | os.PathLike) -> int:
    """Bytes available to this user on the file system holding `path` (its folder if it does not exist)."""
    p = Path(path)
    probe = p if p.is_dir() else p.parent
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    st = os.statvfs(probe)
    return st.f_bavail * st.f_frsize


def _mib(n: int) -> str:
    return f"{n / 2**20:.1f} MiB"


def check_free_space(path: str | os.PathLike, min_free: int = MIN_FREE, *, field: str = "log") -> int:
    """Raise :class:`WireError` (code ``storage``) when the disk of `path` has less than `min_free` bytes free.

    Returns the free bytes."""
    free = free_bytes(path)
    if free < min_free:
        raise WireError(f"{field}: only {_mib(free)} free on the disk of {path}; a log needs at least {_mib(min_free)} "
                        "(free space, another --log-dir, or lower --log-min-free)", code="storage", field=field)
    return free


def reserve_log_path(path: str | os.PathLike, *, field: str = "log") -> Path:
    """Create `path` empty and exclusively (parents too): the name is ours and writable, or a located error.

    Never overwrites: an existing file is refused."""
    p = Path(path)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        raise WireError(f"{field}: {p} exists; a log never overwrites another (give a new path)", code="exists",
                        field=field) from None
    except OSError as exc:
        raise WireError(f"{field}: cannot write the log {p} ({exc.strerror})", code="storage", field=field) from None
    os.close(fd)
    return p


def unique_log_path(directory: str | os.PathLike, stem: str) -> Path:
    """Reserve ``<directory>/<stem>-<YYYYmmdd-HHMMSS.ffffff>-<pid>-<n>.mcap`` (full timestamp, run id, counter).

    The file is created empty and exclusively; a clash (two processes with one pid in
    containers, a clock step) takes the next counter. Raises :class:`WireError` when the
    folder cannot be written."""
    d = Path(directory)
    for _ in range(1000):
        now = time.time()
        with _counter_lock:
            n = next(_counter)
        stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(now)) + f".{int(now % 1 * 1e6):06d}"
        try:
            return reserve_log_path(d / f"{stem}-{stamp}-{os.getpid()}-{n}.mcap", field="log-dir")
        except WireError as exc:
            if exc.code != "exists":
                raise
    raise WireError(f"log-dir: {d}: no free log name after 1000 tries", code="storage")


def _reason(exc: OSError, path: Path) -> str:
    name = errno.errorcode.get(exc.errno or 0, "error")
    return f"{path}: {exc.strerror or exc} ({name})"


class GuardedLog:
    """One run's MCAP log whose disk faults stop the log, not the caller.

    Parameters
    ----------
    path : path
        The log file; normally reserved by :func:`reserve_log_path` (``overwrite=True`` then
        truncates our own empty reservation).
    robot, metadata, t0_ns, prefix, profile, urdf, distro, writer :
        As for :class:`~motorik.runtime.io.log.mcap_log.McapLogger`.
    min_free : int
        [B] the log stops (closed complete, with a ``log_stopped`` event as its last message)
        when the disk's free space falls below this, checked every ``WATCH_PERIOD`` seconds.
    on_stop : callable(t, reason, graceful), optional
        Told once when the log stops by itself: `t` [s] the time of the last message,
        `graceful` whether the file was closed complete.

    The write methods are the logger's (``log_state``, ``log_tf``, ``log_event``) and cost the
    same plus one clock read; after a stop they do nothing.
    """

    def __init__(self, path, *, robot: str, metadata: Mapping[str, Any] | None = None, t0_ns: int | None = None,
                 prefix: str = "", min_free: int = MIN_FREE, overwrite: bool = False,
                 on_stop: Callable[[float, str, bool], None] | None = None, profile: str = "motorik",
                 urdf: str | None = None, record_boundaries: bool = False, distro: str | None = None,
                 writer: str = "lean"):
        self.path = Path(path)
        self.min_free = int(min_free)
        self.on_stop = on_stop
        self.stopped = ""  # why the log stopped by itself ("" while it runs or after close)
        self.graceful = True
        self._t = 0.0
        self._next_watch = time.monotonic() + WATCH_PERIOD
        try:
            self.logger = McapLogger(self.path, robot=robot, metadata=metadata, t0_ns=t0_ns, prefix=prefix,
                                     overwrite=overwrite, profile=profile, urdf=urdf,
                                     record_boundaries=record_boundaries, writer=writer,
                                     **({} if distro is None else {"distro": distro}))
        except WireError:
            raise
        except OSError as exc:  # the header itself did not fit
            raise WireError(f"log: {_reason(exc, self.path)}", code="storage") from None
        self.t0_ns = self.logger.t0_ns
        self.log_time = self.logger.log_time
        self.profile = self.logger.profile

    @property
    def messages(self) -> int:
        return self.logger.messages

    @property
    def active(self) -> bool:
        return not self.stopped and not self.logger.closed

    def _guard(self, fn, payload: bytes, t: float) -> None:
        if not self.active:
            return
        try:
            fn(payload, t)
        except OSError as exc:
            self._fail(_reason(exc, self.path))
            return
        self._t = t
        now = time.monotonic()
        if now >= self._next_watch:
            self._next_watch = now + WATCH_PERIOD
            self.watch()

    def log_state(self, payload: bytes, t: float) -> None:
        self._guard(self.logger.log_state, payload, t)

    def log_tf(self, payload: bytes, t: float) -> None:
        self._guard(self.logger.log_tf, payload, t)

    def log_joint_state(self, payload: bytes, t: float) -> None:
        self._guard(self.logger.log_joint_state, payload, t)

    def log_clock(self, payload: bytes, t: float) -> None:
        self._guard(self.logger.log_clock, payload, t)

    def log_tf_static(self, payload: bytes, t: float) -> None:
        self._guard(self.logger.log_tf_static, payload, t)

    def channel(self, topic: str, schema: str, *, published: bool = True) -> int:
        """The logger's channel id for `topic` (see ``McapLogger.channel``); -1 once the log stopped."""
        if not self.active:
            return -1
        try:
            return self.logger.channel(topic, schema, published=published)
        except OSError as exc:
            self._fail(_reason(exc, self.path))
            return -1

    def write(self, channel_id: int, payload: bytes, log_time_ns: int) -> None:
        """One message on a channel of `channel`, at `log_time_ns` [ns]; nothing after a stop."""
        if not self.active or channel_id < 0:
            return
        try:
            self.logger.write(channel_id, payload, log_time_ns)
        except OSError as exc:
            self._fail(_reason(exc, self.path))

    def log_event(self, payload: bytes, t: float, *, kind: str | None = None, message: str | None = None) -> None:
        if not self.active:
            return
        try:
            self.logger.log_event(payload, t, kind=kind, message=message)
        except OSError as exc:
            self._fail(_reason(exc, self.path))
            return
        self._t = t

    def watch(self) -> None:
        """Stop the log (complete) when the disk's free space is below ``min_free``."""
        if not self.active:
            return
        try:
            free = free_bytes(self.path)
        except OSError as exc:
            self._fail(_reason(exc, self.path))
            return
        if free < self.min_free:
            self._stop_gracefully(f"{self.path}: only {_mib(free)} free on its disk (below {_mib(self.min_free)}): "
                                  "the log stops here, the run goes on")

    def _stop_gracefully(self, reason: str) -> None:
        self.stopped, self.graceful = reason, True
        try:  # the reason is the log's last message, then the footer: the file stays complete
            self.logger.log_event(encode_event(self._t, "log_stopped", reason), self._t, kind="log_stopped", message=reason)
            self.logger.close()
        except OSError as exc:
            self.graceful = False
            self.stopped = f"{reason}; closing it failed too: {_reason(exc, self.path)}"
            self._abandon()
        if self.on_stop is not None:
            self.on_stop(self._t, self.stopped, self.graceful)

    def _fail(self, reason: str) -> None:
        self.stopped, self.graceful = f"{reason}: the log stops here (the part written is readable with "\
                                      f"`motorik log recover`), the run goes on", False
        self._abandon()
        if self.on_stop is not None:
            self.on_stop(self._t, self.stopped, False)

    def _abandon(self) -> None:
        """Give up the file after a disk fault: try the footer, close the descriptor whatever happens."""
        try:
            self.logger.close()
        except OSError:
            self.logger.abandon()

    def flush(self) -> None:
        if self.active:
            try:
                self.logger.flush()
            except OSError as exc:
                self._fail(_reason(exc, self.path))

    def end_record(self) -> bool:
        """``McapLogger.end_record`` (a chunk ends after this record when full or due); False
        once the log stopped."""
        if self.active:
            try:
                return self.logger.end_record()
            except OSError as exc:
                self._fail(_reason(exc, self.path))
        return False

    @property
    def flushes(self) -> int:
        return self.logger.flushes

    def close(self) -> dict:
        """Close the log complete (unless it stopped by itself); return ``{path, messages, complete, stopped}``."""
        if self.active:
            try:
                self.logger.close()
            except OSError as exc:
                self.stopped, self.graceful = f"{_reason(exc, self.path)} while closing the log", False
                self.logger.abandon()
        return {"path": str(self.path), "messages": self.logger.messages,
                "complete": self.graceful and self.logger.closed, "stopped": self.stopped}
