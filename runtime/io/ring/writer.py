"""The tick's side of the I/O process: push records and events into the ring, supervise the writer.

A real-time run publishes and logs from another process (``writer_main``), so that encoding,
Zenoh and the disk never take the tick's GIL or its time. :class:`WriterProcess` is what the
tick's process holds: ``record``/``event`` are the `Runtime`'s ``on_record``/``on_event``
callbacks (one ``marshal.dumps`` and one ring push, no JSON, no system call, never blocking),
``supervise`` goes at the safe point between ticks, ``open_log``/``close_log`` start and end
a run's log, ``serve`` answers commands that the I/O process received on Zenoh.

Start method: ``subprocess.Popen([python, -m, motorik.runtime.io.ring.writer_main])``, i.e.
fork + exec of a fresh interpreter that inherits only the ring's memfd and one end of a
socket pair (``pass_fds``). Nothing of the tick's process is copied (no threads of Zenoh or
DART, no locks held mid-fork), it works the same under pytest-xdist, and unlike
``multiprocessing``'s spawn it does not re-import the parent's ``__main__`` (a benchmark
script, pytest's entry point) nor register the shared memory with a resource tracker that
unlinks it when a child exits.

Nothing is lost silently:

- ring full (the writer fell behind): the record is dropped and counted; once the ring has
  room again (a quarter of it free: the writer drains again; or after a second of losses,
  while it drains slower than the tick pushes) the tick pushes one ``LOSS`` message for the
  whole gap, which the writer publishes and logs as one ``log_gap`` event
  with the count. (Pushed as soon as a LOSS alone fitted, a stopped writer's gap of 535
  records came out as 535 gaps of one.) Events are never dropped while a bounded backlog
  has room.
- the writer dies (SIGKILL, crash): ``supervise`` notices within 64 ticks, pushes a
  ``log_stopped`` event and starts a replacement, which resumes at the first record its
  predecessor had not written to disk (records are released only once on disk) into a
  continuation log ``<stem>.cont<n>.mcap``; the dead writer's log is read by
  ``motorik log recover``. Past the restart budget (`max_restarts` deaths within
  `RESPAWN_WINDOW`) it gives up: an ``io_lost`` notice (the service holds the robot and
  says why; the daemon exits when it cannot serve), the loss counted.
- the writer is alive but silent (SIGSTOP, stuck): it beats the ring's heartbeat at least
  once per drained batch; when the heartbeat is older than `silence` seconds (a starting
  replacement gets `start_timeout`), ``supervise`` reports ``io_silent`` once (the service
  holds the robot: nobody can reach it to stop it), and ``io_back`` when it beats again.
- the disk fails or fills: the writer stops the log (``storage.GuardedLog``), publishes a
  ``log_stopped`` event and tells us; ``on_notice`` hands it to the service at the safe
  point (which may hold the robot).
"""
from __future__ import annotations

import collections
import itertools
import json
import marshal
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, Callable

from motorik.errors import MotorikError

from . import handoff as H
from ..errors import WireError
from .record_codec import RecordPacker
from .ring import DEFAULT_CAPACITY, Ring, RingProducer
from ..log.mcap_log import check_profile
from ..ros2.messages import check_distro
from ..wire.rpc import Submit, error_of, problems_of
from ..log.storage import MIN_FREE, check_free_space, reserve_log_path
from ..scene_view import KEEP

__all__ = ["WriterProcess", "io_priority"]

