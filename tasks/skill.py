"""`Skill`: a validated task graph with its primitives, parameters and source."""
from __future__ import annotations

import math
from typing import Any, Iterable

from .errors import Loc, Problem, Problems, SkillError, did_you_mean
from .expr import Env
from .spec import PrimitiveSpec


class Skill:
    """A loaded skill (from `load_skill`, `loads_skill` or `SkillBuilder.build`).

    Attributes
    ----------
    name, robot : str
    source : str
        The YAML text (for a built skill: a YAML rendering of the builder's spec).
    path : str or None
    primitives : dict str -> PrimitiveSpec
        In declaration order.
    graph : HybridAutomaton | PetriNet
    constants : dict str -> float | (n,) array
    scene : SceneSpec or None
        The world the skill acts in (``scene:``), or None for empty space.
    learning : LearningSpec or None
        How `motorik learn` refines it in its world (``learning:``: reward, weights, start).
    warnings : list of Problem
        Non-fatal findings of `check` at load time.
    limits : LimitsSpec or None
        The skill's ``limits:`` block (joint limits tighter than the robot's), unmerged.
    robot_loc : Loc
        Where the ``robot:`` name is written (for problems with the robot itself).
    """

    def __init__(self, *, name: str, robot: str, source: str, path: str | None, description: str,
                 primitives: dict[str, PrimitiveSpec], graph: Any, env: Env, constants: dict[str, Any],
                 warnings: list[Problem], file: str, limits=None, scene: Any = None, learning: Any = None):
        self.name, self.robot, self.source, self.path = name, robot, source, path
        self.description = description
        self.primitives = primitives
        self.graph = graph
        self.constants = constants
        self.warnings = warnings
        self.file = file
        self.scene = scene
        self.learning = learning
        self.limits = limits
        self._env = env
        self._params = env.params  # shared with every compiled expression
        self.robot_loc = Loc(file, 1, 1)

    # -- learnable parameters ----------------------------------------------------------
    @property
    def parameters(self) -> dict[str, float]:
        """Learnable parameters, name -> current value (a copy; change with `set_parameter`)."""
        return dict(self._params)

    @property
    def parameter_bounds(self) -> dict[str, tuple[float, float]]:
        """name -> (low, high); infinite when not declared."""
        return {k: (i["low"], i["high"]) for k, i in self._env.param_info.items()}

    def set_parameter(self, name: str, value: float) -> None:
        """Change a learnable parameter for all subsequent steps (not inside a tick).

        Raises
        ------
        SkillError
            Unknown name, non-finite value, or outside the declared bounds.
        """
        info = self._env.param_info.get(name)
        if info is None:
            raise SkillError(f"skill '{self.name}' has no learnable parameter '{name}'"
                             f"{did_you_mean(name, self._params)}; it has: {', '.join(self._params) or 'none'}",
                             Loc(self.file, 1, 1))
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise SkillError(f"parameter '{name}': expected a number, got {value!r}", info["loc"]) from None
        if not math.isfinite(v) or not info["low"] <= v <= info["high"]:
            raise SkillError(f"parameter '{name}' = {v} outside [{info['low']}, {info['high']}]", info["loc"])
        self._params[name] = v

    def set_parameters(self, values: dict[str, float]) -> None:
        """`set_parameter` for several names (all checked before any is changed)."""
        saved = dict(self._params)
        try:
            for k, v in values.items():
                self.set_parameter(k, v)
        except SkillError:
            self._params.clear()
            self._params.update(saved)
            raise

    # -- what the runtime must provide -----------------------------------------------------
    @property
    def frames_used(self) -> frozenset[str]:
        """Frame names used by primitive spaces and expressions (the runtime computes these)."""
        return frozenset(self._env.frames_used)

    @property
    def joints_used(self) -> frozenset[int]:
        """Joint indices used by joint-space primitives and ``q[i]``/``qd[i]``."""
        return frozenset(i for i, _ in self._env.joints_used)

    @property
    def objects_used(self) -> frozenset[str]:
        """Scene objects whose positions expressions read (``pos('ball')``): ``Snapshot.objects``."""
        return frozenset(self._env.objects_used)

    @property
    def forces_used(self) -> frozenset[str]:
        """Sensors and objects whose contact force/torque expressions read: ``Snapshot.forces``/``torques``."""
        return frozenset(self._env.forces_used)

    @property
    def contacts_used(self) -> frozenset[str]:
        """Scene names whose contacts expressions test (``contact('hand', 'table')``): ``Snapshot.contacts``."""
        return frozenset(self._env.contacts_used)

    @property
    def arrival_used(self) -> frozenset[str]:
        """Primitives whose arrival a criterion reads (``goal_dist``, ``goal_angle``,
        ``since_progress``; ``reached`` and ``stalled`` are made of them): the runtime keeps
        ``Snapshot.since_progress`` for these and reports a ``stalled`` event when one stops short."""
        return frozenset(self._env.arrival_used)

    @property
    def events_used(self) -> frozenset[str]:
        """Event names guards listen to (external ones come from the daemon)."""
        return frozenset(self._env.events_used)

    def validate_against(self, joint_count: int, frame_names: Iterable[str]) -> None:
        """Check joint indices and frame names against a robot.

        Parameters
        ----------
        joint_count : int
            Length of the robot's q.
        frame_names : iterable of str
            Frames the robot model has.

        Raises
        ------
        SkillError
            At the first offending use (all are listed in ``problems``).
        """
        P = Problems()
        P.items.extend(robot_name_problems(self._env, self.scene, self.robot, joint_count, frame_names))
        P.raise_if_errors()

    def __repr__(self) -> str:
        return (f"Skill({self.name!r}, robot={self.robot!r}, {self.graph.kind}, "
                f"primitives={list(self.primitives)})")


