"""`motorik run SKILL.yaml`: run one skill in simulation, publish on Zenoh, log to MCAP."""
from __future__ import annotations

import argparse
import time
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("skill", help="skill file (YAML)")
    p.add_argument("--fast", action="store_true", help="run as fast as possible (default: real time)")
    p.add_argument("--duration", type=float, default=None, help="seconds of simulated time (default: until the skill is done, at most 60 s)")
    p.add_argument("--log", default=None, help="MCAP log path (default: runs/<skill>-<stamp>.mcap)")
    p.add_argument("--no-log", action="store_true", help="do not write an MCAP log")
    p.add_argument("--plot", default=None, help="PNG of the run (default: next to the log)")
    p.add_argument("--metric", default="M^-2", help="Gauss metric: M^-2, M^-1, I, torque")
    p.add_argument("--dt", type=float, default=1e-3, help="tick period [s]")
    p.add_argument("--rt-priority", type=int, default=None, metavar="P",
                   help="real-time mode: run the loop under SCHED_FIFO priority P (1-99; needs root/CAP_SYS_NICE)")
    p.add_argument("--listen", default=None, help="Zenoh endpoint to listen on (default tcp/127.0.0.1:<free port>)")
    p.add_argument("--connect", default=None, help="Zenoh endpoint to connect to (e.g. a daemon or router on loopback)")
    p.add_argument("--zenoh-config", default=None, help="Zenoh json5 config file (opt-in, e.g. TLS + auth)")
    p.add_argument("--no-bus", action="store_true", help="do not open a Zenoh session")
    p.add_argument("--allow-remote", action="store_true", help="accept non-loopback --listen/--connect endpoints (opt-in)")
    p.add_argument("--state-every", type=int, default=1, help="publish/log every n-th tick's state")
    p.add_argument("--foxglove", action="store_true", help="live view: serve the channels on a Foxglove websocket on 127.0.0.1")
    p.add_argument("--foxglove-port", type=int, default=8765, help="port of the live view (default 8765)")
    p.add_argument("--quiet", action="store_true")


def run(args) -> int:
    from motorik.runtime.service.run_session import run_skill_file

    stamp = time.strftime("%Y%m%d-%H%M%S")
    log = None if args.no_log else (args.log or str(Path("runs") / f"{Path(args.skill).stem}-{stamp}.mcap"))
    summary = run_skill_file(
        args.skill, fast=args.fast, duration=args.duration, log_path=log,
        plot_path=args.plot if args.plot else (str(Path(log).with_suffix(".png")) if log else None),
        metric=args.metric, dt=args.dt, listen=args.listen, connect=args.connect, zenoh_config=args.zenoh_config,
        bus=not args.no_bus, state_every=args.state_every, progress=not args.quiet,
        foxglove_port=args.foxglove_port if args.foxglove else None, allow_remote=args.allow_remote, rt_priority=args.rt_priority,
    )
    if not args.quiet:
        for line in summary.lines():
            print(line)
    return 0 if not summary.fault else 1
