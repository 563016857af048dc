"""`motorik replay LOG.mcap`: republish a log on Zenoh with its original timing (like `ros2 bag play`).

By default under the ``replay/`` prefix (``replay/motorik/<robot>/state``) so replayed data is
never taken for live; ``--no-prefix`` (or ``--prefix ''``) republishes on the original keys and
is refused while a live robot of that name answers. The session listens on
``tcp/127.0.0.1:7447`` unless ``--listen``/``--connect``/``--config`` say otherwise; the first
line of output names the endpoint. 7447 is also `motorik daemon`'s default: with a daemon (or
another replay) there, the replay says so and names a free port to ``--listen`` on (a session
that only ``--connect``s to the daemon is not heard by the daemon's other peers: peers do not
forward each other's samples).

Nothing is published before someone can hear it if you ask: ``--wait-for-subscribers N`` waits
until N other sessions subscribe to a replayed key, ``--delay S`` then waits S seconds more.
``--start-paused`` waits for ``<prefix>/control/resume`` or Enter on stdin (a terminal or a
pipe); while playing, Enter pauses and resumes. ``<prefix>/control/{pause,resume,status,stop}``
answer queries. Every channel can be selected with ``--topics``; the ``log`` channel (the
log's ``foxglove.Log`` copy of the events) is replayed as events when chosen without the
events channel. A damaged log is refused with what is lost (``motorik log recover`` it); a
killed log plays up to its torn end.
``--resim`` re-runs the logged skill instead (``motorik.runtime.service.resim``).
"""
from __future__ import annotations

import argparse
import sys
import threading

from motorik.runtime.io import DEFAULT_PORT, REPLAY_PREFIX, endpoint


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", metavar="LOG.mcap", help="MCAP log (complete or killed)")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument("--loop", action="store_true", help="start over at the end until interrupted")
    p.add_argument("--start-offset", type=float, default=0.0, metavar="S", help="skip the first S seconds")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="replay only S seconds")
    p.add_argument("--topics", default=None, metavar="REGEX", help="replay only topics matching REGEX")
    p.add_argument("--start-paused", action="store_true", help="wait for a resume query or Enter on stdin first")
    p.add_argument("--delay", type=float, default=0.0, metavar="S",
                   help="wait S seconds before the first message (after --wait-for-subscribers)")
    p.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                   help="publish nothing until N other sessions subscribe to a replayed key")
    p.add_argument("--prefix", default=REPLAY_PREFIX, help=f"key prefix (default {REPLAY_PREFIX!r}; '' = original keys)")
    p.add_argument("--no-prefix", action="store_true",
                   help="republish on the original keys (refused while a live robot of that name answers)")
    p.add_argument("--listen", action="append", default=None, metavar="ENDPOINT",
                   help=f"endpoint to listen on (default {endpoint(DEFAULT_PORT)})")
    p.add_argument("--connect", action="append", default=None, metavar="ENDPOINT", help="endpoint to connect to")
    p.add_argument("--config", default=None, metavar="FILE.json5", help="Zenoh config file")
    p.add_argument("--allow-remote", action="store_true", help="accept non-loopback endpoints (opt-in)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.add_argument("--resim", action="store_true",
                   help="re-run the logged skill from the logged initial state in fast mode; report the largest state difference")


def _resim(args: argparse.Namespace) -> int:
    from motorik.runtime.service.resim import resimulate

    report = resimulate(args.log)
    print(report.line(), flush=True)
    return 1 if report.failed else 0


def _stdin_control(replayer) -> None:
    """Enter on stdin resumes a paused replay and pauses a running one; end of input does nothing."""
    def loop():
        while True:
            line = sys.stdin.readline()
            if not line:  # EOF (e.g. stdin is /dev/null): no more input, leave the replay alone
                return
            if replayer.paused:
                replayer.resume()
                print("resumed", file=sys.stderr, flush=True)
            else:
                replayer.pause()
                print("paused: press Enter to resume", file=sys.stderr, flush=True)

    if sys.stdin is not None and not sys.stdin.closed:
        threading.Thread(target=loop, daemon=True, name="replay-stdin").start()