def robot_name_problems(env: Env, scene: Any, robot: str, joint_count: int, frame_names: Iterable[str]) -> list[Problem]:
    """Errors for the joint indices and frame names a skill's declarations use (``env``, its
    scene) that robot ``robot`` (``joint_count`` joints, ``frame_names``) does not have.

    Works on what the loader declared even when a later stage failed, so that `check` lists
    these with the others in one pass. A frame named where a scene object would do too
    (``pos('boxx')``) is suggested from both and the message names both lists."""
    frame_list = [str(f) for f in frame_names]
    frames = set(frame_list)
    objects = [n for n, kind in (env.scene or {}).items() if kind == "object"]
    out: list[Problem] = []
    for i, loc in env.joints_used:
        if not 0 <= i < joint_count:
            out.append(Problem("error", f"joint index {i} out of range: robot '{robot}' has {joint_count} joints "
                                        f"(0..{joint_count - 1})", loc))
    scene_broken = env.scene is not None and scene is None  # its names are unknown, not absent
    for f, loc in env.frames_used.items():
        if f in frames:
            continue
        if f in env.places_used and scene_broken:
            continue  # maybe one of its objects: the scene's own error is the one to fix
        if f in env.places_used and env.scene is not None:
            known = f"; the scene's objects: {', '.join(objects) or 'none'}; the robot's frames: {', '.join(frame_list)}"
            out.append(Problem("error", f"robot '{robot}' has no frame and the scene no object '{f}'"
                                        f"{did_you_mean(f, [*objects, *frame_list])}{known}", loc))
        else:
            out.append(Problem("error", f"robot '{robot}' has no frame '{f}'{did_you_mean(f, frame_list)}; "
                                        f"its frames: {', '.join(frame_list)}", loc))
    if scene is not None:  # tools and sensors sit on robot links
        for item, key in [*((o, "attach") for o in scene.objects if o.attach),
                          *((s, "link") for s in scene.sensors)]:
            link = getattr(item, key)
            if link not in frames:
                out.append(Problem("error", f"scene '{item.name}': robot '{robot}' has no link '{link}'"
                                            f"{did_you_mean(link, frame_list)}; its frames: {', '.join(frame_list)}",
                                            item.locs.get(key, item.loc)))
    return out
