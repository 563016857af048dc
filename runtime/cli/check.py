"""`motorik check SKILL...`: validate skill files and analyse their graphs.

Prints every problem as ``file:line:col: error|warning: message`` and a verdict line per file
(``<file>: ok (0 errors, 1 warning)`` or ``FAILED``), all on stdout; exits 1 if any file has
an error (2 is reserved by the CLI for bad input it cannot read at all), 0 otherwise.
``--strict`` also fails on warnings.

Every stage reports in one pass: a skill with a schema error still has its guards compiled
and its frame names checked against the robot; a stage is skipped only where it cannot run
(no world is built with a link the robot lacks).

Frame names and joint indices are checked against the skill's own robot (its ``robot:``
name, loaded from the catalogue or a URDF path, once per robot), so a misspelt frame such as
``panda_hnd`` is an error here and not only when the skill runs (with the nearest name and
the robot's frames; a ``pos('boxx')`` also with the scene's objects); ``--no-robot`` skips
that (no robot model is imported). Goals the robot cannot reach are warnings: a joint goal
outside the URDF's position limits (or the skill's ``limits:``), a frame position goal
beyond the arm's reach (runtime/control/reach_check.py). With a ``scene:`` the robot check also builds the world in
DART (tool and sensor links, files DART cannot read, a tool the arm cannot carry, objects and
links that start interpenetrating), and warns about what the torque limits cannot produce: a
``force:`` target, tools the arm cannot hold in part of its joint box (runtime/control/capacity.py).
``--robot`` is accepted for scripts that still pass it.
"""
from __future__ import annotations

import argparse

from motorik.runtime.cli.shipped import skill_path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("skills", nargs="+", metavar="SKILL", type=skill_path,
                        help="skill YAML files, or names of shipped skills (reach, tball, ...)")
    parser.add_argument("--strict", action="store_true", help="treat warnings as errors")
    parser.add_argument("--quiet", "-q", action="store_true", help="print errors only")
    robot = parser.add_mutually_exclusive_group()
    robot.add_argument("--robot", action="store_true",
                       help="check frame names and joint indices against the skill's robot and build its scene in DART (the default)")
    robot.add_argument("--no-robot", action="store_true",
                       help="do not load the skill's robot: frames and joint indices are not checked")


def _robot_problems(skill, declared, robots: dict) -> list:
    """Everything the skill's robot can tell (loaded lazily, once per name): the frames and
    joints the declarations name (also of a skill that failed to load: ``declared``, the
    loader's `Declared`), and for a loaded skill its world, the goals it cannot reach and
    what the torque limits cannot produce. A stage runs unless an error it depends on was
    found: the world is not built with a link the robot lacks."""
    from motorik.errors import MotorikError
    from motorik.robots import load_robot
    from motorik.tasks import Problem
    from motorik.tasks.skill import robot_name_problems

    name = declared.robot
    if name is None:  # no robot name: its own error
        return []
    if name not in robots:
        try:
            robots[name] = load_robot(name)
        except MotorikError as exc:
            robots[name] = exc
    robot = robots[name]
    if isinstance(robot, MotorikError):
        return [Problem("error", f"robot {name!r}: {exc_text(robot)}", declared.robot_loc)]
    model = robot.model
    problems = robot_name_problems(declared.env, declared.scene, name, model.nv, model.frame_names)
    from motorik.runtime.control.reach_check import goal_problems

    if skill is None:  # the primitives that built: their goals (the graph's resets are not judged)
        return problems + goal_problems(robot, declared)
    from motorik.runtime.control.capacity import capacity_problems

    links_missing = any(p.message.startswith("scene '") for p in problems)
    if getattr(skill, "scene", None) is not None and not links_missing:
        from motorik.runtime.control.scene_binding import scene_problems

        problems = problems + scene_problems(robot, skill)
    problems = problems + goal_problems(robot, skill)
    if not any(p.severity == "error" for p in problems):
        problems = problems + capacity_problems(robot, skill)
    return problems


def exc_text(exc) -> str:
    return str(exc).splitlines()[0]


def run(args: argparse.Namespace) -> int:
    from motorik.tasks.check import check
    from motorik.tasks.loader import load_with_problems

    failed = False
    robots: dict = {}
    for path in args.skills:
        skill, P = load_with_problems(path)
        problems = set(check(skill) if skill is not None else ()) | set(P.items)
        if not args.no_robot and P.declared is not None:  # also when the skill failed to load: one pass
            problems |= set(_robot_problems(skill, P.declared, robots))
        problems = sorted(problems, key=lambda p: (p.severity != "error", p.loc.line if p.loc else 0,
                                                   p.loc.col if p.loc else 0))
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
                  flush=True)
    return 1 if failed else 0
