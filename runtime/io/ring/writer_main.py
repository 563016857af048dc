"""The I/O process of a real-time run: drains the tick's ring, publishes on Zenoh, writes the MCAP log.

Started by :class:`~motorik.runtime.io.ring.writer.WriterProcess` as
``python -m motorik.runtime.io.ring.writer_main`` with the ring's memfd and one end of a control
socket inherited (``pass_fds``) and its configuration as JSON on stdin. It owns the run's only
Zenoh session: state/tf/events publishers, ``info``, the ``alive`` token, the command
queryables (bodies sized and parsed here, handed to the tick's process with their client's key, answered when the
reply comes back), the live view, the link poses (Pinocchio forward kinematics) and the log.

Nothing it does can stall the tick: it runs in its own process and interpreter. When it
falls behind, the ring fills and the tick counts what it could not push; when the disk
fails, the log stops (:class:`~motorik.runtime.io.log.storage.GuardedLog`) and publishing goes
on; when the tick's process goes away (even by SIGKILL), it drains what is left in the ring,
closes the log complete and exits. SIGINT is ignored (a terminal's Ctrl-C reaches the whole
process group; the tick's process decides when to stop), SIGTERM without a STOP closes
everything after a grace period, SIGXFSZ is ignored so that a file-size limit is an ``EFBIG``
error (a stopped log), not death.

A record is released from the ring exactly when the log has handed it to the OS (chunks end
only at message ends: ``McapLogger(record_boundaries=True)``), so a replacement for a
SIGKILLed writer starts at the first record not yet on disk (none lost, none logged twice),
and skips publishing what its predecessor had already published.
"""
from __future__ import annotations

import json
import marshal
import os
import signal
import sys
import threading
import time
from multiprocessing.connection import Connection

from motorik.errors import MotorikError

from . import handoff as H
from .record_codec import RecordUnpacker
from .ring import Ring, RingConsumer

IDLE_SLEEP = 2e-4  # [s] poll period of an empty ring: adds <= ~0.25 ms to the state latency
GRACE = 3.0  # [s] after SIGTERM without a STOP from the tick's process
# Commands waiting for the tick's reply; more get a `busy` error at once. Above the service's own
# bounds (runtime.service.command_desk: 16 per client and lane, 256 per lane, two lanes), so that
# the service's fair queue decides who waits, and a flooding client cannot fill this one for others.
MAX_PENDING = 1024
MAX_PENDING_PER_CLIENT = 64
STALE_COMMAND = 30.0  # [s] a command without a reply from the tick's process is answered `unavailable`
LINGER = 0.2  # [s] between the last publication and closing the session (Zenoh has no flush)


