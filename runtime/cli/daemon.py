"""`motorik daemon`: one robot ticking in real time, commanded over Zenoh on loopback."""
from __future__ import annotations

import argparse
import sys


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", default="panda", help="catalogue name or URDF path (default panda)")
    p.add_argument("--listen", default=None, help="endpoint (default tcp/127.0.0.1:7447)")
    p.add_argument("--zenoh-config", default=None, help="Zenoh json5 config (opt-in: TLS, auth, ACL)")
    p.add_argument("--allow-remote", action="store_true", help="accept a non-loopback --listen endpoint (opt-in; prefer a config with TLS + auth)")
    p.add_argument("--skills", action="append", default=None, help="allowed skill directory (repeatable; default ./skills)")
    p.add_argument("--log-dir", default="runs", help="where each run's MCAP log goes")
    p.add_argument("--no-log", action="store_true")
    p.add_argument("--fast", action="store_true", help="do not pace ticks to the wall clock (tests)")
    p.add_argument("--dt", type=float, default=1e-3)
    p.add_argument("--rt-priority", type=int, default=None, metavar="P",
                   help="run the loop under SCHED_FIFO priority P (1-99; needs root/CAP_SYS_NICE)")
    p.add_argument("--metric", default="M^-2")
    p.add_argument("--state-every", type=int, default=1)
    p.add_argument("--foxglove", action="store_true", help="live view on a Foxglove websocket on 127.0.0.1")
    p.add_argument("--foxglove-port", type=int, default=8765)
    p.add_argument("--duration", type=float, default=None, help="stop after this much simulated time [s]")


def run(args) -> int:
    from motorik.robots import load_robot
    from motorik.runtime.io import DEFAULT_PORT, endpoint, open_session
    from motorik.runtime.service.daemon import Daemon
    from motorik.runtime.loop.tick import RuntimeConfig

    robot = load_robot(args.robot)
    listen = args.listen or (None if args.zenoh_config else endpoint(DEFAULT_PORT))
    session = open_session(args.zenoh_config, listen=listen, allow_remote=args.allow_remote)
    try:
        eps = [str(x) for x in session.info.locators()] if hasattr(session.info, "locators") else []
    except Exception:  # noqa: BLE001 - only for the banner
        eps = []
    print(f"listening on {listen or (eps[0] if eps else 'the configured endpoints')}", flush=True)
    daemon = Daemon(robot, session, skill_dirs=args.skills or ["skills"], log_dir=args.log_dir, log=not args.no_log,
                    config=RuntimeConfig(dt=args.dt, metric=args.metric, realtime=not args.fast, rt_priority=args.rt_priority),
                    state_every=args.state_every, foxglove_port=args.foxglove_port if args.foxglove else None)
    try:
        daemon.serve_forever(args.duration)
    finally:
        session.close()
    print("daemon stopped", file=sys.stderr, flush=True)
    return 0
