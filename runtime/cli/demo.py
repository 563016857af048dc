"""`motorik demo` (what `make demo` runs): the flagship skill on the embedded defaults.

Runs `skills/travelling_salesman.yaml` on the simulated Panda (DART, exact model) in real
time, publishing every tick on an in-process Zenoh peer listening on tcp/127.0.0.1 and
logging every channel to `runs/<stamp>.mcap`, then writes a PNG of the run next to it and
re-simulates the log (`--resim`) to show the run is reproducible.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

_SKILL = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "skills",
                                       "travelling_salesman.yaml"))


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--skill", default=_SKILL, help="skill to run (default: the travelling salesman)")
    p.add_argument("--fast", action="store_true", help="do not pace to the wall clock")
    p.add_argument("--out", default="runs", help="folder for the log and the plot (default runs/)")


def run(args) -> int:
    from motorik.runtime.service.resim import resimulate
    from motorik.runtime.service.run_session import run_skill_file

    from motorik.runtime.io.log.storage import unique_log_path

    log = str(unique_log_path(args.out, "demo"))  # reserved: two demos never share a file
    png = str(Path(log).with_suffix(".png"))
    print(f"motorik demo: {os.path.relpath(args.skill)} on the simulated panda "
          f"({'fast' if args.fast else 'real time'}, DART + Pinocchio, Gauss metric M^-2)", flush=True)
    summary = run_skill_file(args.skill, fast=args.fast, log_path=log, plot_path=png, bus=True, progress=True,
                             reserved_log=True)
    for line in summary.lines():
        print("  " + line)
    report = resimulate(log)
    print("  " + report.line())
    print(f"  replay it:  .venv/bin/motorik replay {log}    (republishes under replay/motorik/panda/...)")
    return 0 if not summary.fault and report.max_diff == 0.0 else 1
