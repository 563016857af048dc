"""YAML skill files -> validated `Skill` objects (the format is in FORMAT.md).

Stages: parse (located YAML, ``yamlsrc``) -> schema (keys, types, ``schema``) -> ``base:``
merges (``merge``) -> declarations (``declarations``) -> the world (``scene``, so that
guards can name its objects) -> primitives (``build_primitives``)
-> graph (``build_graph``) -> structural analysis (``analysis``). Problems are collected
across stages where the loader can go on, and the load fails if there is any error:
nothing is ever dropped with a warning.
"""
from __future__ import annotations

import os
from typing import Iterable

from . import input_limits as limits
from .analysis import analyse as analyse_skill
from .build_context import BuildContext
from .build_graph import GraphBuilder
from .build_primitives import PrimitiveBuilder
from .declarations import declare_constants, declare_learnables
from .errors import Loc, Problems, SkillError, did_you_mean, known_names
from .expr import Env
from .learning_spec import parse_learning
from .limits import parse_limits
from .scene import build_scene
from .paths import UNCONFINED, SkillPaths
from .python_skill import PYTHON_SUFFIX, load_python_skill
from .schema import check_map
from .skill import Skill
from .yamlsrc import Y, parse_yaml

__all__ = ["load_skill", "loads_skill", "load_with_problems", "loads_with_problems", "build_skill", "Declared"]


class Declared:
    """What the loader declared of a skill, kept in ``Problems.declared`` also when it failed:
    ``env`` (the frames, joints and names its expressions and spaces use), ``scene`` (None if
    absent or broken), ``robot`` (the name, or None) and ``robot_loc``, the ``primitives`` that
    built (name -> PrimitiveSpec) and the ``limits:`` block. `check` validates these against
    the robot whatever else failed (`Skill.validate_against`'s rules, the reachable goals)."""

    __slots__ = ("env", "scene", "robot", "robot_loc", "primitives", "limits", "name", "path", "graph")

    def __init__(self, env, scene, robot, robot_loc, limits=None, name="", path=None):
        self.env, self.scene, self.robot, self.robot_loc = env, scene, robot, robot_loc
        self.primitives: dict = {}
        self.limits, self.name, self.path = limits, name, path
        self.graph = None  # resets are not judged without a graph


def load_skill(path: str | os.PathLike, *, roots: Iterable[str | os.PathLike] | None = None) -> Skill:
    """Load and validate a skill file.

    `roots`: when given, every file the skill names must resolve inside these directories
    (`paths.SkillPaths`; the daemon passes its skill directories); None = unconfined.

    Raises
    ------
    SkillError
        ``"file:line:col: message"`` for the first problem; ``.problems`` lists all.
    """
    skill, P = load_with_problems(path, roots=roots)
    P.raise_if_errors()
    return skill


def loads_skill(text: str, name: str = "<string>", base_dir: str | None = None, *,
                roots: Iterable[str | os.PathLike] | None = None) -> Skill:
    """Load a skill from YAML text; `name` is used as the file name in messages.

    Relative ``file:``/``library:`` paths are resolved against `base_dir`
    (default: the directory of `name` if it exists, else the current directory), and
    confined to `roots` when given (as in `load_skill`).
    """
    skill, P = loads_with_problems(text, name, base_dir, roots=roots)
    P.raise_if_errors()
    return skill


def load_with_problems(path: str | os.PathLike, *, roots: Iterable[str | os.PathLike] | None = None
                       ) -> tuple[Skill | None, Problems]:
    """Like `load_skill` but returns ``(skill or None, problems)`` instead of raising.

    A ``.py`` file is a Python skill (`python_skill`): it runs, so only an unconfined load
    (no `roots`: the user's own command line) takes one."""
    path = os.fspath(path)
    if path.endswith(PYTHON_SUFFIX):
        if roots is not None:
            P = Problems()
            P.error("a Python skill file runs code and is not loaded here (a confined load, as the daemon's): "
                    "send its YAML, the skill's `source` (SkillBuilder.source())", Loc(path, 1, 1))
            return None, P
        if not os.path.isfile(path):
            P = Problems()
            P.error("cannot read skill file: No such file or directory", Loc(path, 1, 1))
            return None, P
        return load_python_skill(path)
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except (OSError, UnicodeDecodeError) as exc:
        P = Problems()
        P.error(f"cannot read skill file: {exc.strerror if isinstance(exc, OSError) else exc}", Loc(path, 1, 1))
        return None, P
    return loads_with_problems(text, path, os.path.dirname(os.path.abspath(path)), path=path, roots=roots)


