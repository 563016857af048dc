"""What a primitive acts on and how hard: spaces, gains, and the `PrimitiveSpec` record."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import Loc


@dataclass(frozen=True, slots=True)
class JointSpace:
    """The primitive drives the joints ``indices`` (model q order); dims = len(indices)."""

    indices: tuple[int, ...]

    @property
    def dims(self) -> int:
        return len(self.indices)


@dataclass(frozen=True, slots=True)
class FrameSpace:
    """The primitive drives a frame in the base frame.

    dims = 3 if position (x, y, z [m]) + 3 if orientation (the goal chart ``g + log(exp(g)ᵀ R)``
    of the frame's orientation about its goal rotation vector ``g`` [rad], see
    motorik.primitives.quaternion); position comes first.
    """

    frame: str
    position: bool = True
    orientation: bool = False

    @property
    def dims(self) -> int:
        return 3 * int(self.position) + 3 * int(self.orientation)


@dataclass(frozen=True, slots=True)
class Gains:
    """Attractor gains of the primitive's task constraint, ``ẍ = ẍ_d + kd (ẋ_d - ẋ) + kp (x_d - x)``.

    kp [1/s²] and kd [1/s] are floats or (dims,) arrays.
    """

    kp: Any = 100.0
    kd: Any = 20.0


# a primitive's ``on_limits``: what gives way when the joint limits (or a torque bound) keep it
# from following its DMP (runtime/loop/active_skill.py)
ON_LIMITS = {
    "stretch": "its time: the phase slows until the robot can follow, the path is kept (a pose keeps its "
               "position first and its orientation on the path by the stretch)",
    "keep_orientation": "its time, as stretch, but a pose keeps its orientation first and its position yields",
    "trade": "its path: the phase keeps its time and the level's rows are traded in the metric",
}


@dataclass(eq=False)
class PrimitiveSpec:
    """One primitive of a skill, as the runtime needs it.

    Attributes
    ----------
    name : str
    dmp : DiscreteDMP | RhythmicDMP
        The skill's own instance (the runtime may step it or copy it).
    space : JointSpace | FrameSpace
    gains : Gains
    priority : int
        0 = highest; a larger number is a lower, strictly subordinate level (null space of
        the levels above); equal numbers share a level and are superimposed.
    weight : float
        Relative weight within its level.
    kind : {"discrete", "rhythmic"}
    loc : Loc
        Where the primitive is declared.
    done_when : str
        Its completion criterion as an expression (what ``done('name')`` means).
    goal_set : bool
        Whether the skill gives its DMP a goal (inline ``goal:``, a file or library entry,
        or a reset of ``g``); `check` warns about a discrete primitive whose goal nothing sets.
    force : ForceSpec or None
        The primitive presses on the world through a force law (``force:``, tasks/force_spec.py).
    goal_loc : Loc or None
        Where the skill writes its goal (``goal:``, a rhythmic ``anchor:``), for `check`'s
        warnings about goals the robot cannot reach; None when a reset or a file sets it.
    on_limits : {"stretch", "keep_orientation", "trade"}
        What gives way when the joint limits keep it from following its DMP (`ON_LIMITS`).
    """

    name: str
    dmp: Any
    space: JointSpace | FrameSpace
    gains: Gains = field(default_factory=Gains)
    priority: int = 0
    weight: float = 1.0
    kind: str = "discrete"
    loc: Loc = field(default_factory=Loc)
    done_when: str = ""
    goal_set: bool = True
    force: Any = None
    goal_loc: Loc | None = None
    on_limits: str = "stretch"

    @property
    def dims(self) -> int:
        return self.space.dims

    def __repr__(self) -> str:
        return (f"PrimitiveSpec({self.name!r}, {self.kind}, {self.space}, priority={self.priority}, "
                f"weight={self.weight})")


def space_kind(space: JointSpace | FrameSpace) -> str:
    """``"joints"``, ``"position"``, ``"orientation"`` or ``"pose"`` (a frame's position and orientation)."""
    if isinstance(space, JointSpace):
        return "joints"
    if space.position and space.orientation:
        return "pose"
    return "position" if space.position else "orientation"


def as_gain(value: Any, dims: int) -> float | np.ndarray:
    """A gain as a float or a read-only (dims,) array."""
    if isinstance(value, (list, tuple, np.ndarray)):
        arr = np.asarray(value, dtype=float).reshape(-1)
        arr.setflags(write=False)
        return arr
    return float(value)
