"""The solver reproduces the proposal's closed-form laws on random Panda states, to 1e-8.

Targets and gains are random; the task quantities (x, ẋ, J, J̇q̇) in the closed forms come
from the model's plain functions, not from the constraint objects, so the constraint
builders are checked along with the solver. Each law is written out as published
(typos fixed as commented).
"""
import numpy as np
import pytest
import scipy.linalg as sla
from scipy.spatial.transform import Rotation

from motorik.robots import load_robot
from motorik.runtime.control.constraints import (ActuationMap, FrameAttractor, HybridForce, Impedance,
                                         JointAttractor, PostureLaw)
from motorik.runtime.control.gauss import ControlError, GaussSolver, gauss_solve

FRAME = "panda_hand"
N_STATES = 8


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def states(model, seed):
    """Random states inside the limits where the hand's position Jacobian is well conditioned."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < N_STATES:
        q = model.q_lower + (model.q_upper - model.q_lower) * rng.uniform(0.05, 0.95, model.nv)
        qd = rng.uniform(-1.0, 1.0, model.nv)
        s = np.linalg.svd(model.frame_jacobian(q, FRAME), compute_uv=False)
        if s[-1] > 0.05 * s[0]:
            out.append((q, qd, rng))
    return out


def close(u, u_ref):
    np.testing.assert_allclose(u, u_ref, rtol=0, atol=1e-8 * max(1.0, np.abs(u_ref).max()))


def task_terms(model, q, qd, task, rows):
    """ẍ* − J̇q̇ of (4.27) from the plain model functions, and J."""
    J = model.frame_jacobian(q, FRAME)[rows]
    x = model.frame_position(q, FRAME)
    if rows == slice(0, 3):
        e = task.x_d - x
    else:
        R = model.frame_rotation(q, FRAME)
        e_rot = Rotation.from_matrix(task.R_d @ R.T).as_rotvec()  # an independent log map
        e = e_rot if rows == slice(3, 6) else np.concatenate((task.x_d - x, e_rot))
    xdd_star = task.xdd_d + task.kd * (task.xd_d - J @ qd) + task.kp * e
    return J, xdd_star - model.frame_jdot_qd(q, qd, FRAME)[rows]


def random_frame_task(model, q, rng, mode):
    task = FrameAttractor(FRAME, kp=float(rng.uniform(50, 400)), kd=float(rng.uniform(10, 40)), mode=mode)
    k = task.k
    R_d = sla.expm(np.cross(np.eye(3), rng.normal(scale=0.4, size=3))) @ model.frame_rotation(q, FRAME)
    task.set_target(model.frame_position(q, FRAME) + rng.normal(scale=0.05, size=3), R_d,
                    velocity=rng.normal(scale=0.3, size=k), acceleration=rng.normal(size=k))
    return task


@pytest.mark.parametrize("metric", ["M^-2", "M^-1", "I", "torque"])
def test_4_17_inverse_dynamics_for_every_metric(panda, metric):
    """(4.17): u = M (q̈_d + K_D (q̇_d − q̇) + K_P (q_d − q)) + C + G; u1 drops out."""
    m = panda.model
    solver = GaussSolver(7, metric, tau_max=m.tau_max)
    for q, qd, rng in states(m, 17):
        task = JointAttractor(7, kp=rng.uniform(10, 100, 7), kd=rng.uniform(5, 20, 7))
        q_d, qd_d, qdd_d = rng.normal(size=(3, 7))
        task.set_target(q_d, qd_d, qdd_d)
        m.compute(q, qd)
        sol = solver.solve(m.M, -m.h, [[task.compute(m, q, qd)]], u1=rng.normal(scale=10, size=7))
        M, h = m.mass_matrix(q), m.nonlinear_effects(q, qd)
        close(sol.u, M @ (qdd_d + task.kd * (qd_d - qd) + task.kp * (q_d - q)) + h)


@pytest.mark.parametrize("mode", ["position", "pose"])
def test_4_28_resolved_acceleration(panda, mode):
    """(4.28), N = M^-2: u = M J⁺ (ẍ* − J̇q̇) + C + G + M (I − J⁺J) M⁻¹ u0."""
    m = panda.model
    rows = slice(0, 3) if mode == "position" else slice(0, 6)
    for q, qd, rng in states(m, 28):
        task = random_frame_task(m, q, rng, mode)
        m.compute(q, qd)
        posture = PostureLaw(m.q_rest, 25.0, 10.0)
        u0 = posture.u0(m, q, qd)
        sol = gauss_solve(m.M, -m.h, [[task.compute(m, q, qd)]], N="M^-2", u1=posture.u1(m, q, qd))
        M, h = m.mass_matrix(q), m.nonlinear_effects(q, qd)
        J, r = task_terms(m, q, qd, task, rows)
        Jp = np.linalg.pinv(J)
        close(sol.u, M @ Jp @ r + h + M @ (np.eye(7) - Jp @ J) @ np.linalg.solve(M, u0))


@pytest.mark.parametrize("mode", ["position", "orientation", "pose"])
def test_4_29_operational_space(panda, mode):
    """(4.29), N = M^-1: u = Jᵀ Λ (ẍ* − J̇q̇) + C + G + M (I − M⁻¹ Jᵀ Λ J) M⁻¹ u0, Λ = (J M⁻¹ Jᵀ)⁻¹."""
    m = panda.model
    rows = {"position": slice(0, 3), "orientation": slice(3, 6), "pose": slice(0, 6)}[mode]
    for q, qd, rng in states(m, 29):
        task = random_frame_task(m, q, rng, mode)
        m.compute(q, qd)
        posture = PostureLaw(m.q_rest, 25.0, 10.0)
        u0 = posture.u0(m, q, qd)
        sol = gauss_solve(m.M, -m.h, [[task.compute(m, q, qd)]], N="M^-1", u1=posture.u1(m, q, qd))
        M, h = m.mass_matrix(q), m.nonlinear_effects(q, qd)
        Minv = np.linalg.inv(M)
        J, r = task_terms(m, q, qd, task, rows)
        Lam = np.linalg.inv(J @ Minv @ J.T)
        close(sol.u, J.T @ Lam @ r + h + M @ (np.eye(7) - Minv @ J.T @ Lam @ J) @ Minv @ u0)


def test_4_30_identity_metric(panda):
    """(4.30), N = I: u = (J M⁻¹)⁺ (ẍ* − J̇q̇ + J M⁻¹ (C + G)) + (I − (J M⁻¹)⁺ J M⁻¹) u1."""
    m = panda.model
    for q, qd, rng in states(m, 30):
        task = random_frame_task(m, q, rng, "position")
        m.compute(q, qd)
        u1 = PostureLaw(m.q_rest, 25.0, 10.0).u1(m, q, qd)
        sol = gauss_solve(m.M, -m.h, [[task.compute(m, q, qd)]], N="I", u1=u1)
        M, h = m.mass_matrix(q), m.nonlinear_effects(q, qd)
        J, r = task_terms(m, q, qd, task, slice(0, 3))
        JMp = np.linalg.pinv(J @ np.linalg.inv(M))
        close(sol.u, JMp @ (r + J @ np.linalg.solve(M, h)) + (np.eye(7) - JMp @ J @ np.linalg.inv(M)) @ u1)


def random_impedance(model, q, rng, mode):
    k = 3 if mode == "position" else 6
    B = rng.normal(size=(k, k))
    imp = Impedance(FRAME, Md=B @ B.T + k * np.eye(k), Dd=np.diag(rng.uniform(10, 50, k)),
                    Pd=np.diag(rng.uniform(100, 500, k)), mode=mode)
    imp.set_target(model.frame_position(q, FRAME) + rng.normal(scale=0.05, size=3),
                   sla.expm(np.cross(np.eye(3), rng.normal(scale=0.3, size=3))) @ model.frame_rotation(q, FRAME),
                   velocity=rng.normal(scale=0.2, size=k), acceleration=rng.normal(size=k))
    imp.set_force(rng.normal(scale=5.0, size=k))
    return imp


def impedance_rhs(model, q, qd, imp):
    """M_d⁻¹ (M_d ẍ_d − F_C + D_d (ẋ_d − ẋ) + P_d (x_d − x)): the desired task acceleration of (4.32)."""
    rows = imp.rows
    J = model.frame_jacobian(q, FRAME)[rows]
    x = model.frame_position(q, FRAME)
    e_rot = Rotation.from_matrix(imp.R_d @ model.frame_rotation(q, FRAME).T).as_rotvec()
    e = (imp.x_d - x) if imp.k == 3 else np.concatenate((imp.x_d - x, e_rot))
    rhs = imp.Md @ imp.xdd_d - imp.F_C + imp.Dd @ (imp.xd_d - J @ qd) + imp.Pd @ e
    return J, np.linalg.solve(imp.Md, rhs), model.frame_jdot_qd(q, qd, FRAME)[rows]


@pytest.mark.parametrize("mode", ["position", "pose"])
def test_4_34_impedance_separated(panda, mode):
    """(4.34), N = M^-2: u = M J⁺ M_d⁻¹ (...) − M J⁺ J̇q̇ + C + G + M (I − J⁺J) M⁻¹ u0.

    The bracket is M_d ẍ_d − F_C + D_d (ẋ_d − ẋ) + P_d (x_d − x) (signs from (4.32); the
    printed (4.33)/(4.34) flip F_C and M_d ẍ_d)."""
    m = panda.model
    for q, qd, rng in states(m, 34):
        imp = random_impedance(m, q, rng, mode)
        m.compute(q, qd)
        posture = PostureLaw(m.q_rest, 25.0, 10.0)
        sol = gauss_solve(m.M, -m.h, [[imp.compute(m, q, qd)]], N="M^-2", u1=posture.u1(m, q, qd))
        M, h = m.mass_matrix(q), m.nonlinear_effects(q, qd)
        J, xdd, jdqd = impedance_rhs(m, q, qd, imp)
        Jp = np.linalg.pinv(J)
        u0 = posture.u0(m, q, qd)
        close(sol.u, M @ Jp @ xdd - M @ Jp @ jdqd + h + M @ (np.eye(7) - Jp @ J) @ np.linalg.solve(M, u0))


@pytest.mark.parametrize("mode", ["position", "pose"])
def test_4_36_impedance_dynamically_consistent(panda, mode):
    """(4.36), N = M^-1: u = Jᵀ Λ M_d⁻¹ (...) − Jᵀ Λ J̇q̇ + C + G + (I − Jᵀ Λ J M⁻¹) u0.

    As printed, (4.36) drops M_d ẍ_d from the bracket and carries the M^-2 terms M J⁺ J̇q̇ and
    M J⁺ J M⁻¹ over from (4.34); the line above it in (4.35) (u1 + Jᵀ Λ (b − A M⁻¹ (F + u1)))
    gives the form tested here."""
    m = panda.model
    for q, qd, rng in states(m, 36):
        imp = random_impedance(m, q, rng, mode)
        m.compute(q, qd)
        posture = PostureLaw(m.q_rest, 25.0, 10.0)
        sol = gauss_solve(m.M, -m.h, [[imp.compute(m, q, qd)]], N="M^-1", u1=posture.u1(m, q, qd))
        M, h = m.mass_matrix(q), m.nonlinear_effects(q, qd)
        Minv = np.linalg.inv(M)
        J, xdd, jdqd = impedance_rhs(m, q, qd, imp)
        Lam = np.linalg.inv(J @ Minv @ J.T)
        u0 = posture.u0(m, q, qd)
        close(sol.u, J.T @ Lam @ (xdd - jdqd) + h + (np.eye(7) - J.T @ Lam @ J @ Minv) @ u0)


@pytest.mark.parametrize("metric", ["M^-2", "M^-1", "I"])
def test_4_40_hybrid_force(panda, metric):
    """(4.38)-(4.40): u1 = C + G + J_Φᵀ F_d and
    u = C + G + N^{-1/2} (A_Φ M⁻¹ N^{-1/2})⁺ b_Φ + N^{-1/2} (I − D⁺ D) N^{1/2} J_Φᵀ F_d,
    D = A_Φ M⁻¹ N^{-1/2}, with the symmetric square root (the printed (4.40) garbles the
    projector: ``ᵀ`` for ``⁺`` and ``I_φ``)."""
    m = panda.model
    for q, qd, rng in states(m, 40):
        axes = np.linalg.qr(rng.normal(size=(3, 2)))[0].T  # two orthonormal world directions
        hyb = HybridForce(FRAME, axes, force=rng.normal(scale=10.0, size=2),
                          surface=m.frame_position(q, FRAME) + 0.01, kp=100.0, kd=20.0)
        m.compute(q, qd)
        A, b = hyb.compute(m, q, qd)
        sol = gauss_solve(m.M, -m.h, [[(A, b)]], N=metric, u1=hyb.joint_law(m))
        M, h = m.mass_matrix(q), m.nonlinear_effects(q, qd)
        J_phi = axes @ m.frame_jacobian(q, FRAME)[:3]
        x = m.frame_position(q, FRAME)
        b_phi = -axes @ m.frame_jdot_qd(q, qd, FRAME)[:3] - 20.0 * J_phi @ qd - 100.0 * axes @ (x - hyb.x_s)
        Minv = np.linalg.inv(M)
        N = {"M^-2": Minv @ Minv, "M^-1": Minv, "I": np.eye(7)}[metric]
        w, V = np.linalg.eigh(N)
        Nh, Nmh = V @ np.diag(np.sqrt(w)) @ V.T, V @ np.diag(1 / np.sqrt(w)) @ V.T
        D = J_phi @ Minv @ Nmh
        Dp = np.linalg.pinv(D)
        close(sol.u, h + Nmh @ Dp @ b_phi + Nmh @ (np.eye(7) - Dp @ D) @ Nh @ J_phi.T @ hyb.F_d)
        np.testing.assert_allclose(A @ sol.qdd, b, atol=1e-8 * max(1.0, np.abs(b).max()))


def test_4_21_overactuated_antagonistic_pairs(panda):
    """(4.21), N = I in actuator space: u = D⁺ M (q̈_d + K_D (q̇_d − q̇) + K_P (q_d − q)) + D⁺ (C + G)
    (the printed − K_P is the sign typo of (4.16)); D u then produces the inverse-dynamics torque."""
    m = panda.model
    for q, qd, rng in states(m, 21):
        D = ActuationMap.antagonistic(rng.uniform(0.02, 0.06, 7))  # lever arms [m], (4.19)
        task = JointAttractor(7, kp=50.0, kd=14.0)
        q_d, qd_d, qdd_d = rng.normal(size=(3, 7))
        task.set_target(q_d, qd_d, qdd_d)
        m.compute(q, qd)
        sol = gauss_solve(m.M, -m.h, [[task.compute(m, q, qd)]], N="I", actuation=D)
        M, h = m.mass_matrix(q), m.nonlinear_effects(q, qd)
        Dp = np.linalg.pinv(D.D)
        close(sol.u, Dp @ M @ (qdd_d + 14.0 * (qd_d - qd) + 50.0 * (q_d - q)) + Dp @ h)
        assert sol.u.shape == (14,)
        close(D.joint_torques(sol.u), M @ (qdd_d + 14.0 * (qd_d - qd) + 50.0 * (q_d - q)) + h)


def test_overactuated_u1_sets_cocontraction_only(panda):
    """With D, a joint-space u1 in actuator space survives only in the null space of D (co-contraction)."""
    m = panda.model
    q, qd, rng = states(m, 5)[0]
    D = ActuationMap.antagonistic(np.full(7, 0.05))
    task = JointAttractor(7, kp=50.0, kd=14.0)
    task.set_target(q)
    m.compute(q, qd)
    base = gauss_solve(m.M, -m.h, [[task.compute(m, q, qd)]], N="I", actuation=D)
    co = gauss_solve(m.M, -m.h, [[task.compute(m, q, qd)]], N="I", actuation=D, u1=np.full(14, 30.0))
    close(D.joint_torques(co.u), D.joint_torques(base.u))  # same joint torque
    close(co.u - base.u, np.full(14, 30.0))  # equal pull on both sides of every pair: pure co-contraction


def test_constraint_inputs_are_checked(panda):
    with pytest.raises(ControlError, match="FrameAttractor.mode: expected one of position, orientation, pose"):
        FrameAttractor(FRAME, 1.0, 1.0, mode="twist")
    with pytest.raises(ControlError, match="JointAttractor.kp: expected a scalar, \\(7,\\) or \\(7, 7\\)"):
        JointAttractor(7, kp=np.ones(3), kd=1.0)
    task = FrameAttractor("no_such_frame", 1.0, 1.0)
    m = panda.model
    m.compute(m.q_rest, np.zeros(7))
    with pytest.raises(ControlError, match="unknown frame 'no_such_frame'; frames: .*panda_hand"):
        task.compute(m, m.q_rest, np.zeros(7))
    with pytest.raises(ControlError, match="metric 'M\\^-2' is a joint-space metric"):
        GaussSolver(7, "M^-2", actuation=ActuationMap.antagonistic(np.ones(7)))


def test_log3_matches_scipy_from_zero_to_pi():
    """The orientation error's log map, including the branches near 0 and near π (1e-9 rad)."""
    from motorik.runtime.control.so3 import log3

    rng = np.random.default_rng(33)
    for theta in (0.0, 1e-9, 1e-5, 0.3, 2.0, np.pi - 1e-3, np.pi - 1e-6, np.pi):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R = Rotation.from_rotvec(theta * axis).as_matrix()
        w = log3(R)
        np.testing.assert_allclose(Rotation.from_rotvec(w).as_matrix(), R, atol=1e-9)
        assert abs(np.linalg.norm(w) - theta) < 1e-6
