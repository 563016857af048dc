"""A skill written in Python: a ``.py`` file that defines ``skill`` at module level.

``skill`` is a `SkillBuilder` (built here, with relative ``file:``/``library:``/scene paths
resolved against the file's directory unless the builder was given a ``base_dir``) or a
finished `Skill`. The file runs as a script would (it is the user's own code, on their
machine): this is for ``motorik run/check/graph/learn skill.py``. A confined load (the
daemon, ``roots`` given) never runs Python: the daemon takes the skill's YAML, which every
built skill carries as its ``source`` (`SkillBuilder.source`).

A problem is located in the Python file: a `SkillError` at the builder call that caused it,
any other exception at the file's deepest line on its traceback.
"""
from __future__ import annotations

import os
import runpy
import sys
import traceback

from .builder import SkillBuilder
from .errors import Loc, Problems, SkillError
from .skill import Skill

__all__ = ["PYTHON_SUFFIX", "load_python_skill"]

PYTHON_SUFFIX = ".py"


def _where(exc: BaseException, path: str) -> Loc:
    """The deepest frame of `exc`'s traceback that is in `path` (else the file's first line)."""
    real = os.path.realpath(path)
    line = 1
    for frame in traceback.extract_tb(exc.__traceback__):
        if os.path.realpath(frame.filename) == real and frame.lineno:
            line = frame.lineno
    return Loc(path, line, 1)


def load_python_skill(path: str) -> tuple[Skill | None, Problems]:
    """Run the Python skill file `path` and return ``(its skill or None, problems)``."""
    P = Problems()
    directory = os.path.dirname(os.path.abspath(path))
    sys.path.insert(0, directory)  # its own helper modules beside it import as in a script
    try:
        namespace = runpy.run_path(path, run_name="__motorik_skill__")
    except SkillError as exc:
        P.add(exc)
        return None, P
    except SyntaxError as exc:
        P.error(f"invalid Python: {exc.msg}", Loc(path, exc.lineno or 1, exc.offset or 1))
        return None, P
    except Exception as exc:  # the user's code failed: say where, in their file, without a traceback
        P.error(f"the skill file raised {type(exc).__name__}: {exc}", _where(exc, path))
        return None, P
    finally:
        try:
            sys.path.remove(directory)
        except ValueError:
            pass
    skill = namespace.get("skill")
    if isinstance(skill, SkillBuilder):
        if not skill.base_dir_given:
            skill.base_dir = directory
        skill, built = skill.build_with_problems()
        P.items.extend(built.items)
        if skill is None:
            return None, P
    if not isinstance(skill, Skill):
        got = "nothing" if skill is None else f"a {type(skill).__name__}"
        P.error("a Python skill file defines `skill` at module level: a SkillBuilder or a built Skill "
                f"(motorik.tasks); this one defines {got}", Loc(path, 1, 1))
        return None, P
    return skill, P
