"""`motorik daemon`: one robot ticking in real time, commanded over Zenoh on loopback.

Prints ``listening on <endpoint>`` first, then one line per command as it is answered::

    14:02:07.512 load {"path": "reach.yaml", "start": true} -> ok (41.2 ms)
    14:02:09.003 set {"primitive": "rech", ...} -> error invalid: cmd/set: field 'primitive': ...

(long strings in a body, e.g. a skill's YAML text, are shortened); ``--quiet`` prints none.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import sys
import threading
import time

from .ros2_args import add_ros2_arguments

_PRINT = threading.Lock()  # commands are answered on Zenoh threads: one line at a time
# what a client's text must not do to the operator's terminal: C0/C1 controls (ESC[2J clears
# it), DEL, and the bidirectional overrides that reorder what is shown
_CONTROL = re.compile("[\x00-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]")


def printable(text: str) -> str:
    """`text` with every control character escaped (``\\x1b``, ``\\u202e``): safe to print."""
    return _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}" if ord(m.group()) < 0x100 else f"\\u{ord(m.group()):04x}",
                        text)


def _short(body) -> str:
    """The body as one short JSON line (strings over 40 characters shortened)."""
    def cut(v):
        if isinstance(v, str) and len(v) > 40:
            return f"{v[:30]}... ({len(v)} chars)"
        if isinstance(v, dict):
            return {k: cut(x) for k, x in v.items()}
        if isinstance(v, list):
            return [cut(x) for x in v[:8]] + (["..."] if len(v) > 8 else [])
        return v
    text = json.dumps(cut(body), separators=(", ", ": "), default=str)
    return text if len(text) <= 160 else text[:157] + "..."


def command_line(verb: str, body, outcome: str, seconds: float) -> str:
    """``HH:MM:SS.mmm <verb> <body> -> <outcome> (<ms> ms)``: what the daemon prints per command."""
    now = time.time()
    stamp = time.strftime("%H:%M:%S", time.localtime(now)) + f".{int(now % 1 * 1000):03d}"
    return printable(f"{stamp} {verb} {_short(body)} -> {outcome} ({seconds * 1e3:.1f} ms)")


def _printing(cls):
    """A `Daemon` subclass whose ``handle`` prints one line per command (the reply is unchanged)."""
    from motorik.errors import MotorikError

    class PrintingDaemon(cls):
        def handle(self, verb, body):
            t0 = time.perf_counter()
            try:
                result = super().handle(verb, body)
            except MotorikError as exc:
                code = getattr(exc, "code", "") or type(exc).__name__
                self._say(command_line(verb, body, f"error {code}: {str(exc).splitlines()[0]}", time.perf_counter() - t0))
                raise
            except BaseException as exc:
                self._say(command_line(verb, body, f"internal error {type(exc).__name__}", time.perf_counter() - t0))
                raise
            self._say(command_line(verb, body, "ok", time.perf_counter() - t0))
            return result

        @staticmethod
        def _say(line: str) -> None:
            with _PRINT:
                print(line, flush=True)

    return PrintingDaemon


def default_skill_dirs() -> list[str]:
    """``./skills`` when it is a folder (a checkout, a user's project), else the shipped skills'
    folder (a fresh install run from anywhere serves ``reach.yaml`` as `motorik run reach` runs it)."""
    from .shipped import shipped_dir

    if os.path.isdir("skills"):
        return ["skills"]
    shipped = shipped_dir()
    return [str(shipped)] if shipped is not None else ["skills"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", default="panda", help="catalogue name or URDF path (default panda)")
    p.add_argument("--listen", default=None, help="endpoint (default tcp/127.0.0.1:7447)")
    p.add_argument("--zenoh-config", default=None, help="Zenoh json5 config (opt-in: TLS, auth, ACL)")
    p.add_argument("--allow-remote", action="store_true", help="accept a non-loopback --listen endpoint (opt-in; prefer a config with TLS + auth)")
    p.add_argument("--insecure", action="store_true",
                   help="accept a non-loopback listener without TLS + user/password authentication (warns at start and in info)")
    p.add_argument("--skills", action="append", default=None, help="allowed skill directory (repeatable; default ./skills, or the shipped skills "
                        "where there is no ./skills)")
    p.add_argument("--log-dir", default="runs", help="where each run's MCAP log goes")
    p.add_argument("--no-log", action="store_true")
    p.add_argument("--log-min-free", type=float, default=32.0, metavar="MIB",
                   help="free disk space [MiB] a run's log needs: start refused below it, log stopped below it (default 32)")
    p.add_argument("--on-log-fault", choices=("continue", "hold"), default="continue",
                   help="when a log stops (disk full or failing): the robot goes on (default) or holds with a fault")
    p.add_argument("--io-restarts", type=int, default=3, metavar="N",
                   help="I/O process deaths replaced within a minute; past that the robot holds and the daemon exits "
                        "with status 3 (default 3)")
    p.add_argument("--io-silence", type=float, default=1.0, metavar="S",
                   help="seconds without a heartbeat from the I/O process (stopped, stuck) before a running skill "
                        "holds; 0: never (default 1)")
    p.add_argument("--on-io-lost", choices=("exit", "hold"), default="exit",
                   help="past the restart budget: hold the robot and exit 3 (default), or hold and stay up")
    p.add_argument("--fast", action="store_true", help="do not pace ticks to the wall clock (tests)")
    p.add_argument("--dt", type=float, default=1e-3)
    p.add_argument("--rt-priority", type=int, default=None, metavar="P",
                   help="run the loop under SCHED_FIFO priority P (1-99; needs root/CAP_SYS_NICE)")
    p.add_argument("--spin-margin", type=float, default=None, metavar="S",
                   help="sleep until S seconds before each tick is due, then spin (default 0.0002; a period or more "
                        "spins all the time: a core of its own, warm, for contact skills on a VM)")
    p.add_argument("--metric", default="M^-2")
    p.add_argument("--state-every", type=int, default=1)
    p.add_argument("--foxglove", action="store_true", help="live view on a Foxglove websocket on 127.0.0.1")
    p.add_argument("--foxglove-port", type=int, default=8765)
    add_ros2_arguments(p)
    p.add_argument("--log-profile", default="motorik", metavar="PROFILE", help="MCAP log profile: motorik (JSON) or ros2 (CDR)")
    p.add_argument("--duration", type=float, default=None, help="stop after this much simulated time [s]")
    p.add_argument("--robot-ip", default=None, metavar="ADDRESS",
                   help="serve the real robot at ADDRESS instead of the simulation (--robot fr3: pylibfranka, "
                        "pip install motorik[franka]); exits with status 4 when the robot is lost")
    p.add_argument("--robot-loss-cycles", type=int, default=None, metavar="N",
                   help="with --robot-ip: robot cycles without a state that mean the robot is lost (default 8; a franky-sim "
                        "on a loaded machine can fall silent for longer)")
    p.add_argument("--quiet", "-q", action="store_true", help="do not print a line per command")


def run(args) -> int:
    from motorik.robots import load_robot
    from motorik.runtime.io import DEFAULT_PORT, endpoint
    from motorik.runtime.io.wire.session import INSECURE_WARNING
    from motorik.runtime.loop.tick import RuntimeConfig
    from motorik.runtime.service.daemon import Daemon

    from motorik.runtime.io.log.mcap_log import check_profile
    from .ros2_args import ros2_from_args

    check_profile(args.log_profile)
    ros2 = ros2_from_args(args)
    robot = load_robot(args.robot)
    plant = None
    if args.robot_ip is not None:
        options = {} if args.robot_loss_cycles is None else {"loss_cycles": args.robot_loss_cycles}
        plant = robot.plant(args.dt, address=args.robot_ip, **options)
    listen = args.listen or (None if args.zenoh_config else endpoint(DEFAULT_PORT))
    zenoh = {"config": args.zenoh_config, "listen": listen, "allow_remote": args.allow_remote, "insecure": args.insecure}
    from motorik.runtime.io.errors import WireError

    try:
        daemon = (Daemon if args.quiet else _printing(Daemon))(robot, skill_dirs=args.skills or default_skill_dirs(), log_dir=args.log_dir, log=not args.no_log,
                        config=RuntimeConfig(dt=args.dt, metric=args.metric, realtime=not args.fast, rt_priority=args.rt_priority,
                                             **({} if args.spin_margin is None else {"spin_margin": args.spin_margin})),
                        state_every=args.state_every, foxglove_port=args.foxglove_port if args.foxglove else None, zenoh=zenoh,
                        log_min_free=int(args.log_min_free * 2**20), on_log_fault=args.on_log_fault, ros2=ros2,
                        log_profile=args.log_profile, ros2_distro=args.ros2_distro, io_restarts=args.io_restarts,
                        io_silence=args.io_silence or None, on_io_lost=args.on_io_lost, plant=plant)
    except WireError as exc:
        # the session opens in the I/O process: its error arrives as text
        if listen and "Address already in use" in str(exc):
            from motorik.runtime.io import free_port

            default = " (the default; a `motorik replay` listens there by default too)" if listen == endpoint(DEFAULT_PORT) else ""
            raise WireError(f"daemon: {listen} is in use{default}: another daemon or a replay runs there; give "
                            f"--listen {endpoint(free_port())} (and --connect it from the clients)",
                            field="--listen", code="unavailable") from None
        raise
    info = daemon.io.info
    eps = info.get("locators") or []
    if not listen and not eps and args.zenoh_config:  # the endpoints the config names (issue 24: none were printed)
        from motorik.runtime.io.wire.session import listen_endpoints, session_config

        eps = listen_endpoints(session_config(args.zenoh_config))
    print(f"listening on {listen or (', '.join(eps) if eps else 'no endpoint (the Zenoh config has no listen endpoints)')}",
          flush=True)
    if info.get("insecure"):
        print("motorik daemon: WARNING: " + INSECURE_WARNING.format(eps=", ".join(info["insecure"])), file=sys.stderr, flush=True)
    if info.get("live_url"):
        print(f"live view: {info['live_url']}", flush=True)
    daemon.serve_forever(args.duration)
    why = {3: "its I/O is lost", 4: f"its robot is lost: {daemon.runtime.ended}"}.get(daemon.exit_code, "")
    print("daemon stopped" + (f" (exit status {daemon.exit_code}: {why})" if why else ""), file=sys.stderr, flush=True)
    return daemon.exit_code
