"""`motorik bench [NAME ...]`: run the benchmark scripts of a source checkout (bench/*.py).

Each script prints what ran, versions, medians and the ratio to its peer or floor. Peers
come with the ``bench`` extra (``make bench`` installs it).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys


def bench_dir() -> str:
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.normpath(os.path.join(here, "..", "..", "bench"))


def available() -> list[str]:
    d = bench_dir()
    if not os.path.isdir(d):
        return []
    return sorted(f[:-3] for f in os.listdir(d) if f.endswith(".py") and not f.startswith("_"))


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("names", nargs="*", help=f"benchmarks to run (default: all): {', '.join(available()) or 'none found'}")
    p.add_argument("--list", action="store_true", help="list the benchmarks and exit")


def run(args) -> int:
    names = available()
    if not names:
        print(f"motorik: no benchmarks found at {bench_dir()} (they ship with a source checkout)", file=sys.stderr)
        return 2
    if args.list:
        print("\n".join(names))
        return 0
    chosen = args.names or names
    unknown = [n for n in chosen if n not in names]
    if unknown:
        print(f"motorik: unknown benchmark(s) {', '.join(unknown)}; available: {', '.join(names)}", file=sys.stderr)
        return 2
    status = 0
    for name in chosen:
        print(f"=== bench/{name}.py", flush=True)
        rc = subprocess.call([sys.executable, os.path.join(bench_dir(), f"{name}.py")])  # each script puts the checkout (lab/) on its path
        status = status or rc
    return status
