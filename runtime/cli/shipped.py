"""The skills that ship with motorik (``skills/*.yaml``, installed as ``motorik.skills``).

A skill argument on the command line (``motorik run|check|graph|learn SKILL``) that is not a
file but the name of a shipped skill (``reach`` or ``reach.yaml``) means that skill, so a
fresh install runs ``motorik run reach --fast`` from any directory. A path that exists always
wins over a name; a bare name that is neither is passed on unchanged, and the loader's
"not found" error names the shipped skills (`missing_hint`).
"""
from __future__ import annotations

import importlib.util
import os
from pathlib import Path


def shipped_dir() -> Path | None:
    """The folder of the shipped skills (the checkout's ``skills/`` in an editable install).

    ``motorik.skills`` is a namespace package (YAML only, no ``__init__.py``): its search
    locations are read from its spec (``importlib.resources.files`` refuses a namespace path
    that names a folder which is not there, as an editable install's may)."""
    try:
        spec = importlib.util.find_spec("motorik.skills")
    except (ModuleNotFoundError, ValueError):
        return None
    for candidate in (spec.submodule_search_locations or []) if spec is not None else []:
        path = Path(candidate)
        if path.is_dir() and any(path.glob("*.yaml")):
            return path
    return None


def shipped_names() -> list[str]:
    """Names (file stems) of the shipped skills, sorted; empty when none are installed."""
    d = shipped_dir()
    return sorted(p.stem for p in d.glob("*.yaml")) if d is not None else []


def shipped_skill(name: str) -> Path | None:
    """The file of shipped skill ``name`` (``reach`` or ``reach.yaml``), or None."""
    d = shipped_dir()
    stem = name[:-5] if name.endswith(".yaml") else name
    if d is None or not stem or os.sep in stem or "/" in stem or stem != Path(stem).name:
        return None
    path = d / f"{stem}.yaml"
    return path if path.is_file() else None


def skill_path(arg: str) -> str:
    """argparse ``type=`` for a skill argument: an existing path as given, else a shipped name's file."""
    if os.path.exists(arg):
        return arg
    path = shipped_skill(arg)
    return str(path) if path is not None else arg


def missing_hint() -> str:
    """What to say after "skill file not found": the shipped skills a user can run by name."""
    names = shipped_names()
    return f" (shipped skills, run by name: {', '.join(names)})" if names else ""
