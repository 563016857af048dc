"""The runtime daemon: one robot, ticking forever, commanded over Zenoh.

The daemon owns one `Runtime` (and so one simulated robot) and its I/O. The robot is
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
                                                                 fault, overruns, log, log_parts, ...}``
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

Each ``start`` opens a new MCAP log under ``log_dir`` (a unique name, reserved before the
start; log times are the wall clock of that start); ``stop`` (and SIGINT/SIGTERM) closes it
complete, off the loop's thread. Its metadata has what a re-simulation needs to start the
run where it started (q0 and q̇0, the simulated time t_start, the graph's time origin t0, the
skill's values changed since its load, pending events), and every change a command applies
to the running skill (set, pause, resume, event, a hot-swap load with the skill's source,
a hold) is written to it at the safe point where it takes effect, as a ``command`` event
with the tick it acts on (`command_record`): ``replay --resim`` applies them again at the
same ticks and reproduces the run exactly.

I/O: in real time the daemon's only Zenoh session lives in its I/O process
(``io.writer.WriterProcess``): the loop pushes records and events into a ring; queries
arrive there, are sized and parsed, and reach the command desk here with their client's key
(``WriterProcess.serve(submit=)``); the reply goes back the same way. Given a ``session``
(tests, fast mode), the same happens in this process (``io.local.LocalIO``,
``command_desk.ZenohCommands``). A full or failing disk stops the log, not the loop
(``on_log_fault``: ``continue``, or ``hold`` the robot: state ``holding``, label ``holding``,
until ``resume``, ``start`` or ``stop``).

A daemon without I/O holds the robot and says so: an I/O process that dies is replaced up to
``io_restarts`` times a minute; past that budget the robot holds, the daemon prints why on
stderr and (``on_io_lost="exit"``, the default) stops with `exit_code` 3, since nobody can
command it any more (``"hold"``: it stays up, holding). An I/O process that is alive but
silent for ``io_silence`` seconds (SIGSTOPped, stuck: an operator who cannot reach the robot
cannot stop it) holds a running skill too, printed; ``resume`` goes on once it is back.

Skills with a ``scene:`` (or force primitives) run in their own world (`daemon_world`): each
start builds a fresh DART world with the scene's objects on the command's thread, and the
safe point moves the robot into it, carried over (positions, velocities, simulated time; a
world that would put an object through the robot where it stands is refused with
``conflict``, nothing changed). The run's log holds the objects' frames, the scene update and
the sensors' wrenches (the I/O gets the world with each log: ``open_log(scene=)``); the
wrenches are on the bus too. A skill without a scene runs on the robot-alone runtime kept
from the start; ``status`` says which world the robot is in (``world``). The loop's run of
the old runtime ends at that safe point and goes on at once with the new one
(`serve_forever`).

Loading is untrusted input: the text (or the file, which must resolve inside the skill
directories, as must every file it names: `motorik.tasks.paths`) is checked by a worker
process under hard limits (`skill_check`), then built here bounded by `motorik.tasks.input_limits`.
Commands are queued per client and lane (`command_desk`): a load never delays a
``status`` and no client can starve another.
"""
from __future__ import annotations

import contextlib
import os
import queue
import signal
import threading
import time
from pathlib import Path

from motorik.errors import MotorikError

from motorik.tasks import input_limits as skill_limits
from motorik.tasks.errors import Loc, SkillError
from motorik.tasks.loader import loads_with_problems
from motorik.tasks.paths import SkillPaths
from motorik.tasks.yamlsrc import check_text

from ..io.errors import WireError
from ..io.log.metadata import run_metadata
from ..io.log.storage import MIN_FREE, check_free_space, unique_log_path
from ..loop import gc_guard
from ..loop.config import RuntimeConfig
from ..loop.tick import Runtime
from .command_desk import CommandDesk
from .command_body import field as _field, only as _only
from .command_record import COMMAND_KIND, command_messages
from .skill_set import apply_set
from .skill_state import skill_state
from .daemon_states import ACTIVE, State, next_state
from .skill_check import SkillChecker
from . import daemon_world
from .daemon_world import PreparedWorld, world_key
from ..io.scene_view import KEEP
from ..learning.world_runtime import scene_key