def _open(args, listen):
    from motorik.runtime.io import open_session, session_config
    from motorik.runtime.io.log.replay import enable_admin_space

    cfg = session_config(args.config, listen=listen, connect=args.connect, allow_remote=args.allow_remote)
    if args.wait_for_subscribers:
        enable_admin_space(cfg)
    return open_session(cfg)


def run(args: argparse.Namespace) -> int:
    if args.resim:
        return _resim(args)
    from tqdm import tqdm

    from motorik.runtime.io.errors import WireError
    from motorik.runtime.io.log.replay import Replayer

    prefix = "" if args.no_prefix else args.prefix
    if args.no_prefix and args.prefix != REPLAY_PREFIX:
        raise WireError(f"--no-prefix and --prefix {args.prefix!r}: give one of them")
    listen = args.listen
    if listen is None and args.config is None and args.connect is None:
        listen = [endpoint(DEFAULT_PORT)]
    try:
        session = _open(args, listen)
    except WireError as exc:
        if getattr(exc, "address_in_use", False):
            from motorik.runtime.io import free_port

            port = free_port()
            taken = ", ".join(listen or [])
            default = " (the default, also `motorik daemon`'s: a daemon or another replay runs there)" \
                if listen == [endpoint(DEFAULT_PORT)] else ""
            raise WireError(f"replay: {taken} is in use{default}; replay on a free port with --listen {endpoint(port)} "
                            f"and point the viewer there (motorik echo replay/motorik/<robot>/state --connect "
                            f"{endpoint(port)})", field="--listen", code="unavailable") from None
        raise
    with session:
        bar = None
        replayer = Replayer(
            args.log, session, prefix=prefix, rate=args.rate, loop=args.loop,
            start_offset=args.start_offset, duration=args.duration, topics=args.topics,
            start_paused=args.start_paused, delay=args.delay, wait_for_subscribers=args.wait_for_subscribers,
        )
        with replayer:
            control = replayer.serve_control()
            where = ", ".join(listen or args.connect or ["(config file)"])
            notes = []
            if replayer.contents.torn_bytes:
                notes.append(f"a killed log: its torn last {replayer.contents.torn_bytes} bytes are not replayed")
            for topic, n in replayer.skipped.items():
                notes.append(f"{topic}: {n} lines are copies of the replayed events, not sent twice")
            on = f"under {prefix}/" if prefix else "on the original keys"
            print(f"replaying {args.log} ({len(replayer.messages)} messages, {on}) on {where}; control {control}/*"
                  + "".join(f"; {n}" for n in notes), flush=True)
            if args.wait_for_subscribers:
                print(f"waiting for {args.wait_for_subscribers} subscriber(s)", flush=True)
            if args.start_paused:
                print(f"paused: query {control}/resume or press Enter", flush=True)
            _stdin_control(replayer)
            if not args.quiet and not args.loop and sys.stderr.isatty():
                bar = tqdm(total=len(replayer.messages), unit="msg", file=sys.stderr, mininterval=0.5, leave=False)
                replayer.on_publish = lambda key, m: bar.update(1)
            try:
                stats = replayer.run()
            except KeyboardInterrupt:
                replayer.stop()
                stats = replayer.stats
            finally:
                if bar is not None:
                    bar.close()
        extra = [f"paused {stats.paused_time:.3f} s"] if stats.paused_time >= 5e-4 else []
        if stats.waited_time >= 5e-4:
            extra.append(f"waited {stats.waited_time:.3f} s for subscribers/delay")
        print(f"published {stats.published} messages in {stats.wall_time:.3f} s ({stats.loops} loops"
              + "".join(f", {e}" for e in extra) + ")", flush=True)
    return 0
