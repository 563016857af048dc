"""`motorik run SKILL.yaml`: run one skill in simulation, publish on Zenoh, log to MCAP.

The progress bar shows only when stderr is a terminal. ``--keep-open`` keeps the run up after
the skill ends (the robot holding in real time, the bus, the ``--foxglove`` live view and the
log going on) until Ctrl-C, so that a viewer can connect after a fast run.

Without ``--duration`` the run waits for the skill to complete, at most ``--max-duration``
seconds of simulated time (60): a skill that reaches no final state by then is *not done*
(said in the summary, with the last ``stalled`` event if a primitive stopped short of its
goal) and the exit status is 4 (`motorik.runtime.cli.NOT_DONE`; the table is in ``--help``).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from motorik.runtime.cli.ros2_args import add_ros2_arguments
from motorik.runtime.cli.shipped import skill_path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("skill", type=skill_path, help="skill file (YAML) or a shipped skill's name (reach, tball, ...)")
    p.add_argument("--fast", action="store_true", help="run as fast as possible (default: real time)")
    p.add_argument("--duration", type=float, default=None,
                   help="run exactly this many seconds of simulated time, done or not (exit 0 either way)")
    p.add_argument("--max-duration", type=float, default=60.0, metavar="S",
                   help="without --duration: wait at most S seconds of simulated time for the skill to complete; "
                        "past it the run ends 'not done', exit 4 (default 60)")
    p.add_argument("--log", default=None, help="MCAP log path, never overwritten (default: runs/<skill>-<stamp>-<run id>.mcap)")
    p.add_argument("--no-log", action="store_true", help="do not write an MCAP log")
    p.add_argument("--log-min-free", type=float, default=32.0, metavar="MIB",
                   help="free disk space [MiB] a log needs: refused below it at the start, stopped below it while running (default 32)")
    p.add_argument("--on-log-fault", choices=("continue", "hold"), default="continue",
                   help="when the log stops (disk full or failing): the run goes on (default) or the robot holds with a fault")
    p.add_argument("--plot", default=None, help="PNG of the run (default: next to the log)")
    p.add_argument("--no-plot", action="store_true", help="do not write the PNG")
    p.add_argument("--metric", default="M^-2", help="Gauss metric: M^-2, M^-1, I, torque")
    p.add_argument("--dt", type=float, default=1e-3, help="tick period [s]")
    p.add_argument("--rt-priority", type=int, default=None, metavar="P",
                   help="real-time mode: run the loop under SCHED_FIFO priority P (1-99; needs root/CAP_SYS_NICE)")
    p.add_argument("--spin-margin", type=float, default=None, metavar="S",
                   help="real-time mode: sleep until S seconds before each tick is due, then spin (default 0.0002; "
                        "a period or more spins all the time: a core of its own, warm, for contact skills on a VM)")
    p.add_argument("--listen", default=None, help="Zenoh endpoint to listen on (default tcp/127.0.0.1:<free port>)")
    p.add_argument("--connect", default=None, help="Zenoh endpoint to connect to (e.g. a daemon or router on loopback)")
    p.add_argument("--zenoh-config", default=None, help="Zenoh json5 config file (opt-in, e.g. TLS + auth)")
    p.add_argument("--no-bus", action="store_true", help="do not open a Zenoh session")
    p.add_argument("--allow-remote", action="store_true", help="accept non-loopback --listen/--connect endpoints (opt-in)")
    p.add_argument("--insecure", action="store_true",
                   help="accept a non-loopback listener without TLS + user/password (prints a warning; shown in info)")
    p.add_argument("--state-every", type=int, default=1, help="publish/log every n-th tick's state")
    p.add_argument("--foxglove", action="store_true", help="live view: serve the channels on a Foxglove websocket on 127.0.0.1")
    p.add_argument("--foxglove-port", type=int, default=8765, help="port of the live view (default 8765)")
    add_ros2_arguments(p)
    p.add_argument("--log-profile", default="motorik", metavar="PROFILE",
                   help="MCAP log profile: motorik (JSON channels, default) or ros2 (ROS 2 CDR channels: /joint_states, "
                        "/tf, /rosout, /robot_description; what ros2 bag and Foxglove's ROS readers read)")
    p.add_argument("--keep-open", action="store_true",
                   help="when the skill ends, go on holding in real time (bus, live view and log stay up) until Ctrl-C")
    p.add_argument("--robot-ip", default=None, metavar="ADDRESS",
                   help="drive the real robot at ADDRESS instead of the simulation (the FR3 through pylibfranka: "
                        "pip install motorik[franka]; franky-sim serves a simulated one at 127.0.0.1); real time, "
                        "paced by the robot, starting where it stands")
    p.add_argument("--robot-loss-cycles", type=int, default=None, metavar="N",
                   help="with --robot-ip: robot cycles without a state that mean the robot is lost (default 8; a franky-sim "
                        "on a loaded machine can fall silent for longer)")
    p.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                   help="before the first tick, wait until N other Zenoh sessions subscribe to motorik/<robot>/... on "
                        "this run's listener (printed), so that a late `motorik echo` sees the start and every transition")
    p.add_argument("--quiet", action="store_true")


def run(args) -> int:
    from motorik.runtime.io.log.mcap_log import check_profile
    from .ros2_args import ros2_from_args
    from motorik.runtime.io.log.storage import unique_log_path
    from motorik.runtime.service.run_session import run_skill_file

    check_profile(args.log_profile)  # before a log name is reserved
    ros2 = ros2_from_args(args)

    log = None
    if not args.no_log:
        log = args.log or str(unique_log_path("runs", Path(args.skill).stem))
    plot = None if args.no_plot else (args.plot if args.plot else (str(Path(log).with_suffix(".png")) if log else None))
    if args.insecure:
        print("motorik run: --insecure: a non-loopback listener accepts unauthenticated peers", file=sys.stderr, flush=True)
    if not args.max_duration > 0:
        from motorik.runtime.control.errors import RuntimeSetupError

        raise RuntimeSetupError(f"--max-duration: expected a positive number of seconds, got {args.max_duration}")
    summary = run_skill_file(
        args.skill, fast=args.fast, duration=args.duration, max_duration=args.max_duration, log_path=log, plot_path=plot,
        metric=args.metric, dt=args.dt, listen=args.listen, connect=args.connect, zenoh_config=args.zenoh_config,
        # a progress bar only on a terminal: in a pipe or a file its carriage returns run into the summary
        bus=not args.no_bus, state_every=args.state_every, progress=not args.quiet and sys.stderr.isatty(),
        foxglove_port=args.foxglove_port if args.foxglove else None, allow_remote=args.allow_remote, rt_priority=args.rt_priority,
        spin_margin=args.spin_margin,
        insecure=args.insecure, log_min_free=int(args.log_min_free * 2**20), on_log_fault=args.on_log_fault,
        reserved_log=log is not None and args.log is None,
        keep_open=args.keep_open, ros2=ros2, log_profile=args.log_profile, ros2_distro=args.ros2_distro,
        robot_ip=args.robot_ip, loss_cycles=args.robot_loss_cycles,
        wait_for_subscribers=args.wait_for_subscribers,
    )
    if not args.quiet:
        for line in summary.lines():
            print(line)
    if summary.log_incomplete:
        print(f"motorik run: the log {log} is incomplete: {summary.log_incomplete}", file=sys.stderr)
    from motorik.runtime.cli import FAILED, NOT_DONE, OK

    if summary.fault or summary.log_incomplete:
        return FAILED
    if summary.not_done:
        if args.quiet:  # else the summary said it
            print(f"motorik run: not done: {summary.not_done}", file=sys.stderr)
        return NOT_DONE
    return OK
