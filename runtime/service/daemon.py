"""The runtime daemon: one robot, ticking forever, commanded over Zenoh.

The daemon owns one `Runtime` (and so one simulated robot) and a `Bus`. The robot is
always ticking: with no skill, or a stopped one, it idles in damped gravity compensation.
Commands (``motorik/<robot>/cmd/<verb>``, JSON bodies) arrive on a Zenoh thread, which does
the slow part (parsing and validating a skill file, binding it to the robot) without
touching the loop; what changes the runtime is then handed to the loop as one action and
executed *between two ticks* (the safe point), and the reply waits for it. So a command
never races the control loop, loading a skill never stalls it, and a hot reload swaps the
skill at a tick boundary.

Verbs and their bodies (every field is validated; a bad one gets an error reply naming it
and the daemon goes on):

==========  ===================================================  =============================
verb        body                                                 result
==========  ===================================================  =============================
``load``    ``{"path": "skills/reach.yaml"}`` (under an allowed  ``{"skill", "robot",
            skill directory) or ``{"yaml": "<text>"}``;          "reloaded": bool}``
            optional ``"start": true``
``start``   ``{}``                                               status
``stop``    ``{}``                                               status
``pause``   ``{}`` / ``resume`` ``{}``                           status
``status``  ``{}``                                               ``{state, skill, label, t,
                                                                 fault, overruns, log, ...}``
``set``     ``{"name": "<learnable parameter>", "value": x}`` or
            ``{"primitive": "reach", "param": "g", "value": [..]}``  status
``event``   ``{"name": "grasped"}``                              status
==========  ===================================================  =============================

Loading a skill whose name equals the running one's swaps it in without stopping the
robot (hot reload): the new graph starts from the robot's current state at the next tick.
Each ``start`` opens a new MCAP log under ``log_dir`` (a unique name; log times are the
wall clock of that start); ``stop`` (and SIGINT/SIGTERM) closes it complete.

I/O: in real time the daemon's only Zenoh session lives in its I/O process
(``io.writer.WriterProcess``): the loop pushes records and events into a ring; queries
arrive there, are parsed and checked, and reach :meth:`Daemon.handle` here on a worker
thread; the reply goes back the same way. Given a ``session`` (tests, fast mode), the same
happens in this process (``io.local.LocalIO``). A full or failing disk stops the log, not the
loop (``on_log_fault``: ``continue``, or ``hold`` the robot with a fault).
"""
from __future__ import annotations

import math
import queue
import signal
import threading
import time
from pathlib import Path

import numpy as np

from ..io.errors import WireError
from ..io.metadata import run_metadata
from ..io.storage import MIN_FREE, check_free_space, unique_log_path
from ..loop.config import RuntimeConfig
from ..loop.tick import IDLE, Runtime

VERBS = ("load", "start", "stop", "pause", "resume", "status", "set", "event")


def _field(body: dict, name: str, kind, verb: str, *, required=True):
    if name not in body:
        if required:
            raise WireError(f"cmd/{verb}: field '{name}' is required")
        return None
    value = body[name]
    if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
        names = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
        raise WireError(f"cmd/{verb}: field '{name}' must be {names}, got {type(value).__name__}")
    return value


