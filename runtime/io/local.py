"""Publishing and logging in the tick's own process: fast mode, tests, a daemon built on a caller's session.

:class:`LocalIO` has the interface of :class:`~motorik.runtime.io.ring.writer.WriterProcess`
(``record``, ``event``, ``supervise``, ``open_log``, ``end_log``/``finish_log``/``close_log``,
``serve``, ``stats``, ``close``) but encodes, publishes and writes in the caller's thread.
A fast-mode run has no deadline to protect, so the I/O process would only add a hop (and drop records when the
tick outruns the writer). Disk faults are handled the same way (``storage.GuardedLog``): the
log stops, a ``log_stopped`` event is published and reaches ``on_notice`` at the next safe
point; the caller goes on.
"""
from __future__ import annotations

import collections
import time
from pathlib import Path
from typing import Any, Callable

from .errors import WireError
from .wire.rpc import Submit, SubmitQueries
from .log.mcap_log import check_profile
from .ros2.messages import check_distro
from .sinks import RecordSink
from .log.storage import MIN_FREE, GuardedLog, check_free_space, reserve_log_path
from .scene_view import KEEP

__all__ = ["LocalIO"]


class LocalIO:
    """In-process publishing (on `session`, when given) and logging of one robot's records.

    Parameters
    ----------
    model : RobotModel or pinocchio.Model, optional
        For link poses (None: none).
    session : zenoh.Session, optional
        Publish on it (the caller owns it); None: log only.
    info, verbs, state_every, tf_every, prefix, on_notice :
        As for ``WriterProcess``.
    live : FoxgloveLive, optional
        A live view the caller started (closed by :meth:`close`).
    frames : sequence of str
        Frames whose poses go into every state record (needs `model`).
    ros2 : dict, optional
        Mirror for ROS 2 (``ros2_mirror.ros2_options``: ``{"domain_id", "distro", "router"}``, and
        ``robot_description``) on `session` (or through its router).
    """

    def __init__(self, model=None, *, robot: str, session=None, info: dict | None = None, verbs=None,
                 state_every: int = 1, tf_every: int = 20, prefix: str = "", live=None,
                 on_notice: Callable | None = None, parent_frame: str = "world", frames=(), ros2: dict | None = None):
        self.robot = robot
        self.prefix = prefix
        self.bus = None
        if session is not None:
            from .wire.bus import Bus

            self.bus = Bus(session, robot, prefix=prefix, info=info)
        self.verbs = None if verbs is None else list(verbs)
        self.live = live
        self.mirror = None
        joint_names = (info or {}).get("joint_names")
        if ros2 is not None:
            if session is None:
                raise WireError("ros2: the ROS 2 mirror publishes on a Zenoh session; this run has none (--no-bus?)",
                                field="ros2")
            from .ros2.mirror import Ros2Mirror

            self.mirror = Ros2Mirror.from_options(session, robot, ros2)
        self.sink = RecordSink(model, bus=self.bus, live=live, state_every=state_every, tf_every=tf_every,
                               parent_frame=parent_frame, frames=frames, ros2=self.mirror, joint_names=joint_names,
                               locked_joints=(info or {}).get("locked_joints") or ())
        self.scene = None  # the world's sink of the current log's records (a daemon's scene skill: open_log)
        self.on_notice = on_notice
        self._notices: collections.deque = collections.deque()
        self.log: GuardedLog | None = None
        self.records = 0
        self.info: dict = {"live_url": live.url} if live is not None else {}
        self._t = 0.0

    # -- the tick's callbacks ----------------------------------------------------------
    def record(self, r) -> None:
        self._t = r.t
        self.records += 1
        self.sink(r)
        if self.scene is not None:
            self.scene(r)

    def event(self, t: float, kind: str, message: str) -> None:
        if not self.sink.idle:  # as for records: nothing to encode for nobody
            self.sink.event(t, kind, message)

    def serve(self, handler: Callable[[str, dict], Any] | None = None, *, submit: Submit | None = None) -> None:
        """Answer ``cmd/<verb>``: with ``handler(verb, body)`` on a Zenoh thread, or through
        ``submit(client, verb, body, reply)`` (``rpc.SubmitQueries``: queued by the caller,
        answered when it calls ``reply``). Exactly one of the two."""
        if self.bus is None or self.verbs is None:
            raise WireError("serve: commands need a session and verbs")
        if (handler is None) == (submit is None):
            raise WireError("serve: give exactly one of handler or submit")
        if submit is not None:
            self.bus.serve_queries(SubmitQueries(submit, self.verbs), verbs=self.verbs)
        else:
            self.bus.serve(handler, verbs=self.verbs, threaded=True)

    def supervise(self) -> None:
        if self._notices:
            self.check()

    def check(self) -> None:
        while self._notices:
            t, kind, message = self._notices.popleft()
            if self.on_notice is not None:
                self.on_notice(t, kind, message)

    # -- logs ----------------------------------------------------------------------------
    def open_log(self, path, metadata: dict | None = None, *, t0_ns: int | None = None, min_free: int = MIN_FREE,
                 reserved: bool = False, profile: str = "motorik", urdf: str | None = None,
                 distro: str | None = None, scene=KEEP) -> str:
        """Start logging to `path` (free space checked, file reserved: see ``WriterProcess.open_log``;
        `scene` too: the world of the records from here on, its object frames, scene update and
        wrenches published and logged by a ``scene_view.SceneSink``)."""
        check_profile(profile)
        if distro is not None:
            check_distro(distro, field="--ros2-distro")
        self.close_log()
        path = Path(path)
        check_free_space(path, min_free)
        if not reserved:
            reserve_log_path(path)
        self.log = GuardedLog(path, robot=self.robot, metadata=metadata, t0_ns=t0_ns if t0_ns is not None else time.time_ns(),
                              prefix=self.prefix, min_free=min_free, overwrite=True, on_stop=self._log_stopped,
                              profile=profile, urdf=urdf, distro=distro)
        self.sink.logger = self.log
        if scene is not KEEP:
            from .scene_view import scene_sink_from_config

            self.scene = scene_sink_from_config(scene, self.robot, bus=self.bus, live=self.live) if scene else None
        if self.scene is not None:
            self.scene.logger = self.log
        return str(path)

    @property
    def log_path(self) -> str | None:
        return str(self.log.path) if self.log is not None else None

    @property
    def t0_ns(self) -> int | None:
        return self.log.t0_ns if self.log is not None else None

    def _log_stopped(self, t: float, reason: str, graceful: bool) -> None:
        self.sink.logger = None
        if self.scene is not None:
            self.scene.logger = None
        self.sink.event(t, "log_stopped", reason)  # published (the log has stopped)
        self._notices.append((t, "log_stopped", reason))

    def close_log(self, timeout: float = 10.0) -> dict | None:
        return self.finish_log(self.end_log(), timeout)

    def end_log(self):
        """Take the current log out of use (the following records go to none); the handle
        :meth:`finish_log` closes (None without a log). See ``WriterProcess.end_log``."""
        log, self.log = self.log, None
        self.sink.logger = None
        if self.scene is not None:
            self.scene.logger = None
        return log

    def finish_log(self, handle, timeout: float = 10.0) -> dict | None:
        """Close the log `handle` from :meth:`end_log` (any thread: nothing writes to it any more)."""
        return None if handle is None else handle.close()

    def stats(self) -> dict:
        return {"records": self.records, "dropped_records": 0, "dropped_events": 0, "writer_restarts": 0,
                "log": self.log_path}

    def close(self, timeout: float = 10.0) -> dict:
        result = self.close_log()
        if self.live is not None:
            self.live.close()
        if self.mirror is not None:
            self.mirror.close()
        if self.bus is not None:
            self.bus.close()
        stats = self.stats()
        stats["last_log"] = result
        return stats
