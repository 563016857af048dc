"""`SkillBuilder`: the same skills from Python, validated by the same code as YAML files.

Each call records where it was made (the caller's file and line), so a bad edge built in
Python is reported at the line that built it::

    from motorik.primitives import DiscreteDMP
    b = SkillBuilder("reach", robot="panda")
    b.constant("goal", [0.5, 0.0, 0.4])
    b.primitive("reach", frame="panda_hand", discrete={"goal": "goal", "duration": 2.0},
                done_when={"phase": 0.99})
    b.primitive("hold", frame="panda_hand", dmp=DiscreteDMP(3, 10, tau=0.5))
    b.mode("reach", active=["reach"]).edge("reach", "hold", when="done('reach')",
                                           reset={"hold": {"g": "pos('panda_hand')"}})
    b.mode("hold", active=["hold"], final=True)
    skill = b.build()

The keyword arguments are the YAML keys (``in``/``out`` of a transition are ``inputs``/
``outputs``); a primitive may also be given as a DMP instance with ``dmp=``. Every key of the
format has its call (`scene`, `limits`, `learning` for the top-level sections;
tests/test_builder_travel.py holds the builder against `schema.SECTIONS`).

A built skill travels as YAML: `source()` writes a fitted DMP as its saved form inline
(``dmp: {format: motorik-primitive, ...}``, floats in their shortest round-trip form), so
the skill's ``source`` loads back into the same skill: it is what a log records, what
``--resim`` rebuilds and what the daemon's ``load {"yaml"}`` takes. A Python file that
defines ``skill`` (a `SkillBuilder` or a `Skill`) at module level is a skill file for
``motorik run/check/graph`` (`tasks.python_skill`).
"""
from __future__ import annotations

import os
import sys
from typing import Any, Sequence

import yaml

from motorik.primitives import DiscreteDMP, RhythmicDMP
from motorik.primitives.serialization import primitive_to_dict

from .errors import Loc, Problems, SkillError
from .skill import Skill
from .yamlsrc import Y, from_python


def _caller() -> Loc:
    f = sys._getframe(2)
    return Loc(f.f_code.co_filename, f.f_lineno, 1)


def _clean(d: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in d.items() if v is not None}


