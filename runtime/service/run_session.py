"""Run one skill file end to end: robot, runtime, Zenoh bus, MCAP log, summary and plot.

This is what `motorik run` and `make demo` do; tests and `--resim` call it too.
"""
from __future__ import annotations

import contextlib
import dataclasses
from math import isfinite
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..control.errors import RuntimeSetupError
from ..io.log.metadata import plant_metadata, run_metadata
from ..io.ring.ring import DEFAULT_CAPACITY
from ..io.log.storage import MIN_FREE
from ..loop.config import RuntimeConfig
from ..learning.world_runtime import make_runtime, needs_world

LOG_FAULT_POLICIES = ("continue", "hold")


_HOLD_FOREVER = 1e9  # [s] of simulated time: "until stopped" for Runtime.run
FAST_BACKPRESSURE = 5.0  # [s] a fast run waits at most for the I/O process to make room for a record


@dataclass
class RunSummary:
    """What a run did: ticks, simulated time, final label, faults, errors, files."""

    skill: str
    robot: str
    ticks: int
    t_end: float
    label: str
    done: bool
    fault: str
    wall_s: float
    realtime: dict
    log_path: str | None
    plot_path: str | None
    endpoint: str | None
    max_errors: dict = field(default_factory=dict)
    final_errors: dict = field(default_factory=dict)
    events: list = field(default_factory=list)
    notices: list = field(default_factory=list)  # (t, kind, message) the I/O layer reported: log_stopped, log_gap
    log_result: dict | None = None  # {path, messages, records, complete, stopped}
    io: dict = field(default_factory=dict)  # pushed/dropped records, writer restarts
    plant: str = ""  # "" for DART in this process; else the real robot's address ("fr3 at 127.0.0.1")
    # how the run ended: "done" (the skill completed), "cap" (at max_duration without completing:
    # not done), "duration" (the asked --duration ran out), "stopped" (SIGINT/SIGTERM), "ended"
    # (the plant ended it: a hold that could not keep the limits)
    ended: str = "done"
    cap: float | None = None  # [s] of simulated time the run was allowed when it waited for the skill

    @property
    def not_done(self) -> str:
        """Why the skill did not complete although the run waited for it ("" if it did, or the
        run was asked for a --duration, or stopped): ``motorik run`` exits with NOT_DONE then."""
        if self.ended != "cap":
            return ""
        stalls = [m for _, kind, m in self.events if kind == "stalled"]
        why = f"no final state within the {self.cap:g} s cap (--max-duration)"
        return why + (f"; last stall: {stalls[-1]}" if stalls else "")

    @property
    def log_incomplete(self) -> str:
        """Why the log does not hold the whole run ("" when it does, or without a log)."""
        if not self.log_path:
            return ""
        r = self.log_result or {}
        if r.get("stopped"):
            return r["stopped"]
        dropped = self.io.get("dropped_records", 0)
        if dropped:
            return f"{dropped} records were dropped (the I/O process fell behind)"
        if self.io.get("writer_restarts"):
            return f"the I/O process died {self.io['writer_restarts']} time(s); the log continues in .cont files"
        if not r.get("complete", True):
            return "the log was not closed complete"
        return ""

    def lines(self) -> list[str]:
        out = [f"skill {self.skill!r} on {self.robot}: {self.ticks} ticks, {self.t_end:.3f} s simulated in {self.wall_s:.2f} s wall "
               f"({self.t_end / max(self.wall_s, 1e-9):.1f}x real time)",
               f"final state: {self.label}{' (done)' if self.done else ''}"
               f"{'; not done: ' + self.not_done if self.not_done else ''}{'; FAULT: ' + self.fault if self.fault else ''}"]
        out += [f"stalled: {m}" for _, kind, m in self.events if kind == "stalled"][:5]
        if self.final_errors:
            out.append("final tracking errors: " + ", ".join(f"{k} {v:.2e}" for k, v in self.final_errors.items()))
        if self.plant:
            out.insert(1, f"real robot: {self.plant}")
        if self.realtime.get("ticks"):
            rt = self.realtime
            what = "missed robot cycles" if self.plant else "overruns"
            out.append(f"real time: {rt['overruns']} {what} in {rt['ticks']} ticks, worst {rt['worst_overrun_s'] * 1e3:.3f} ms, "
                       f"p99 jitter {rt['p99_jitter_s'] * 1e6:.1f} us")
        if self.endpoint:
            out.append(f"published on {self.endpoint} (motorik/{self.robot}/state, events, tf)")
        if self.io.get("writer"):
            io = self.io
            out.append(f"I/O process: {io['records']} records pushed, {io['dropped_records']} dropped, "
                       f"{io['writer_restarts']} restarts")
        if self.log_path:
            r = self.log_result or {}
            count = f" ({r['records']} records)" if r.get("records") is not None else ""
            out.append(f"log: {self.log_path}{count}")
            if self.log_incomplete:
                out.append(f"LOG INCOMPLETE: {self.log_incomplete}")
        if self.plot_path:
            out.append(f"plot: {self.plot_path}")
        return out


