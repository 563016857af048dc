"""`motorik demo` (what `make demo` runs): the flagship skill on the embedded defaults.

Runs `skills/travelling_salesman.yaml` on the simulated Panda (DART, exact model) in real
time, publishing every tick on an in-process Zenoh peer listening on tcp/127.0.0.1 and
logging every channel to `runs/<stamp>.mcap`, then writes a PNG of the run next to it and
re-simulates the log (`--resim`) to show the run is reproducible. `--figure-eight` also
prints the Table 4.1 study.
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

_SKILL = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "skills",
                                       "travelling_salesman.yaml"))


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--skill", default=_SKILL, help="skill to run (default: the travelling salesman)")
    p.add_argument("--fast", action="store_true", help="do not pace to the wall clock")
    p.add_argument("--out", default="runs", help="folder for the log and the plot (default runs/)")
    p.add_argument("--figure-eight", action="store_true", help="also run the Table 4.1 figure-eight study")


def run(args) -> int:
    from motorik.runtime.service.resim import resimulate
    from motorik.runtime.service.run_session import run_skill_file

    stamp = time.strftime("%Y%m%d-%H%M%S")
    log = str(Path(args.out) / f"{stamp}.mcap")
    png = str(Path(args.out) / f"{stamp}.png")
    print(f"motorik demo: {os.path.relpath(args.skill)} on the simulated panda "
          f"({'fast' if args.fast else 'real time'}, DART + Pinocchio, Gauss metric M^-2)", flush=True)
    summary = run_skill_file(args.skill, fast=args.fast, log_path=log, plot_path=png, bus=True, progress=True)
    for line in summary.lines():
        print("  " + line)
    report = resimulate(log)
    print("  " + report.line())
    print(f"  replay it:  .venv/bin/motorik replay {log}    (republishes under replay/motorik/panda/...)")
    if args.figure_eight:
        from motorik.runtime.cli import figure_eight

        parser = argparse.ArgumentParser()
        figure_eight.add_arguments(parser)
        figure_eight.run(parser.parse_args([]))
    return 0 if not summary.fault and report.max_diff == 0.0 else 1
