"""`python -m lab.control` (from a checkout): the Table 4.1 study in simulation (Panda, DART, three Gauss metrics).

Without options: the exact model and a uniformly wrong one (``--model-error``), under the
passive null-space law. ``--null-space proposal`` (or ``both``) runs the proposal's law too;
``--draws N`` adds Table 4.1 under N random non-uniform model errors (per-link masses,
inertias and centres of mass wrong, unmodelled friction, a payload); ``--learn`` adds the
model-learning study (the inverse dynamics learned online, RMS per cycle over time).
"""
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
    parser.add_argument("--null-space", choices=["passive", "proposal", "both"], default="passive",
                        help="null-space law: passive (minimum-norm projected PD, default), proposal (Sec. 4.4), both")
    parser.add_argument("--draws", type=int, default=0,
                        help="also run Table 4.1 under this many random non-uniform model errors (default 0: not run)")
    parser.add_argument("--learn", action="store_true",
                        help="also run the model-learning study (learned inverse dynamics, RMS per cycle over time)")
    parser.add_argument("--learn-cycles", type=int, default=10, help="measured cycles of the learning study (default 10)")
    parser.add_argument("--dt", type=float, default=1e-3, help="control and simulation step [s] (default 1e-3)")
    parser.add_argument("--out", default=os.path.join("runs", "figure_eight"), help="folder for the PNG plots")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from motorik.runtime.control.gauss import ControlError
    from lab.control.figure_eight import run_study

    if (args.cycles < 1 or args.warmup < 0 or args.dt <= 0 or any(p <= 0 for p in args.periods) or args.model_error <= 0
            or args.draws < 0 or args.learn_cycles < 1):
        raise ControlError("figure-eight: --cycles >= 1, --warmup >= 0, --dt > 0, --periods > 0, --model-error > 0, "
                           "--draws >= 0 and --learn-cycles >= 1 expected")
    models = [("exact", 1.0)]
    if args.model_error != 1.0:
        models.append((f"inertia x{args.model_error:g}", args.model_error))
    laws = ("passive", "proposal") if args.null_space == "both" else (args.null_space,)
    command = "python -m lab.control " + shlex.join(args.argv)
    paths = []
    for law in laws:
        result = run_study(periods=tuple(args.periods), metrics=tuple(args.metrics), models=tuple(models),
                           cycles=args.cycles, warmup_cycles=args.warmup, dt=args.dt, progress=not args.quiet,
                           null_space=law)
        print(result.table())
        print()
        if not args.no_plots:
            paths += result.save_plots(args.out, command)
    if args.draws:
        from lab.control.model_error_study import run_model_error_study

        study = run_model_error_study(draws=args.draws, periods=tuple(args.periods), metrics=tuple(args.metrics),
                                      cycles=args.cycles, warmup_cycles=args.warmup, dt=args.dt, null_space=laws[0],
                                      progress=not args.quiet)
        print(study.table())
        print()
        if not args.no_plots:
            paths += study.save(args.out, command)
    if args.learn:
        from lab.control.model_learning import run_learning_study

        learning = run_learning_study(metrics=tuple(args.metrics), period=min(args.periods), cycles=args.learn_cycles,
                                      dt=args.dt, null_space=laws[0], progress=not args.quiet)
        print(learning.table())
        print()
        if not args.no_plots:
            paths += learning.save(args.out, command)
    for path in paths:
        print(f"wrote {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m lab.control [options]``; returns the exit code (2 with one line for a bad argument)."""
    from motorik.errors import MotorikError

    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")  # single-threaded BLAS, as the motorik CLI runs
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="python -m lab.control", description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args(argv)
    args.argv = argv
    try:
        return run(args)
    except MotorikError as exc:
        print(f"lab.control: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
