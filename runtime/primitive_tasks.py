"""A skill's primitive, bound to a robot: DMP output in its space -> an acceleration constraint.

One `BoundPrimitive` per primitive of a skill, built once when the skill is loaded onto a
robot (frames and joint indices are checked then, not in the tick). In the tick it

1. reads the current value of its space (joint positions, or the frame's position /
   orientation from the model's cached kinematics),
2. on a (re)start, resets its DMP from that value (a continuous start: no jump in the
   desired trajectory) and applies the graph's resets (``g``, ``tau``, ...),
3. advances its DMP one step and hands the desired ``(x_d, ẋ_d, ẍ_d)`` to its constraint
   (`JointAttractor` (4.14-4.16) or `FrameAttractor` (4.22-4.27)), which returns ``(A, b)``.

Orientation: the DMP's three dimensions are a rotation vector ``r`` of the frame's world
orientation (``R = exp(r)``); its derivatives are used as angular velocity and
acceleration, which is exact for rotations about a fixed axis and a first-order
approximation otherwise (documented model error, small for the slow orientation changes
primitives describe).
"""
from __future__ import annotations

import math

import numpy as np

from .constraints.frame_attractor import FrameAttractor
from .constraints.joint_attractor import JointAttractor
from .constraints._so3 import log3


def _exp3(r: np.ndarray) -> np.ndarray:
    """Rotation matrix of the rotation vector ``r`` (3,) (Rodrigues)."""
    theta = float(np.sqrt(r @ r))
    K = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    if theta < 1e-12:
        return np.eye(3) + K
    K /= theta
    return np.eye(3) + np.sin(theta) * K + (1.0 - np.cos(theta)) * (K @ K)


class BoundPrimitive:
    """A `PrimitiveSpec` of a skill bound to a robot model (lives in the tick).

    Parameters
    ----------
    spec : motorik.tasks.PrimitiveSpec
    model : motorik.robots.RobotModel
        Only ``nv`` and frame names are used at construction.
    """

    __slots__ = ("name", "spec", "dmp", "priority", "weight", "constraint", "kind", "frame",
                 "joints", "position", "orientation", "error", "_sqrt_w")

    def __init__(self, spec, model):
        self.name = spec.name
        self.spec = spec
        self.dmp = spec.dmp
        self.priority = int(spec.priority)
        self.weight = float(spec.weight)
        self._sqrt_w = float(np.sqrt(self.weight))
        self.error = float("inf")
        kp, kd = spec.gains.kp, spec.gains.kd
        space = spec.space
        if hasattr(space, "indices"):
            self.kind = "joint"
            self.joints = np.asarray(space.indices, dtype=int)
            self.frame = None
            self.position = self.orientation = False
            self.constraint = JointAttractor(model.nv, kp, kd, joints=self.joints)
        else:
            self.kind = "frame"
            self.frame = space.frame
            self.joints = None
            self.position, self.orientation = bool(space.position), bool(space.orientation)
            mode = "pose" if (self.position and self.orientation) else ("position" if self.position else "orientation")
            self.constraint = FrameAttractor(self.frame, kp, kd, mode=mode)

    # -- the current value of the primitive's space ------------------------------------
    def current(self, model, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """``(x, ẋ)`` of the space at the cached state: each (dims,)."""
        if self.kind == "joint":
            return q[self.joints], qd[self.joints]
        J = model.jacobian(self.frame)
        v = J @ qd
        parts_x, parts_v = [], []
        if self.position:
            parts_x.append(model.position(self.frame))
            parts_v.append(v[:3])
        if self.orientation:
            parts_x.append(log3(model.rotation(self.frame)))
            parts_v.append(v[3:])
        return np.concatenate(parts_x), np.concatenate(parts_v)

    def start(self, model, q, qd, resets) -> None:
        """Continuous (re)start from the current state, then the graph's resets."""
        x, xd = self.current(model, q, qd)
        self.dmp.reset(y0=x, yd0=xd)
        if resets:
            self.apply(resets)

    def apply(self, resets) -> None:
        """Apply reset values ``{"g": (dims,), "tau": s, ...}`` to the DMP."""
        for key, value in resets.items():
            setattr(self.dmp, key, value)

    def advance(self, dt: float, model, q, qd, coupling=None) -> tuple[np.ndarray, np.ndarray]:
        """Step the DMP by ``dt`` [s] and return this tick's constraint ``(A, b)`` weighted for its level."""
        y, yd, ydd = self.dmp.step(dt, coupling)  # fresh arrays every step: safe to hand over unchecked
        c = self.constraint
        if self.kind == "joint":
            c.set_target(y, yd, ydd, check=False)
            e = y - q[self.joints]
        elif self.position and self.orientation:
            c.set_target(y[:3], _exp3(y[3:]), yd, ydd, check=False)
            e = y[:3] - model.position(self.frame)
        elif self.position:
            c.set_target(y, None, yd, ydd, check=False)
            e = y - model.position(self.frame)
        else:
            R_d = _exp3(y)
            c.set_target(None, R_d, yd, ydd, check=False)
            e = log3(R_d @ model.rotation(self.frame).T)
        self.error = math.sqrt(e @ e)
        A, b = c.compute(model, q, qd)
        if self._sqrt_w != 1.0:
            return self._sqrt_w * A, self._sqrt_w * b
        return A, b