class Daemon:
    """A robot, its runtime and its presence on Zenoh.

    Parameters
    ----------
    robot : motorik.robots.Robot
    session : zenoh.Session, optional
        Publish and serve in this process on this session (the caller owns it): tests and
        fast mode. None: start the I/O process with `zenoh`.
    zenoh : dict, optional
        ``{config, listen, connect, allow_remote, insecure}`` of the I/O process's session
        (default: listen on tcp/127.0.0.1:7447).
    skill_dirs : sequence of path
        ``load {"path"}`` accepts only files inside these directories.
    log_dir : path
        Where each run's MCAP log goes (``<log_dir>/<robot>-<timestamp>-<pid>-<n>.mcap``).
    config : RuntimeConfig
        ``realtime=True`` paces the loop to the wall clock (the default for a daemon).
    log_min_free : int
        [B] free space a run's log needs (``start`` is refused below it; the log stops below it).
    on_log_fault : {"continue", "hold"}
        What a stopped log does to the robot.
    """

    def __init__(self, robot, session=None, *, skill_dirs=("skills",), log_dir="runs", config: RuntimeConfig | None = None,
                 state_every: int = 1, log: bool = True, foxglove_port: int | None = None, zenoh: dict | None = None,
                 log_min_free: int = MIN_FREE, on_log_fault: str = "continue", ros2: dict | None = None,
                 log_profile: str = "motorik"):
        if on_log_fault not in ("continue", "hold"):
            raise WireError(f"on_log_fault: {on_log_fault!r}; expected 'continue' or 'hold'")
        self.robot = robot
        self.skill_dirs = [Path(d).resolve() for d in skill_dirs]
        self.log_dir = Path(log_dir)
        self.log_enabled = log
        self.log_min_free = int(log_min_free)
        self.on_log_fault = on_log_fault
        self.log_fault = ""
        from ..io.mcap_log import check_profile
        from .robot_view import pose_frames, robot_urdf

        self.log_profile, self._urdf = check_profile(log_profile), robot_urdf(robot)
        frames = pose_frames(robot)  # the end effector: the skills come and go, the state's layout stays
        info = {"dof": robot.model.nv, "joint_names": robot.model.joint_names, "verbs": list(VERBS)}
        if session is not None:
            from ..io.local import LocalIO

            live = None
            if foxglove_port is not None:
                from ..io.live import FoxgloveLive

                live = FoxgloveLive(robot.name, port=foxglove_port)
            self.io = LocalIO(robot.model, robot=robot.name, session=session, info=info, verbs=VERBS,
                              state_every=state_every, live=live, on_notice=self._on_notice, frames=frames, ros2=ros2)
        else:
            from ..io.session import DEFAULT_PORT, endpoint
            from ..io.writer import WriterProcess, io_priority

            zenoh = dict(zenoh or {})
            if not zenoh.get("config") and not zenoh.get("listen"):
                zenoh["listen"] = endpoint(DEFAULT_PORT)
            self.io = WriterProcess(robot.name, urdf_xml=robot.source.xml, zenoh=zenoh, info=info, verbs=VERBS,
                                    state_every=state_every, foxglove_port=foxglove_port, on_notice=self._on_notice,
                                    rt_priority=io_priority((config or RuntimeConfig(realtime=True)).rt_priority),
                                    frames=frames, ros2=ros2)
        self.runtime = Runtime(None, robot, config=config or RuntimeConfig(realtime=True),
                               on_record=self.io.record, on_event=self.io.event)
        self.loaded = None  # the skill loaded but maybe not running
        self.running = False
        self.log_path: str | None = None
        self.last_log: dict | None = None
        self._stop = False
        self._actions: queue.SimpleQueue = queue.SimpleQueue()
        self._loop_thread = threading.get_ident()
        import motorik.primitives  # noqa: F401 - import before serving, not inside the first command
        import motorik.tasks  # noqa: F401

        self.io.serve(self.handle)

    def _on_notice(self, t: float, kind: str, message: str) -> None:
        """What the I/O layer reports, at the safe point: a stopped log holds the robot if so configured."""
        if kind == "log_stopped":
            self.log_fault = message
            if self.on_log_fault == "hold" and self.running:
                self.runtime._enter_fault(f"log stopped: {message}")  # TODO(loop): a public Runtime.hold(reason)

    # -- commands ------------------------------------------------------------------------
    def handle(self, verb: str, body: dict):
        """Answer one command (on a Zenoh thread); raises WireError/SkillError for bad input.

        ``load`` parses and validates here; every change to the runtime runs in the loop's
        thread between two ticks (``_at_safe_point``)."""
        if verb == "load":
            return self._cmd_load(body)
        return self._at_safe_point(getattr(self, f"_cmd_{verb}"), body)

    def _at_safe_point(self, fn, *args, timeout: float = 5.0):
        if threading.get_ident() == self._loop_thread:
            return fn(*args)
        done = threading.Event()
        box: dict = {}

        def action():
            try:
                box["result"] = fn(*args)
            except BaseException as exc:  # noqa: BLE001 - re-raised in the command thread
                box["error"] = exc
            finally:
                done.set()

        self._actions.put(action)
        if not done.wait(timeout):
            raise WireError(f"the control loop did not reach a safe point within {timeout} s", code="unavailable")
        if "error" in box:
            raise box["error"]
        return box["result"]

    def status(self) -> dict:
        rt = self.runtime
        state = "fault" if rt.fault else ("paused" if rt.paused else ("running" if self.running else "idle"))
        q, _ = rt.sim.state()
        return {"state": state, "skill": getattr(self.loaded, "name", None), "label": rt.label if self.running else IDLE,
                "t": rt.sim.t, "fault": rt.fault, "overruns": rt.realtime.overruns, "log": self.log_path,
                "q": q.tolist(), "parameters": dict(getattr(self.loaded, "parameters", {}) or {})}

    def _cmd_status(self, body):
        return self.status()

    def _resolve_path(self, raw: str) -> str:
        path = Path(raw)
        candidates = [path] if path.is_absolute() else [Path.cwd() / path] + [d / path for d in self.skill_dirs]
        for c in candidates:
            real = c.resolve()
            if any(real == d or d in real.parents for d in self.skill_dirs) and real.is_file():
                return str(real)
        raise WireError(f"cmd/load: field 'path': {raw!r} is not a skill file inside the allowed skill directories "
                        f"({', '.join(map(str, self.skill_dirs))})", code="forbidden")

    def _cmd_load(self, body):
        from motorik.tasks import load_skill, loads_skill

        path = _field(body, "path", str, "load", required=False)
        text = _field(body, "yaml", str, "load", required=False)
        start = _field(body, "start", bool, "load", required=False)
        unknown = set(body) - {"path", "yaml", "start"}
        if unknown:
            raise WireError(f"cmd/load: unknown field(s) {sorted(unknown)}; expected 'path' or 'yaml', and 'start'")
        if (path is None) == (text is None):
            raise WireError("cmd/load: give exactly one of the fields 'path' (a skill file) or 'yaml' (skill text)")
        skill = load_skill(self._resolve_path(path)) if path is not None else loads_skill(text, name="<cmd/load>")
        bound = self.runtime.bind(skill)  # validated against the robot here: an error replies, nothing changes
        return self._at_safe_point(self._install, skill, bound, bool(start))

    def _install(self, skill, bound, start: bool) -> dict:
        reloaded = False
        if self.running and self.loaded is not None and skill.name == self.loaded.name:
            self.runtime.swap(skill, bound)  # hot reload at the next tick boundary
            reloaded = True
        elif self.running:
            self._cmd_stop({})
        self.loaded = skill
        if start and not reloaded:
            self._cmd_start({})
        return {"skill": skill.name, "robot": skill.robot, "reloaded": reloaded}

    def _open_log(self):
        if not self.log_enabled:
            return
        rt = self.runtime
        check_free_space(self.log_dir, self.log_min_free, field="log-dir")
        path = unique_log_path(self.log_dir, self.robot.name)
        t_start = rt.sim.t
        meta = run_metadata(self.loaded, rt.config, rt.sim.state()[0])
        meta["t_start"] = t_start  # the daemon's simulated time at this start [s]
        # log time = wall clock of this start + (t - t_start): the daemon's uptime never shifts a log into the future
        t0_ns = time.time_ns() - int(round(t_start * 1e9))
        self.log_path = self.io.open_log(path, meta, t0_ns=t0_ns, min_free=self.log_min_free, reserved=True,
                                         profile=self.log_profile, urdf=self._urdf)
        self.log_fault = ""

    def _close_log(self):
        result = self.io.close_log()
        if result is not None:
            self.last_log = result

    def _cmd_start(self, body):
        if self.loaded is None:
            raise WireError("cmd/start: no skill loaded; send cmd/load first", code="conflict")
        self._close_log()
        rt = self.runtime
        rt.load(self.loaded)
        rt.restart()
        rt.paused = False
        self._open_log()
        self.running = True
        rt.emit("start", f"skill {self.loaded.name!r} started")
        return self.status()

    def _cmd_stop(self, body):
        rt = self.runtime
        if self.running:
            rt.emit("stop", f"skill {getattr(self.loaded, 'name', None)!r} stopped")
        rt.load(None)
        rt.fault = ""
        rt.paused = False
        self.running = False
        self._close_log()
        return self.status()

    def _cmd_pause(self, body):
        if not self.running:
            raise WireError("cmd/pause: no skill is running", code="conflict")
        self.runtime.paused = True
        return self.status()

    def _cmd_resume(self, body):
        if not self.running:
            raise WireError("cmd/resume: no skill is running", code="conflict")
        self.runtime.paused = False
        return self.status()

    def _cmd_event(self, body):
        name = _field(body, "name", str, "event")
        self.runtime.post_event(name)
        return self.status()

    def _cmd_set(self, body):
        if self.loaded is None:
            raise WireError("cmd/set: no skill loaded", code="conflict")
        value = body.get("value")
        if "name" in body:
            name = _field(body, "name", str, "set")
            params = getattr(self.loaded, "parameters", {}) or {}
            if name not in params:
                raise WireError(f"cmd/set: field 'name': unknown parameter {name!r}; parameters: {sorted(params)}")
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise WireError("cmd/set: field 'value' must be a finite number")
            self.loaded.set_parameter(name, float(value))
            return self.status()
        prim = _field(body, "primitive", str, "set")
        param = _field(body, "param", str, "set")
        specs = self.loaded.primitives
        if prim not in specs:
            raise WireError(f"cmd/set: field 'primitive': unknown primitive {prim!r}; primitives: {sorted(specs)}")
        if param not in ("g", "tau"):
            raise WireError(f"cmd/set: field 'param': {param!r}; settable: 'g' (goal), 'tau' (duration)")
        dmp = specs[prim].dmp
        if param == "tau":
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not (math.isfinite(value) and value > 0):
                raise WireError("cmd/set: field 'value': tau must be a positive number of seconds")
            dmp.tau = float(value)
        else:
            ok = isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
            arr = np.asarray(value, dtype=float) if ok else None
            if arr is None or arr.shape != (dmp.n_dims,) or not np.isfinite(arr).all():
                raise WireError(f"cmd/set: field 'value': goal of {prim!r} must be a list of {dmp.n_dims} finite numbers")
            dmp.g = arr
        return self.status()

    # -- the loop ------------------------------------------------------------------------
    def request_stop(self, *_):
        self._stop = True

    def serve_forever(self, duration: float | None = None) -> None:
        """Tick until SIGINT/SIGTERM (or for ``duration`` seconds of simulated time), then close
        the log complete and undeclare everything."""
        old = {s: signal.signal(s, self.request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            while not self._stop:
                chunk = 3600.0 if duration is None else duration
                self.runtime.run(chunk, until_done=False, should_stop=lambda: self._stop, between_ticks=self._between)
                if duration is not None:
                    break
        finally:
            for s, h in old.items():
                signal.signal(s, h)
            self.close()

    def _between(self):
        self.io.supervise()
        actions = self._actions
        while not actions.empty():
            actions.get_nowait()()
        rt = self.runtime
        if self.running and rt.skill_done and not rt.fault:
            rt.emit("done", f"skill {rt.skill.name!r} reached its final state")
            self._cmd_stop({})

    def close(self) -> None:
        self._close_log()
        self.io.close()
