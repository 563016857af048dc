"""Muscles that only pull (proposal 4.3.1.2, (4.18)-(4.21)) with the limit-aware Gauss solver.

The catalogue's two-link arm (``planar2``, vertical plane) driven by one agonist-antagonist
pair per joint, ``D u = M q̈ + C q̇ + G`` with ``D = [[−l₁, l₁, 0, 0], [0, 0, −l₂, l₂]]`` (4.19).
A joint attractor (4.14-4.16) gives the task ``A = I``; without bounds the solver returns
(4.21), ``u = D⁺ (M b + h)``, which asks one muscle of a pair to push (a negative force)
whenever the joint needs a torque. A muscle can only pull: the bounds ``0 <= u <= f_max``
[N] enter the same hierarchical QP as the joint limits (``GaussSolver.solve(bounds=...)``),
and the solver then meets the task with the pulling muscle of each pair alone — the least
``Σ u²`` among non-negative forces, ``u = (max(0, −τ/l), max(0, τ/l))`` per pair — or, with a
muscle tone ``u >= tone``, with that co-contraction on top.
"""
from __future__ import annotations

import types
from dataclasses import dataclass

import numpy as np

from motorik.runtime.control.constraints import ActuationMap, JointAttractor
from motorik.runtime.control.gauss import GaussSolver

__all__ = ["MuscleRun", "reach_with_muscles", "muscle_bounds"]


def muscle_bounds(nv: int, m: int, tone: float = 0.0, f_max: float = np.inf):
    """The solver's bounds for muscles: forces in ``[tone, f_max]`` [N], accelerations free."""
    return types.SimpleNamespace(qdd_lo=np.full(nv, -np.inf), qdd_hi=np.full(nv, np.inf),
                                 u_lo=np.full(m, float(tone)), u_hi=np.full(m, float(f_max)))


@dataclass
class MuscleRun:
    """Times (T,), joint states (T, 2), muscle forces (T, 4) [N] with the pull-only bounds and
    without them (4.21), the joint torques they produce (T, 2) [N m], and the joint reference (T, 2)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    u_unbounded: np.ndarray
    tau: np.ndarray
    tau_unbounded: np.ndarray
    q_ref: np.ndarray


def reach_with_muscles(robot, q0=(0.8, -0.6), goal=(-0.5, 1.0), *, duration: float = 2.0, move: float = 1.5,
                       lever_arms=(0.05, 0.04), tone: float = 0.0, f_max: float = 5000.0, kp: float = 100.0,
                       kd: float = 20.0, dt: float = 1e-3) -> MuscleRun:
    """A minimum-jerk joint reach from ``q0`` to ``goal`` [rad] in ``move`` s, driven by muscles (DART)."""
    model = robot.model
    nv = model.nv
    D = ActuationMap.antagonistic(lever_arms)
    solver = GaussSolver(nv, "I", actuation=D)
    bounds = muscle_bounds(nv, D.m, tone, f_max)
    task = JointAttractor(nv, kp, kd)
    sim = robot.simulation(dt=dt)
    q0, goal = np.asarray(q0, dtype=float), np.asarray(goal, dtype=float)
    sim.set_state(q0, np.zeros(nv))
    n = int(round(duration / dt))
    out = {k: [] for k in ("t", "q", "qd", "u", "uf", "qr")}
    for i in range(n):
        t = i * dt
        x = min(t / move, 1.0)
        s, sd, sdd = x**3 * (10 - 15 * x + 6 * x * x), 30 * x * x * (1 - x) ** 2 / move, 60 * x * (1 - x) * (1 - 2 * x) / move**2
        task.set_target(q0 + s * (goal - q0), sd * (goal - q0), sdd * (goal - q0))
        q, qd = sim.state()
        model.compute(q, qd)
        level = [[task.compute(model, q, qd)]]
        free = solver.solve(model.M, -model.h, level)
        sol = solver.solve(model.M, -model.h, level, bounds=bounds)
        sim.step(D.joint_torques(sol.u))
        for key, val in (("t", t), ("q", q), ("qd", qd), ("u", sol.u.copy()), ("uf", free.u.copy()),
                         ("qr", task.q_d.copy())):
            out[key].append(val)
    a = {k: np.array(v) for k, v in out.items()}
    return MuscleRun(a["t"], a["q"], a["qd"], a["u"], a["uf"], a["u"] @ D.D.T, a["uf"] @ D.D.T, a["qr"])
