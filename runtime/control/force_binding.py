"""A pressing primitive bound to a robot and a sensor: motion in a surface's plane, force along its normal.

A `ForcePrimitive` replaces the `BoundPrimitive` of a primitive with a ``force:`` block
(tasks/force_spec.py). Its DMP still gives the frame's desired motion; the force law decides
what happens along the surface normal ``n`` (world axes, away from the surface), and the
measured force of the scene's sensor closes the loop (the table pushes the hand along
``+n``: ``F_meas = n · F_sensor``).

``hybrid`` — hybrid position/force control (4.37)-(4.40) in the rows the solver stacks:

* motion rows ``T J q̈ = T (ẍ_d + K_D (ẋ_d − ẋ) + K_P (x_d − x) − J̇ q̇)`` with ``T`` (2, 3)
  the surface's tangent directions: the DMP's motion projected into the plane (4.22)-(4.27);
* the contact row of `HybridForce` (4.37), ``nᵀ J q̈ = −nᵀ J̇ q̇ − k_d Φ̇ − k_p Φ`` with
  ``Φ = nᵀ (x − x_s)`` and ``x_s`` where the primitive started (on the surface), plus the
  commanded force. (4.38) puts ``J_Φᵀ F`` into the joint-space law ``u1``, but the solver
  then removes every part of ``u1`` that would accelerate along the constraint (4.40): on a
  real surface the robot would not push at all. The force is therefore written into the
  row as the acceleration it would cause in free space, ``−(nᵀ Λ⁻¹ n) F`` with
  ``Λ⁻¹ = J M⁻¹ Jᵀ``: where the surface stops the hand, the contact answers with exactly
  ``F`` (``f_c = Λ ẍ*`` when the rigid contact holds ``ẍ_n = 0``), under every metric and
  inside the joint limits the solver enforces;
* the commanded force ``F = F_d + k_i ∫ (F_d − F_meas) dt`` (integral clamped to ``±F_d``)
  corrects what the model does not know;
* the measured wrench other than the normal force — friction in the plane and the moments
  it makes about the frame — is the external force of (4.31) that the model lacks: every row
  subtracts the acceleration it causes, ``b ← b − A M⁻¹ J₆ᵀ W`` with ``W = [(I − n nᵀ) F_s; τ_s]``,
  so the motion in the plane does not lag the friction and the friction does not leak into
  the normal force through the off-diagonal terms of ``Λ``. (The normal component is left
  out: compensating it too would turn the contact row into an integrator of the force.)

``impedance`` — (4.32)-(4.33) through `Impedance`: ``M_d (ẍ_d − ẍ) + D_d (ẋ_d − ẋ) + P_d
(x_d − x) = F_C`` with ``F_C = −F_sensor`` (the force the robot exerts, as in (4.31)) and the
DMP's motion in the plane. Against a rigid surface the commanded acceleration cannot happen,
the contact answers it (``f = Λ_n a*``), and the loop settles at ``f = P_d e Λ_n / (Λ_n + M_d)``
rather than ``P_d e``; so the normal set-point is put ``e = target (Λ_n + M_d) / (P_d Λ_n)``
into the surface from where the primitive started (``Λ_n = 1 / (nᵀ J M⁻¹ Jᵀ n)``, the arm's
apparent mass along the normal at the start). The measured force closes an algebraic loop of
gain ``Λ_n / M_d`` from one tick to the next: it is stable only for ``M_d > Λ_n`` (a desired
inertia above the arm's own; a few kg for the Panda's hand), which the default 10 kg is.

Both laws also hold the frame's orientation where the primitive started (three more rows,
the orientation law of `FrameAttractor` with ``ORIENTATION_KP``/``KD``): a sponge dragged with
friction would otherwise tilt onto an edge and chatter.

``push`` — the DMP drives the frame in all three directions (it pushes an object along a
stroke, as in box tumbling) and the force is superimposed on that motion: ``−(J M⁻¹ Jᵀ n) F``
added to the attractor's rows, the acceleration that pressing with ``F`` along ``−n`` would
cause in free space; where the object resists, the hand presses on it with ``F`` beyond what
the attractor alone gives. While there is contact (``F_meas > 0.1 F_d``) the measured force
corrects ``F`` (integral, as for ``hybrid``), so a steady contact settles at ``target``
whatever the stroke itself presses with.

The primitive's ``error`` is the tracking error in the plane [m] (all three directions for ``push``).
"""
from __future__ import annotations

import math

import numpy as np

from motorik.tasks.force_spec import LAWS as DECLARED_LAWS

from .binding import ArrivalReport
from .constraints.frame_attractor import FrameAttractor
from .constraints.hybrid_force import HybridForce
from .constraints.impedance import Impedance
from .errors import ControlError

__all__ = ["ForcePrimitive", "FORCE_LAWS", "tangent_basis", "ORIENTATION_KP", "ORIENTATION_KD"]

