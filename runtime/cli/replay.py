"""`motorik replay LOG.mcap`: republish a log on Zenoh with its original timing.

By default under the ``replay/`` prefix (``replay/motorik/<robot>/state``) so replayed data is
never taken for live; ``--prefix ''`` republishes on the live keys (opt-in). The session listens
on ``tcp/127.0.0.1:7447`` unless ``--listen``/``--connect``/``--config`` say otherwise; its first
line of output names the endpoint. While it runs, ``<prefix>/control/{pause,resume,status,stop}``
answer queries; with ``--start-paused`` it waits for ``resume`` (or Enter on a terminal).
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
    p.add_argument("--start-paused", action="store_true", help="wait for a resume command (or Enter) first")
    p.add_argument("--prefix", default=REPLAY_PREFIX, help=f"key prefix (default {REPLAY_PREFIX!r}; '' = live keys)")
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
    return 0 if report.max_diff == 0.0 and not report.label_mismatches else 1


def run(args: argparse.Namespace) -> int:
    if args.resim:
        return _resim(args)
    from tqdm import tqdm

    from motorik.runtime.io import open_session
    from motorik.runtime.io.replay import Replayer

    listen = args.listen
    if listen is None and args.config is None and args.connect is None:
        listen = [endpoint(DEFAULT_PORT)]
    with open_session(args.config, listen=listen, connect=args.connect, allow_remote=args.allow_remote) as session:
        bar = None
        replayer = Replayer(
            args.log, session, prefix=args.prefix, rate=args.rate, loop=args.loop,
            start_offset=args.start_offset, duration=args.duration, topics=args.topics,
            start_paused=args.start_paused,
        )
        with replayer:
            control = replayer.serve_control()
            where = ", ".join(listen or args.connect or ["(config file)"])
            print(f"replaying {args.log} ({len(replayer.messages)} messages) on {where}; control {control}/*", flush=True)
            if args.start_paused:
                print(f"paused: query {control}/resume" + (" or press Enter" if sys.stdin.isatty() else ""), flush=True)
                if sys.stdin.isatty():
                    threading.Thread(target=lambda: (sys.stdin.readline(), replayer.resume()), daemon=True).start()
            if not args.quiet and not args.loop:
                bar = tqdm(total=len(replayer.messages), unit="msg", file=sys.stderr, mininterval=0.5)
                replayer.on_publish = lambda key, m: bar.update(1)
            try:
                stats = replayer.run()
            except KeyboardInterrupt:
                replayer.stop()
                stats = replayer.stats
            finally:
                if bar is not None:
                    bar.close()
        print(f"published {stats.published} messages in {stats.wall_time:.3f} s ({stats.loops} loops)", flush=True)
    return 0
