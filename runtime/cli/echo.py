"""`motorik echo KEY`: subscribe to a Zenoh key expression and print each sample.

One sample per line: the payload as text (JSON for motorik keys). ``--verbose`` prefixes the
key, declared encoding and source timestamp. Connects to ``tcp/127.0.0.1:7447`` (the daemon's
default) unless ``--connect`` or ``--config`` say otherwise.
"""
from __future__ import annotations

import argparse
import sys
import threading

from motorik.runtime.io import DEFAULT_PORT, endpoint


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("key", metavar="KEY", help="key expression, e.g. motorik/panda/state or 'replay/motorik/**'")
    p.add_argument("--count", "-n", type=int, default=None, help="exit after N samples")
    p.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                   help=f"endpoint to connect to (repeatable; default {endpoint(DEFAULT_PORT)})")
    p.add_argument("--listen", action="append", default=None, metavar="ENDPOINT", help="also listen on ENDPOINT")
    p.add_argument("--config", default=None, metavar="FILE.json5", help="Zenoh config file (TLS, credentials, ...)")
    p.add_argument("--allow-remote", action="store_true", help="accept non-loopback endpoints (opt-in)")
    p.add_argument("--timeout", type=float, default=None, metavar="S", help="exit with status 1 if nothing arrives for S seconds")
    p.add_argument("--verbose", "-v", action="store_true", help="print key, encoding and timestamp before each payload")


def run(args: argparse.Namespace) -> int:
    import zenoh

    from motorik.runtime.io import open_session
    from motorik.runtime.io.errors import WireError

    if args.count is not None and args.count < 1:
        raise WireError(f"--count: {args.count}; expected a positive number of samples")
    try:
        zenoh.KeyExpr(args.key)
    except zenoh.ZError:
        raise WireError(f"KEY: {args.key!r} is not a Zenoh key expression; expected e.g. motorik/panda/state") from None
    connect = args.connect
    if connect is None and args.config is None:
        connect = [endpoint(DEFAULT_PORT)]
    seen = 0
    done = threading.Event()
    lock = threading.Lock()
    out = sys.stdout

    def on_sample(sample: zenoh.Sample) -> None:
        nonlocal seen
        with lock:
            if done.is_set():
                return
            text = sample.payload.to_bytes().decode("utf-8", errors="backslashreplace")
            if args.verbose:
                out.write(f"{sample.key_expr} [{sample.encoding}] {sample.timestamp}\n")
            out.write(text + "\n")
            out.flush()
            seen += 1
            if args.count is not None and seen >= args.count:
                done.set()

    with open_session(args.config, listen=args.listen, connect=connect, allow_remote=args.allow_remote) as session:
        sub = session.declare_subscriber(args.key, on_sample)
        try:
            last = 0
            while not done.wait(args.timeout if args.timeout is not None else 3600.0):
                if args.timeout is not None:
                    with lock:
                        if seen == last:
                            print(f"motorik echo: nothing on {args.key} for {args.timeout} s", file=sys.stderr)
                            return 1
                        last = seen
        finally:
            sub.undeclare()
    return 0
