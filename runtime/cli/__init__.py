"""The `motorik` command line.

Each subcommand lives in its own module under `motorik.runtime.cli` with two
functions: ``add_arguments(parser)`` and ``run(args) -> int`` (the exit code). The
registry below names them; a module is imported only when its subcommand runs, so
`motorik check` does not pay for importing DART.

Errors that carry a location (``SkillError``, ``RobotError``, ``PrimitiveError``, ...)
are printed as one line, ``motorik: <message>``, and exit with status 2: never a
Python traceback for bad input. The exit statuses are `EXIT_CODES` (in every ``--help``).
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

from motorik.errors import MotorikError

# the exit statuses of every command (printed at the end of every --help)
OK, FAILED, BAD_INPUT, DAEMON_GAVE_UP, NOT_DONE, INTERRUPTED, CLOSED_PIPE = 0, 1, 2, 3, 4, 130, 141
EXIT_CODES = f"""exit status:
  {OK}    success: the skill completed (run), no errors (check), the resim matched (replay --resim)
  {FAILED}    failed: check found errors, a run faulted (safe hold) or its log is incomplete,
       a resim differs, a log is damaged
  {BAD_INPUT}    bad input: a skill, file, option or command the command cannot use (one located line)
  {DAEMON_GAVE_UP}    daemon: its I/O process died more often than --io-restarts allows (the robot held)
  {NOT_DONE}    run: not done: the skill reached no final state within its cap (--max-duration,
       default 60 s; a stall is reported as a 'stalled' event). --duration runs that long, and exits 0
  {INTERRUPTED}  interrupted (Ctrl-C) before the command could finish
  {CLOSED_PIPE}  the reader of the output went away (... | head): the command stopped quietly
"""

# subcommand -> (module under motorik.runtime.cli, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "check": ("check", "validate skill files and analyse their task graphs (exit 1 on errors)"),
    "segment": ("segment", "parse a demonstration (CSV/NPZ/MCAP) into library primitives and a sequential skill"),
    "graph": ("graph", "draw a skill's task graph (PNG/SVG) or print it as Mermaid/DOT"),
    "demo": ("demo", "run the flagship demo on the embedded defaults"),
    "run": ("run", "run a skill in simulation: publish on Zenoh (loopback), log to MCAP"),
    "daemon": ("daemon", "a robot ticking in real time, commanded over Zenoh (loopback by default)"),
    "bench": ("bench", "run the benchmarks in bench/ (ratios against peers and the physical floor)"),
    "echo": ("echo", "subscribe to a Zenoh key and print each sample"),
    "learn": ("learn", "learn a skill's switch phases (and DMP weights) by episodic RL: power, enac, pibb"),
    "replay": ("replay", "republish an MCAP log on Zenoh with its original timing (under replay/)"),
    "log": ("log", "MCAP logs: `log recover IN [OUT]` rewrites a killed log complete, `log info FILE`"),
}


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="motorik", description=__doc__.splitlines()[0], epilog=EXIT_CODES,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text, epilog=EXIT_CODES,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        p.set_defaults(_module=module)
        # argument definitions are cheap to import lazily only when this command is chosen
        if len(sys.argv) > 1 and sys.argv[1] == name:
            importlib.import_module(f"motorik.runtime.cli.{module}").add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `motorik` console script; returns the exit code.

    A reader that closes the output early (``motorik log info x.mcap | head -1``) ends the
    command quietly with `CLOSED_PIPE`, like a process killed by SIGPIPE, and never with a
    traceback (SIGPIPE itself stays ignored: a daemon whose output goes away keeps the robot)."""
    try:
        code = _main(argv)
        sys.stdout.flush()  # a closed pipe shows here, not as an "Exception ignored" at exit
        return code
    except BrokenPipeError:
        # nobody reads any more: what is still buffered for stdout would raise again at exit
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return CLOSED_PIPE


def _main(argv: list[str] | None) -> int:
    # single-threaded BLAS unless the user says otherwise: a 1 kHz loop of 7x7 products gains
    # nothing from threads, loses real time to their wake-ups, and a threaded reduction order
    # would make fast-mode runs (and --resim) non-reproducible. Before numpy is imported.
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    argv = list(sys.argv[1:] if argv is None else argv)
    saved, sys.argv = sys.argv, ["motorik", *argv]
    try:
        parser = _build_parser()
    finally:
        sys.argv = saved
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return BAD_INPUT
    module = importlib.import_module(f"motorik.runtime.cli.{args._module}")
    try:
        return int(module.run(args) or 0)
    except KeyboardInterrupt:
        return INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - only our located errors are turned into one line
        if isinstance(exc, MotorikError):
            print(f"motorik: {exc}", file=sys.stderr)
            return BAD_INPUT
        raise