class Writer:
    """The drain loop and everything it feeds (one instance per I/O process)."""

    def __init__(self, cfg: dict, ring: Ring, conn: Connection):
        self.cfg = cfg
        self.ring = ring
        self.consumer = RingConsumer(ring)
        self.conn = conn
        self._send_lock = threading.Lock()
        self.robot = cfg["robot"]
        self.prefix = cfg.get("prefix", "")
        self.unpacker = RecordUnpacker(cfg["layout"]) if cfg.get("layout") else None
        self.session = self.bus = self.live = None
        self.scene = None  # the world's sink (object frames, scene update, wrenches) of a skill with a scene
        self.log = None
        self.log_result: dict | None = None
        self.records = self.events = self.published = 0
        self.logged_records = 0
        self.gaps = 0
        self.bad = 0  # messages that could not be handled (reported as fault events)
        self.skip_publish_until = ring.published if cfg.get("resume") else 0
        self.t_last = 0.0
        self.stop = False
        self.run_cpu = 0.0  # [s] CPU time (all threads) of the drain loop: its cost per record, for bench/tick.py
        self.parent_gone = False
        self.term_at: float | None = None
        self._pending: dict[int, tuple] = {}  # cid -> (query, request id, monotonic time, client)
        self._per_client: dict[str, int] = {}  # pending commands per client
        self._pending_lock = threading.Lock()
        self._next_id = 1
        self._replies: list[tuple] = []
        self._replies_lock = threading.Lock()
        self._flushes = 0
        self._next_reap = 0.0
        self._specs: dict[int, dict] = {int(k): v for k, v in (cfg.get("specs") or {}).items()}
        self._specs_ready = threading.Condition()

    # -- messages to the tick's process ------------------------------------------------
    def send(self, *msg) -> None:
        with self._send_lock:
            try:
                self.conn.send(msg)
            except (OSError, ValueError):
                self.parent_gone = True

    # -- setup -------------------------------------------------------------------------
    def open(self) -> dict:
        cfg = self.cfg
        info: dict = {"pid": os.getpid()}
        z = cfg.get("zenoh")
        if z is not None:
            from ..wire.bus import Bus
            from ..wire.session import INSECURE_WARNING, insecure_connectors, insecure_listeners, open_session, session_config

            kw = dict(listen=z.get("listen"), connect=z.get("connect"), allow_remote=z.get("allow_remote", False),
                      insecure=z.get("insecure", False))
            resolved = session_config(z.get("config"), **kw)
            listeners, connectors = insecure_listeners(resolved), insecure_connectors(resolved)
            exposed = listeners + connectors
            config = z.get("config")
            if z.get("admin_space"):  # read only: a run that waits for its subscribers counts them there
                from ..log.replay import enable_admin_space

                config = enable_admin_space(session_config(config, **kw))
            self.session = open_session(config, **kw)
            extra = dict(cfg.get("info") or {})
            if exposed:
                extra["insecure"] = {"listeners": listeners, "connectors": connectors,
                                     "warning": INSECURE_WARNING.format(eps=", ".join(exposed))}
            self.bus = Bus(self.session, self.robot, prefix=self.prefix, info=extra)
            if cfg.get("verbs") is not None:
                self.verbs = frozenset(cfg["verbs"])
                self.bus.serve_queries(self._on_command, verbs=self.verbs)
            try:
                info["locators"] = [str(x) for x in self.session.info.locators()]
            except (AttributeError, TypeError):
                info["locators"] = []
            info["insecure"] = exposed
        fox = cfg.get("foxglove")
        if fox is not None:
            from ..live import FoxgloveLive

            self.live = FoxgloveLive(self.robot, port=int(fox["port"]), prefix=self.prefix, t0_ns=fox.get("t0_ns"))
            info["live_url"] = self.live.url
        model = None
        frames = cfg.get("frames") or ()
        if (cfg.get("tf_every", 0) or frames) and cfg.get("urdf_xml"):
            import pinocchio as pin

            model = pin.buildModelFromXML(cfg["urdf_xml"])
        self.mirror = None
        if cfg.get("ros2") is not None and self.session is not None:
            from ..ros2.mirror import Ros2Mirror

            self.mirror = Ros2Mirror.from_options(self.session, self.robot, cfg["ros2"])
            info["ros2"] = {"domain_id": self.mirror.domain_id, "node": self.mirror.node, "distro": self.mirror.distro,
                            "router": self.mirror.router}
        from ..sinks import RecordSink

        self.sink = RecordSink(model, bus=self.bus, live=self.live, state_every=cfg.get("state_every", 1),
                               tf_every=cfg.get("tf_every", 0), parent_frame=cfg.get("parent_frame", "world"),
                               frames=frames if model is not None else (), ros2=self.mirror,
                               joint_names=(cfg.get("info") or {}).get("joint_names"),
                               locked_joints=(cfg.get("info") or {}).get("locked_joints") or ())
        if cfg.get("scene"):
            from ..scene_view import scene_sink_from_config

            self.scene = scene_sink_from_config(cfg["scene"], self.robot, bus=self.bus, live=self.live,
                                                parent_frame=cfg.get("parent_frame", "world"))
        if cfg.get("log"):
            self._open_log(cfg["log"])
        return info

    # -- commands (Zenoh threads) ---------------------------------------------------------
    def _on_command(self, query) -> None:
        from ..wire.rpc import client_of, error_of, parse_command, reply_error

        key = str(query.key_expr)
        rid = None
        try:
            verb, body, rid = parse_command(query, self.verbs)  # sized (rpc.BODY_BYTES) before it is decoded
        except Exception as exc:  # noqa: BLE001 - nothing a client sends may kill the I/O process
            code, message = error_of(exc, key)
            rid = getattr(exc, "request_id", rid)
            del exc
            reply_error(query, rid, code, message)
            return
        client = client_of(rid)
        with self._pending_lock:
            mine = self._per_client.get(client, 0)
            full = len(self._pending) >= MAX_PENDING or mine >= MAX_PENDING_PER_CLIENT
            if not full:
                cid = self._next_id
                self._next_id += 1
                self._pending[cid] = (query, rid, time.monotonic(), client)
                self._per_client[client] = mine + 1
        if full:
            reply_error(query, rid, "busy", f"{key}: too many commands are already waiting ({MAX_PENDING} in all, "
                                            f"{MAX_PENDING_PER_CLIENT} per client); wait for their replies")
            return
        self.send("cmd", cid, verb, body, client)

    def _take_pending(self, cid: int):
        """The pending command `cid` (query, rid, time, client), no longer counted; None if gone.
        Call with ``_pending_lock`` held."""
        entry = self._pending.pop(cid, None)
        if entry is not None:
            client = entry[3]
            left = self._per_client.get(client, 1) - 1
            if left > 0:
                self._per_client[client] = left
            else:
                self._per_client.pop(client, None)
        return entry

    def _answer_replies(self) -> None:
        """Answer the replies whose ring position the drain has passed (events before replies)."""
        now = time.monotonic()
        if now > self._next_reap:  # a command the tick's process never answered is not kept forever
            self._next_reap = now + 1.0
            with self._pending_lock:
                stale = [cid for cid, entry in self._pending.items() if now - entry[2] > STALE_COMMAND]
                stale = [(cid, self._take_pending(cid)) for cid in stale]
            from ..wire.rpc import reply_error  # here, once a second: an import statement per drain cost ~2 % of the process

            for cid, (query, rid, _, _) in stale:
                reply_error(query, rid, "unavailable", f"no reply from the control loop within {STALE_COMMAND:.0f} s")
        with self._replies_lock:
            if not self._replies:
                return
            ready = [r for r in self._replies if r[4] <= self.consumer.pos]
            self._replies = [r for r in self._replies if r[4] > self.consumer.pos]
        for msg in ready:
            self._answer(msg)

    def _answer(self, msg: tuple) -> None:
        """Answer the query of one ``("reply", cid, ok, payload, pos)`` from the tick's process."""
        from ..wire.rpc import reply_error, reply_ok

        _, cid, ok, payload, _pos = msg
        with self._pending_lock:
            entry = self._take_pending(cid)
        if entry is None:
            return
        query, rid, _, _ = entry
        if ok:
            reply_ok(query, rid, payload)
        else:
            reply_error(query, rid, payload[0], payload[1], payload[2] if len(payload) > 2 else None)

    def control_loop(self) -> None:
        """The control socket's reader thread: replies, and the end of the tick's process."""
        while True:
            try:
                msg = self.conn.recv()
            except (EOFError, OSError):
                self.parent_gone = True
                return
            if msg and msg[0] == "reply":
                if msg[4] == H.UNORDERED:  # changes nothing: no event to wait for, answered now
                    self._answer(msg)
                    continue
                with self._replies_lock:
                    self._replies.append(msg)
            elif msg and msg[0] == "log_spec":
                with self._specs_ready:
                    self._specs[msg[1]] = msg[2]
                    self._specs_ready.notify_all()

    # -- the log ------------------------------------------------------------------------
    def _open_log(self, spec: dict) -> None:
        from ..log.storage import GuardedLog

        self._close_log()
        try:
            self.log = GuardedLog(spec["path"], robot=self.robot, metadata=spec.get("metadata"), t0_ns=spec.get("t0_ns"),
                                  prefix=self.prefix, min_free=int(spec.get("min_free", 0)), overwrite=True,
                                  on_stop=self._log_stopped, profile=spec.get("profile", "motorik"),
                                  urdf=spec.get("urdf"), record_boundaries=True, distro=spec.get("distro"))
        except MotorikError as exc:
            self.log = None
            self._log_stopped(self.t_last, f"{spec.get('path')}: the log cannot be opened: {exc}", False)
            return
        self.sink.logger = self.log
        if "scene" in spec:  # this log's world (a daemon's runs change worlds): its sink replaces the last
            self._set_scene(spec["scene"])
        if self.scene is not None:
            self.scene.logger = self.log
        self.consumer.set_log_state(H.LOG_OPEN)
        self._flushes = self.log.flushes

    def _set_scene(self, cfg) -> None:
        """The scene sink of `cfg` (``scene_view.scene_config``; None: the robot alone, no sink).
        A config that is not one is reported as a ``fault`` event; the records go on without it."""
        from ..errors import WireError
        from ..scene_view import scene_sink_from_config

        self.scene = None
        if not cfg:
            return
        try:
            self.scene = scene_sink_from_config(cfg, self.robot, bus=self.bus, live=self.live,
                                                parent_frame=self.cfg.get("parent_frame", "world"))
        except WireError as exc:
            self._publish_event(self.t_last, "fault", f"the I/O process cannot show this log's world: {exc}")

    def _spec(self, token: int, timeout: float = 10.0) -> dict | None:
        """The log spec sent over the socket before its OPEN_LOG (it is on its way: wait)."""
        with self._specs_ready:
            self._specs_ready.wait_for(lambda: token in self._specs or self.parent_gone, timeout)
            return self._specs.pop(token, None)

    def _close_log(self) -> dict | None:
        if self.log is None:
            return None
        result = self.log.close()
        result["records"] = self.logged_records
        self.sink.logger = None
        if self.scene is not None:
            self.scene.logger = None
        self.log = None
        self.logged_records = 0
        if not result["stopped"]:
            self.consumer.set_log_state(H.LOG_NONE)
        return result

    def _log_stopped(self, t: float, reason: str, graceful: bool) -> None:
        """The log stopped by itself (disk full or failing): say so on the bus, to the tick, go on."""
        self.consumer.set_log_state(H.LOG_STOPPED)
        if self.sink.logger is not None:
            self.sink.logger = None
        if self.scene is not None:
            self.scene.logger = None
        self._publish_event(t, "log_stopped", reason, log=False)
        self.send("notice", t, "log_stopped", reason)

    # -- the drain ----------------------------------------------------------------------
    def _publish_event(self, t: float, kind: str, message: str, *, log: bool = True, publish: bool = True) -> None:
        logger = self.sink.logger
        if not log:
            self.sink.logger = None
        try:
            self.sink.event(t, kind, message, publish=publish)
        finally:
            self.sink.logger = logger

    def handle(self, kind: int, payload, end: int) -> None:
        """One message; a message that cannot be encoded is cleaned once, then reported, never fatal.

        A replacement writer would meet the same message again, so a message that killed us
        would kill every replacement: a lone surrogate in a mode name (JSON has no encoding for
        it), say. Such a failure is retried with every text cleaned (lone surrogates escaped);
        what still fails is counted, printed with its traceback (a bug must show) and reported
        as a ``fault`` event, and the drain goes on."""
        try:
            self._handle(kind, payload, end)
            return
        except (TypeError, ValueError, UnicodeError) as exc:
            failure = exc
            if kind in (H.RECORD, H.RECORD_PKL, H.EVENT):
                try:
                    self._handle(kind, payload, end, clean=True)
                    return
                except Exception as again:  # noqa: BLE001 - reported below, with its traceback
                    failure = again
        except Exception as exc:  # noqa: BLE001 - a bug: reported below, with its traceback, and the drain goes on
            failure = exc
        self._report_bad(kind, failure)

    def _report_bad(self, kind: int, exc: BaseException) -> None:
        """Count a dropped message, print its traceback (the first three), and send a ``fault`` event.

        The traceback is formatted from the exception itself: outside its ``except`` block
        ``traceback.format_exc()`` has nothing left to format."""
        import traceback

        self.bad += 1
        what = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__, limit=4))
        if self.bad <= 3:
            print(f"motorik I/O process: message of kind {kind} dropped:\n{what}", file=sys.stderr, flush=True)
        try:
            self._publish_event(self.t_last, "fault", _clean(f"the I/O process could not handle a message (kind {kind}): "
                                                             f"{what.strip().splitlines()[-1]}"))
        except Exception as failed:  # noqa: BLE001 - the drain must go on; the failure was printed above
            print(f"motorik I/O process: the fault event could not be sent either: {failed!r}", file=sys.stderr, flush=True)

    def _handle(self, kind: int, payload, end: int, *, clean: bool = False) -> None:
        publish = end > self.skip_publish_until
        if kind == H.RECORD or kind == H.RECORD_PKL:
            r = self.unpacker.unpack(kind, payload)
            if clean:
                r = type(r)(*(_clean(v) for v in r))
            self.records += 1
            self.t_last = r.t
            # a replacement writer logs what never reached the disk and publishes nothing twice
            self.sink(r, publish)
            if self.scene is not None:
                self.scene(r, publish)
            if self.log is not None and self.log.active:
                self.logged_records += 1
        elif kind == H.EVENT:
            t, ek, message = marshal.loads(payload)
            if clean:
                ek, message = _clean(ek), _clean(message)
            self.events += 1
            self._publish_event(t, ek, message, publish=publish)
        elif kind == H.LAYOUT:
            self.unpacker = RecordUnpacker(json.loads(bytes(payload)))
        elif kind == H.OPEN_LOG:
            token = json.loads(bytes(payload))["token"]
            spec = self._spec(token)
            if spec is None:
                self._log_stopped(self.t_last, f"the log spec {token} never arrived from the tick's process", False)
            else:
                self._open_log(spec)
        elif kind == H.CLOSE_LOG:
            token = json.loads(bytes(payload)).get("token")
            result = self._close_log()
            self.send("log_closed", token, result)
        elif kind == H.LOSS:
            records, events, t0, t1 = marshal.loads(payload)
            self.gaps += 1
            self._publish_event(t1, "log_gap", H.gap_message(records, events, t0, t1), publish=publish)
        elif kind == H.STOP:
            self.stop = True

    def drain(self) -> int:
        """Handle every message available now; release what is on disk. Returns how many."""
        n = 0
        consumer = self.consumer
        while True:
            batch = consumer.read(256)
            if not batch:
                break
            for kind, payload, end in batch:
                self.handle(kind, payload, end)
                payload.release()
                n += 1
                log = self.log
                if log is not None and log.active and log.end_record():
                    # a chunk ends with this message (the logger closes chunks only here, at
                    # message ends): everything up to `end` is on disk, nothing after it
                    self._flushes = log.flushes
                    consumer.release(end)
                if self.stop:
                    break
            consumer.set_published(max(self.skip_publish_until, batch[-1][2]))
            consumer.beat(time.monotonic_ns())  # alive while busy too: the tick holds the robot on silence
            self._release()
            if self.stop:
                break
        self._answer_replies()
        return n

    def _release(self) -> None:
        """Release the ring up to what the log has handed to the OS (everything, without a log).

        After a flush of the whole log (``run``'s timed flush, between drains) that is every
        message handled; a chunk that fills inside a batch ends with a message and is released
        message-exactly in ``drain`` (releasing the whole batch there lost the records after the
        one that filled the chunk when the writer was killed before the next flush: 1 of 4000 in
        a test; a chunk that the mcap writer closed inside a message put it on disk unreleased,
        and the replacement logged it a second time)."""
        log = self.log
        if log is None or not log.active:
            self.consumer.release(self.consumer.pos)
        elif log.flushes != self._flushes:
            self._flushes = log.flushes
            self.consumer.release(self.consumer.pos)

    def run(self) -> None:
        cpu0 = time.process_time()
        try:
            self._run()
        finally:
            self.run_cpu = time.process_time() - cpu0

    def _run(self) -> None:
        sleep, consumer = time.sleep, self.consumer
        idle = float(self.cfg.get("idle_sleep") or IDLE_SLEEP)  # a fast run's: writer.FAST_IDLE_SLEEP
        # a long sleep must not let the ring fill (the tick would wait for room): when more than
        # an eighth of it arrived since the last sleep, the next one is the short one
        busy, last = self.ring.capacity // 8, consumer.pos
        while True:
            if self.drain():
                if self.stop:
                    break
                continue
            consumer.beat(time.monotonic_ns())
            if self.log is not None and self.log.active and self.log.logger.flush_due():
                self.log.flush()
                self._release()
            if self.parent_gone and self.ring.head == consumer.pos:
                break  # the tick's process is gone and everything it pushed is handled
            if self.term_at is not None and time.monotonic() > self.term_at:
                break
            pos = consumer.pos
            sleep(IDLE_SLEEP if pos - last > busy else idle)
            last = pos

    def close(self) -> dict:
        result = self._close_log()
        with self._pending_lock:
            pending = list(self._pending.values())
            self._pending.clear()
            self._per_client.clear()
        from ..wire.rpc import reply_error

        for query, rid, _, _ in pending:
            reply_error(query, rid, "unavailable", "the robot's I/O process is shutting down")
        if self.live is not None:
            self.live.close()
        if getattr(self, "mirror", None) is not None:
            self.mirror.close()
        if self.bus is not None:
            time.sleep(LINGER)  # let the last events leave the transmission queue before the session goes
            self.bus.close()
        if self.session is not None:
            self.session.close()
        return {"records": self.records, "events": self.events, "gaps": self.gaps, "bad": self.bad, "log": result,
                "cpu_s": round(self.run_cpu, 6)}