CHECK_EVERY = 64  # ticks between two looks at the writer's health (a waitpid and a deque)
MAX_BACKLOG = 4096  # events kept in the tick's process while the ring is full
RESPAWN_LIMIT = 3  # writer deaths tolerated within RESPAWN_WINDOW
RESPAWN_WINDOW = 60.0  # [s]
# [s] the I/O process's poll period of an empty ring in a fast run (backpressure > 0; real time
# keeps writer_main.IDLE_SLEEP, 0.2 ms, for the state's latency). A fast run has no latency to keep:
# a drain then handles ~10 ms of records at once instead of one or two, and the process wakes 100
# times a second instead of ~5000. wipe_table --fast --log, 2 vCPUs at load ~2, the I/O process's
# CPU (/proc) per record 134 -> 80 us, the run's wall per tick 400 -> 300 us (each wake-up's kernel
# entry, batch bookkeeping and cache pollution had been paid per record).
FAST_IDLE_SLEEP = 1e-2
SILENCE = 1.0  # [s] of no heartbeat from a ready I/O process before it is reported silent
LOSS_ROOM = 4  # a gap is reported once 1/LOSS_ROOM of the ring is free again ...
LOSS_EVERY = 1.0  # [s of simulated time] ... or once the writer has drained this long without catching up


def _describe_exit(code: int | None) -> str:
    if code is None:
        return "still running"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


def io_priority(loop_priority: int | None) -> int | None:
    """The I/O process's SCHED_FIFO priority for a loop at `loop_priority`: 10 below it (None: none)."""
    return None if not loop_priority else max(1, int(loop_priority) - 10)


def _error_class(name: str) -> type[MotorikError]:
    if name == "LiveViewError":
        from ..live import LiveViewError

        return LiveViewError
    return WireError


