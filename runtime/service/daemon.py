"""The runtime daemon: one robot, ticking forever, commanded over Zenoh.

The daemon owns one `Runtime` (and so one simulated robot) and a `Bus`. The robot is
always ticking: with no skill, or a stopped one, it idles in damped gravity compensation.
Commands (``motorik/<robot>/cmd/<verb>``, JSON bodies) are queued by the command desk and
run on its threads, which do the slow part (checking a skill in a worker process, building
it, binding it to the robot) without touching the loop; what changes the runtime is then
handed to the loop as one action and executed *between two ticks* (the safe point), and
the reply waits for it. So a command never races the control loop, loading a skill never
stalls it, and a hot reload swaps the skill at a tick boundary.

Verbs and their bodies (every field is validated; a bad one gets an error reply naming it
and the daemon goes on):

==========  ===================================================  =============================
verb        body                                                 result
==========  ===================================================  =============================
``load``    ``{"path": "skills/reach.yaml"}`` (under an allowed  ``{"skill", "robot",
            skill directory) or ``{"yaml": "<text>"}``;          "reloaded", "warnings",
            optional ``"start": true``                           "state", "did"}``
``start``   ``{}``                                               status
``stop``    ``{}``                                               status
``pause``   ``{}`` / ``resume`` ``{}``                           status
``status``  ``{}``                                               ``{state, skill, label, t,
                                                                 fault, overruns, log, ...}``
``set``     ``{"name": "<learnable parameter>", "value": x}`` or
            ``{"primitive": "reach", "param": "g", "value": [..]}``  status
``event``   ``{"name": "grasped"}``                              status
==========  ===================================================  =============================

Every reply that carries a status also says ``previous`` (the state before the command)
and ``did`` (one sentence: what the command changed, or that it changed nothing). What
each verb does in each state is the table of `daemon_states` (idle, loaded, running,
paused, holding, done, fault); a verb that makes no sense in a state is refused with code
``conflict``, never half-done.

A ``start`` validates the skill and opens the run's log *before* it touches the runtime:
when either fails the reply is an error and the robot stays as it was. ``start`` after
``done`` runs the skill again from the robot's current state.

Loading is untrusted input: the text (or the file, which must resolve inside the skill
directories, as must every file it names: `motorik.tasks.paths`) is checked by a worker
process under hard limits (`skill_check`), then built here bounded by `motorik.tasks.limits`.
Commands are queued per client and lane (`command_desk`): a load never delays a
``status`` and no client can starve another.
"""
from __future__ import annotations

import math
import os
import queue
import signal
import threading
import time
from pathlib import Path

import numpy as np

from motorik.errors import MotorikError

from motorik.tasks import limits as skill_limits
from motorik.tasks.errors import Loc, SkillError
from motorik.tasks.loader import loads_with_problems
from motorik.tasks.paths import SkillPaths
from motorik.tasks.yamlsrc import check_text

from ..io.bus import Bus
from ..io.errors import WireError
from ..io.mcap_log import McapLogger
from ..io.metadata import run_metadata
from ..io.sinks import RecordSink
from ..loop.config import RuntimeConfig
from ..loop.tick import Runtime
from .command_desk import CommandDesk, ZenohCommands
from .daemon_states import ACTIVE, State, next_state
from .skill_check import SkillChecker

VERBS = ("load", "start", "stop", "pause", "resume", "status", "set", "event")
SAFE_POINT_SECONDS = 5.0  # a command waits this long for the loop's next safe point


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


def _only(body: dict, verb: str, *allowed: str) -> None:
    unknown = set(body) - set(allowed)
    if unknown:
        want = ", ".join(repr(a) for a in allowed) if allowed else "no fields"
        raise WireError(f"cmd/{verb}: unknown field(s) {sorted(map(str, unknown))}; expected {want}")