class _Trace:
    """Decimated copy of the records (every ``every``-th tick), for the plot and the summary."""

    def __init__(self, model, frame: str, every: int = 10):
        self.model, self.frame = model, frame
        self.every, self.n = every, 0
        self.t, self.q, self.labels = [], [], []
        self.errors: dict[str, list] = {}
        self.max_errors: dict[str, float] = {}
        self.last = None

    def __call__(self, r):
        self.last = r
        worst = self.max_errors
        for k, v in r.errors.items():  # every tick: math.isfinite, not numpy's ufunc on a scalar
            if isfinite(v) and not v <= worst.get(k, -1.0):
                worst[k] = v
        if self.n % self.every == 0:
            i = len(self.t)
            self.t.append(r.t)
            self.q.append(r.q.copy())
            self.labels.append(r.label)
            for k, v in r.errors.items():
                self.errors.setdefault(k, [np.nan] * i)
            for k, series in self.errors.items():
                series.extend([np.nan] * (i - len(series)))
                series.append(r.errors.get(k, np.nan))
        self.n += 1

    @property
    def hand(self) -> list:
        """The frame's position (3,) [m] at each kept record (NaN where q is not finite): made
        when the plot asks, not in the tick's callback."""
        return [self.model.frame_position(q, self.frame) if np.isfinite(q).all() else np.full(3, np.nan)
                for q in self.q]