class WriterProcess:
    """The I/O process of a real-time run or daemon, seen from the tick's process.

    Parameters
    ----------
    robot : str
        Robot name (the ``<robot>`` chunk of every key).
    urdf_xml : str, optional
        The robot's URDF text, for the link poses (``tf``); None: no link poses.
    zenoh : dict, optional
        ``{config, listen, connect, allow_remote, insecure}`` for ``session.open_session``;
        None: no Zenoh session (log only). The options are checked here first, so a bad
        endpoint is a located error before any process starts.
    info : dict, optional
        Extra fields of the ``info`` reply.
    verbs : sequence of str, optional
        Serve ``cmd/<verb>`` (answered by the handler given to :meth:`serve`).
    state_every, tf_every : int
        As for ``sinks.RecordSink`` (applied in the I/O process).
    foxglove_port : int, optional
        Serve the live view on 127.0.0.1 at this port (`live_t0_ns`: its log-time origin,
        the run log's, so both share one time axis).
    capacity : int
        Ring size [B] (default 4 MiB: ~12 s of 1 kHz records).
    on_notice : callable(t, kind, message), optional
        Called at the safe point (from :meth:`supervise`) for what the I/O layer reports:
        ``log_stopped`` (disk fault, writer died), ``log_gap``, ``io_lost`` (the restart
        budget is spent: no I/O process any more), ``io_silent`` / ``io_back`` (no heartbeat
        for `silence` seconds / beating again).
    respawn : bool
        Replace a writer that dies, up to `max_restarts` times within `RESPAWN_WINDOW`.
    silence : float or None
        [s] without a heartbeat from a ready I/O process before ``io_silent`` (None: never).
    start_timeout : float
        [s] to wait for the I/O process to be ready (Zenoh session open, live view bound).
    rt_priority : int, optional
        Run the I/O process under SCHED_FIFO at this priority (give it one below the loop's,
        see :func:`io_priority`): under load its records still leave promptly.
    frames, ros2 :
        As for ``local.LocalIO`` (frame poses in the state; the ROS 2 mirror's options).
    scene : dict, optional
        ``scene_view.scene_config(objects, sensors)`` of a skill with a scene: its records
        (``WorldTickRecord``: objects, wrenches) cross the ring like any other, and the I/O
        process publishes and logs the object frames, the scene update and the wrenches.
    backpressure : float
        0 (real time): a record that finds the ring full is dropped and counted at once.
        > 0 (fast mode, which has no deadline to protect): the tick waits up to this many
        seconds [s] for the writer to release room (sleeping 0.1 ms at a time, looking at
        the writer's health), so a fast run's log is complete; after that, or when the
        writer died, the record is dropped and counted as in real time.

    Raises
    ------
    WireError, LiveViewError
        The I/O process could not start (bad endpoint, port in use, live view port taken):
        the same located errors as when the session was opened in-process.

    Threads: :meth:`record`, :meth:`event`, :meth:`supervise`, :meth:`open_log`,
    :meth:`end_log`, :meth:`close_log` and :meth:`close` belong to the thread that created
    the object (the loop); :meth:`finish_log` may wait on any thread. An event from any
    other thread is queued and pushed by the loop at its next push.
    """

    def __init__(self, robot: str, *, urdf_xml: str | None = None, zenoh: dict | None = None, info: dict | None = None,
                 verbs=None, state_every: int = 1, tf_every: int = 20, foxglove_port: int | None = None,
                 prefix: str = "", capacity: int = DEFAULT_CAPACITY, on_notice: Callable | None = None,
                 respawn: bool = True, start_timeout: float = 30.0, parent_frame: str = "world",
                 live_t0_ns: int | None = None, rt_priority: int | None = None, max_restarts: int = RESPAWN_LIMIT,
                 frames=(), ros2: dict | None = None, silence: float | None = SILENCE, backpressure: float = 0.0,
                 scene: dict | None = None):
        if zenoh is not None:
            from ..wire.session import session_config

            session_config(zenoh.get("config"), listen=zenoh.get("listen"), connect=zenoh.get("connect"),
                           allow_remote=zenoh.get("allow_remote", False), insecure=zenoh.get("insecure", False))
        self.robot = robot
        self._base_cfg = {"robot": robot, "prefix": prefix, "urdf_xml": urdf_xml, "zenoh": zenoh, "info": info or {},
                          "verbs": list(verbs) if verbs is not None else None, "state_every": int(state_every),
                          "tf_every": int(tf_every) if urdf_xml else 0, "parent_frame": parent_frame,
                          "foxglove": None if foxglove_port is None else {"port": int(foxglove_port), "t0_ns": live_t0_ns},
                          "rt_priority": rt_priority, "frames": list(frames), "ros2": ros2, "scene": scene,
                          # a fast run (backpressure) has no latency to keep: the I/O process polls the
                          # empty ring less often and handles its records in larger batches
                          "idle_sleep": FAST_IDLE_SLEEP if backpressure > 0 else None}
        self.on_notice = on_notice
        self.backpressure = max(0.0, float(backpressure))
        self._stalled = False  # a backpressure wait timed out: no waiting until the ring has room again
        self.stalls = 0  # backpressure waits that timed out
        self.respawn = respawn
        self.max_restarts = int(max_restarts)
        self.silence = None if silence is None else float(silence)
        self._silent = False
        self._alive_since = 0  # [ns, CLOCK_MONOTONIC] the current process started, then became ready
        self.start_timeout = float(start_timeout)
        self.ring = Ring.create(capacity)
        self.producer = RingProducer(self.ring)
        # an event must fit the ring whatever its characters (4 B each in UTF-8, at worst)
        self._text_limit = min(H.MAX_EVENT_TEXT, self.producer.max_payload // 4 - 256)
        self.packer = RecordPacker()
        self._owner = threading.get_ident()
        self._backlog: collections.deque = collections.deque()  # (kind, payload) waiting for ring space, in order
        self._foreign: collections.deque = collections.deque()  # events from other threads (deque ops are atomic)
        self._pending = False  # backlog, foreign events or a loss to report: checked on every push
        self._loss: list | None = None  # [records, events, t_first, t_last] not yet reported
        self._loss_release = 0  # the ring's release position when the loss began
        self._loss_draining: float | None = None  # t at which the writer was first seen draining since
        self.dropped_records = 0
        self.dropped_events = 0
        self.records = 0
        self.restarts = 0
        self._deaths: list[float] = []
        self._dead = False
        self._closing = False
        self._t = 0.0
        self._log: dict | None = None
        self._cont = 0
        self._tokens = itertools.count(1)
        self._specs: dict[int, dict] = {}  # the latest log specs by token
        self._closed_logs: dict[int, Any] = {}
        self._log_closed = threading.Condition()
        self._notices: collections.deque = collections.deque()
        self._handler = None
        self._submit: Submit | None = None
        self._commands = ThreadPoolExecutor(max_workers=4, thread_name_prefix="motorik-cmd")
        self._send_lock = threading.Lock()
        self._ticks = 0
        self.info: dict = {}
        self.bye: dict | None = None
        try:
            self._start(resume=False)
            self.wait_ready()
        except BaseException:
            self._commands.shutdown(wait=False)
            self.ring.close()
            raise

    # -- the process -------------------------------------------------------------------
    def _start(self, *, resume: bool) -> None:
        ours, theirs = socket.socketpair()
        cfg = dict(self._base_cfg, ring_fd=self.ring.fd, control_fd=theirs.fileno(), resume=resume,
                   layout=self.packer.layout, log=self._log if resume else None, specs=self._specs)
        env = dict(os.environ)
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            env.setdefault(var, "1")
        try:
            proc = subprocess.Popen([sys.executable, "-m", "motorik.runtime.io.ring.writer_main"], stdin=subprocess.PIPE,
                                    pass_fds=(self.ring.fd, theirs.fileno()), env=env)
        finally:
            theirs.close()
        proc.stdin.write(json.dumps(cfg, default=str).encode())
        proc.stdin.close()
        self.proc = proc
        self._alive_since = time.monotonic_ns()
        self.conn = Connection(ours.detach())
        self._ready = threading.Event()
        self._fatal: tuple | None = None
        self._reader = threading.Thread(target=self._read, args=(self.conn, proc), name="motorik-io-reader", daemon=True)
        self._reader.start()

    def wait_ready(self) -> dict:
        """Block until the I/O process is serving (or raise its located error)."""
        end = time.monotonic() + self.start_timeout
        while not self._ready.wait(0.05):
            if self._fatal is not None or self.proc.poll() is not None or time.monotonic() > end:
                break
        if self._fatal is not None:
            cls, code, message = self._fatal
            self._shutdown_process()
            raise _error_class(cls)(message, code=code)
        if not self._ready.is_set():
            why = _describe_exit(self.proc.poll())
            self._shutdown_process()
            raise WireError(f"the I/O process did not start within {self.start_timeout} s ({why})", code="unavailable")
        return self.info

    def _read(self, conn: Connection, proc: subprocess.Popen) -> None:
        """Reader thread: everything the I/O process sends."""
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                return
            kind = msg[0]
            if kind == "cmd":
                _, cid, verb, body, client = msg
                submit = self._submit
                if submit is not None:  # queued by the service (never blocks); answered by reply()
                    submit(client, verb, body, self._replier(conn, cid, verb))
                else:
                    self._commands.submit(self._run_command, conn, cid, verb, body)
            elif kind == "log_closed":
                with self._log_closed:
                    self._closed_logs[msg[1]] = msg[2]
                    self._log_closed.notify_all()
            elif kind == "notice":
                self._notices.append(tuple(msg[1:]))
            elif kind == "ready":
                self.info = msg[1]
                self._alive_since = time.monotonic_ns()
                self._ready.set()
            elif kind == "fatal":
                self._fatal = tuple(msg[1:])
            elif kind == "bye":
                self.bye = msg[1]

    # -- commands ----------------------------------------------------------------------
    def serve(self, handler: Callable[[str, dict], Any] | None = None, *, submit: Submit | None = None) -> None:
        """Answer the commands the I/O process received (needs ``verbs`` at construction),
        with exactly one of:

        - ``handler(verb, body) -> result``, run on a pool of 4 worker threads of this process;
        - ``submit(client, verb, body, reply)``, called on the reader thread as each command
          arrives (it must not block: queue the command and return), with the client's key
          (``rpc.client_of`` of the request id, computed in the I/O process); the reply goes
          back when ``reply(result, None)`` or ``reply(None, error)`` is called, from any thread.

        A change to the runtime goes through the service's safe point either way."""
        if self._base_cfg["verbs"] is None:
            raise WireError("serve: this I/O process was started without verbs")
        if (handler is None) == (submit is None):
            raise WireError("serve: give exactly one of handler or submit")
        self._handler = handler
        self._submit = submit

    def _after(self, verb: str) -> int:
        """The ring position a reply to `verb` waits for in the I/O process: the head now (the
        events the command caused go out first), or `H.UNORDERED` for a verb that changes
        nothing (``status``: answered as soon as it arrives, never behind a backlog)."""
        return H.UNORDERED if verb in H.UNORDERED_VERBS else self.ring.head

    def _replier(self, conn: Connection, cid: int, verb: str) -> Callable[[Any, BaseException | None], None]:
        def reply(result, exc: BaseException | None = None) -> None:
            if exc is None:
                self._send_reply(conn, ("reply", cid, True, result, self._after(verb)))
            else:
                self._send_reply(conn, ("reply", cid, False, _error(exc, f"{self.robot}/cmd/{verb}"), self._after(verb)))
        return reply

    def _run_command(self, conn: Connection, cid: int, verb: str, body: dict) -> None:
        handler = self._handler
        try:
            if handler is None:
                raise WireError(f"cmd/{verb}: the robot is not accepting commands yet", code="unavailable")
            reply = ("reply", cid, True, handler(verb, body), self._after(verb))
        except Exception as exc:  # noqa: BLE001 - a client must never be able to kill the daemon
            reply = ("reply", cid, False, _error(exc, f"{self.robot}/cmd/{verb}"), self._after(verb))
            del exc
        self._send_reply(conn, reply)

    def _send_reply(self, conn: Connection, reply: tuple) -> None:
        with self._send_lock:
            try:
                conn.send(reply)
            except (OSError, ValueError):
                pass  # the I/O process died: its client times out, a replacement is on its way

    # -- the tick's callbacks ------------------------------------------------------------
    def record(self, r) -> None:
        """``on_record``: pack the tick's record and push it. Inside the tick: ~2 us."""
        if self._dead:  # no I/O process any more (it kept dying): counted, not packed
            self._lose(r.t, records=1)
            return
        if self._pending:
            self._flush_pending()
            if self._backlog:  # older messages still wait for space: this record cannot pass them
                self._lose(r.t, records=1)
                return
        packer = self.packer
        if packer.type is not type(r):  # the first record, or records of another world (a daemon's scene skill)
            self._bind(r)
        kind, data = packer.pack(r)
        self._t = r.t
        if self.producer.push(kind, data):
            self.records += 1
            self._stalled = False
        elif self.backpressure and self._wait_push(kind, data):
            self.records += 1
        else:
            self._lose(r.t, records=1)

    def _wait_push(self, kind: int, payload: bytes) -> bool:
        """Fast mode's full ring: wait (bounded by `backpressure` [s]) for the writer to
        release room; False when it does not in time or is not alive to do it. After one
        wait that timed out (a writer alive but stuck: stopped, a stalled disk) no record
        waits again until one passes without waiting: the run goes on at its own speed,
        dropping and counting, instead of `backpressure` seconds per tick."""
        if self._stalled:
            return False
        end = time.monotonic() + self.backpressure
        push = self.producer.push
        while time.monotonic() < end:
            if self.proc.poll() is not None:
                return False  # a dead writer releases nothing; supervise() replaces it
            time.sleep(1e-4)
            if push(kind, payload):
                return True
        self._stalled = True
        self.stalls += 1
        return False

    def event(self, t: float, kind: str, message: str) -> None:
        """``on_event``: push one event (kept in a bounded backlog while the ring is full)."""
        message = str(message)
        if len(message) > self._text_limit:
            message = f"{message[:self._text_limit]}... (cut: {len(message)} characters)"
        item = (float(t), str(kind), message)
        if threading.get_ident() != self._owner:
            self._foreign.append(item)
            self._pending = True
            return
        self._push_event(item)

    def _push_event(self, item: tuple) -> None:
        data = marshal.dumps(item)
        if self._pending:
            self._flush_pending()
        if self._backlog or not self.producer.push(H.EVENT, data):
            if len(self._backlog) < MAX_BACKLOG:
                self._backlog.append((H.EVENT, data))
                self._pending = True
            else:
                self._lose(item[0], events=1)

    def _bind(self, r) -> None:
        layout = self.packer.bind(r)
        self._control(H.LAYOUT, json.dumps(layout).encode())

    def _control(self, kind: int, payload: bytes) -> None:
        """A message that must not be lost: pushed in order, kept until there is room."""
        if self._pending:
            self._flush_pending()
        if self._backlog or not self.producer.push(kind, payload):
            self._backlog.append((kind, payload))
            self._pending = True

    def _lose(self, t: float, *, records: int = 0, events: int = 0) -> None:
        self.dropped_records += records
        self.dropped_events += events
        self.producer.count_dropped(records, events)
        if self._loss is None:
            self._loss = [0, 0, t, t]
            self._loss_release, self._loss_draining = self.ring.release_pos, None
        self._loss[0] += records
        self._loss[1] += events
        self._loss[3] = t
        self._pending = True

    def _flush_pending(self) -> None:
        foreign = self._foreign
        while foreign:
            item = foreign.popleft()
            if len(self._backlog) < MAX_BACKLOG:
                self._backlog.append((H.EVENT, marshal.dumps(item)))
            else:
                self._lose(item[0], events=1)
        backlog, push = self._backlog, self.producer.push
        while backlog and push(*backlog[0]):
            backlog.popleft()
        loss = self._loss
        if loss is not None and self._loss_draining is None and self.ring.release_pos != self._loss_release:
            self._loss_draining = loss[3]
        # one gap per stall: reported once the writer drains again (room for a quarter of the ring),
        # or after LOSS_EVERY of draining slower than we push. The clock starts when the writer is
        # seen draining, not when the loss began: after a long stall the first free bytes would
        # otherwise carry the report, and the catch-up that follows would lose again as a second gap.
        if (not backlog and loss is not None
                and (self.ring.capacity - self.ring.used() >= self.ring.capacity // LOSS_ROOM
                     or (self._loss_draining is not None and loss[3] - self._loss_draining >= LOSS_EVERY))
                and push(H.LOSS, marshal.dumps(tuple(loss)))):
            self._notices.append((self._loss[3], "log_gap", H.gap_message(*self._loss)))
            self._loss = None
        self._pending = bool(backlog or foreign or self._loss is not None)

    # -- the safe point ----------------------------------------------------------------
    def supervise(self) -> None:
        """At the safe point between ticks: every 64th call, look at the writer's health and
        hand the I/O layer's notices to ``on_notice``. Cheap: a counter otherwise."""
        self._ticks += 1
        if self._ticks % CHECK_EVERY:
            return
        self.check()

    def check(self) -> None:
        """Deliver notices; replace a writer that died (see the module docstring)."""
        if self._pending:
            self._flush_pending()
        if not self._dead and not self._closing and self.proc.poll() is not None:
            self._writer_died()
        if self.silence is not None and not self._dead and not self._closing:
            self._watch_heartbeat()
        while self._notices:
            t, kind, message = self._notices.popleft()
            if self.on_notice is not None:
                self.on_notice(t, kind, message)

    def _watch_heartbeat(self) -> None:
        """``io_silent`` once when the I/O process has not beaten the heartbeat for `silence`
        seconds since it became ready (`start_timeout` while it starts), ``io_back`` when it does again."""
        now = time.monotonic_ns()
        ready = self._ready.is_set()
        last = max(self.ring.heartbeat_ns, self._alive_since) if ready else self._alive_since
        limit = self.silence if ready else max(self.silence, self.start_timeout)
        quiet = (now - last) / 1e9
        if quiet > limit and not self._silent:
            self._silent = True
            what = "has not drained the ring" if ready else "has not become ready"
            self._notices.append((self._t, "io_silent", f"the I/O process (pid {self.proc.pid}) {what} for {quiet:.1f} s "
                                  f"(stopped or stuck; limit {limit:g} s): no command can reach the robot"))
        elif quiet <= limit and self._silent:
            self._silent = False
            self._notices.append((self._t, "io_back", f"the I/O process (pid {self.proc.pid}) drains the ring again"))

    def _writer_died(self) -> None:
        pid, why = self.proc.pid, _describe_exit(self.proc.returncode)
        now = time.monotonic()
        self._deaths = [d for d in self._deaths if now - d < RESPAWN_WINDOW] + [now]
        old = self._log["path"] if self._log else None
        message = f"the I/O process (pid {pid}) died ({why}) at t={self._t:.3f} s"
        if old:
            message += f"; its log {old} ends there (read it with `motorik log recover {old}`)"
        if self.respawn and len(self._deaths) <= self.max_restarts:
            if self._log is not None:
                self._log = self._continuation(self._log)
                message += f"; the records not yet on disk and what follows go to {self._log['path']}"
            self.restarts += 1
            self._notices.append((self._t, "log_stopped", message + "; publishing resumes in a new I/O process"))
            self.event(self._t, "log_stopped", message)  # published and logged by the replacement, in tick order
            self._reader.join(timeout=1.0)
            self._start(resume=True)
        else:
            self._dead = True
            why = f"{len(self._deaths)} deaths within {RESPAWN_WINDOW:.0f} s" if self.respawn else "no restarts allowed"
            budget = f"restart budget {self.max_restarts} per {RESPAWN_WINDOW:.0f} s" if self.respawn else "respawn off"
            self._notices.append((self._t, "log_stopped", message + f"; {why}: no more publishing or logging in this run "
                                  f"({budget})"))
            self._notices.append((self._t, "io_lost", message + f"; {why} ({budget}): no listener, no state, no log"))

    def _continuation(self, spec: dict) -> dict:
        p = Path(spec["path"])
        stem = p.stem.split(".cont")[0]
        while True:
            self._cont += 1
            candidate = p.with_name(f"{stem}.cont{self._cont}{p.suffix or '.mcap'}")
            try:
                reserve_log_path(candidate)
                break
            except WireError as exc:
                if exc.code != "exists":
                    raise
        meta = dict(spec.get("metadata") or {}, continues=str(p))
        return dict(spec, path=str(candidate), metadata=meta)

    # -- logs ----------------------------------------------------------------------------
    def open_log(self, path, metadata: dict | None = None, *, t0_ns: int | None = None, min_free: int = MIN_FREE,
                 reserved: bool = False, profile: str = "motorik", urdf: str | None = None,
                 distro: str | None = None, scene=KEEP) -> str:
        """Start logging every following record and event to `path` (at a safe point).

        Checks the free space and reserves the file here (a located ``WireError`` before
        anything is written: an existing file, an unwritable folder, a full disk); the I/O
        process opens it. `t0_ns` [ns since the epoch] is the log time of simulation time 0;
        `profile`, `urdf` and `distro` (the ROS 2 distro of a ``ros2`` log; None: the default) as
        for ``mcap_log.McapLogger``. `scene`: the world of the records from here on
        (``scene_view.scene_config``, or None for the robot alone), replacing the I/O process's
        scene sink with this log (a daemon's runs change worlds); `KEEP` (the default) leaves the
        one given at construction."""
        check_profile(profile)
        if distro is not None:
            check_distro(distro, field="--ros2-distro")
        path = Path(path)
        check_free_space(path, min_free)
        if not reserved:
            reserve_log_path(path)
        spec = {"path": str(path), "metadata": dict(metadata or {}), "t0_ns": t0_ns if t0_ns is not None else time.time_ns(),
                "min_free": int(min_free), "profile": profile, "urdf": urdf, "distro": distro}
        if scene is not KEEP:
            spec["scene"] = scene
        self._log = spec
        # the spec (the skill's source may be large) travels over the socket; the ring message
        # only says where in the stream of records the new log begins
        token = next(self._tokens)
        plain = json.loads(json.dumps(spec, default=str))
        self._specs[token] = plain  # a replacement writer may meet this OPEN_LOG again: it gets them all
        while len(self._specs) > 8:
            self._specs.pop(next(iter(self._specs)))
        with self._send_lock:
            self.conn.send(("log_spec", token, plain))
        self._control(H.OPEN_LOG, json.dumps({"token": token}).encode())
        return str(path)

    @property
    def log_path(self) -> str | None:
        return self._log["path"] if self._log else None

    def close_log(self, timeout: float = 10.0) -> dict | None:
        """Finish the current log and wait until the file is complete; its result
        ``{path, messages, records, complete, stopped}`` (None without a log)."""
        return self.finish_log(self.end_log(), timeout)

    def end_log(self):
        """End the current log after the records pushed so far, without waiting (at a safe
        point; a few microseconds). Returns the handle :meth:`finish_log` waits on (None
        without a log); the following records go to no log until the next :meth:`open_log`."""
        if self._log is None:
            return None
        path = self._log["path"]
        token = next(self._tokens)
        self._control(H.CLOSE_LOG, json.dumps({"token": token}).encode())
        self._log = None
        return (token, path)

    def finish_log(self, handle, timeout: float = 10.0) -> dict | None:
        """Wait until the log `handle` (from :meth:`end_log`) is complete on disk; its result
        (None for None). Any thread: the loop's thread helps a close message still waiting
        for ring space on its way out, another thread leaves that to the loop's next push."""
        if handle is None:
            return None
        token, path = handle
        owner = threading.get_ident() == self._owner
        end = time.monotonic() + timeout
        with self._log_closed:
            while token not in self._closed_logs:
                if owner and self._pending:
                    self._flush_pending()
                if time.monotonic() > end or self._dead or self.proc.poll() is not None:
                    return {"path": path, "complete": False, "messages": None, "records": None,
                            "stopped": f"the I/O process did not confirm the close within {timeout} s "
                                       f"({_describe_exit(self.proc.poll())})"}
                self._log_closed.wait(0.01)
            return self._closed_logs.pop(token) or {"path": path, "complete": False, "stopped": "no log was open"}

    # -- statistics and the end ----------------------------------------------------------
    def stats(self) -> dict:
        return {"records": self.records, "dropped_records": self.dropped_records, "dropped_events": self.dropped_events,
                "writer_restarts": self.restarts, "ring_bytes": self.ring.capacity, "ring_used": self.ring.used(),
                "log": self.log_path}

    def close(self, timeout: float = 10.0) -> dict:
        """Close the log, stop the I/O process (it drains the ring first), free the ring.
        Returns :meth:`stats` with the I/O process's own counts (``writer``)."""
        if self._closing:
            return self.stats()
        result = self.close_log(timeout) if self._log is not None else None
        self._closing = True
        end = time.monotonic() + timeout
        self._control(H.STOP, b"")
        while self._pending and time.monotonic() < end and self.proc.poll() is None:
            self._flush_pending()
            time.sleep(0.001)
        self._shutdown_process(max(0.1, end - time.monotonic()))
        stats = self.stats()
        stats["writer"] = self.bye
        stats["last_log"] = result
        self._commands.shutdown(wait=False, cancel_futures=True)
        self.ring.close()
        return stats

    def _shutdown_process(self, timeout: float = 5.0) -> None:
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.terminate()
            try:
                self.proc.wait(3.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._reader.join(timeout=2.0)
        try:
            self.conn.close()
        except OSError:
            pass  # already closed by a dead peer


def _error(exc: BaseException, key: str) -> tuple:
    """``(code, message, problems or None)`` of an error, as it crosses to the I/O process."""
    return (*error_of(exc, key), problems_of(exc))
