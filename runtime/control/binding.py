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

Arrival (what a primitive knows about itself, for the guard terms ``goal_dist``,
``goal_angle``, ``speed('p')`` and ``goal``): after each advance, the distance of its space
to the DMP's *current* goal ``g`` (read every tick, so it follows resets and ``set``), the
rotation angle to the goal orientation, and the speed of its space. Unlike ``error`` (the
distance to the moving set-point) these say whether the robot has arrived.

Orientation (``motorik.primitives.quaternion``): the DMP's three orientation dimensions are
the *goal chart* ``y = g + log(exp(g)ᵀ R)`` of the frame's world orientation ``R``, with ``g``
the goal rotation vector the skill gives (the DMP's own goal for those dimensions). A start
enters as the shortest rotation to the goal (``|y − g| <= π``, whichever rotation vector
writes the goal: ``±π`` about an axis give the same movement), the desired orientation is
``R_d = exp(g) exp(y − g)``, and its angular velocity and acceleration are exact
(``ω = R_d J_r(ρ) ẏ``, ``ω̇ = R_d (J_r ÿ + J̇_r ẏ)``, ``ρ = y − g``). A reset of ``g`` during
an execution re-expresses the DMP's state and start about the new goal (`rechart`): the
desired orientation and angular velocity do not jump.
"""
from __future__ import annotations

import math

import numpy as np

from motorik.primitives import goal_chart, goal_chart_change, goal_chart_orientation
from motorik.primitives.rotations import matrix_from_rotvec

from .constraints._gains import apply_gain
from .constraints.frame_attractor import FrameAttractor
from .constraints.joint_attractor import JointAttractor
from .errors import ControlError

_dist, _hypot = math.dist, math.hypot


class ArrivalReport:
    """What every bound primitive tells the guards after its advance: ``goal`` (dims,),
    ``goal_dist`` [m | rad], ``goal_angle`` [rad] and ``speed`` [m/s | rad/s] (see the module doc)."""

    __slots__ = ()

    def report(self, S) -> None:
        """Write this tick's arrival values into a `motorik.tasks.Snapshot`'s dicts (``goals``,
        ``goal_dist``, ``goal_angle``, ``speeds``), where the guards read them next tick."""
        n = self.name
        S.goals[n], S.goal_dist[n], S.goal_angle[n], S.speeds[n] = self.goal, self.goal_dist, self.goal_angle, self.speed

    def retract(self, S) -> None:
        """The primitive stopped: its distance, angle and speed read as +inf again (its goal stays)."""
        for d in (S.goal_dist, S.goal_angle, S.speeds):
            d.pop(self.name, None)


class BoundPrimitive(ArrivalReport):
    """A `PrimitiveSpec` of a skill bound to a robot model (lives in the tick).

    Parameters
    ----------
    spec : motorik.tasks.PrimitiveSpec
    model : motorik.robots.RobotModel
        Only ``nv`` and frame names are used at construction.
    """

    __slots__ = ("name", "spec", "dmp", "priority", "weight", "constraint", "kind", "frame", "constraint_rows",
                 "joints", "position", "orientation", "error", "_sqrt_w", "_pos", "_force", "_stiff", "_damp",
                 "_plain", "goal", "goal_dist", "goal_angle", "speed", "_ori", "_ori_dims", "_goal_key", "_G",
                 "stop_error", "motion")

    def __init__(self, spec, model):
        self.name = spec.name
        self.spec = spec
        self.dmp = spec.dmp
        self.priority = int(spec.priority)
        self.weight = float(spec.weight)
        self._sqrt_w = float(np.sqrt(self.weight))
        self.error = float("inf")
        self.stop_error = float("inf")  # all its rows' tracking error (a pose: [m] and [rad]): its phase stopping
        self.motion = float("inf")  # ‖ẍ_d + K_D ẋ_d‖ of its rows: what slowing its phase can take off its demand
        # arrival, after each advance: goal (dims,), goal distance [m | rad], goal angle [rad]
        # (inf without an orientation), speed of the space [m/s | rad/s]
        self.goal = np.asarray(self.dmp.g, dtype=float)
        self.goal_dist = self.goal_angle = self.speed = float("inf")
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
        # the orientation part: rows of the kinematic (y, ẏ, ÿ) and DMP dimensions (goal chart)
        self._ori = None
        self._ori_dims = None
        if self.kind == "frame" and self.orientation:
            self._ori = slice(3, 6) if self.position else slice(0, 3)
            self._ori_dims = self._pos[self._ori]
        self._goal_key = None  # the goal rotation vector exp(g) was last computed for
        self._G = None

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
        if self.orientation:  # the goal chart of the current orientation: the short way to the goal
            y, yd = goal_chart(self.dmp.g[self._ori_dims], model.rotation(self.frame), v[3:])
            parts_x.append(y)
            parts_v.append(yd)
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
        """Apply reset values ``{"g": (dims,), "tau": s, ...}`` to the DMP.

        A new goal of an orientation primitive re-expresses the DMP's state and start about
        it (`rechart`), so that the desired orientation does not jump."""
        for key, value in resets.items():
            if key == "g" and not self._plain and np.size(value) == len(self._pos):
                g = self.dmp.g  # a kinematic goal (e.g. pos('panda_hand')) moves the position dims only
                g[self._pos] = value
                value = g
            if key == "g" and self._ori_dims is not None:
                old = self.dmp.g
                setattr(self.dmp, key, value)
                y, yd = self.rechart(old, *self.dmp.state)
                y0, _ = self.rechart(old, self.dmp.y0, np.zeros(self.dmp.n_dims))
                self.dmp.y0 = y0
                self.dmp.set_state(y, yd)
                continue
            setattr(self.dmp, key, value)

    def rechart(self, g_old, y, yd) -> tuple[np.ndarray, np.ndarray]:
        """A DMP state ``(y, ẏ)`` (n_dims,) whose orientation dimensions are in the goal chart of
        ``g_old`` (n_dims,) moved to the chart of the DMP's current goal (same orientation and
        angular velocity); the other dimensions unchanged. Identity for other primitives."""
        if self._ori_dims is None:
            return y, yd
        d = self._ori_dims
        g_new = self.dmp.g
        g_old = np.asarray(g_old, dtype=float)
        if np.array_equal(g_old[d], g_new[d]):
            return y, yd
        y, yd = np.array(y, dtype=float), np.array(yd, dtype=float)
        y[d], yd[d] = goal_chart_change(g_old[d], g_new[d], y[d], yd[d])
        return y, yd

    def _goal_rotation(self, g_ori: np.ndarray) -> np.ndarray:
        """``exp(g)`` (3, 3) of the orientation goal, recomputed only when the goal changed."""
        key = (float(g_ori[0]), float(g_ori[1]), float(g_ori[2]))
        if key != self._goal_key:
            self._G = matrix_from_rotvec(g_ori)
            self._goal_key = key
        return self._G

    def advance(self, dt: float, model, q, qd, coupling=None) -> tuple[np.ndarray, np.ndarray]:
        """Step the DMP by ``dt`` [s] and return this tick's constraint ``(A, b)`` weighted for its level."""
        y, yd, ydd = self.dmp.step(dt, coupling)  # fresh arrays every step: safe to hand over unchecked
        c = self.constraint
        if not self._plain:
            y, yd, ydd = self._channels(model, y, yd, ydd)
        if self.kind == "joint":
            c.set_target(y, yd, ydd, check=False)
        elif self.orientation:
            o = self._ori
            g_ori = self.dmp.g[self._ori_dims]
            R_d, w_d, wd_d = goal_chart_orientation(g_ori, y[o], yd[o], ydd[o], self._goal_rotation(g_ori))
            if self.position:
                c.set_target(y[:3], R_d, np.concatenate((yd[:3], w_d)), np.concatenate((ydd[:3], wd_d)), check=False)
            else:
                c.set_target(None, R_d, w_d, wd_d, check=False)
        else:
            c.set_target(y, None, yd, ydd, check=False)
        A, b = c.compute(model, q, qd)
        pose = self.position and self.orientation
        e = c.error[:3] if pose else c.error  # [m] for a pose: its position part
        self.error = math.sqrt(e @ e)
        self.stop_error = math.sqrt(c.error @ c.error) if pose else self.error
        if self.kind == "joint":
            m = c.qdd_d + apply_gain(c.kd, c.qd_d)
        else:
            m = c.xdd_d + apply_gain(c.kd, c.xd_d)
        self.motion = math.sqrt(m @ m) * self._sqrt_w
        self.arrival(model, q, qd)
        if self._sqrt_w != 1.0:
            return self._sqrt_w * A, self._sqrt_w * b
        return A, b

    def arrival(self, model, q, qd) -> None:
        """``goal``, ``goal_dist``, ``goal_angle`` and ``speed`` at the cached state (see the module doc).

        `model` needs ``position(frame)``, ``rotation(frame)`` and ``jacobian(frame)`` of the
        cached kinematics (a `RobotModel`); the compiled path computes the same values in the
        core (``PrimitiveCore::arrival``, `CompiledSkill.report`) and the tests hold them equal. The goal
        is read from the DMP every tick (a copy), so it follows resets and ``set``. Lives in
        the tick: the small vectors go through Python floats (``math.dist``/``hypot``), several
        times faster than numpy on 3-vectors; the goal's rotation matrix is kept until the
        goal changes."""
        g = self.dmp.g
        if not self._plain:
            g = g[self._pos]
        self.goal = g
        if self.kind == "joint":
            j = self.joints
            self.goal_dist = _dist(g.tolist(), q[j].tolist())  # [rad]
            self.speed = _hypot(*qd[j].tolist())  # [rad/s]
            self.goal_angle = math.inf
            return
        f = self.frame
        v = (model.jacobian(f) @ qd).tolist()  # [linear; angular] world-aligned
        if self.position:
            self.goal_dist = _dist(g[:3].tolist(), model.position(f).tolist())  # [m]
            self.speed = _hypot(v[0], v[1], v[2])  # [m/s]
        if self.orientation:
            R_g = self._goal_rotation(g[3:] if self.position else g)  # cached until the goal changes
            # rotation angle of R_g Rᵀ from its trace: cos θ = (tr - 1) / 2
            c = (float(np.einsum("ij,ij->", R_g, model.rotation(f))) - 1.0) * 0.5
            self.goal_angle = math.acos(1.0 if c > 1.0 else (-1.0 if c < -1.0 else c))  # [rad]
            if not self.position:
                self.goal_dist = self.goal_angle
                self.speed = _hypot(v[3], v[4], v[5])  # [rad/s]
        else:
            self.goal_angle = math.inf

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
