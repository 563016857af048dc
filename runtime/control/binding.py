"""A skill's primitive, bound to a robot: DMP output in its space -> an acceleration constraint.

One `BoundPrimitive` per primitive of a skill, built once when the skill is loaded onto a
robot (frames and joint indices are checked then, not in the tick). In the tick it

1. reads the current value of its space (joint positions, or the frame's position /
   orientation from the model's cached kinematics),
2. on a (re)start, resets its DMP from that value (a continuous start: no jump in the
   desired trajectory) and applies the graph's resets (``g``, ``tau``, ...),
3. advances its DMP one step and hands the desired ``(x_d, ẋ_d, ẍ_d)`` to its constraint
   (`JointAttractor` (4.14-4.16) or `FrameAttractor` (4.22-4.27)), which returns ``(A, b)``.

Channels beyond kinematics (proposal 1.2): a primitive whose DMP carries ``stiffness``
(and optionally ``damping``) channels drives the attractor's gains with them every tick
(variable impedance: ``K_P = stiffness`` [1/s²], ``K_D = damping`` or ``2 sqrt(K_P)``); one
with ``force`` channels (N for a frame position, N m for joints) renders that force through
the attractor: its set-point is moved by ``Λ⁻¹ F / K_P``, with ``Λ⁻¹ = J M⁻¹ Jᵀ`` (``M⁻¹``
for joints) the inverse operational-space inertia, so that the attractor pushes with ``F``
on a surface at the kinematic target, and in free space settles ``Λ⁻¹ F / K_P`` beyond it.
Each channel must have one value per dimension of the space.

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
from .so3 import exp3, log3
from .errors import ControlError


class BoundPrimitive:
    """A `PrimitiveSpec` of a skill bound to a robot model (lives in the tick).

    Parameters
    ----------
    spec : motorik.tasks.PrimitiveSpec
    model : motorik.robots.RobotModel
        Only ``nv`` and frame names are used at construction.
    """

    __slots__ = ("name", "spec", "dmp", "priority", "weight", "constraint", "kind", "frame", "constraint_rows",
                 "joints", "position", "orientation", "error", "_sqrt_w", "_pos", "_force", "_stiff", "_damp",
                 "_plain")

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
            self.constraint_rows = len(self.joints)
        else:
            self.kind = "frame"
            self.frame = space.frame
            self.joints = None
            self.position, self.orientation = bool(space.position), bool(space.orientation)
            mode = "pose" if (self.position and self.orientation) else ("position" if self.position else "orientation")
            self.constraint = FrameAttractor(self.frame, kp, kd, mode=mode)
            self.constraint_rows = 6 if mode == "pose" else 3
        kinds = np.array(getattr(self.dmp, "channel_kinds", None) or ("position",) * self.dmp.n_dims)
        self._pos = np.flatnonzero(kinds == "position")
        self._force = np.flatnonzero(kinds == "force")
        self._stiff = np.flatnonzero(kinds == "stiffness")
        self._damp = np.flatnonzero(kinds == "damping")
        self._plain = len(self._pos) == len(kinds)
        dims = len(self._pos)
        for what, idx in (("force", self._force), ("stiffness", self._stiff), ("damping", self._damp)):
            if len(idx) not in (0, dims):
                raise ControlError(f"primitive {self.name!r}: {len(idx)} {what} channels for a {dims}-dimensional space; "
                                   f"expected 0 or {dims}")
        if len(self._damp) and not len(self._stiff):
            raise ControlError(f"primitive {self.name!r}: damping channels need stiffness channels")
        if len(self._force) and np.ndim(self.constraint.kp) == 2:
            raise ControlError(f"primitive {self.name!r}: force channels need a scalar or per-dimension kp (the set-point "
                               f"offset divides by it), got a full ({len(self._pos)}, {len(self._pos)}) matrix")
        if len(self._force) and self.kind == "frame" and self.orientation:
            raise ControlError(f"primitive {self.name!r}: force channels are supported for joint and frame-position spaces")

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
        if self._plain:
            self.dmp.reset(y0=x, yd0=xd)
        else:  # kinematic dims start where the robot is; the other channels at their own start
            y0, yd0 = self.dmp.y0, np.zeros(self.dmp.n_dims)
            y0[self._pos], yd0[self._pos] = x, xd
            self.dmp.reset(y0=y0, yd0=yd0)
        if resets:
            self.apply(resets)

    def apply(self, resets) -> None:
        """Apply reset values ``{"g": (dims,), "tau": s, ...}`` to the DMP."""
        for key, value in resets.items():
            if key == "g" and not self._plain and np.size(value) == len(self._pos):
                g = self.dmp.g  # a kinematic goal (e.g. pos('panda_hand')) moves the position dims only
                g[self._pos] = value
                value = g
            setattr(self.dmp, key, value)

    def advance(self, dt: float, model, q, qd, coupling=None) -> tuple[np.ndarray, np.ndarray]:
        """Step the DMP by ``dt`` [s] and return this tick's constraint ``(A, b)`` weighted for its level."""
        y, yd, ydd = self.dmp.step(dt, coupling)  # fresh arrays every step: safe to hand over unchecked
        c = self.constraint
        if not self._plain:
            y, yd, ydd = self._channels(model, y, yd, ydd)
        if self.kind == "joint":
            c.set_target(y, yd, ydd, check=False)
        elif self.position and self.orientation:
            c.set_target(y[:3], exp3(y[3:]), yd, ydd, check=False)
        elif self.position:
            c.set_target(y, None, yd, ydd, check=False)
        else:
            c.set_target(None, exp3(y), yd, ydd, check=False)
        A, b = c.compute(model, q, qd)
        e = c.error[:3] if (self.position and self.orientation) else c.error  # [m] for a pose: its position part
        self.error = math.sqrt(e @ e)
        if self._sqrt_w != 1.0:
            return self._sqrt_w * A, self._sqrt_w * b
        return A, b

    def _channels(self, model, y, yd, ydd):
        """Gains from stiffness/damping channels, set-point offset from force channels; returns
        the kinematic part ``(y, ẏ, ÿ)`` (dims,) the attractor tracks."""
        c = self.constraint
        pos = self._pos
        if len(self._stiff):
            kp = np.maximum(y[self._stiff], 1e-6)  # [1/s²]; a stiffness trajectory never goes negative
            c.kp = kp
            c.kd = np.maximum(y[self._damp], 0.0) if len(self._damp) else 2.0 * np.sqrt(kp)
        x_d = y[pos]
        if len(self._force):
            F = y[self._force]
            kp = c.kp
            if self.kind == "joint":
                j = self.joints
                lam_inv = np.linalg.inv(model.M)[np.ix_(j, j)]  # joint-space "operational" inertia⁻¹
            else:
                J = model.jacobian(self.frame)[:3]
                lam_inv = J @ np.linalg.solve(model.M, J.T)  # Λ⁻¹ = J M⁻¹ Jᵀ [1/kg]
            x_d = x_d + (lam_inv @ F) / kp  # [m] or [rad]: Λ⁻¹ F / K_P
        return x_d, yd[pos], ydd[pos]
