"""`motorik check SKILL...`: validate skill files and analyse their graphs.

Prints every problem as ``file:line:col: error|warning: message`` and exits 1 if any
file has an error (2 is reserved by the CLI for bad input it cannot read at all),
0 otherwise. ``--strict`` also fails on warnings. Optionally validates the frames and
joints against a robot from the catalogue (``--robot``), which imports the robot layer.
"""
from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("skills", nargs="+", metavar="SKILL", help="skill YAML files")
    parser.add_argument("--strict", action="store_true", help="treat warnings as errors")
    parser.add_argument("--quiet", "-q", action="store_true", help="print errors only")
    parser.add_argument("--robot", action="store_true",
                        help="also check frame names and joint indices against the skill's robot (loads the model)")


def _robot_problems(skill) -> list:
    """Frames/joints against the robot model; imported lazily (the robot layer is heavy)."""
    from motorik.tasks import SkillError

    try:
        from motorik.robots import load_robot  # type: ignore[attr-defined]
    except ImportError as exc:
        raise SkillError(f"--robot needs motorik.robots.load_robot ({exc})")
    robot = load_robot(skill.robot)
    model = getattr(robot, "model", robot)
    nq = int(getattr(model, "nq", getattr(model, "n_joints", 0)))
    frames = getattr(model, "frame_names", None)
    frames = frames() if callable(frames) else frames
    try:
        skill.validate_against(nq, frames or ())
    except SkillError as exc:
        return exc.problems
    return []


def run(args: argparse.Namespace) -> int:
    from motorik.tasks.check import check
    from motorik.tasks.loader import load_with_problems

    failed = False
    for path in args.skills:
        skill, P = load_with_problems(path)
        problems = check(skill) if skill is not None else list(P.items)
        if skill is not None:
            problems = sorted(set(problems) | set(P.items), key=lambda p: (p.severity != "error",
                              p.loc.line if p.loc else 0, p.loc.col if p.loc else 0))
            if args.robot:
                problems = [*_robot_problems(skill), *problems]
        n_err = sum(p.severity == "error" for p in problems)
        n_warn = len(problems) - n_err
        for p in problems:
            if p.severity == "error" or not args.quiet:
                print(p)
        if n_err or (args.strict and n_warn):
            failed = True
        if not args.quiet:
            verdict = "ok" if not n_err else "FAILED"
            print(f"{path}: {verdict} ({n_err} error{'s' * (n_err != 1)}, {n_warn} warning{'s' * (n_warn != 1)})",
                  file=sys.stderr)
    return 1 if failed else 0