VERBS = ("load", "start", "stop", "pause", "resume", "status", "set", "event")
SAFE_POINT_SECONDS = 5.0  # a command waits this long for the loop's next safe point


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
        ``load {"path"}`` accepts only files inside these directories, and every file a
        loaded skill names must resolve inside them too (symlinks resolved).
    log_dir : path
        Where each run's MCAP log goes (``<log_dir>/<robot>-<timestamp>-<pid>-<n>.mcap``).
    config : RuntimeConfig
        ``realtime=True`` paces the loop to the wall clock (the default for a daemon).
    log_min_free : int
        [B] free space a run's log needs (``start`` is refused below it; the log stops below it).
    on_log_fault : {"continue", "hold"}
        What a stopped log does to a running skill: nothing, or `hold` it.
    io_restarts : int
        I/O process deaths replaced within a minute (the restart budget); the next one is ``io_lost``.
    io_silence : float or None
        [s] without a heartbeat from the I/O process before a running skill holds (None: never).
    on_io_lost : {"exit", "hold"}
        After the restart budget: hold and stop serving (`exit_code` 3), or hold and stay up.
    plant : motorik.robots.Plant, optional
        What the runtime drives (default: the robot's DART simulation): a real robot's plant
        (``robot.plant(dt, address=...)``), configured here and activated while serving. It
        paces the loop; the robot starts where it stands; a robot error or a lost connection is
        a ``fault`` event and the end of serving (`exit_code` 4). Logs say it in their metadata.

    Attributes
    ----------
    state : State
        The daemon's state (`daemon_states`); changed only at the loop's safe point.
    exit_code : int
        0, 3 once the daemon stopped because its I/O is lost (`on_io_lost` ``exit``), 4 once
        it stopped because its real robot is lost (the reason is in `runtime.ended`).
    """

    def __init__(self, robot, session=None, *, skill_dirs=("skills",), log_dir="runs", config: RuntimeConfig | None = None,
                 state_every: int = 1, log: bool = True, foxglove_port: int | None = None, zenoh: dict | None = None,
                 log_min_free: int = MIN_FREE, on_log_fault: str = "continue", ros2: dict | None = None,
                 log_profile: str = "motorik", ros2_distro: str | None = None, io_restarts: int = 3, io_silence: float | None = 1.0,
                 on_io_lost: str = "exit", plant=None):
        if on_log_fault not in ("continue", "hold"):
            raise WireError(f"on_log_fault: {on_log_fault!r}; expected 'continue' or 'hold'")
        if on_io_lost not in ("exit", "hold"):
            raise WireError(f"on_io_lost: {on_io_lost!r}; expected 'exit' or 'hold'")
        if int(io_restarts) < 0 or (io_silence is not None and not float(io_silence) > 0):
            raise WireError(f"io_restarts {io_restarts!r} / io_silence {io_silence!r}: expected a count >= 0 and "
                            "a positive number of seconds (or None)")
        self.on_io_lost = on_io_lost
        self.exit_code = 0
        self._io_supervision = {"max_restarts": int(io_restarts), "silence": io_silence}
        config = config or RuntimeConfig(realtime=True)
        self.robot = robot
        self.plant = plant
        self._plant_meta = None
        if plant is not None:
            from ..io.log.metadata import plant_metadata

            if not config.realtime:
                raise WireError("a real robot runs in real time, paced by the robot: drop --fast", field="--fast")
            plant.configure()  # connect and read where the robot stands (PlantFault names the address)
            self._plant_meta = plant_metadata(plant, getattr(plant, "address", ""))
        self._gc = session is None  # the daemon's own process: keep the collector off the tick (gc_guard)
        self.skill_dirs = [Path(d).resolve() for d in skill_dirs]
        # as configured (a directory behind a symlink is then accepted by its link's path too: SkillPaths)
        self.paths = SkillPaths([os.path.abspath(d) for d in skill_dirs])
        self.log_dir = Path(log_dir)
        self.log_enabled = log
        self.log_min_free = int(log_min_free)
        self.on_log_fault = on_log_fault
        self.log_fault = ""  # why the current run's log stopped ("" while it runs)
        from ..io.log.mcap_log import check_profile
        from .robot_view import pose_frames, robot_urdf

        from ..io.ros2.mirror import log_distro

        self.log_profile, self._urdf = check_profile(log_profile), robot_urdf(robot)
        self.log_distro = log_distro(ros2, ros2_distro)  # whose rosbag2 a ros2 log is written like
        frames = pose_frames(robot)  # the end effector: the skills come and go, the state's layout stays
        info = {"dof": robot.model.nv, "joint_names": robot.model.joint_names, "verbs": list(VERBS),
                "locked_joints": list(robot.source.locked_joints)}
        # the checker's worker imports the loader (seconds on a busy host) while the I/O starts
        self.checker = SkillChecker(self.skill_dirs, robot=(robot.name, robot.model.nv, robot.model.frame_names))
        if ros2 is not None:
            ros2 = dict(ros2, robot_description=self._urdf)  # latched on /robot_description
        try:
            self._open_io(robot, session, zenoh, info, config, state_every, foxglove_port, frames, ros2)
        except BaseException:
            self.checker.close()
            raise
        self.runtime = Runtime(None, robot, config=config, on_record=self.io.record, on_event=self.io.event,
                               plant=plant)
        # the robot alone, for every skill without a scene; a skill with one gets a world of its
        # own at its start (`daemon_world`: built off the loop, the robot carried over into it)
        self._alone = self.runtime
        self._scene_cfg = None  # scene_view.scene_config of the world the robot is in (None: alone)
        self._old_world = None  # a world out of use, freed on a command's thread, not the loop's
        self.state = State.IDLE
        self.loaded = None  # the skill loaded but maybe not running
        self.hold_reason = ""
        self.log_path: str | None = None  # the current (or last) run's log file
        self.log_parts: list[str] = []  # every file of that run's log: the first, then continuations
        self.last_log: dict | None = None  # what closing the last log reported: {path, messages, complete, stopped}
        self._log_open = False
        self._run_ticks = 0  # ticks of the current run (status: run_ticks)
        self._log_ticks = 0  # ticks written to the current log: the tick index of a command record
        self._stop = False
        self._actions: queue.SimpleQueue = queue.SimpleQueue()
        self._retired: queue.SimpleQueue = queue.SimpleQueue()  # logs out of use, to finish off the loop
        self._closers: list[threading.Thread] = []
        self._loop_thread = threading.get_ident()
        try:
            self.checker.wait_ready()  # a daemon that serves can check a skill at once
        except BaseException:
            self.checker.close()
            self.io.close()
            raise
        # every command goes through `handle` (a subclass may wrap it: the CLI prints a line per command)
        self.desk = CommandDesk(self.handle)
        if self._gc:
            gc_guard.settle()  # what the daemon is made of is never walked by a collection again
        self.io.serve(submit=self.desk.submit)

    def _building(self):
        """`gc_guard.building` in a daemon that owns its process (with an I/O process); a no-op
        in a caller's process (tests, fast mode): its heap is not ours to freeze."""
        return gc_guard.building() if self._gc else contextlib.nullcontext()

    def _open_io(self, robot, session, zenoh, info, config, state_every, foxglove_port, frames, ros2) -> None:
        if session is not None:
            from ..io.local import LocalIO

            live = None
            if foxglove_port is not None:
                from ..io.live import FoxgloveLive

                live = FoxgloveLive(robot.name, port=foxglove_port)
            self.io = LocalIO(robot.model, robot=robot.name, session=session, info=info, verbs=VERBS,
                              state_every=state_every, live=live, on_notice=self._on_notice, frames=frames, ros2=ros2)
        else:
            from ..io.wire.session import DEFAULT_PORT, endpoint
            from ..io.ring.writer import WriterProcess, io_priority

            zenoh = dict(zenoh or {})
            if not zenoh.get("config") and not zenoh.get("listen"):
                zenoh["listen"] = endpoint(DEFAULT_PORT)
            self.io = WriterProcess(robot.name, urdf_xml=robot.source.xml, zenoh=zenoh, info=info, verbs=VERBS,
                                    state_every=state_every, foxglove_port=foxglove_port, on_notice=self._on_notice,
                                    rt_priority=io_priority(config.rt_priority), frames=frames, ros2=ros2,
                                    **self._io_supervision)

    @property
    def running(self) -> bool:
        """A skill is in the runtime (running, paused or holding)."""
        return self.state in ACTIVE

    # -- commands ------------------------------------------------------------------------
    def handle(self, verb: str, body: dict):
        """Execute one command in the caller's thread and return its result (raises a
        `MotorikError` for a refused one): `execute`. The desk runs every command through here."""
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
            self._old_world = None  # freeing a DART world takes ~1 ms: here, while the loop waits for its next tick

    def _start(self, body):
        """``start``: the run's log file is checked and reserved here, on the command's thread
        (free space, a unique name, an exclusive create); the safe point only starts it."""
        _only(body, "start")
        skill = self.loaded
        if skill is None:
            raise WireError("cmd/start: no skill loaded; send cmd/load first", code="conflict")
        log = self._new_log(skill)
        # built here, off the loop, unless this very skill object is running (its primitives are
        # in the tick's hands then: it is rebuilt at the safe point, as before, in the world it
        # runs in); a skill with a scene gets a new world, the objects as the scene declares them
        prepared = None
        if not (self.state is State.RUNNING and self.runtime.skill is skill):
            try:
                with self._building():
                    prepared = self._prepare(skill)
            except BaseException:
                self._discard(log)
                raise
        try:
            return self._at_safe_point(self._cmd_start, body, log, skill, prepared)
        except BaseException:
            self._discard(log)
            raise
        finally:
            daemon_world.discard(prepared, self.runtime)

    def _prepare(self, skill, *, reload: bool = False) -> PreparedWorld:
        """`daemon_world.prepare` of `skill` (on the command's thread): the runtime it runs in
        (the robot alone, a new world, or with `reload` the current world if it is the skill's)
        and the skill bound to it."""
        return daemon_world.prepare(skill, alone=self._alone, current=self.runtime, robot=self.robot,
                                    on_record=self.io.record, on_event=self.io.event, plant=self.plant,
                                    reuse_current=reload)

    def _on_notice(self, t: float, kind: str, message: str) -> None:
        """What the I/O layer reports, at the safe point (from ``io.supervise``): a stopped log
        holds a running skill if the policy says so."""
        if kind == "log_stopped":
            self.log_fault = message
            # a replaced I/O process logs on in a continuation file: status names the live one
            current = self.io.log_path
            if current and current != self.log_path:
                self.log_path = current
                self.log_parts.append(current)
            if self.on_log_fault == "hold" and self.state in ACTIVE:
                self.hold(f"log stopped: {message}")
        elif kind == "io_silent":
            self._warn(f"{message}; the robot holds" if self.state in ACTIVE else message)
            if self.state in ACTIVE:
                self.hold(f"I/O silent: {message}")
        elif kind == "io_back":
            self._warn(message + ("; the robot holds until `resume`" if self.state is State.HOLDING else ""))
        elif kind == "io_lost":
            self.hold(f"I/O lost: {message}")
            if self.on_io_lost == "exit":
                self._warn(f"{message}; the robot holds and the daemon stops (exit status 3): it cannot serve")
                self.exit_code = 3
                self._stop = True
            else:
                self._warn(f"{message}; the robot holds (on_io_lost=hold): it cannot be commanded any more")

    @staticmethod
    def _warn(line: str) -> None:
        """What the operator must see even with no I/O left: one line on stderr."""
        import sys

        print(f"motorik daemon: {line}", file=sys.stderr, flush=True)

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
                "log": self.log_path, "log_parts": list(self.log_parts), "log_fault": self.log_fault, "q": q.tolist(),
                "parameters": dict(getattr(self.loaded, "parameters", {}) or {}),
                "world": daemon_world.describe(rt)}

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
        # ... and only a text it accepted is built here (bounded by the same limits; no re-analysis),
        # with no garbage collection walking it (a full one stalled the tick: gc_guard)
        with self._building():
            skill, P = loads_with_problems(text, name, base_dir, path=real, roots=self.skill_dirs, analyse=False)
            P.raise_if_errors()
            # bound, validated against the robot and its core built here, on the command's
            # thread, and so is a scene's world (DART, meshes): an error replies and nothing
            # changes; the safe point only installs it. A new version of the running skill in
            # the same world is bound to that world (a hot reload)
            loaded = self.loaded
            reload = self.state in ACTIVE and loaded is not None and skill.name == loaded.name
            prepared = self._prepare(skill, reload=reload)
        skill.warnings = [w for w in warnings if w.severity == "warning"]
        # a reload into another world is a start there (`_install`): its log is reserved here too
        log = self._new_log(skill) if start or (reload and prepared.runtime is not self.runtime) else None
        try:
            result = self._at_safe_point(self._install, skill, prepared, bool(start), log)
        except BaseException:
            self._discard(log)
            raise
        finally:
            daemon_world.discard(prepared, self.runtime)  # a load without start builds its world only to check it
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

    def _install(self, skill, prepared, start: bool, log=None) -> dict:
        previous = self.state
        rt = self.runtime
        hot = self.state in ACTIVE and self.loaded is not None and skill.name == self.loaded.name
        if hot and not (prepared.runtime is rt and world_key(rt) == scene_key(getattr(skill, "scene", None))):
            # the new version's world differs (another scene, or one where there was none): not a
            # hot reload but a start in that world, from the robot's current state (a new log)
            hot, start = False, True
            if log is None:
                log = self._new_log(skill)
        if hot:
            # hot reload at the next tick: the new primitives start from the robot's current state
            # and the command blends over config.blend_time (Runtime.swap, which emits "reload");
            # a stop, start or load before that tick drops the swap (Runtime.load)
            self._discard(log)
            rt.swap(skill, prepared=prepared.prepared)
            self.loaded = skill
            self._run_ticks = 0
            self._record("load", {"skill_source": skill.source, "skill_path": str(skill.path or "")})
            return {"skill": skill.name, "robot": skill.robot, "reloaded": True, "state": str(self.state),
                    "previous": str(previous),
                    "did": f"hot reload: skill {skill.name!r} swapped in at the next tick, from the robot's current state"}
        if start and prepared.fresh:
            try:  # a world the robot stands in is refused before the running skill is stopped
                daemon_world.install(prepared, rt)
            except WireError as exc:
                self._discard(log)
                raise WireError(f"cmd/load: {exc}; skill {getattr(self.loaded, 'name', None)!r} goes on as it was "
                                f"(state {self.state})", code=exc.code) from None
        stopped = self._halt() if self.state in (*ACTIVE, State.FAULT) else None
        self.loaded = skill
        self._to(next_state(previous, "load"))
        did = f"loaded skill {skill.name!r}" + (f" (stopped {stopped!r})" if stopped else "")
        if start:
            try:
                self._cmd_start({}, log, skill, prepared)
            except MotorikError as exc:
                raise WireError(f"cmd/load: {did}, but it did not start (state {self.state}): {exc}",
                                code=getattr(exc, "code", "bad_request")) from None
            did += " and started it"
        return {"skill": skill.name, "robot": skill.robot, "reloaded": False, "state": str(self.state),
                "previous": str(previous), "did": did}

    # -- runs ------------------------------------------------------------------------------
    def _new_log(self, skill) -> Path | None:
        """Reserve the log file of a run of `skill` (free space checked, a unique name created
        empty and exclusively); None when logging is off. Not yet in use: `_use_log` starts it.

        Raises WireError (code ``storage``) when it cannot be created."""
        if not self.log_enabled:
            return None
        try:
            check_free_space(self.log_dir, self.log_min_free, field="log-dir")
            return unique_log_path(self.log_dir, self.robot.name)
        except WireError as exc:
            raise WireError(f"cmd/start: cannot open the run's log: {exc}; nothing started",
                            code=exc.code or "storage") from None

    def _use_log(self, path: Path | None, rt=None, scene=KEEP) -> None:
        """Start logging to the reserved `path` (at the safe point, before the run's first tick):
        log time = the wall clock of this start + (t - t_start), so the daemon's uptime never
        shifts a log into the future. `rt`: the runtime the run ticks in (default the current
        one); `scene`: its world for the I/O (``scene_view.scene_config``, None: the robot
        alone), so that the log gets the objects' frames, the scene update and the wrenches.
        Raises WireError (free space gone meanwhile): nothing changed."""
        self._close_log()
        if path is None:
            return
        rt = rt if rt is not None else self.runtime
        t_start = rt.sim.t
        q0, qd0 = rt.sim.state()  # the robot may be moving (a start from a running skill)
        # what a re-simulation needs besides the source: where in simulated time the run begins
        # (t_start) and its graph's time origin (t0), the skill's values changed since its load
        # (set, the last run's resets) and events posted but not yet seen
        extra = {"plant": self._plant_meta} if self._plant_meta is not None else {}
        meta = run_metadata(self.loaded, rt.config, q0, qd0, t_start=t_start, t0=rt.t0,
                            skill_state=skill_state(self.loaded), pending_events=list(rt.pending_events), **extra)
        t0_ns = time.time_ns() - int(round(t_start * 1e9))
        try:
            self.log_path = self.io.open_log(path, meta, t0_ns=t0_ns, min_free=self.log_min_free, reserved=True,
                                             profile=self.log_profile, urdf=self._urdf, distro=self.log_distro,
                                             scene=scene)
            self.log_parts = [self.log_path]
        except WireError as exc:
            raise WireError(f"cmd/start: cannot open the run's log: {exc}; nothing started",
                            code=exc.code or "storage") from None
        self._log_open = True
        self._log_ticks = 0
        self.log_fault = ""

    def _record(self, verb: str, body: dict) -> None:
        """Write what a command just applied to the running log's runtime as a ``command``
        event (`command_record`) at this safe point: it acts on the log's next tick."""
        if self._log_open:
            rt = self.runtime
            for message in command_messages(self._log_ticks, rt.sim.t, verb, body):
                rt.emit(COMMAND_KIND, message)

    def _close_log(self) -> None:
        """Take the run's log out of use (at the safe point: the following records go to no
        log); it is finished off the loop's thread (`_close_retired`: by the command that ended
        the run, or a helper thread after done)."""
        if self._log_open:
            self._log_open = False
            self._retired.put(self.io.end_log())

    def _close_retired(self) -> None:
        while True:
            try:
                handle = self._retired.get_nowait()
            except queue.Empty:
                return
            result = self.io.finish_log(handle)
            if result is not None:
                self.last_log = result

    @staticmethod
    def _discard(path: Path | None) -> None:
        """A log reserved for a run that did not start: removed (it is empty)."""
        if path is not None:
            Path(path).unlink(missing_ok=True)

    def _halt(self) -> str | None:
        """Take the skill out of the runtime (the robot idles), close the log; its name."""
        rt = self.runtime
        name = getattr(self.loaded, "name", None)
        if self.state in (*ACTIVE, State.FAULT):
            rt.emit("stop", f"skill {name!r} stopped")
        rt.load(None)
        rt.restart()  # clears a fault or a hold
        rt.paused = False
        self.hold_reason = ""
        self._close_log()
        return name

    def _cmd_start(self, body, log=None, skill=None, prepared=None):
        """At the safe point; the `log` file was reserved for `skill` beforehand (`_start`), else
        here; ``prepared``: the `PreparedWorld` of `skill`, made off the loop (None: the skill is
        bound here, to the world the robot is in, which must then be the skill's). The robot
        moves into the skill's world here (`daemon_world.install`), carried over."""
        _only(body, "start")
        if self.loaded is None:
            raise WireError("cmd/start: no skill loaded; send cmd/load first", code="conflict")
        previous = self.state
        nxt = next_state(previous, "start")
        rt = self.runtime
        # everything that can fail comes first: the robot stays as it was if any of it does
        if skill is not self.loaded:  # none prepared, or another load came in between
            self._discard(log)
            log = self._new_log(self.loaded)
            prepared = None
        if prepared is None or prepared.skill is not self.loaded:
            if world_key(rt) != scene_key(getattr(self.loaded, "scene", None)):
                self._discard(log)
                raise WireError(f"cmd/start: skill {self.loaded.name!r} needs another world than the one being "
                                "built for it (a load came in between); nothing started: send start again",
                                code="conflict")
            prepared = PreparedWorld(self.loaded, rt, rt.prepare(self.loaded), self._scene_cfg, False)
        try:
            new = daemon_world.install(prepared, rt)  # the robot placed and checked in the skill's world
            self._use_log(log, new, prepared.scene)
        except BaseException:
            self._discard(log)
            raise
        try:
            self._old_world = daemon_world.commit(new, rt)  # dropped by the command's thread (`execute`)
            self.runtime = rt = new  # serve_forever's run of the old runtime ends after this safe point
            self._scene_cfg = prepared.scene
            rt.load(self.loaded, prepared.prepared)
            rt.restart()
            rt.paused = False
        except BaseException:
            self._close_log()
            raise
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
        self._record("pause", {})
        return self._reply(previous, "nothing: already paused" if previous is State.PAUSED else
                           f"paused skill {self.loaded.name!r}: the robot holds where it is")

    def _cmd_resume(self, body):
        _only(body, "resume")
        previous = self.state
        nxt = next_state(previous, "resume")
        self.runtime.release()  # ends a hold
        self.runtime.paused = False
        self.hold_reason = ""
        self._to(nxt)
        self._record("resume", {})
        return self._reply(previous, "nothing: already running" if previous is State.RUNNING else
                           f"resumed skill {self.loaded.name!r}")

    def hold(self, reason: str) -> None:
        """Hold the robot where it is (`Runtime.hold`: the safe hold, a ``fault`` event with
        `reason`, label ``holding``; state ``holding``) for `reason`, e.g. the log stopped and
        the policy says hold. ``resume`` goes on, ``start`` restarts, ``stop`` stops.
        Thread-safe (runs at the safe point); a no-op unless a skill is running, paused or
        holding."""
        def act():
            if self.state in ACTIVE:
                self.runtime.hold(str(reason))
                if not self.hold_reason:
                    self.hold_reason = str(reason)
                self._to(next_state(self.state, "hold"))
                self._record("hold", {"reason": str(reason)})
        self._at_safe_point(act)

    def _cmd_event(self, body):
        _only(body, "event", "name")
        name = _field(body, "name", str, "event")
        if self.state not in ACTIVE:
            raise WireError(f"cmd/event: no skill is running (state {self.state}): nothing would see event {name!r}",
                            code="conflict")
        self.runtime.post_event(name)
        self._record("event", {"name": name})
        when = "at the next tick" if self.state is State.RUNNING else "when the skill resumes"
        return self._reply(self.state, f"event {name!r} goes to skill {self.loaded.name!r} {when}")

    def _cmd_set(self, body):
        if self.loaded is None:
            raise WireError("cmd/set: no skill loaded", code="conflict")
        applied, did = apply_set(self.loaded, body)
        self._record("set", applied)
        return self._reply(self.state, did)

    # -- the loop ------------------------------------------------------------------------
    def request_stop(self, *_):
        self._stop = True

    def serve_forever(self, duration: float | None = None) -> None:
        """Tick until SIGINT/SIGTERM (or for ``duration`` seconds of simulated time), then close
        the log complete and undeclare everything."""
        old = {s: signal.signal(s, self.request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            if self.plant is not None:
                self.plant.activate()  # from here on the robot expects a command every cycle
            left = duration
            while not self._stop:
                ticks, switched = self._run_once(3600.0 if left is None else left)
                if self.runtime.ended and self.plant is not None:  # the robot is lost: nothing left to drive
                    self._between()  # the fault reaches the state machine and the log
                    self.exit_code = 4
                    break
                if left is not None:
                    left -= ticks * self.runtime.config.dt
                    if not switched or left < 0.5 * self.runtime.config.dt:
                        break
        finally:
            if self.plant is not None:
                for line in self.plant.deactivate():  # before the logs close: the robot must not wait for commands
                    self._warn(line)
            for s, h in old.items():
                signal.signal(s, h)
            self.close()

    def _run_once(self, seconds: float) -> tuple[int, bool]:
        """Tick the current runtime for `seconds` of simulated time, or until a start moves the
        robot into another world (`daemon_world`: that run ends at its safe point and the next
        goes on at once with the new runtime). Returns (ticks, whether the runtime changed);
        holds no reference to the old runtime afterwards (it is freed off the loop)."""
        rt = self.runtime
        ticks = rt.run(seconds, until_done=False, should_stop=lambda: self._stop or self.runtime is not rt,
                       between_ticks=self._between)
        return ticks, self.runtime is not rt

    def _between(self):
        """The safe point after each tick: the I/O layer's notices, what the tick did to the
        state, then the commands."""
        if self._log_open:
            self._log_ticks += 1  # first: a hold from `supervise` acts on the next tick too
        self.io.supervise()  # may hold the robot (a stopped log, on_log_fault='hold')
        rt = self.runtime
        if self.state in ACTIVE:
            self._run_ticks += 1
            if rt.fault and not rt.held:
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
        """Answer what still waits, stop the checker, finish the log, stop the I/O (in the
        loop's thread: ``serve_forever`` calls it last)."""
        self.desk.close()
        self.checker.close()
        self._close_log()
        for closer in self._closers:
            closer.join()
        self._close_retired()
        self.io.close()