def loads_with_problems(text: str, name: str = "<string>", base_dir: str | None = None,
                        path: str | None = None, *, roots: Iterable[str | os.PathLike] | None = None,
                        analyse: bool = True) -> tuple[Skill | None, Problems]:
    """`loads_skill` returning ``(skill or None, problems)``; ``analyse=False`` skips the
    structural analysis (for a text another process has just checked with it: the daemon)."""
    P = Problems()
    if not isinstance(text, str):
        P.error(f"skill text must be a string, got {type(text).__name__}", Loc(name, 1, 1))
        return None, P
    if base_dir is None:
        base_dir = os.path.dirname(os.path.abspath(name)) if os.path.exists(name) else os.getcwd()
    try:
        root = parse_yaml(text, name)
    except SkillError as exc:
        P.add(exc)
        return None, P
    skill = build_skill(root, P, file=name, base_dir=base_dir, source=text, path=path,
                        paths=UNCONFINED if roots is None else SkillPaths(roots), analyse=analyse)
    return skill, P


# ---------------------------------------------------------------------------------------
def build_skill(root: Y, P: Problems, *, file: str, base_dir: str, source: str, path: str | None,
                paths: SkillPaths = UNCONFINED, analyse: bool = True) -> Skill | None:
    """Build a skill from a located tree (YAML or builder); problems go to `P`."""
    if not check_map(root, "skill", "skill file", P):
        return None
    top = root.v
    desc = top.get("description")
    if desc is not None and isinstance(desc.v, str) and len(desc.v) > limits.DESCRIPTION_CHARS:
        P.error(f"'description' of {len(desc.v)} characters is too long ({limits.named('DESCRIPTION_CHARS')})", desc.loc)
    graphs = [k for k in ("automaton", "petri") if k in top]
    if len(graphs) != 1:
        P.error("a skill needs exactly one graph: 'automaton:' (modes and edges) or 'petri:' (places and transitions)"
                + (f", got both" if len(graphs) == 2 else ""), root.loc)
    env = Env()
    joint_limits = parse_limits(top.get("limits"), P)
    constants = declare_constants(top.get("constants"), env, P)
    declare_learnables(top.get("learnable"), env, P)
    scene = build_scene(top.get("scene"), P, base_dir, paths)
    if "scene" in top:
        env.scene = scene.names if scene is not None else {}  # a broken scene: its names are unknown, not absent
    learning = parse_learning(top.get("learning"), env, P)
    robot_node = top.get("robot")
    P.declared = Declared(env, scene, robot_node.v if robot_node is not None and isinstance(robot_node.v, str) else None,
                          robot_node.loc if robot_node is not None else root.loc, joint_limits, file, path)
    ctx = BuildContext(env, P, file, base_dir, paths)
    pb = PrimitiveBuilder(ctx)
    prims = pb.primitives(top.get("primitives"))
    P.declared.primitives = dict(prims or {})
    if learning is not None and prims is not None:  # the primitives whose weights are learned exist
        wnode = top["learning"].v.get("weights")
        for w in learning.weights:
            if w not in prims:
                P.error(f"learning: 'weights' names no primitive '{w}'{did_you_mean(w, prims)}"
                        f"{known_names(prims, 'the primitives')}", wnode.loc)
    criteria = pb.criteria(prims)
    graph = None
    if len(graphs) == 1 and prims is not None:
        order = sorted(prims, key=lambda n: (prims[n].priority, list(prims).index(n)))
        gb = GraphBuilder(ctx)
        if graphs[0] == "automaton":
            graph = gb.automaton(top["automaton"], prims, order, criteria)
        else:
            graph = gb.petri(top["petri"], prims, order, criteria)
    if P.errors or graph is None:
        if graph is None and not P.errors:  # pragma: no cover - every None path reports
            P.error("no graph could be built", root.loc)
        return None
    skill = Skill(name=top["skill"].v, robot=top["robot"].v, source=source, path=path,
                  description=top["description"].v if "description" in top else "",
                  primitives=prims, graph=graph, env=env, constants=constants, warnings=[], file=file,
                  limits=joint_limits, scene=scene, learning=learning)
    skill.robot_loc = top["robot"].loc
    if analyse:
        P.items.extend(analyse_skill(skill))
    skill.warnings = [p for p in P.items if p.severity == "warning"]
    return skill if not P.errors else None
