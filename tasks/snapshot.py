"""The plain data a task graph reads (`Snapshot`) and answers (`Step`) once per tick."""
from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping, NamedTuple

import numpy as np

_EMPTY = np.zeros(0)
_EMPTY.setflags(write=False)
NO_RESETS: Mapping[str, Mapping[str, Any]] = MappingProxyType({})


@dataclass(slots=True)
class Snapshot:
    """The continuous state of one tick, as the runtime sees it.

    Mutable on purpose: the runtime may keep one instance and overwrite its fields every
    tick (no allocation). The graph never keeps a reference to it or its arrays across
    ticks (vector resets are copied).

    Attributes
    ----------
    t : float
        Time [s].
    q, qd : (n,) arrays
        Joint positions [rad] and velocities [rad/s] in the model's order.
    phase : dict str -> float
        Phase in [0, 1] of each primitive (every primitive of the skill, not only the
        active ones; one that never ran has phase 0). Missing entries read as 0.
    done : dict str -> bool
        Each primitive's own end flag (phase >= 1); used by ``done('p')`` for a
        primitive without ``done_when``. Missing entries read as False.
    frames : dict str -> (3,) array
        Positions [m] in the base frame of at least ``Skill.frames_used``.
    errors : dict str -> float
        Tracking error of each active primitive to its moving set-point (the DMP's
        current desired value, not its goal) in its space ([m] or [rad]); missing
        entries read as +inf (never "converged").
    events : frozenset of str
        External events that arrived since the previous tick.
    goals : dict str -> (dims,) array
        Each primitive's current goal ``g`` in its space (after resets and ``set``), as
        of the last tick it was active (or the skill's start). Read by ``goal('p')``.
    goal_dist : dict str -> float
        Distance of each active primitive's space to its current goal: [m] for a frame
        position (a pose: its position part), [rad] for joints (the norm over its joints)
        and for an orientation-only frame (the rotation angle). Missing entries read as +inf.
    goal_angle : dict str -> float
        Rotation angle [rad] from the frame's orientation to the goal orientation, for
        active primitives that drive an orientation. Missing entries read as +inf.
    speeds : dict str -> float
        Speed of each active primitive's space: [m/s] for a frame position (a pose: the
        linear part), [rad/s] for joints (norm) and orientations. Missing entries read as +inf.
    since_progress : dict str -> float
        Time [s] since each tracked primitive's goal distance (or angle) last shrank by a
        progress step (`motorik.tasks.criteria.PROGRESS_STEPS`); what ``stalled`` reads.
        Missing entries read as 0 (not stalled).
    objects : dict str -> (3,) array
        World positions [m] of at least ``Skill.objects_used`` (scene objects).
    contacts : frozenset
        Who touches whom after the last physics step: sorted name pairs ``(a, b)`` and every
        single name in contact (objects, and sensors for the bodies beyond their links).
    forces, torques : dict str -> (3,) array
        Contact force [N] and torque [N m], world axes, of at least ``Skill.forces_used``:
        a sensor's measurement, or the net contact wrench on an object.
    """

    t: float = 0.0
    q: np.ndarray = field(default_factory=lambda: _EMPTY)
    qd: np.ndarray = field(default_factory=lambda: _EMPTY)
    phase: dict[str, float] = field(default_factory=dict)
    done: dict[str, bool] = field(default_factory=dict)
    frames: dict[str, np.ndarray] = field(default_factory=dict)
    errors: dict[str, float] = field(default_factory=dict)
    events: frozenset[str] = frozenset()
    goals: dict[str, np.ndarray] = field(default_factory=dict)
    goal_dist: dict[str, float] = field(default_factory=dict)
    goal_angle: dict[str, float] = field(default_factory=dict)
    speeds: dict[str, float] = field(default_factory=dict)
    since_progress: dict[str, float] = field(default_factory=dict)
    objects: dict[str, np.ndarray] = field(default_factory=dict)
    contacts: frozenset = frozenset()
    forces: dict[str, np.ndarray] = field(default_factory=dict)
    torques: dict[str, np.ndarray] = field(default_factory=dict)


class TransitionEvent(NamedTuple):
    """One switch of the task graph: a mode change, a fired Petri transition, a fallback.

    Attributes
    ----------
    t : float
        Time of the tick [s] (the snapshot's ``t``).
    name : str
        The edge's name (``"a->b"`` unless named), the transition's name, ``"start"`` for
        entering the start mode / initial marking, ``"<mode>.violated"`` for a fallback.
    source, target : str
        Mode names; for a Petri transition its input and output places
        (``"reaching+posing"``; ``""`` for none). ``source`` is ``""`` for ``"start"``.
    guard : str
        The guard that fired, as an expression (``"true"`` without ``when:``,
        ``"not (<invariant>)"`` for a fallback, ``"start"`` on entering the start).
    label : str
        The mode, or the whole marking, after the switch.
    """

    t: float
    name: str
    source: str
    target: str
    guard: str
    label: str

    @property
    def message(self) -> str:
        """One line for an event log, e.g. ``"join: reaching+posing -> holding when done('reach') (t=2.501 s)"``."""
        src = self.source or "(none)"
        tgt = self.target or "(none)"
        where = "" if self.label == self.target else f" [now {self.label}]"
        return f"{self.name}: {src} -> {tgt}{where} when {self.guard} (t={self.t:.3f} s)"

    def fields(self) -> dict:
        """The structured form for an event payload: ``{from, to, guard, name, label, graph_t}``."""
        return {"from": self.source, "to": self.target, "guard": self.guard, "name": self.name,
                "label": self.label, "graph_t": self.t}


NO_TRANSITIONS: tuple[TransitionEvent, ...] = ()


class Step(NamedTuple):
    """What a task graph answers for one tick.

    Attributes
    ----------
    active : tuple of str
        Active primitives, highest priority first (stable: declaration order within a
        priority level).
    started : tuple of str
        Primitives that (re)started this tick: the runtime resets each from the current
        state in its space (continuous start) and then applies ``resets[name]``.
    stopped : tuple of str
        Primitives that stopped being active this tick.
    events : tuple of str
        Events of this tick: the external ones from the snapshot, then internal ones
        (``'<primitive>.done'`` when a completion criterion becomes true,
        ``'<mode>.violated'`` when an invariant fails with a fallback).
    done : bool
        The skill is complete: a final mode / final marking is reached *and* every
        primitive active in it is done (its ``done_when``; default: phase >= 1). A final
        mode therefore holds its primitives until they finish (a "final hold" needs no
        extra mode); one without primitives completes on entry.
    label : str
        The mode name, or the marking as ``"reach_a+reach_b"`` (``"p*2"`` for two tokens).
    resets : mapping str -> mapping str -> float or (n,) array
        Parameter updates evaluated from the reset expressions, e.g.
        ``{"reach": {"g": array([...]), "tau": 1.5}}``. For a started primitive apply them
        after the continuous start; for one that stays active (an edge that only moves
        a goal) apply them directly.
    transitions : tuple of TransitionEvent
        The switches of this tick, in firing order (empty in a steady tick): the runtime
        emits each as a ``transition`` event (``TransitionEvent.message``/``fields()``).
    """

    active: tuple[str, ...]
    started: tuple[str, ...]
    stopped: tuple[str, ...]
    events: tuple[str, ...]
    done: bool
    label: str
    resets: Mapping[str, Mapping[str, Any]] = NO_RESETS
    transitions: tuple[TransitionEvent, ...] = NO_TRANSITIONS