class Daemon:
    """A robot, its runtime and its bus.

    Parameters
    ----------
    robot : motorik.robots.Robot
    session : zenoh.Session
        From ``bus.open_session`` (the caller owns it).
    skill_dirs : sequence of path
        ``load {"path"}`` accepts only files inside these directories, and every file a
        loaded skill names must resolve inside them too (symlinks resolved).
    log_dir : path
        Where each run's MCAP log goes (``<log_dir>/<robot>-<stamp>.mcap``).
    config : RuntimeConfig
        ``realtime=True`` paces the loop to the wall clock (the default for a daemon).

    Attributes
    ----------
    state : State
        The daemon's state (`daemon_states`); changed only at the loop's safe point.
    """

    def __init__(self, robot, session, *, skill_dirs=("skills",), log_dir="runs", config: RuntimeConfig | None = None,
                 state_every: int = 1, log: bool = True, foxglove_port: int | None = None):
        self.robot = robot
        self.skill_dirs = [Path(d).resolve() for d in skill_dirs]
        self.paths = SkillPaths(self.skill_dirs)
        self.log_dir = Path(log_dir)
        self.log_enabled = log
        self.bus = Bus(session, robot.name, info={"dof": robot.model.nv, "joint_names": robot.model.joint_names,
                                                    "verbs": list(VERBS)})
        self.live = None
        if foxglove_port is not None:
            from ..io.live import FoxgloveLive

            self.live = FoxgloveLive(robot.name, port=foxglove_port)
        self.sink = RecordSink(robot.model, bus=self.bus, state_every=state_every, live=self.live)
        self.runtime = Runtime(None, robot, config=config or RuntimeConfig(realtime=True),
                               on_record=self.sink, on_event=self.sink.event)
        self.state = State.IDLE
        self.loaded = None  # the skill loaded but maybe not running
        self.hold_reason = ""
        self.logger: McapLogger | None = None
        self.log_path: str | None = None
        self._run_ticks = 0  # ticks of the current run (status: run_ticks)
        self._stop = False
        self._actions: queue.SimpleQueue = queue.SimpleQueue()
        self._retired: queue.SimpleQueue = queue.SimpleQueue()  # logs out of use, to close off the loop
        self._closers: list[threading.Thread] = []
        self._loop_thread = threading.get_ident()
        self.checker = SkillChecker(self.skill_dirs)
        self.desk = CommandDesk(self.execute)
        self.bus.serve(self.handle, verbs=VERBS, on_query=ZenohCommands(self.desk, VERBS))

    @property
    def running(self) -> bool:
        """A skill is in the runtime (running, paused or holding)."""
        return self.state in ACTIVE

    # -- commands ------------------------------------------------------------------------
    def handle(self, verb: str, body: dict):
        """Execute one command in the caller's thread and return its result (raises a
        `MotorikError` for a refused one). The same as `execute`; transports use the desk."""
        return self.execute(verb, body)

    def execute(self, verb: str, body: dict):
        """Run one command: ``load`` checks and builds here, then every change to the runtime
        runs in the loop's thread between two ticks (``_at_safe_point``)."""
        try:
            if verb == "load":
                return self._cmd_load(body)
            if verb == "start":
                return self._start(body)
            if verb not in VERBS:
                raise WireError(f"cmd/{verb}: unknown verb; expected one of {list(VERBS)}", code="unknown_verb")
            return self._at_safe_point(getattr(self, f"_cmd_{verb}"), body)
        finally:
            self._close_retired()  # a log the command took out of use is closed here, off the loop

    def _start(self, body):
        """``start``: the run's log is opened here (tens of ms: file, metadata), on the command's
        thread; the safe point only swaps it in."""
        _only(body, "start")
        skill = self.loaded
        if skill is None:
            raise WireError("cmd/start: no skill loaded; send cmd/load first", code="conflict")
        logger = self._new_log(skill)
        try:
            return self._at_safe_point(self._cmd_start, body, logger, skill)
        except BaseException:
            self._discard(logger)
            raise

    def _at_safe_point(self, fn, *args, timeout: float = SAFE_POINT_SECONDS):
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
        q, _ = rt.sim.state()
        return {"state": str(self.state), "skill": getattr(self.loaded, "name", None), "label": rt.label,
                "t": rt.sim.t, "run_ticks": self._run_ticks, "fault": rt.fault, "hold_reason": self.hold_reason,
                "overruns": rt.realtime.overruns,
                "log": self.log_path, "q": q.tolist(), "parameters": dict(getattr(self.loaded, "parameters", {}) or {})}

    def _reply(self, previous: State, did: str) -> dict:
        return {**self.status(), "previous": str(previous), "did": did}

    def _to(self, state: State) -> State:
        previous, self.state = self.state, state
        return previous

    def _cmd_status(self, body):
        _only(body, "status")
        return self._reply(self.state, "nothing (status only)")

    # -- load ------------------------------------------------------------------------------
    def _skill_file(self, raw: str) -> str:
        """The real path of a skill file named by ``load {"path"}`` (relative to the working
        directory or to a skill directory; inside the skill directories either way)."""
        err = None
        for base in (os.getcwd(), *map(str, self.skill_dirs)):
            try:
                return self.paths.resolve(raw, base, what="cmd/load: field 'path': skill file", loc=None)
            except MotorikError as exc:
                err = exc
        raise WireError(str(err), code="forbidden")

    def _cmd_load(self, body):
        path = _field(body, "path", str, "load", required=False)
        text = _field(body, "yaml", str, "load", required=False)
        start = _field(body, "start", bool, "load", required=False)
        unknown = set(body) - {"path", "yaml", "start"}
        if unknown:
            raise WireError(f"cmd/load: unknown field(s) {sorted(map(str, unknown))}; expected 'path' or 'yaml', and 'start'")
        if (path is None) == (text is None):
            raise WireError("cmd/load: give exactly one of the fields 'path' (a skill file) or 'yaml' (skill text)")
        if path is not None:
            real = self._skill_file(path)
            name, base_dir = real, os.path.dirname(real)
            text = self._read_skill_file(real)
        else:
            real, name, base_dir = None, "<cmd/load>", str(self.skill_dirs[0])
        check_text(text, name)  # size and surrogates, before the text goes anywhere
        # the full check runs in the worker process under hard limits ...
        warnings = self.checker.check(text, name=name, base_dir=base_dir)
        # ... and only a text it accepted is built here (bounded by the same limits; no re-analysis)
        skill, P = loads_with_problems(text, name, base_dir, path=real, roots=self.skill_dirs, analyse=False)
        P.raise_if_errors()
        skill.warnings = [w for w in warnings if w.severity == "warning"]
        bound = self.runtime.bind(skill)  # validated against the robot here: an error replies, nothing changes
        logger = self._new_log(skill) if start else None
        try:
            result = self._at_safe_point(self._install, skill, bound, bool(start), logger)
        except BaseException:
            self._discard(logger)
            raise
        return {**result, "warnings": [str(w) for w in skill.warnings]}

    @staticmethod
    def _read_skill_file(real: str) -> str:
        size = os.stat(real).st_size
        if size > 4 * skill_limits.SKILL_CHARS:  # UTF-8: at most 4 bytes per character
            raise SkillError(f"skill file of {size} bytes is too long ({skill_limits.named('SKILL_CHARS')})",
                             Loc(real, 1, 1))
        try:
            with open(real, encoding="utf-8") as fh:
                return fh.read()
        except UnicodeDecodeError as exc:
            raise SkillError(f"skill file is not UTF-8 text (byte {exc.start})", Loc(real, 1, 1)) from None
        except OSError as exc:
            raise WireError(f"cmd/load: cannot read the skill file: {exc.strerror}", code="forbidden") from None

    def _install(self, skill, bound, start: bool, logger=None) -> dict:
        previous = self.state
        rt = self.runtime
        if self.state in ACTIVE and self.loaded is not None and skill.name == self.loaded.name:
            # hot reload: we are at the safe point, so install now (what Runtime.swap defers to the
            # next tick); a deferred swap would survive a stop in between and bring the skill back
            self._discard(logger)
            rt.load(skill)
            rt.emit("reload", f"skill {skill.name!r} swapped in at t={rt.sim.t:.3f} s")
            self.loaded = skill
            self._run_ticks = 0
            return {"skill": skill.name, "robot": skill.robot, "reloaded": True, "state": str(self.state),
                    "previous": str(previous),
                    "did": f"hot reload: skill {skill.name!r} swapped in at the next tick, from the robot's current state"}
        stopped = self._halt() if self.state in (*ACTIVE, State.FAULT) else None
        self.loaded = skill
        self._to(next_state(previous, "load"))
        did = f"loaded skill {skill.name!r}" + (f" (stopped {stopped!r})" if stopped else "")
        if start:
            try:
                self._cmd_start({}, logger, skill)
            except MotorikError as exc:
                raise WireError(f"cmd/load: {did}, but it did not start (state {self.state}): {exc}",
                                code=getattr(exc, "code", "bad_request")) from None
            did += " and started it"
        return {"skill": skill.name, "robot": skill.robot, "reloaded": False, "state": str(self.state),
                "previous": str(previous), "did": did}

    # -- runs ------------------------------------------------------------------------------
    def _new_log(self, skill):
        """Open the log of a run of `skill` (not yet in use); None when logging is off.

        Raises WireError (code ``unavailable``) when it cannot be created."""
        if not self.log_enabled:
            return None
        stamp = time.strftime("%Y%m%d-%H%M%S")
        path = self.log_dir / f"{self.robot.name}-{stamp}-{os.getpid()}.mcap"
        try:
            return McapLogger(path, robot=self.robot.name,
                              metadata=run_metadata(skill, self.runtime.config, self.runtime.sim.state()[0]))
        except (OSError, MotorikError) as exc:
            why = exc.strerror if isinstance(exc, OSError) else str(exc)
            raise WireError(f"cmd/start: cannot open the run's log: {why}; nothing started", code="unavailable") from None

    def _use_log(self, logger) -> None:
        self._close_log()
        if logger is not None:
            self.logger = logger
            self.sink.logger = logger
            self.log_path = str(logger.path)

    def _close_log(self):
        """Take the run's log out of use (at the safe point); it is closed off the loop's thread
        (`_close_retired`: by the command that ended the run, or a helper thread after done)."""
        if self.logger is not None:
            self.sink.logger = None
            self._retired.put(self.logger)
            self.logger = None

    def _close_retired(self) -> None:
        while True:
            try:
                logger = self._retired.get_nowait()
            except queue.Empty:
                return
            logger.close()

    @staticmethod
    def _discard(logger) -> None:
        """A log opened for a run that did not start: closed and removed (it holds nothing)."""
        if logger is not None:
            logger.close()
            Path(logger.path).unlink(missing_ok=True)

    def _halt(self) -> str | None:
        """Take the skill out of the runtime (the robot idles), close the log; its name."""
        rt = self.runtime
        name = getattr(self.loaded, "name", None)
        if self.state in (*ACTIVE, State.FAULT):
            rt.emit("stop", f"skill {name!r} stopped")
        rt.load(None)
        rt.fault = ""
        rt.paused = False
        self.hold_reason = ""
        self._close_log()
        return name

    def _cmd_start(self, body, logger=None, skill=None):
        """At the safe point; `logger` was opened for `skill` beforehand (`_start`), else here."""
        _only(body, "start")
        if self.loaded is None:
            raise WireError("cmd/start: no skill loaded; send cmd/load first", code="conflict")
        previous = self.state
        nxt = next_state(previous, "start")
        rt = self.runtime
        # everything that can fail comes first: the robot stays as it was if any of it does
        rt.bind(self.loaded)
        if skill is not self.loaded:  # none prepared, or another load came in between
            self._discard(logger)
            logger = self._new_log(self.loaded)
        try:
            # every primitive from phase 0: Runtime._control decides "done" from the DMPs' own
            # flags before it starts the ones a switch activates, so a final mode's DMP left
            # at phase 1 by the previous run would end the new run the tick it gets there
            for spec in self.loaded.primitives.values():
                spec.dmp.reset()
            rt.load(self.loaded)
            rt.restart()
            rt.paused = False
        except BaseException:
            if logger is not None:
                logger.close()
            raise
        self._use_log(logger)
        self.hold_reason = ""
        self._run_ticks = 0
        self._to(nxt)
        rt.emit("start", f"skill {self.loaded.name!r} started")
        again = {State.DONE: " again", State.RUNNING: " again from the robot's current state",
                 State.PAUSED: " again from the robot's current state", State.HOLDING: " again from the robot's current state",
                 State.FAULT: " again (fault cleared)"}.get(previous, "")
        return self._reply(previous, f"started skill {self.loaded.name!r}{again}")

    def _cmd_stop(self, body):
        _only(body, "stop")
        previous = self.state
        nxt = next_state(previous, "stop")
        if previous in (*ACTIVE, State.FAULT):
            name = self._halt()
            did = f"stopped skill {name!r}" + (" (fault cleared)" if previous is State.FAULT else "")
        else:
            did = "nothing: no skill was running"
        self._to(nxt)
        return self._reply(previous, did)

    def _cmd_pause(self, body):
        _only(body, "pause")
        previous = self.state
        nxt = next_state(previous, "pause")
        self.runtime.paused = True
        self._to(nxt)
        return self._reply(previous, "nothing: already paused" if previous is State.PAUSED else
                           f"paused skill {self.loaded.name!r}: the robot holds where it is")

    def _cmd_resume(self, body):
        _only(body, "resume")
        previous = self.state
        nxt = next_state(previous, "resume")
        self.runtime.paused = False
        self.hold_reason = ""
        self._to(nxt)
        return self._reply(previous, "nothing: already running" if previous is State.RUNNING else
                           f"resumed skill {self.loaded.name!r}")

    def hold(self, reason: str) -> None:
        """Hold the robot where it is (state ``holding``) for `reason`, e.g. the log stopped
        and the policy says hold. Thread-safe (runs at the safe point); a no-op unless a
        skill is running, paused or holding."""
        def act():
            if self.state in ACTIVE:
                self.runtime.paused = True
                self.hold_reason = str(reason)
                self._to(next_state(self.state, "hold"))
                self.runtime.emit("hold", f"holding: {reason}")
        self._at_safe_point(act)

    def _cmd_event(self, body):
        _only(body, "event", "name")
        name = _field(body, "name", str, "event")
        if self.state not in ACTIVE:
            raise WireError(f"cmd/event: no skill is running (state {self.state}): nothing would see event {name!r}",
                            code="conflict")
        self.runtime.post_event(name)
        when = "at the next tick" if self.state is State.RUNNING else "when the skill resumes"
        return self._reply(self.state, f"event {name!r} goes to skill {self.loaded.name!r} {when}")

    def _cmd_set(self, body):
        if self.loaded is None:
            raise WireError("cmd/set: no skill loaded", code="conflict")
        value = body.get("value")
        if "name" in body:
            _only(body, "set", "name", "value")
            name = _field(body, "name", str, "set")
            params = getattr(self.loaded, "parameters", {}) or {}
            if name not in params:
                raise WireError(f"cmd/set: field 'name': unknown parameter {name!r}; parameters: {sorted(params)}")
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise WireError("cmd/set: field 'value' must be a finite number")
            self.loaded.set_parameter(name, float(value))
            return self._reply(self.state, f"parameter {name!r} = {float(value)!r}")
        _only(body, "set", "primitive", "param", "value")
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
        return self._reply(self.state, f"{param} of primitive {prim!r} = {np.asarray(value, dtype=float).tolist()!r}")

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
        """The safe point after each tick: what the tick did to the state, then the commands."""
        rt = self.runtime
        if self.state in ACTIVE:
            self._run_ticks += 1
            if rt.fault:
                self._to(next_state(self.state, "fault"))
            elif self.state is State.RUNNING and rt.skill_done:
                # before the commands: a start below leaves the runtime's done flag of the last
                # run set until the next tick begins the skill again, so it is read only here
                name = rt.skill.name
                rt.emit("done", f"skill {name!r} reached its final state")
                self._halt_quietly()
                self._to(next_state(self.state, "done"))
                closer = threading.Thread(target=self._close_retired, name="log-close", daemon=True)
                closer.start()
                self._closers = [c for c in self._closers if c.is_alive()] + [closer]
        actions = self._actions
        while not actions.empty():
            actions.get_nowait()()

    def _halt_quietly(self) -> None:
        rt = self.runtime
        rt.load(None)
        rt.paused = False
        self._close_log()

    def close(self) -> None:
        self.desk.close()
        self.checker.close()
        self._close_log()
        for closer in self._closers:
            closer.join()
        self._close_retired()
        if self.live is not None:
            self.live.close()
        self.bus.close()
