"""A non-holonomic robot under the same Gauss solver (proposal 4.5.2, item 1): a differential-drive
base carrying the Panda follows a path while the hand reaches.

Coordinates ``q = (x, y, θ, q_arm)`` (base position [m] and heading [rad], then the arm's 7
joints); the actuators are the two wheel torques ``τ_L, τ_R`` [N m] (wheel radius ``r``, half
track ``b``) and the arm's 7 joint torques. Rolling without slipping forbids any lateral
velocity of the base, ``φ(q, q̇) = −ẋ sin θ + ẏ cos θ = 0`` — a non-holonomic constraint,
which in acceleration form is ``A_φ q̈ = b_φ`` with ``A_φ = [−sin θ, cos θ, 0, …]`` and
``b_φ = θ̇ (ẋ cos θ + ẏ sin θ)`` (4.37), exactly the form of every other task.

The ground holds the base on that constraint with a lateral force ``λ``: it enters the
generalized forces as ``A_φᵀ λ``. So the Gauss problem has the actuation map
``D̃ = [D_wheels ⊕ I_arm, A_φᵀ]`` (full row rank: the wheels push along the heading and turn
the base, the ground pushes sideways) with ``λ`` all but free in the metric (weight 1e-6:
the ground's force costs nothing), and the levels

    0: rolling without slipping        A_φ q̈ = b_φ  (+ a small Baumgarte term against drift)
    1: the base's look-ahead point     P = (x + l cos θ, y + l sin θ) follows the path's (4.22-4.27)
    2: the hand                        its world position follows a smooth reach (4.22-4.27)

with the arm's posture PD in the remaining null space (the passive law). Level 0 fixes ``λ``
for whatever the wheels and the arm do, so every lower level is solved with the constraint
force it will meet. The plant is the constrained rigid-body system itself (Pinocchio's
``M``, ``h``; the constraint force of an ideal rolling contact, Udwadia & Kalaba 1996; the
velocity kept on ``A_φ q̇ = 0`` exactly after each step).

A base path whose own heading violates the constraint (a lateral velocity) is reported as a
`NonholonomicPathError` naming the time and the lateral speed; it is not bent into one that
could be followed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from motorik.robots import RobotModel

from motorik.runtime.control.constraints import FrameAttractor
from motorik.runtime.control.errors import ControlError
from motorik.runtime.control.gauss import GaussSolver
from motorik.runtime.control.nullspace import PassivePostureLaw

__all__ = ["ArcPath", "BaseRun", "MobileManipulator", "NonholonomicPathError", "check_path", "drive_and_reach"]

HAND = "panda_hand"
LATERAL_TOLERANCE = 1e-6  # [m/s] a path's lateral velocity above this is not rollable


class NonholonomicPathError(ControlError):
    """A base path that asks for a velocity the wheels cannot produce (sideways)."""


def _smooth_time(t: float, ramp: float):
    """``(τ, τ̇, τ̈)``: a time warp that starts at rest and runs at unit rate after ``ramp`` [s]."""
    if ramp <= 0 or t >= ramp:
        return (t - 0.5 * ramp if ramp > 0 else t), 1.0, 0.0
    x = t / ramp
    return (ramp * (2.5 * x**4 - 3 * x**5 + x**6), x**3 * (10 - 15 * x + 6 * x * x),
            30 * x * x * (1 - x) ** 2 / ramp)


@dataclass(frozen=True)
class ArcPath:
    """A base path: an arc of radius ``radius`` [m] at ``speed`` [m/s] (ramped in over ``ramp`` s), or
    with ``sideways`` a straight line driven sideways (heading 0, moving along y: not rollable).

    ``at(t)`` gives the pose ``(x, y, θ)`` and its first two derivatives, each (3,)."""

    radius: float = 1.0
    speed: float = 0.3
    ramp: float = 1.0
    sideways: bool = False

    def at(self, t: float):
        s, sd, sdd = _smooth_time(t, self.ramp)
        v = self.speed
        if self.sideways:
            return np.array([0.0, v * s, 0.0]), np.array([0.0, v * sd, 0.0]), np.array([0.0, v * sdd, 0.0])
        w = v / self.radius
        phi, phid, phidd = w * s, w * sd, w * sdd
        R = self.radius
        p = np.array([R * math.sin(phi), R * (1 - math.cos(phi)), phi])
        pd = np.array([R * math.cos(phi) * phid, R * math.sin(phi) * phid, phid])
        pdd = np.array([R * (math.cos(phi) * phidd - math.sin(phi) * phid**2),
                        R * (math.sin(phi) * phidd + math.cos(phi) * phid**2), phidd])
        return p, pd, pdd


def check_path(path, duration: float, dt: float = 1e-2) -> None:
    """NonholonomicPathError at the first time the path's lateral velocity exceeds the tolerance."""
    for t in np.arange(0.0, duration + 1e-12, dt):
        p, pd, _ = path.at(float(t))
        lateral = -pd[0] * math.sin(p[2]) + pd[1] * math.cos(p[2])
        if abs(lateral) > LATERAL_TOLERANCE:
            raise NonholonomicPathError(
                f"base path: at t={t:.3f} s it moves sideways at {lateral:.4g} m/s (heading {p[2]:.4g} rad); rolling "
                f"without slipping allows no lateral velocity (tolerance {LATERAL_TOLERANCE:g} m/s). The path is not "
                f"followed: give one whose heading points along its velocity")