def plot_run(trace: _Trace, path: str, title: str, joint_names) -> None:
    """Joints, per-primitive tracking errors, and the end-effector path, in one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array(trace.t)
    q = np.array(trace.q)
    hand = np.array(trace.hand)
    fig = plt.figure(figsize=(12, 7))
    a1 = fig.add_subplot(2, 2, 1)
    a2 = fig.add_subplot(2, 2, 3, sharex=a1)
    a3 = fig.add_subplot(2, 2, 2)
    a4 = fig.add_subplot(2, 2, 4)
    for j in range(q.shape[1]):
        a1.plot(t, q[:, j], label=joint_names[j])
    a1.set_ylabel("q [rad]")
    a1.legend(fontsize=6, ncol=4)
    for name, series in trace.errors.items():
        a2.semilogy(t[: len(series)], np.asarray(series) + 1e-12, label=name)
    a2.set_ylabel("tracking error [m | rad]")
    a2.set_xlabel("t [s]")
    a2.legend(fontsize=7)
    for i in range(1, len(trace.labels)):
        if trace.labels[i] != trace.labels[i - 1]:
            for a in (a1, a2):
                a.axvline(t[i], color="0.75", lw=0.8)
            a1.annotate(trace.labels[i], (t[i], 1.0), xycoords=("data", "axes fraction"), fontsize=7, rotation=90,
                        va="top", ha="right")
    for ax, (i, j), names in ((a3, (1, 2), "yz"), (a4, (0, 2), "xz")):
        ax.plot(hand[:, i], hand[:, j], lw=1.5)
        ax.plot(hand[0, i], hand[0, j], "go", label="start")
        ax.plot(hand[-1, i], hand[-1, j], "rs", label="end")
        ax.set_xlabel(f"{names[0]} [m]")
        ax.set_ylabel(f"{names[1]} [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"{trace.frame} path, {names}-plane", fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_skill_file(skill_path: str, *, fast: bool = True, duration: float | None = None, log_path: str | None = None,
                   plot_path: str | None = None, metric="M^-2", dt: float = 1e-3, listen: str | None = None,
                   connect: str | None = None, zenoh_config: str | None = None, bus: bool = True,
                   state_every: int = 1, progress: bool = False, max_duration: float = 60.0, skill=None,
                   q0=None, foxglove_port: int | None = None, allow_remote: bool = False,
                   rt_priority: int | None = None, insecure: bool = False, log_min_free: int = MIN_FREE,
                   on_log_fault: str = "continue", io_process: bool | None = None,
                   ring_bytes: int = DEFAULT_CAPACITY, reserved_log: bool = False,
                   keep_open: bool = False, ros2: dict | None = None, log_profile: str = "motorik",
                   ros2_distro: str | None = None, robot_ip: str | None = None, loss_cycles: int | None = None,
                   wait_for_subscribers: int = 0, spin_margin: float | None = None) -> RunSummary:
    """Load ``skill_path`` and run it on its robot. See `motorik run --help` for the options.

    Real time (``fast=False``) publishes and logs from the I/O process (``io.writer``): the
    tick only pushes its record into a ring. Fast mode does the same when it publishes or
    logs (the tick waits for room rather than drop a record) and runs with no I/O at all
    (``io.local`` with nothing to encode) when it does neither; a skill with a scene
    publishes and logs in this process (``io.local``); `io_process` overrides the choice. `log_min_free` [B]: the log is
    refused before the start, and stopped while running, below this free space;
    `on_log_fault`: ``"continue"`` (the run goes on when the log stops) or ``"hold"`` (the
    robot goes to the safe hold with a fault). The log never overwrites a file (`reserved_log`:
    `log_path` is an empty file this run reserved, e.g. by ``storage.unique_log_path``).
    SIGINT/SIGTERM end the run early and still close the log complete. ``keep_open``: when
    the skill has ended, the robot goes on holding in real time (its final primitives at
    their goals), publishing and logging as before, until SIGINT/SIGTERM, so that a viewer
    can still connect to the bus or the live view. ``ros2``: mirror joint states and link poses
    for ROS 2 on the bus (``io.ros2_mirror.ros2_options()``: ``{"domain_id", "distro", "router"}``; the
    robot's URDF goes on ``/robot_description``); `log_profile`:
    ``"motorik"`` (JSON) or ``"ros2"`` (CDR channels that ROS 2 tools read; ``io.mcap_log``);
    ``ros2_distro``: the distro whose rosbag2 a ``ros2`` log is written like (default: the
    mirror's, else ``jazzy``).
    ``robot_ip``: drive the real robot at this address instead of DART (the catalogue's real
    plant, ``robots/plant.py``; the FR3 through pylibfranka): always real time, paced by the
    robot; it starts where it stands; a fault of the robot or a lost connection ends the run
    with a ``fault`` event (``loss_cycles``: robot cycles without a state that mean lost). The
    log's metadata says it was a real-robot run (``plant``).
    ``wait_for_subscribers``: before the first tick, wait until that many other Zenoh sessions
    subscribe to a key under ``motorik/<robot>/`` on this run's listener (so that a late
    ``motorik echo`` sees the start and the first transitions); SIGINT/SIGTERM end the wait.
    """
    from motorik.robots import load_robot
    from motorik.tasks import load_skill

    if on_log_fault not in LOG_FAULT_POLICIES:
        raise RuntimeSetupError(f"on_log_fault: {on_log_fault!r}; expected one of {', '.join(LOG_FAULT_POLICIES)}")
    from ..io.log.mcap_log import check_profile

    check_profile(log_profile)
    from ..io.ros2.mirror import log_distro as _log_distro

    log_distro = _log_distro(ros2, ros2_distro)
    if ros2 is not None and not bus:
        raise RuntimeSetupError("--ros2: the ROS 2 mirror publishes on the Zenoh bus; it cannot go with --no-bus")
    if isinstance(wait_for_subscribers, bool) or not isinstance(wait_for_subscribers, int) or wait_for_subscribers < 0:
        raise RuntimeSetupError(f"--wait-for-subscribers: {wait_for_subscribers!r}; expected a count >= 0")
    if wait_for_subscribers and not bus:
        raise RuntimeSetupError("--wait-for-subscribers: the subscribers come over the Zenoh bus; it cannot go with --no-bus")
    if wait_for_subscribers and (connect or zenoh_config) and not listen:
        raise RuntimeSetupError("--wait-for-subscribers counts the subscribers of the run's own listener: give --listen "
                                "(with --connect or --zenoh-config it has none it knows of)")
    skill = skill if skill is not None else load_skill(skill_path)
    robot = load_robot(skill.robot)
    plant = None
    if robot_ip is not None:
        if fast:
            raise RuntimeSetupError("--robot-ip: a real robot runs in real time, paced by the robot; drop --fast",
                                    field="--fast")
        if needs_world(skill):
            raise RuntimeSetupError(f"{skill.path or skill.name}: a skill with a scene or force primitives runs in the simulated world only; "
                                    "the real robot's world is not modelled (--robot-ip)", field="--robot-ip")
        options = {} if loss_cycles is None else {"loss_cycles": loss_cycles}
        plant = robot.plant(dt, address=robot_ip, **options)
    from .robot_view import pose_frames, robot_urdf

    frames = pose_frames(robot, skill)
    if ros2 is not None:
        ros2 = dict(ros2, robot_description=robot_urdf(robot))  # latched on /robot_description
    config = RuntimeConfig(dt=dt, metric=metric, realtime=not fast, rt_priority=rt_priority,
                           **({} if spin_margin is None else {"spin_margin": spin_margin}))
    # whatever is published or logged leaves through the ring and the I/O process, in fast mode
    # too (waiting for room instead of dropping: `backpressure`), so that encoding and the disk
    # cost the tick's process a pack and a push; a skill with a scene sends its world the same
    # way (the records carry objects and wrenches; the I/O process has the scene's sink). A fast
    # run that publishes and logs nothing gets LocalIO, whose sink then encodes nothing.
    has_scene = getattr(skill, "scene", None) is not None
    wanted = bool(log_path) or bus or foxglove_port is not None
    use_process = (not fast or wanted) if io_process is None else bool(io_process)
    scene_parts = None
    if has_scene:
        from ..control.scene_binding import robot_scene

        scene_parts = robot_scene(skill.scene)  # (objects, sensors) in the simulation's order
    endpoint_used = None
    stack = contextlib.ExitStack()
    notices: list = []
    holder: dict = {}

    def on_notice(t, kind, message):
        notices.append((t, kind, message))
        if progress or kind == "log_stopped":
            print(f"motorik run: [{kind}] {message}", file=sys.stderr, flush=True)
        rt = holder.get("rt")
        if kind == "log_stopped" and on_log_fault == "hold" and rt is not None:
            rt.hold(f"log stopped: {message}")

    try:
        if plant is not None:
            plant.configure()  # connect and read where the robot stands (a PlantFault names the address)
            stack.callback(plant.deactivate)  # last in, first out: the robot is let go before the I/O closes
            q0 = plant.state()[0]
        runtime_q0 = np.asarray(q0 if q0 is not None else robot.model.q_rest, dtype=float)
        info = {"skill": skill.name, "dof": robot.model.nv, "joint_names": robot.model.joint_names,
                "locked_joints": list(robot.source.locked_joints)}
        if bus:
            from ..io.wire.session import endpoint, free_port

            endpoint_used = listen or (None if (connect or zenoh_config) else endpoint(free_port()))
        t0_ns = time.time_ns()
        if log_path:
            from ..io.log.storage import check_free_space, reserve_log_path

            check_free_space(log_path, log_min_free, field="--log")
            if not reserved_log:
                reserve_log_path(log_path, field="--log")
        if use_process:
            from ..io.scene_view import scene_config
            from ..io.ring.writer import WriterProcess, io_priority

            zenoh_opts = ({"config": zenoh_config, "listen": endpoint_used, "connect": connect,
                           "allow_remote": allow_remote, "insecure": insecure,
                           "admin_space": bool(wait_for_subscribers)} if bus else None)
            io = WriterProcess(robot.name, urdf_xml=robot.source.xml, zenoh=zenoh_opts, info=info, state_every=state_every,
                               foxglove_port=foxglove_port, live_t0_ns=t0_ns, on_notice=on_notice, capacity=ring_bytes,
                               rt_priority=io_priority(rt_priority), frames=frames, ros2=ros2,
                               backpressure=FAST_BACKPRESSURE if fast else 0.0,
                               scene=scene_config(*scene_parts) if scene_parts is not None else None)
        else:
            from ..io.local import LocalIO

            session = None
            if bus:
                from ..io.wire.session import open_session

                config_z = zenoh_config
                if wait_for_subscribers:  # read only: the wait below counts the subscribers there
                    from ..io.log.replay import enable_admin_space
                    from ..io.wire.session import session_config

                    config_z = enable_admin_space(session_config(zenoh_config, listen=endpoint_used, connect=connect,
                                                                 allow_remote=allow_remote, insecure=insecure))
                session = open_session(config_z, listen=endpoint_used, connect=connect, allow_remote=allow_remote,
                                       insecure=insecure)
                stack.callback(session.close)
            live = None
            if foxglove_port is not None:
                from ..io.live import FoxgloveLive

                live = FoxgloveLive(robot.name, port=foxglove_port, t0_ns=t0_ns)
            io = LocalIO(robot.model, robot=robot.name, session=session, info=info, state_every=state_every, live=live,
                         on_notice=on_notice, frames=frames, ros2=ros2)
        io_stats: dict = {}
        stack.callback(lambda: io_stats.update(io.close()))
        if io.info.get("live_url"):
            print(f"live view: {io.info['live_url']}", flush=True)
        if log_path:
            extra = {"plant": plant_metadata(plant, robot_ip)} if plant is not None else {}
            io.open_log(log_path, run_metadata(skill, config, runtime_q0, **extra), t0_ns=t0_ns, min_free=log_min_free,
                        reserved=True, profile=log_profile, urdf=robot_urdf(robot), distro=log_distro)
        trace = _Trace(robot.model, robot.end_effector)
        events: list = []
        record_to_io = io.record
        # in-process I/O: the world's objects' frames on tf, their shapes as a scene update, the
        # sensors' wrenches on their channels (runtime/io/scene_view.py)
        scene = None
        if scene_parts is not None and not use_process:  # the I/O process has its own
            from ..io.scene_view import SceneSink

            scene = SceneSink(scene_parts[0], robot.name, bus=getattr(io, "bus", None), logger=getattr(io, "log", None),
                              live=getattr(io, "live", None), sensors=scene_parts[1])

        def on_record(r):
            record_to_io(r)
            trace(r)
            if scene is not None:
                scene(r)

        def on_event(t, kind, message):
            events.append((t, kind, message))
            io.event(t, kind, message)

        # a skill with a scene gets its world (objects, contact, sensors, pressing primitives)
        rt = make_runtime(skill, robot, config=config, q0=runtime_q0, on_record=on_record, on_event=on_event,
                          **({"plant": plant} if plant is not None else {}))
        holder["rt"] = rt
        if not use_process and io.sink.idle and hasattr(rt, "world_records"):
            rt.world_records = False  # nothing publishes or logs the world: its records need not carry it
        stop = {"flag": False}

        def request_stop(*_):
            stop["flag"] = True

        old = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
        old[signal.SIGXFSZ] = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # past a file-size limit: EFBIG, not death
        stack.callback(lambda: [signal.signal(s, h) for s, h in old.items()])
        if wait_for_subscribers:
            _wait_for_subscribers(wait_for_subscribers, robot.name, endpoint_used, lambda: stop["flag"])
        if plant is not None:
            plant.activate()  # from here on the robot expects a command every cycle
        w0 = time.perf_counter()
        ticks = rt.run(duration if duration is not None else max_duration, until_done=duration is None,
                       progress=progress, should_stop=lambda: stop["flag"], between_ticks=io.supervise)
        if keep_open and not stop["flag"] and not rt.ended:
            where = [f"live view {io.info['live_url']}"] if io.info.get("live_url") else []
            where += [f"bus {endpoint_used}"] if endpoint_used else []
            print(f"skill {'done' if rt.skill_done else 'ended'} at t={rt.sim.t:.3f} s; holding in real time"
                  + (f" ({', '.join(where)})" if where else "") + "; Ctrl-C to end", flush=True)
            rt.config = dataclasses.replace(rt.config, realtime=True)  # holding is paced, even after a fast run
            ticks += rt.run(_HOLD_FOREVER, until_done=False, should_stop=lambda: stop["flag"],
                            between_ticks=io.supervise)
        wall = time.perf_counter() - w0
        if plant is not None:
            for line in plant.deactivate():  # at once: the robot must not wait for commands while the log closes
                notices.append((rt.sim.t, "plant_end", line))
        if rt.skill_done:
            ended = "done"
        elif stop["flag"]:
            ended = "stopped"
        elif rt.ended:
            ended = "ended"
        else:
            ended = "duration" if duration is not None else "cap"
        log_result = io.close_log()
        io.check()  # notices of the last ticks
        last = trace.last
        summary = RunSummary(skill.name, robot.name, ticks, rt.sim.t, last.label if last else "", bool(last and last.done),
                             rt.fault, wall, rt.realtime.as_dict(), log_path, None, endpoint_used,
                             trace.max_errors, dict(last.errors) if last else {}, sorted(events + notices, key=lambda e: e[0]))
        summary.log_result = log_result
        summary.notices = notices
        if plant is not None:
            summary.plant = f"{robot.name} at {robot_ip} ({type(plant).__name__})"
        summary.ended, summary.cap = ended, (None if duration is not None else max_duration)
        if plot_path and trace.t:
            try:
                plot_run(trace, plot_path, f"motorik run {skill_path}" + (" --fast" if fast else ""), robot.model.joint_names)
                summary.plot_path = plot_path
            except OSError as exc:  # a full disk costs the plot, not the run's summary
                print(f"motorik run: plot {plot_path} not written ({exc.strerror})", file=sys.stderr)
    finally:
        stack.close()
    summary.io = io_stats
    return summary


def _wait_for_subscribers(n: int, robot: str, listen: str, stopped, poll: float = 0.1) -> None:
    """Block until `n` other sessions subscribe to a key under ``motorik/<robot>/`` on the
    run's listener `listen` (whose admin space is readable), or `stopped()` says so. A probe
    session connects there and reads the subscriptions that listener's session was told of."""
    from ..io.log.replay import admin_subscribers
    from ..io.wire.session import open_session

    print(f"waiting for {n} subscriber(s) on {listen} (motorik/{robot}/state, events, tf); "
          f"e.g. motorik echo motorik/{robot}/events --connect {listen}", flush=True)
    with open_session(connect=listen) as probe:
        while not stopped():
            found = admin_subscribers(probe, [f"motorik/{robot}/**"], "*", timeout=1.0)
            if found is not None and len(found) >= n:
                print(f"{len(found)} subscriber(s): starting", flush=True)
                return
            time.sleep(poll)
