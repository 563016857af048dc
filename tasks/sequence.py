"""A sequential skill from a parsed demonstration (proposal 2.3.1, Fig. 2.3).

One mode (hybrid automaton, the default) or one place (Petri net) per segment, each holding
that segment's primitive; the transition to the next one fires on the primitive's phase
(discrete: ``phase >= switch_k``, a learnable parameter initialised at 1.0, the nominal end:
lowering it is the co-articulation of Fig. 2.3) or, for a rhythm, whose phase repeats every
cycle, after the segment's duration in the mode. The last primitive stays active in a final
mode ``end`` (it converges to its goal).

The primitives are written as files next to the skill (``<dir>/<skill>_primitives/*.json``,
:func:`motorik.primitives.save_primitive`) and referenced with ``file:`` plus explicit
``goal:`` and ``duration:`` (readable in the YAML; equal to what the file holds). The YAML text
is validated with :func:`loads_skill` before it is returned.

:func:`replay_kinematic` steps such a skill without a robot: the graph (``graph.step``) and
its primitives (``dmp.step``), the position being the active primitive's output.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import yaml

from motorik.primitives import RhythmicDMP, save_primitive

from .errors import SkillError
from .loader import loads_skill
from .snapshot import Snapshot

__all__ = ["SequentialSkill", "sequential_skill", "replay_kinematic"]


@dataclass
class SequentialSkill:
    """Result of :func:`sequential_skill`.

    Attributes
    ----------
    text : str
        The YAML skill.
    spec : dict
        The same as a plain dict.
    skill : Skill
        The validated, loaded skill.
    files : list of str
        Primitive files written.
    t0 : float
        Onset [s] of the first movement in the demonstration: the skill starts there (the
        rest before it is not part of the skill).
    """

    text: str
    spec: dict
    skill: Any
    files: list[str] = field(default_factory=list)
    t0: float = 0.0


def _vec(x) -> list[float]:
    return [float(v) for v in np.asarray(x, dtype=float).reshape(-1)]


def sequential_skill(steps: Sequence[tuple], *, name: str, robot: str = "generic", out_dir: str | os.PathLike,
                     joints: Sequence[int] | None = None, graph: str = "automaton", switch: float = 1.0,
                     description: str = "") -> SequentialSkill:
    """Build, write and validate a sequential skill.

    Parameters
    ----------
    steps : sequence of (primitive name, segment, DMP, reused) tuples
        As :attr:`motorik.primitives.parse.ParsedDemo.sequence`; ``segment`` needs
        ``onset`` and ``offset`` [s] (its movement). The DMP is saved as this step's file.
    name : str
        Skill name (also the stem of the primitive folder).
    robot : str
        The skill's robot (the runtime checks it).
    out_dir : path
        Directory of the skill file; the primitives go to ``<out_dir>/<name>_primitives/``.
    joints : sequence of int, optional
        Joint indices (model's q order) of the DMP dimensions; default ``0 .. n-1``.
    graph : {"automaton", "petri"}
    switch : float
        Initial value of the learnable switching phases ``switch_k`` (in [0.5, 1]).

    Returns
    -------
    SequentialSkill

    Raises
    ------
    SkillError
        No steps, a bad ``graph``, or the emitted skill does not validate.
    """
    if graph not in ("automaton", "petri"):
        raise SkillError(f"sequential_skill: graph {graph!r}; expected 'automaton' or 'petri'")
    if not steps:
        raise SkillError("sequential_skill: no steps (the demonstration has no segments)")
    if not 0.5 <= float(switch) <= 1.0:
        raise SkillError(f"sequential_skill: switch {switch!r}; expected a phase in [0.5, 1]")
    out_dir = os.fspath(out_dir)
    prim_dir_rel = f"{name}_primitives"
    prim_dir = os.path.join(out_dir, prim_dir_rel)
    os.makedirs(prim_dir, exist_ok=True)
    n = steps[0][2].n_dims
    joints = list(range(n)) if joints is None else [int(j) for j in joints]
    if len(joints) != n:
        raise SkillError(f"sequential_skill: {len(joints)} joint indices for {n}-dimensional primitives")
    primitives: dict[str, dict] = {}
    learnable: dict[str, dict] = {}
    names: list[str] = []
    files: list[str] = []
    guards: list[dict] = []
    onsets = [float(getattr(st[1], "onset", np.nan)) for st in steps]
    for k, (lib_name, seg, dmp, reused) in enumerate(steps, start=1):
        pname = f"s{k:02d}_{lib_name}".replace(".", "_")
        rel = f"{prim_dir_rel}/{pname}.json"
        path = os.path.join(out_dir, rel)
        save_primitive(path, dmp)
        files.append(path)
        rhythmic = isinstance(dmp, RhythmicDMP)
        entry = {"file": rel, "joints": joints, "goal": _vec(dmp.g),
                 "duration": float(dmp.period if rhythmic else dmp.tau)}
        primitives[pname] = entry
        names.append(pname)
        move = float(seg.offset - seg.onset) if hasattr(seg, "offset") else float(seg.duration)
        # time from this movement's onset to the next one's: the movement, then a rest
        span = onsets[k] - onsets[k - 1] if k < len(steps) and np.isfinite(onsets[k]) else move
        if rhythmic:  # the phase repeats each cycle: switch after the movement's duration,
            guards.append({"timeout": round(move, 6)})
            y_end = getattr(seg, "y_offset", None)
            if y_end is not None and span - move > 0.05:  # then come to rest where the demonstration did
                sname = f"{pname}_settle"
                settle = max(span - move, 0.1)
                primitives[sname] = {"joints": joints, "discrete": {"goal": _vec(y_end), "duration": round(settle, 6)}}
                names.append(sname)
                guards.append({"phase": {sname: 1.0}})
            continue
        sw = f"switch_{k}"
        learnable[sw] = {"init": float(switch), "low": 0.5, "high": 1.0}
        rest = span - float(dmp.tau)
        if rest > 1e-3:  # wait out the demonstrated rest at the goal
            guards.append(f"phase('{pname}') >= {sw} and time_in_mode >= {sw} * {float(dmp.tau):.6g} + {rest:.6g}")
        else:
            guards.append({"phase": {pname: sw}})
    spec: dict[str, Any] = {
        "skill": name,
        "robot": robot,
        "description": description or f"sequence of {len(names)} primitives parsed from a demonstration",
    }
    if learnable:
        spec["learnable"] = learnable
    spec["primitives"] = primitives
    if graph == "automaton":
        modes: dict[str, dict] = {}
        for k, pname in enumerate(names):
            nxt = names[k + 1] if k + 1 < len(names) else "end"
            modes[pname] = {"active": [pname], "exits": [{"to": nxt, "when": guards[k]}]}
        modes["end"] = {"active": [names[-1]], "final": True}
        spec["automaton"] = {"start": names[0], "modes": modes}
    else:
        places = {pname: {"active": pname} for pname in names}
        places["end"] = {"active": names[-1]}
        transitions = {}
        for k, pname in enumerate(names):
            nxt = names[k + 1] if k + 1 < len(names) else "end"
            transitions[f"after_{pname}"] = {"in": pname, "out": nxt, "when": guards[k]}
        spec["petri"] = {"places": places, "marking": [names[0]], "transitions": transitions, "final": ["end"]}
    text = yaml.safe_dump(spec, sort_keys=False, default_flow_style=None, width=120)
    skill = loads_skill(text, name=os.path.join(out_dir, f"{name}.yaml"), base_dir=out_dir)
    return SequentialSkill(text, spec, skill, files, float(onsets[0]) if np.isfinite(onsets[0]) else 0.0)


def replay_kinematic(skill, y0, dt: float, duration: float, yd0=None) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Run a skill of joint-space primitives without a robot.

    Each tick: ``skill.graph.step(Snapshot(t, q, qd, phase, done))``; a started primitive is
    reset from the current state (continuous start) and gets the step's resets; every active
    primitive advances by ``dt`` (``dmp.step``); the position is the highest-priority active
    primitive's output (a sequential skill has one).

    Parameters
    ----------
    skill : Skill
    y0 : (n,) start position; yd0 : (n,) start velocity (default 0).
    dt : float
        Tick [s].
    duration : float
        Simulated time [s].

    Returns
    -------
    t : (K,) [s], y : (K, n), labels : list of str (mode/marking per tick)
    """
    y = np.array(y0, dtype=float)
    yd = np.zeros_like(y) if yd0 is None else np.array(yd0, dtype=float)
    dmps = {name: spec.dmp.copy() for name, spec in skill.primitives.items()}
    graph = skill.graph
    graph.reset()
    K = int(round(duration / dt)) + 1
    ts = np.arange(K) * dt
    out = np.empty((K, y.size))
    labels: list[str] = []
    snap = Snapshot()
    for i in range(K):
        out[i] = y
        snap.t, snap.q, snap.qd = float(ts[i]), y, yd
        snap.phase = {k: float(d.phase) for k, d in dmps.items()}
        snap.done = {k: bool(d.done) for k, d in dmps.items()}
        st = graph.step(snap)
        labels.append(st.label)
        for name in st.started:
            dmps[name].reset(y0=y.copy(), yd0=yd.copy())
        for name, params in st.resets.items():
            for key, val in params.items():
                setattr(dmps[name], key, val)
        if st.active:
            for name in st.active[1:]:
                dmps[name].step(dt)
            y, yd, _ = dmps[st.active[0]].step(dt)
            y, yd = np.array(y, dtype=float), np.array(yd, dtype=float)
    return ts, out, labels