# The one registry of the force laws: every law the skill format declares
# (tasks/force_spec.LAWS) -> its code in the compiled core (core/primitive_core.hpp) and the
# proposal's equations; the reference path (`ForcePrimitive`) and the core (compiled.py) both
# read it, so a law cannot be added to one and forgotten by the other.
FORCE_LAWS = {
    "hybrid": (1, "(4.37)-(4.40) position/force split, joint-space force term"),
    "push": (2, "position law with an integral on the normal force"),
    "impedance": (3, "(4.32)-(4.33) task-space impedance on the measured force"),
}
if set(FORCE_LAWS) != set(DECLARED_LAWS):  # pragma: no cover - a law added to the format but not here
    raise ImportError(f"force laws of the format {sorted(DECLARED_LAWS)} != the runtime's {sorted(FORCE_LAWS)}")

ORIENTATION_KP = 2500.0  # [1/s²] holding the frame's orientation while pressing
ORIENTATION_KD = 100.0  # [1/s]


def tangent_basis(n: np.ndarray) -> np.ndarray:
    """Two orthonormal directions (2, 3) perpendicular to the unit vector ``n``."""
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = np.cross(n, a)
    t1 /= np.linalg.norm(t1)
    return np.vstack((t1, np.cross(n, t1)))


class ForcePrimitive(ArrivalReport):
    """A frame-position primitive that presses on the world (lives in the tick).

    Parameters
    ----------
    spec : motorik.tasks.PrimitiveSpec
        With ``spec.force`` a `motorik.tasks.force_spec.ForceSpec`.
    model : motorik.robots.RobotModel
    sim : motorik.robots.Simulation
        Holds the sensor named by the force spec.
    params : dict, optional
        The skill's learnable values (a ``target`` given by a learnable's name reads it here).
    """

    kind = "frame"
    joints = None
    position, orientation = True, False
    constraint_rows = 6  # three of the law, three holding the orientation

    def __init__(self, spec, model, sim, params=None):
        f = spec.force
        self.name, self.spec, self.dmp = spec.name, spec, spec.dmp
        self.priority, self.weight = int(spec.priority), float(spec.weight)
        self._sqrt_w = math.sqrt(self.weight)
        self.frame = spec.space.frame
        if f.law not in FORCE_LAWS:
            raise ControlError(f"primitive {self.name!r}: force law {f.law!r} unknown; laws: {', '.join(FORCE_LAWS)}")
        self.law = f.law
        # arrival (ArrivalReport): of the frame's position, like a frame-position BoundPrimitive
        self.goal = np.asarray(self.dmp.g, dtype=float)
        self.goal_dist = self.speed = math.inf
        self.goal_angle = math.inf
        sensor = getattr(sim, "sensors", {}).get(f.sensor)
        if sensor is None:
            raise ControlError(f"primitive {self.name!r}: the world has no force sensor {f.sensor!r}")
        self.sensor = sensor
        if getattr(self.dmp, "channel_kinds", None) and any(k != "position" for k in self.dmp.channel_kinds):
            raise ControlError(f"primitive {self.name!r}: a pressing primitive takes its force from 'force:', "
                               "not from force/stiffness channels")
        self.n = np.asarray(f.normal, dtype=float)
        self.T = tangent_basis(self.n)
        self.target = float(params[f.target_param]) if (params and f.target_param) else float(f.target)  # [N]
        self.gain = float(f.gain)
        self.error = float("inf")
        self.force_cmd = self.target  # [N] commanded along -n (hybrid)
        self.force_meas = 0.0  # [N] measured along +n (what the surface pushes back with)
        self._integral = 0.0
        self._x_s = np.zeros(3)
        kp, kd = spec.gains.kp, spec.gains.kd
        if self.law in ("hybrid", "push"):
            self.constraint = FrameAttractor(self.frame, kp, kd, mode="position")
        if self.law == "hybrid":
            self.contact = HybridForce(self.frame, [self.n], [self.target], np.zeros(3), kp=f.kp, kd=f.kd)
        elif self.law == "impedance":
            self.constraint = Impedance(self.frame, f.mass, f.damping, f.stiffness, mode="position")
            self._mass, self._stiffness = float(f.mass), float(f.stiffness)
            self._depth = self.target / f.stiffness  # [m] normal set-point into the surface (set at start)
        self.orient = FrameAttractor(self.frame, ORIENTATION_KP, ORIENTATION_KD, mode="orientation")
        self._zero3 = np.zeros(3)
        self._rows = np.zeros((6, model.nv))
        self._b = np.zeros(6)

    # -- the same face as BoundPrimitive ---------------------------------------------------
    def current(self, model, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """``(x (3,), ẋ (3,))`` of the frame at the cached state."""
        return model.position(self.frame), (model.jacobian(self.frame) @ qd)[:3]

    def start(self, model, q, qd, resets) -> None:
        """Continuous start from the current state; the surface point is where the frame is now."""
        x, xd = self.current(model, q, qd)
        self.dmp.reset(y0=x, yd0=xd)
        self._x_s = np.array(x)
        self.orient.set_target(None, np.array(model.rotation(self.frame)), self._zero3, self._zero3, check=False)
        if self.law == "hybrid":
            self.contact.x_s = self._x_s
        elif self.law == "impedance":
            J = model.jacobian(self.frame)[:3]
            lam_n = 1.0 / float(self.n @ J @ np.linalg.solve(model.M, J.T @ self.n))  # [kg]
            self._depth = self.target * (lam_n + self._mass) / (self._stiffness * lam_n)
        self._integral = 0.0
        if resets:
            self.apply(resets)

    def apply(self, resets) -> None:
        """Apply reset values ``{"g": (3,), "tau": s, ...}`` to the DMP."""
        for key, value in resets.items():
            setattr(self.dmp, key, value)

    def advance(self, dt: float, model, q, qd, coupling=None) -> tuple[np.ndarray, np.ndarray]:
        """Step the DMP by ``dt`` [s] and return this tick's rows ``(A (6, nv), b (6,))``: three
        of the law (plane and normal, or the impedance), three holding the orientation."""
        y, yd, ydd = self.dmp.step(dt, coupling)
        x, xd = self.current(model, q, qd)
        self.goal = self.dmp.g
        self.goal_dist = math.dist(self.goal.tolist(), x.tolist())  # [m]
        self.speed = math.hypot(*xd.tolist())  # [m/s]
        n = self.n
        F_sensor = self.sensor.force  # [N] what the world exerts on the hand and its tool
        self.force_meas = float(n @ F_sensor)
        rows, rhs = self._rows, self._b
        if self.law == "hybrid":
            self._hybrid(dt, model, q, qd, y, yd, ydd)
            W = self.sensor.wrench.copy()
            W[:3] -= n * self.force_meas  # friction and moments: what the model lacks (4.31)
        elif self.law == "push":
            self._push(dt, model, q, qd, y, yd, ydd)
            W = None
        else:
            self._impedance(model, q, qd, y, yd, ydd, F_sensor)
            W = None  # the impedance law takes the measured force itself (F_C)
        rows[3:], rhs[3:] = self.orient.compute(model, q, qd)
        if W is not None and W.any():
            rhs -= rows @ np.linalg.solve(model.M, model.jacobian(self.frame).T @ W)
        A, b = rows.copy(), rhs.copy()
        if self._sqrt_w != 1.0:
            return self._sqrt_w * A, self._sqrt_w * b
        return A, b

    def _hybrid(self, dt, model, q, qd, y, yd, ydd):
        F_d = self.target
        self._integral = min(max(self._integral + self.gain * (F_d - self.force_meas) * dt, -F_d), F_d)
        F = self.force_cmd = F_d + self._integral
        att = self.constraint
        att.set_target(y, None, yd, ydd, check=False)
        A_att, b_att = att.compute(model, q, qd)  # (3, nv), (3,) (4.26)-(4.27)
        T = self.T
        e = T @ att.error
        self.error = math.sqrt(e @ e)  # [m] in the plane
        rows, b = self._rows, self._b
        rows[:2] = T @ A_att
        b[:2] = T @ b_att
        A_phi, b_phi = self.contact.compute(model, q, qd)  # (4.37) with the drift attractor
        J = model.jacobian(self.frame)[:3]
        w = np.linalg.solve(model.M, J.T @ self.n)  # M⁻¹ Jᵀ n
        rows[2] = A_phi[0]
        b[2] = b_phi[0] - (self.n @ J @ w) * F  # the force as free-space acceleration: −(nᵀ Λ⁻¹ n) F

    def _push(self, dt, model, q, qd, y, yd, ydd):
        F_d = self.target
        if self.force_meas > 0.1 * F_d:  # in contact: correct the force on what is measured
            self._integral = min(max(self._integral + self.gain * (F_d - self.force_meas) * dt, -F_d), F_d)
        F = self.force_cmd = F_d + self._integral
        att = self.constraint
        att.set_target(y, None, yd, ydd, check=False)
        A_att, b_att = att.compute(model, q, qd)
        e = att.error
        self.error = math.sqrt(e @ e)
        J = model.jacobian(self.frame)[:3]
        w = np.linalg.solve(model.M, J.T @ self.n)
        self._rows[:3] = A_att
        self._b[:3] = b_att - (J @ w) * F  # pressing with F along −n, superimposed on the stroke

    def _impedance(self, model, q, qd, y, yd, ydd, F_sensor):
        n, T = self.n, self.T
        # in the plane: the DMP; along the normal: the surface point pushed target/P_d into it
        x_d = y - n * (n @ (y - self._x_s)) - n * self._depth
        P = T.T @ T  # projector onto the plane
        imp = self.constraint
        imp.set_target(x_d, None, P @ yd, P @ ydd, check=False)
        imp.set_force(-F_sensor)  # F_C: the force the robot exerts on the world (4.31)
        self._rows[:3], self._b[:3] = imp.compute(model, q, qd)
        e = T @ imp.error
        self.error = math.sqrt(e @ e)
