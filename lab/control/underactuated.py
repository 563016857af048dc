"""An underactuated robot as a Gauss problem (proposal 4.5.2, item 2): the cart-pole balanced upright.

A cart on a rail (``x`` [m], pushed by a force) carries a pole on an unpowered hinge (``φ``
[rad], 0 = upright): the actuation map ``D = [1, 0]ᵀ`` has a zero row, ``M q̈ + h = D u``. The
task constrains the *passive* joint, ``A = [0, 1]``, ``A q̈ = v``: the solver finds the cart
force that gives the pole the acceleration ``v`` through the inertial coupling,
``u = (A M⁻¹ D)⁺ (v − A M⁻¹ F)`` — Spong's non-collocated partial feedback linearization
("The swing up control problem for the acrobot", IEEE Control Systems 15(1), 1995; "Energy
based control of a class of underactuated mechanical systems", IFAC 1996) falling out of
Theorem 13, "part of the system becomes a constraint". With ``φ̈ = v`` the cart follows from
the pole's row of the dynamics, ``ẍ = −(m₂₂ v + h₂)/m₂₁``; ``v = −K s`` on the state
``s = (x, φ, ẋ, φ̇)`` with the LQR gain of that system linearized at the top (scipy's
continuous Riccati solver), so cart and pole both come to rest. The plant is DART; the hinge
gets exactly zero torque.

(The catalogue's two-link ``planar2`` as an acrobot was tried first: its heavy upper link
needs elbow excursions of ~2 rad to balance from 0.05 rad even in the linearization, beyond
its 20 N m; the cart-pole is the other example the proposal's issue names.)
"""
from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from motorik.runtime.control.gauss import GaussSolver

__all__ = ["ACTUATION", "CARTPOLE_URDF", "CartPoleRun", "balance", "cartpole", "lqr_gain"]

ACTUATION = np.array([[1.0], [0.0]])  # the cart is pushed; the hinge is passive: a zero row
TASK = np.array([[0.0, 1.0]])  # the pole's acceleration

CARTPOLE_URDF = """<?xml version="1.0"?>
<!-- motorik study: a 1 kg cart on a rail (x, force-driven) with a 0.2 kg, 0.6 m pole on a passive hinge about y;
     the pole points up (+z) at phi = 0; gravity along -z. -->
<robot name="cartpole">
  <link name="rail"/>
  <link name="cart">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="slider" type="prismatic">
    <parent link="rail"/><child link="cart"/><origin xyz="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-5" upper="5" effort="50" velocity="10"/>
  </joint>
  <link name="pole">
    <inertial><origin xyz="0 0 0.3"/><mass value="0.2"/><inertia ixx="0.006" ixy="0" ixz="0" iyy="0.006" iyz="0" izz="1e-5"/></inertial>
  </link>
  <joint name="hinge" type="revolute">
    <parent link="cart"/><child link="pole"/><origin xyz="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="10" velocity="20"/>
  </joint>
  <link name="tip">
    <inertial><origin xyz="0 0 0"/><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial>
  </link>
  <joint name="tip_joint" type="fixed"><parent link="pole"/><child link="tip"/><origin xyz="0 0 0.6"/></joint>
</robot>
"""


def cartpole():
    """The cart-pole as a motorik Robot (Pinocchio model and DART world from `CARTPOLE_URDF`)."""
    from motorik.robots import load_robot

    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "cartpole.urdf")
        with open(path, "w") as fh:
            fh.write(CARTPOLE_URDF)
        return load_robot(path)


def _pfl_dynamics(model, s: np.ndarray, v: float) -> np.ndarray:
    """``ṡ`` (4,) with ``φ̈ = v`` imposed (the cart's acceleration follows from the pole's row)."""
    q, qd = s[:2], s[2:]
    model.compute(q, qd)
    M, h = model.M, model.h
    return np.r_[qd, -(M[1, 1] * v + h[1]) / M[1, 0], v]


def lqr_gain(model, Q=(10.0, 10.0, 1.0, 1.0), R: float = 1.0, eps: float = 1e-6) -> np.ndarray:
    """LQR gain (4,) of the partially feedback-linearized cart-pole at the top (central differences)."""
    s0 = np.zeros(4)
    A = np.zeros((4, 4))
    for i in range(4):
        d = np.zeros(4)
        d[i] = eps
        A[:, i] = (_pfl_dynamics(model, s0 + d, 0.0) - _pfl_dynamics(model, s0 - d, 0.0)) / (2 * eps)
    B = ((_pfl_dynamics(model, s0, eps) - _pfl_dynamics(model, s0, -eps)) / (2 * eps))[:, None]
    P = scipy.linalg.solve_continuous_are(A, B, np.diag(Q), np.array([[R]]))
    return (B.T @ P / R).ravel()


@dataclass
class CartPoleRun:
    """Times (T,), states (T, 2) [m, rad] and velocities, joint forces/torques (T, 2) [N, N m] (the
    hinge's all zero), and the task residual ``|φ̈ − v|`` the model predicts (T,) [rad/s²]."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    residual: np.ndarray


def balance(robot=None, q0=(0.3, -0.3), duration: float = 6.0, dt: float = 1e-3, control: bool = True) -> CartPoleRun:
    """Balance the pole from ``q0`` = (cart [m], pole [rad]) at rest; ``control=False`` pushes
    nothing (the pole falls)."""
    robot = cartpole() if robot is None else robot
    model = robot.model
    K = lqr_gain(model)
    solver = GaussSolver(model.nv, "I", actuation=ACTUATION, underactuated=True)
    sim = robot.simulation(dt=dt)
    sim.set_state(np.asarray(q0, dtype=float), np.zeros(2))
    n = int(round(duration / dt))
    T, Q, QD, TAU, RES = [], [], [], [], []
    for i in range(n):
        q, qd = sim.state()
        tau = np.zeros(2)
        res = 0.0
        if control:
            model.compute(q, qd)
            v = -float(K @ np.r_[q, qd])
            sol = solver.solve(model.M, -model.h, [[(TASK, np.array([v]))]])
            tau = ACTUATION @ sol.u
            res = sol.residual[0]
        sim.step(tau)
        T.append(i * dt)
        Q.append(q)
        QD.append(qd)
        TAU.append(tau)
        RES.append(res)
    return CartPoleRun(np.array(T), np.array(Q), np.array(QD), np.array(TAU), np.array(RES))
