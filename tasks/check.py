"""`check`: every problem of a skill file, text or built skill (loader + structural analysis), sorted."""
from __future__ import annotations

import os
from typing import Any

from .analysis import analyse
from .errors import Problem
from .loader import load_with_problems, loads_with_problems
from .skill import Skill

__all__ = ["check"]


def check(target: Any) -> list[Problem]:
    """All problems of a skill: a `Skill`, a path to a YAML file, or YAML text.

    A path or text goes through the loader first, so schema and expression errors are
    included (as many as the loader could find); a `Skill` was validated when it was
    built and gets the structural analysis only.

    Returns
    -------
    list of Problem
        Errors first, then warnings, each in source order.
    """
    if isinstance(target, Skill):
        probs = analyse(target)
    elif isinstance(target, os.PathLike) or (isinstance(target, str) and "\n" not in target
                                               and (os.path.exists(target) or target.endswith((".yaml", ".yml")))):
        probs = load_with_problems(target)[1].items
    else:
        probs = loads_with_problems(str(target))[1].items
    key = lambda p: (p.severity != "error", p.loc.file if p.loc else "", p.loc.line if p.loc else 0,
                     p.loc.col if p.loc else 0)
    return sorted(probs, key=key)