class MobileManipulator:
    """The Panda on a differential-drive base: its model, actuation map and constraint (module docstring).

    Parameters
    ----------
    arm : RobotModel
        The arm (the Panda's model); mounted ``mount`` [m] above the axle's midpoint.
    base_mass : float
        [kg] a box 0.6 x 0.5 x 0.3 m.
    wheel_radius, half_track : float
        ``r`` and ``b`` [m].
    """

    def __init__(self, arm: RobotModel, base_mass: float = 20.0, mount=(0.0, 0.0, 0.35),
                 wheel_radius: float = 0.1, half_track: float = 0.25):
        base = pin.Model()
        j = base.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "base_x")
        j = base.addJoint(j, pin.JointModelPY(), pin.SE3.Identity(), "base_y")
        j = base.addJoint(j, pin.JointModelRZ(), pin.SE3.Identity(), "base_yaw")
        base.appendBodyToJoint(j, pin.Inertia.FromBox(base_mass, 0.6, 0.5, 0.3), pin.SE3(np.eye(3), np.array([0, 0, 0.15])))
        fid = base.addFrame(pin.Frame("base", j, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
        full = pin.appendModel(base, arm.pin_model, fid, pin.SE3(np.eye(3), np.asarray(mount, dtype=float)))
        lo, hi = full.lowerPositionLimit.copy(), full.upperPositionLimit.copy()
        lo[:3], hi[:3] = -np.inf, np.inf  # the base drives anywhere and turns freely
        full.lowerPositionLimit, full.upperPositionLimit = lo, hi
        self.model = RobotModel(full, f"{arm.name} on a differential drive")
        self.model.q_rest = np.concatenate([np.zeros(3), arm.q_rest])
        self.nv = self.model.nv
        self.r, self.b = float(wheel_radius), float(half_track)
        self.m = 2 + arm.nv + 1  # wheel torques, arm torques, the ground's lateral force

    def actuation(self, theta: float) -> np.ndarray:
        """``D̃(θ)`` (nv, m): wheel torques [τ_L, τ_R], arm torques, and the lateral ground force."""
        c, s = math.cos(theta), math.sin(theta)
        r, b = self.r, self.b
        D = np.zeros((self.nv, self.m))
        D[0, :2] = c / r
        D[1, :2] = s / r
        D[2, :2] = (-b / r, b / r)
        D[3:, 2:-1] = np.eye(self.nv - 3)
        D[:, -1] = self.constraint_row(theta)
        return D

    def constraint_row(self, theta: float) -> np.ndarray:
        """``A_φ`` (nv,): the lateral velocity of the base is ``A_φ q̇``."""
        a = np.zeros(self.nv)
        a[0], a[1] = -math.sin(theta), math.cos(theta)
        return a

    def constraint(self, q, qd, k_drift: float = 0.0):
        """``(A_φ (1, nv), b_φ (1,))`` of rolling without slipping, with ``−k_drift A_φ q̇`` against drift."""
        A = self.constraint_row(q[2])
        b = qd[2] * (qd[0] * math.cos(q[2]) + qd[1] * math.sin(q[2])) - k_drift * (A @ qd)
        return A[None, :], np.array([b])


@dataclass
class BaseRun:
    """One drive-and-reach run: times (T,), states (T, nv), actuator commands (T, m), the plant's
    ground force (T,), the controller's prediction of it (T,), look-ahead point and hand errors (T,) [m]."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    ground_force: np.ndarray
    predicted_ground_force: np.ndarray
    base_error: np.ndarray
    hand_error: np.ndarray
    lateral_velocity: np.ndarray


def drive_and_reach(arm: RobotModel, path=ArcPath(), *, duration: float = 4.0, dt: float = 1e-3,
                    hand_offset=(0.55, 0.25, 0.55), look_ahead: float = 0.3, kp: float = 100.0, kd: float = 20.0,
                    posture_kp: float = 100.0, posture_kd: float = 20.0) -> BaseRun:
    """Drive the base along ``path`` while the hand reaches for a point ``hand_offset`` [m] (in the
    frame of the path's final pose) on a smooth minimum-jerk reach over ``duration``.

    Raises NonholonomicPathError (before moving) if the path is not rollable.
    """
    check_path(path, duration)
    robot = MobileManipulator(arm)
    model = robot.model
    plant = MobileManipulator(arm).model  # the same physics, its own data
    nv, m = robot.nv, robot.m
    metric = np.diag(np.r_[np.ones(m - 1), 1e-6])  # the ground's force is all but free
    hand = FrameAttractor(HAND, kp=kp, kd=kd, mode="position")
    posture = PassivePostureLaw(model.q_rest, posture_kp, posture_kd)
    mask = np.r_[np.zeros(3), np.ones(nv - 3)]  # the posture PD acts on the arm only
    q = model.q_rest.copy()
    qd = np.zeros(nv)
    model.compute(q, qd)
    hand0 = model.position(HAND).copy()
    pf, _, _ = path.at(duration)
    c, s = math.cos(pf[2]), math.sin(pf[2])
    off = np.asarray(hand_offset, dtype=float)
    target = np.array([pf[0] + c * off[0] - s * off[1], pf[1] + s * off[0] + c * off[1], off[2]])
    n = int(round(duration / dt))
    out = {k: [] for k in ("t", "q", "qd", "u", "lam", "lam_pred", "e_base", "e_hand", "lat")}
    for i in range(n):
        t = i * dt
        model.compute(q, qd)
        # level 0: rolling without slipping
        A0, b0 = robot.constraint(q, qd, k_drift=20.0)
        # level 1: the look-ahead point P of the base follows the path's
        th, thd = q[2], qd[2]
        ct, st = math.cos(th), math.sin(th)
        P = np.array([q[0] + look_ahead * ct, q[1] + look_ahead * st])
        Pd = np.array([qd[0] - look_ahead * st * thd, qd[1] + look_ahead * ct * thd])
        A1 = np.zeros((2, nv))
        A1[0, 0], A1[1, 1] = 1.0, 1.0
        A1[0, 2], A1[1, 2] = -look_ahead * st, look_ahead * ct
        drift = np.array([-look_ahead * ct * thd**2, -look_ahead * st * thd**2])
        p, pd, pdd = path.at(t)
        cp, sp = math.cos(p[2]), math.sin(p[2])
        P_ref = p[:2] + look_ahead * np.array([cp, sp])
        Pd_ref = pd[:2] + look_ahead * pd[2] * np.array([-sp, cp])
        Pdd_ref = pdd[:2] + look_ahead * (pdd[2] * np.array([-sp, cp]) - pd[2] ** 2 * np.array([cp, sp]))
        b1 = Pdd_ref + kd * (Pd_ref - Pd) + kp * (P_ref - P) - drift
        # level 2: the hand on a minimum-jerk reach to the target
        x = min(t / duration, 1.0)
        sm, smd, smdd = (x**3 * (10 - 15 * x + 6 * x * x), 30 * x * x * (1 - x) ** 2 / duration,
                         60 * x * (1 - x) * (1 - 2 * x) / duration**2)
        hand.set_target(hand0 + sm * (target - hand0), None, smd * (target - hand0), smdd * (target - hand0))
        A2, b2 = hand.compute(model, q, qd)
        levels = [[(A0, b0)], [(A1, b1)], [(A2, b2)]]
        D = robot.actuation(th)
        a0 = mask * posture._pd(q, qd)
        a0 = posture.projector(np.vstack((A0, A1, A2))) @ a0
        u1 = np.linalg.lstsq(D, model.h + model.M @ a0, rcond=None)[0]  # D̃ u1 = h + M a0: compensation and posture
        solver = GaussSolver(nv, metric, actuation=D)
        sol = solver.solve(model.M, -model.h, levels, u1=u1)
        u = sol.u
        # the plant: wheels and arm push (D without the ground column); the ground answers with λ
        plant.compute(q, qd)
        Ac, _ = robot.constraint(q, qd)
        tau = D[:, :-1] @ u[:-1]
        Minv = np.linalg.inv(plant.M)
        a_free = Minv @ (tau - plant.h)
        MA = Minv @ Ac[0]
        lam = (qd[2] * (qd[0] * ct + qd[1] * st) - Ac[0] @ a_free) / (Ac[0] @ MA)
        qdd = a_free + MA * lam
        qd = qd + dt * qdd
        q = q + dt * qd
        Ar = robot.constraint_row(q[2])  # keep the velocity on the constraint (an ideal rolling contact)
        MAr = Minv @ Ar
        qd = qd - MAr * (Ar @ qd) / (Ar @ MAr)
        for key, val in (("t", t), ("q", q.copy()), ("qd", qd.copy()), ("u", u.copy()), ("lam", lam),
                         ("lam_pred", u[-1]), ("e_base", float(np.linalg.norm(P_ref - P))),
                         ("e_hand", float(np.linalg.norm(hand.error))), ("lat", float(Ar @ qd))):
            out[key].append(val)
    a = {k: np.array(v) for k, v in out.items()}
    return BaseRun(a["t"], a["q"], a["qd"], a["u"], a["lam"], a["lam_pred"], a["e_base"], a["e_hand"], a["lat"])