def _clean(value):
    """Texts made encodable (a lone surrogate becomes its escape ``\\udXXX``), through tuples and dicts."""
    if isinstance(value, str):
        return value.encode("utf-8", "backslashreplace").decode("utf-8")
    if isinstance(value, tuple):
        return tuple(_clean(v) for v in value)
    if isinstance(value, list):
        return [_clean(v) for v in value]
    if isinstance(value, dict):
        return {_clean(k): _clean(v) for k, v in value.items()}
    return value


def main() -> int:
    cfg = json.loads(sys.stdin.read())
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "SIGXFSZ"):
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    conn = Connection(int(cfg["control_fd"]))
    ring = Ring.attach(int(cfg["ring_fd"]))
    w = Writer(cfg, ring, conn)

    def on_term(*_):
        w.term_at = time.monotonic() + GRACE

    signal.signal(signal.SIGTERM, on_term)
    prio = cfg.get("rt_priority")
    if prio:
        # below the loop's SCHED_FIFO priority, above everything else: under load the records still
        # leave promptly; the loop never waits on us (lock-free ring), so no priority inversion.
        # Before the session opens: Zenoh's threads inherit it.
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(prio)))
        except OSError as exc:
            w.send("fatal", "WireError", "rt_priority", f"I/O process: cannot switch to SCHED_FIFO {prio} ({exc.strerror})")
            return 2
    try:
        info = w.open()
    except MotorikError as exc:
        w.send("fatal", type(exc).__name__, getattr(exc, "code", "error"), str(exc))
        w.close()
        return 2
    reader = threading.Thread(target=w.control_loop, name="motorik-io-control", daemon=True)
    reader.start()
    w.send("ready", info)
    try:
        w.run()
    finally:
        stats = w.close()
        w.send("bye", stats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
