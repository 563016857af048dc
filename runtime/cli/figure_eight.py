"""`motorik figure-eight`: the Table 4.1 study in simulation (Panda, DART, three Gauss metrics)."""
from __future__ import annotations

import argparse
import os
import shlex
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cycles", type=int, default=2, help="measured cycles per run after the warm-up (default 2)")
    parser.add_argument("--warmup", type=float, default=1.0, help="warm-up cycles with the amplitude ramped in (default 1)")
    parser.add_argument("--periods", type=float, nargs="+", default=[8.0, 4.0], help="seconds per cycle (default 8 4)")
    parser.add_argument("--metrics", nargs="+", default=["M^-2", "M^-1", "I"], choices=["M^-2", "M^-1", "I", "torque"],
                        help="Gauss metrics N (default M^-2 M^-1 I)")
    parser.add_argument("--model-error", type=float, default=1.3,
                        help="inertia scale of the wrong controller model (default 1.3 = +30%%; 1 = exact only)")
    parser.add_argument("--dt", type=float, default=1e-3, help="control and simulation step [s] (default 1e-3)")
    parser.add_argument("--out", default=os.path.join("runs", "figure_eight"), help="folder for the PNG plots")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from motorik.runtime.control.gauss import ControlError
    from motorik.runtime.studies.figure_eight import run_study

    if args.cycles < 1 or args.warmup < 0 or args.dt <= 0 or any(p <= 0 for p in args.periods) or args.model_error <= 0:
        raise ControlError("figure-eight: --cycles >= 1, --warmup >= 0, --dt > 0, --periods > 0 and --model-error > 0 expected")
    models = [("exact", 1.0)]
    if args.model_error != 1.0:
        models.append((f"inertia x{args.model_error:g}", args.model_error))
    result = run_study(periods=tuple(args.periods), metrics=tuple(args.metrics), models=tuple(models),
                       cycles=args.cycles, warmup_cycles=args.warmup, dt=args.dt, progress=not args.quiet)
    print(result.table())
    if not args.no_plots:
        argv = sys.argv[1:]
        command = "motorik " + shlex.join(argv) if argv[:1] in (["figure-eight"], ["demo"]) else "motorik figure-eight"
        for path in result.save_plots(args.out, command):
            print(f"wrote {path}")
    return 0
