"""A sequential skill from a parsed demonstration (proposal 2.3.1, Fig. 2.3), with its timing.

One mode (hybrid automaton, the default) or one place (Petri net) per segment, each holding
that segment's primitive; the transition to the next one fires on the primitive's phase
(discrete: ``phase >= switch_k``, a learnable parameter initialised at 1.0, the nominal end:
lowering it is the co-articulation of Fig. 2.3) or, for a rhythm, whose phase repeats every
cycle, after the segment's movement time in the mode.

The demonstration's rests are kept as *hold modes* with durations: ``hold_start`` before the
first movement (as long as the demonstration's leading rest), ``<step>_hold`` after a
movement that the demonstration followed by a rest (until the next movement's onset), and
``hold_end`` after the last one (its trailing rest), which leads to the final mode ``end``
that keeps holding. A hold mode's primitive is an inline zero-forcing DMP to where the
demonstration rested, left on ``timeout``. So the skill, started at the demonstration's first
sample, runs on the demonstration's own clock: leading rest + every movement's duration +
every rest = the demonstration's duration, and a run overlays the demonstration without a
shift.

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

_MIN_HOLD = 1e-3  # [s] a rest shorter than this (a co-articulated junction) gets no hold mode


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
        Time [s] in the demonstration where the skill starts: its first sample (the leading
        rest is the skill's ``hold_start`` mode).
    duration : float
        Nominal duration [s] of the skill up to its final mode: the demonstration's.
    """

    text: str
    spec: dict
    skill: Any
    files: list[str] = field(default_factory=list)
    t0: float = 0.0
    duration: float = 0.0


def _vec(x) -> list[float]:
    return [float(v) for v in np.asarray(x, dtype=float).reshape(-1)]


def sequential_skill(steps: Sequence[tuple], *, name: str, robot: str = "generic", out_dir: str | os.PathLike,
                     joints: Sequence[int] | None = None, frame: str | None = None, graph: str = "automaton",
                     switch: float = 1.0, description: str = "") -> SequentialSkill:
    """Build, write and validate a sequential skill.

    Parameters
    ----------
    steps : sequence of (primitive name, segment, DMP, reused) tuples
        As :attr:`motorik.primitives.parse.ParsedDemo.sequence`; ``segment`` has ``start``
        and ``end`` [s] (its stretch of the demonstration: the first segment's start is the
        demonstration's start, the last one's end its end), ``onset`` and ``offset`` [s] (its
        movement) and ``y_offset`` (n,) (where its movement ended). The DMP is saved as this
        step's file.
    name : str
        Skill name (also the stem of the primitive folder).
    robot : str
        The skill's robot (the runtime checks it).
    out_dir : path
        Directory of the skill file; the primitives go to ``<out_dir>/<name>_primitives/``.
    joints : sequence of int, optional
        Joint indices (model's q order) of the DMP dimensions; default ``0 .. n-1``.
    frame : str, optional
        Instead of joints: the robot frame whose position [m] (x, y, z, base frame) the DMPs
        drive (3-dimensional primitives; a task-space demonstration).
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
    if frame is not None:
        if joints is not None:
            raise SkillError("sequential_skill: give joints or a frame, not both")
        if n != 3:
            raise SkillError(f"sequential_skill: a frame's position is 3-dimensional; the primitives have {n} dimensions")
        space: dict[str, Any] = {"frame": str(frame)}
    else:
        joints = list(range(n)) if joints is None else [int(j) for j in joints]
        if len(joints) != n:
            raise SkillError(f"sequential_skill: {len(joints)} joint indices for {n}-dimensional primitives")
        space = {"joints": joints}
    primitives: dict[str, dict] = {}
    learnable: dict[str, dict] = {}
    names: list[str] = []  # modes / places in order
    actives: list[str] = []  # the primitive each one holds
    files: list[str] = []
    guards: list[Any] = []
    segs = [st[1] for st in steps]
    onsets = [float(getattr(sg, "onset", sg.start)) for sg in segs]
    offsets = [float(getattr(sg, "offset", sg.end)) for sg in segs]
    t_start, t_end = float(segs[0].start), float(segs[-1].end)

    def hold(mode: str, goal, duration: float) -> None:
        """A mode that holds ``goal`` for ``duration`` [s] (a rest of the demonstration)."""
        primitives[mode] = {**space, "discrete": {"goal": _vec(goal), "duration": round(max(duration, 1e-3), 6)}}
        names.append(mode)
        actives.append(mode)
        guards.append({"timeout": round(duration, 6)})

    if onsets[0] - t_start > _MIN_HOLD:  # the first primitive starts where the hand rested
        hold("hold_start", steps[0][2].y0, onsets[0] - t_start)
    for k, (lib_name, seg, dmp, reused) in enumerate(steps, start=1):
        pname = f"s{k:02d}_{lib_name}".replace(".", "_")
        rel = f"{prim_dir_rel}/{pname}.json"
        path = os.path.join(out_dir, rel)
        save_primitive(path, dmp)
        files.append(path)
        rhythmic = isinstance(dmp, RhythmicDMP)
        primitives[pname] = {"file": rel, **space, "goal": _vec(dmp.g),
                             "duration": float(dmp.period if rhythmic else dmp.tau)}
        names.append(pname)
        actives.append(pname)
        move = offsets[k - 1] - onsets[k - 1]
        if rhythmic:  # the phase repeats each cycle: leave after the movement's time
            guards.append({"timeout": round(move, 6)})
        else:
            sw = f"switch_{k}"
            learnable[sw] = {"init": float(switch), "low": 0.5, "high": 1.0}
            guards.append({"phase": {pname: sw}})
        # the rest after this movement: until the next onset, or the demonstration's end
        gap = (onsets[k] if k < len(steps) else t_end) - offsets[k - 1]
        y_rest = getattr(seg, "y_offset", None)
        if y_rest is None:
            y_rest = dmp.g
        if gap > _MIN_HOLD:
            hold(f"{pname}_hold" if k < len(steps) else "hold_end", y_rest, gap)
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
        for k, mode in enumerate(names):
            nxt = names[k + 1] if k + 1 < len(names) else "end"
            modes[mode] = {"active": [actives[k]], "exits": [{"to": nxt, "when": guards[k]}]}
        modes["end"] = {"active": [actives[-1]], "final": True}
        spec["automaton"] = {"start": names[0], "modes": modes}
    else:
        places = {mode: {"active": actives[k]} for k, mode in enumerate(names)}
        places["end"] = {"active": actives[-1]}
        transitions = {}
        for k, mode in enumerate(names):
            nxt = names[k + 1] if k + 1 < len(names) else "end"
            transitions[f"after_{mode}"] = {"in": mode, "out": nxt, "when": guards[k]}
        spec["petri"] = {"places": places, "marking": [names[0]], "transitions": transitions, "final": ["end"]}
    text = yaml.safe_dump(spec, sort_keys=False, default_flow_style=None, width=120)
    skill = loads_skill(text, name=os.path.join(out_dir, f"{name}.yaml"), base_dir=out_dir)
    return SequentialSkill(text, spec, skill, files, t_start, t_end - t_start)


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