class SkillBuilder:
    """Build a `Skill` step by step; `build` validates it exactly like a YAML file.

    Parameters
    ----------
    name, robot : str
    description : str, optional
    base_dir : str, optional
        Directory that relative ``file=``/``library=`` paths are resolved against
        (default: the current directory).
    """

    def __init__(self, name: str, robot: str, description: str | None = None, base_dir: str | None = None):
        self._loc = _caller()
        self._top: dict[str, tuple[Any, Loc]] = {"skill": (name, self._loc), "robot": (robot, self._loc)}
        if description is not None:
            self._top["description"] = (description, self._loc)
        self._sections: dict[str, dict[str, tuple[dict, Loc]]] = {
            "constants": {}, "learnable": {}, "primitives": {}, "modes": {}, "places": {}, "transitions": {}}
        self._graph: str | None = None
        self._graph_loc: Loc | None = None
        self._start: tuple[str, Loc] | None = None
        self._marking: tuple[Any, Loc] | None = None
        self._finals: list[tuple[Any, Loc]] = []
        self.base_dir = base_dir or os.getcwd()  # where relative file:/library:/scene paths resolve
        self.base_dir_given = base_dir is not None
        self._problems = Problems()

    # -- top-level sections ---------------------------------------------------------------
    def scene(self, scene: dict | str) -> "SkillBuilder":
        """The world: ``{"objects": {...}, "sensors": {...}}`` or a scene file (relative to `base_dir`)."""
        self._top["scene"] = (scene, _caller())
        return self

    def limits(self, *, position: dict | None = None, velocity: Any = None, torque: Any = None,
               braking: Any = None) -> "SkillBuilder":
        """Joint limits tighter than the URDF's: ``position={"lower": ..., "upper": ...}`` [rad | m],
        ``velocity`` [rad/s], ``torque`` [N m], ``braking`` [rad/s²]: a number, one per joint or
        ``{joint_name: number}``."""
        self._top["limits"] = (_clean({"position": position, "velocity": velocity, "torque": torque,
                                       "braking": braking}), _caller())
        return self

    def learning(self, reward: dict, *, weights: Sequence[str] | str | None = None, weight_span: float | None = None,
                 start: Any = None, max_duration: float | None = None) -> "SkillBuilder":
        """How `motorik learn` refines the skill in its world (the format's ``learning:``)."""
        self._top["learning"] = (_clean({"reward": reward, "weights": weights, "weight_span": weight_span,
                                         "start": start, "max_duration": max_duration}), _caller())
        return self

    # -- sections -------------------------------------------------------------------------
    def _add(self, section: str, name: str, value: Any, loc: Loc) -> None:
        if not isinstance(name, str) or not name:
            self._problems.error(f"{section}: a name must be a non-empty string, got {name!r}", loc)
            return
        if name in self._sections[section]:
            first = self._sections[section][name][1]
            self._problems.error(f"duplicate {section[:-1] if section.endswith('s') else section} name '{name}' "
                                 f"(first defined at {first})", loc)
            return
        self._sections[section][name] = (value, loc)

    def _use(self, graph: str, loc: Loc) -> None:
        if self._graph is None:
            self._graph, self._graph_loc = graph, loc
        elif self._graph != graph:
            self._problems.error(f"this builder already builds a {self._graph} (at {self._graph_loc}); "
                                 f"a skill has one graph, not also a {graph}", loc)

    def constant(self, name: str, value: float | Sequence[float]) -> "SkillBuilder":
        """A named number or vector usable in goals and expressions."""
        self._add("constants", name, value, _caller())
        return self

    def learnable(self, name: str, init: float, low: float | None = None, high: float | None = None) -> "SkillBuilder":
        """A parameter a learner may tune (use it in guards by name)."""
        self._add("learnable", name, _clean({"init": init, "low": low, "high": high}), _caller())
        return self

    def primitive(self, name: str, *, dmp: Any = None, discrete: dict | None = None, rhythmic: dict | None = None,
                  file: str | None = None, library: str | None = None, lib_name: str | None = None,
                  joints: Sequence[int] | None = None, frame: str | None = None, position: bool | None = None,
                  orientation: bool | None = None, gains: dict | tuple | None = None, priority: int | None = None,
                  weight: float | None = None, done_when: Any = None, goal: Any = None, duration: float | None = None,
                  force: dict | None = None, base: Any = None, abstract: bool | None = None,
                  on_limits: str | None = None) -> "SkillBuilder":
        """A primitive; the keywords are the YAML keys (``lib_name`` is the library's ``name``)."""
        if isinstance(gains, tuple):
            gains = {"kp": gains[0], "kd": gains[1]}
        spec = _clean({"dmp": dmp, "discrete": discrete, "rhythmic": rhythmic, "file": file, "library": library,
                       "name": lib_name, "joints": list(joints) if joints is not None else None, "frame": frame,
                       "position": position, "orientation": orientation, "gains": gains, "priority": priority,
                       "weight": weight, "done_when": done_when, "goal": goal, "duration": duration, "force": force,
                       "base": base, "abstract": abstract, "on_limits": on_limits})
        self._add("primitives", name, spec, _caller())
        return self

    # -- automaton ------------------------------------------------------------------------
    def mode(self, name: str, *, active: Sequence[str] | str = (), final: bool | None = None, invariant: Any = None,
             on_violation: str | None = None, reset: dict | None = None, base: Any = None,
             abstract: bool | None = None) -> "SkillBuilder":
        """A mode of a hybrid automaton (the first mode is the start unless `start` says otherwise)."""
        loc = _caller()
        self._use("automaton", loc)
        act = [active] if isinstance(active, str) else list(active)
        spec = _clean({"active": act or None, "final": final, "invariant": invariant, "on_violation": on_violation,
                       "reset": reset, "base": base, "abstract": abstract})
        spec["exits"] = []
        self._add("modes", name, spec, loc)
        return self

    def edge(self, source: str, target: str, when: Any = None, *, reset: dict | None = None,
             restart: Sequence[str] | None = None, name: str | None = None) -> "SkillBuilder":
        """An edge ``source -> target`` (tried after the source's earlier edges)."""
        loc = _caller()
        self._use("automaton", loc)
        if source not in self._sections["modes"]:
            self._problems.error(f"edge from unknown mode '{source}': declare the mode first", loc)
            return self
        edge = _clean({"to": target, "when": when, "reset": reset,
                       "restart": list(restart) if restart is not None else None, "name": name})
        self._sections["modes"][source][0]["exits"].append((edge, loc))
        return self

    def start(self, mode: str) -> "SkillBuilder":
        loc = _caller()
        self._use("automaton", loc)
        self._start = (mode, loc)
        return self

    # -- Petri net ------------------------------------------------------------------------
    def place(self, name: str, *, active: Sequence[str] | str = (), invariant: Any = None,
              on_violation: str | None = None, reset: dict | None = None, capacity: int | None = None,
              base: Any = None, abstract: bool | None = None) -> "SkillBuilder":
        loc = _caller()
        self._use("petri", loc)
        act = [active] if isinstance(active, str) else list(active)
        self._add("places", name, _clean({"active": act or None, "invariant": invariant, "on_violation": on_violation,
                                          "reset": reset, "capacity": capacity, "base": base, "abstract": abstract}), loc)
        return self

    def transition(self, name: str, inputs: Any = None, outputs: Any = None, when: Any = None, *,
                   reset: dict | None = None, restart: Sequence[str] | None = None, base: Any = None,
                   abstract: bool | None = None) -> "SkillBuilder":
        loc = _caller()
        self._use("petri", loc)
        self._add("transitions", name, _clean({"in": inputs, "out": outputs, "when": when, "reset": reset,
                                               "restart": list(restart) if restart is not None else None,
                                               "base": base, "abstract": abstract}), loc)
        return self

    def marking(self, places: Any) -> "SkillBuilder":
        """The initial marking: a list of places (repeat for more tokens) or {place: tokens}."""
        loc = _caller()
        self._use("petri", loc)
        self._marking = (places, loc)
        return self

    def final(self, marking: Any) -> "SkillBuilder":
        """Add a final marking (a place, a list of places or {place: tokens})."""
        loc = _caller()
        self._use("petri", loc)
        self._finals.append((marking, loc))
        return self

    # -- build ----------------------------------------------------------------------------
    def _tree(self) -> Y:
        top: dict[str, Y] = {k: from_python(v, loc) for k, (v, loc) in self._top.items()}
        for sec in ("constants", "learnable", "primitives"):
            if self._sections[sec] or sec == "primitives":
                top[sec] = self._section(sec)
        if self._graph == "automaton":
            modes = self._section("modes", exits=True)
            g = {"modes": modes}
            if self._start is not None:
                g["start"] = from_python(*self._start)
            top["automaton"] = Y(g, self._graph_loc, {k: self._graph_loc for k in g})
        elif self._graph == "petri":
            g = {"places": self._section("places"), "transitions": self._section("transitions")}
            if self._marking is not None:
                g["marking"] = from_python(*self._marking)
            g["final"] = Y([from_python(v, loc) for v, loc in self._finals], self._graph_loc)
            top["petri"] = Y(g, self._graph_loc, {k: self._graph_loc for k in g})
        return Y(top, self._loc, {k: self._loc for k in top})

    def _section(self, sec: str, exits: bool = False) -> Y:
        items: dict[str, Y] = {}
        kloc: dict[str, Loc] = {}
        for name, (value, loc) in self._sections[sec].items():
            if exits:
                value = dict(value)
                ex = value.pop("exits")
                node = from_python(value, loc)
                if ex:
                    node.v["exits"] = Y([from_python(e, el) for e, el in ex], loc)
                    node.kloc["exits"] = loc
            else:
                node = from_python(value, loc)
            items[name] = node
            kloc[name] = loc
        return Y(items, self._loc, kloc)

    def source(self) -> str:
        """The skill in the YAML format, runnable as it is: a DMP instance is written as its saved
        form inline (exact floats), so ``loads_skill(b.source())`` builds the same skill."""
        def show(v: Any) -> Any:
            if isinstance(v, dict):
                return {k: show(x) for k, x in v.items()}
            if isinstance(v, (list, tuple)):
                return [show(x) for x in v]
            if isinstance(v, (DiscreteDMP, RhythmicDMP)):
                return primitive_to_dict(v)
            if hasattr(v, "n_dims") and hasattr(v, "step"):  # not a kind the format has: build() says so
                return f"<{type(v).__name__} n_dims={v.n_dims}>"
            if hasattr(v, "tolist"):
                return v.tolist()
            return v
        return yaml.safe_dump(show(self._tree().plain()), sort_keys=False)

    def build(self) -> Skill:
        """Validate and return the skill.

        Raises
        ------
        SkillError
            Located at the builder call that caused the (first) problem; ``.problems`` lists all.
        """
        skill, P = self.build_with_problems()
        P.raise_if_errors()
        return skill

    def build_with_problems(self) -> tuple[Skill | None, Problems]:
        """Like `build` but returns ``(skill or None, problems)``, warnings included."""
        from .loader import build_skill

        P = Problems()
        P.items.extend(self._problems.items)
        if self._graph is None:
            P.error("nothing to run: add modes (automaton) or places and transitions (Petri net)", self._loc)
        if P.errors:
            return None, P
        try:
            tree = self._tree()
            source = self.source()
        except SkillError as exc:
            P.add(exc)
            return None, P
        skill = build_skill(tree, P, file=self._loc.file, base_dir=self.base_dir, source=source, path=None)
        return (None if P.errors else skill), P
