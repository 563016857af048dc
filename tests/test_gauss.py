"""The Gauss solver: Theorems 13/16, strict priorities, damping, named errors, Example 15."""
import numpy as np
import pytest
import scipy.linalg as sla

from motorik.robots import load_robot
from motorik.runtime.control.constraints import FrameAttractor, JointAttractor, PostureLaw
from motorik.runtime.control.gauss import ControlError, GaussSolver, gauss_solve
from motorik.errors import MotorikError

METRICS = ["M^-2", "M^-1", "I", "torque"]


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def random_state(model, rng):
    """A state inside the joint limits, away from them by 5 %, and a moderate velocity."""
    lo, hi = model.q_lower, model.q_upper
    q = lo + (hi - lo) * rng.uniform(0.05, 0.95, model.nv)
    qd = rng.uniform(-1.0, 1.0, model.nv)  # [rad/s]
    return q, qd


def metric_matrix(name, M, tau_max):
    Minv = np.linalg.inv(M)
    return {"M^-2": Minv @ Minv, "M^-1": Minv, "I": np.eye(len(M)), "torque": np.diag(1.0 / tau_max)}[name]


@pytest.mark.parametrize("metric", METRICS)
def test_theorem_16_against_symmetric_square_root(panda, metric):
    """u = u1 + N^{-1/2} (A M^-1 N^{-1/2})^+ (b - A M^-1 (F + u1)) with the symmetric root,
    although the solver uses a cheaper factor W (W W^T = N^-1): equal to 1e-9 relative."""
    m = panda.model
    rng = np.random.default_rng(16)
    for _ in range(5):
        q, qd = random_state(m, rng)
        m.compute(q, qd)
        M, F = m.M.copy(), -m.h
        A = m.jacobian("panda_hand").copy()  # a 6-row pose task
        b = rng.normal(size=6)
        u1 = rng.normal(scale=5.0, size=7)
        N = metric_matrix(metric, M, m.tau_max)
        Nmh = np.real(sla.sqrtm(np.linalg.inv(N)))
        Minv = np.linalg.inv(M)
        u_ref = u1 + Nmh @ np.linalg.pinv(A @ Minv @ Nmh) @ (b - A @ Minv @ (F + u1))
        sol = gauss_solve(M, F, [[(A, b)]], N=metric, u1=u1, tau_max=m.tau_max if metric == "torque" else None)
        assert sol.damping == (0.0,) and sol.rank == (6,)
        np.testing.assert_allclose(sol.u, u_ref, rtol=0, atol=1e-9 * np.abs(u_ref).max())
        np.testing.assert_allclose(sol.qdd, Minv @ (sol.u + F), rtol=0, atol=1e-9 * np.abs(sol.qdd).max())
        assert sol.residual[0] < 1e-9 * np.abs(b).max()


@pytest.mark.parametrize("metric", ["M^-2", "M^-1", "I"])
def test_lower_priority_never_changes_higher_levels(panda, metric):
    """A q̈ of a level is the same whatever the levels below ask, conflicting or not (to 1e-9)."""
    m = panda.model
    rng = np.random.default_rng(13)
    pos = FrameAttractor("panda_hand", kp=100.0, kd=20.0, mode="position")
    ori = FrameAttractor("panda_hand", kp=50.0, kd=14.0, mode="orientation")
    post = JointAttractor(7, kp=25.0, kd=10.0)
    solver = GaussSolver(7, metric)
    for _ in range(10):
        q, qd = random_state(m, rng)
        m.compute(q, qd)
        M, F = m.M, -m.h
        pos.set_target(m.position("panda_hand") + rng.normal(scale=0.1, size=3), velocity=rng.normal(size=3))
        ori.set_target(rotation=sla.expm(np.cross(np.eye(3), rng.normal(scale=0.5, size=3))))
        post.set_target(q + rng.normal(scale=0.3, size=7))
        A0, b0 = pos.compute(m, q, qd)
        A1, b1 = ori.compute(m, q, qd)
        A2, b2 = post.compute(m, q, qd)
        u1 = PostureLaw(m.q_rest, 25.0, 10.0).u1(m, q, qd)
        only0 = solver.solve(M, F, [[(A0, b0)]], u1)
        two = solver.solve(M, F, [[(A0, b0)], [(A1, b1)]], u1)
        three = solver.solve(M, F, [[(A0, b0)], [(A1, b1)], [(A2, b2)]], u1)
        # a lower level that fights the top one: the same task with another target
        fight = solver.solve(M, F, [[(A0, b0)], [(A0, b0 + rng.normal(scale=10.0, size=3))], [(A2, b2)]], u1)
        tol0 = 1e-9 * max(1.0, np.abs(b0).max())
        for sol in (two, three, fight):
            np.testing.assert_allclose(A0 @ sol.qdd, b0, rtol=0, atol=tol0)
            np.testing.assert_allclose(A0 @ sol.qdd, A0 @ only0.qdd, rtol=0, atol=tol0)
        # 3 + 3 rows fit in 7 joints: level 1 is achieved too, whatever level 2 asks
        np.testing.assert_allclose(A1 @ three.qdd, A1 @ two.qdd, rtol=0, atol=1e-9 * max(1.0, np.abs(b1).max()))
        np.testing.assert_allclose(A1 @ two.qdd, b1, rtol=0, atol=1e-9 * max(1.0, np.abs(b1).max()))
        assert three.rank == (3, 3, 1)  # the posture level gets the one direction left
        assert fight.rank[1] == 0 and fight.residual[1] > 1.0  # fully blocked, honestly reported
        assert three.residual[2] > 0.0


def test_near_singular_level_is_damped_and_reported(panda):
    """Two almost parallel rows asking different things: a damped, bounded command, damping > 0."""
    m = panda.model
    rng = np.random.default_rng(3)
    q, qd = random_state(m, rng)
    m.compute(q, qd)
    a = m.jacobian("panda_hand")[0].copy()
    A = np.vstack((a, a + 1e-7 * rng.normal(size=7)))
    b = np.array([1.0, 2.0])
    sol = gauss_solve(m.M, -m.h, [[(A, b)]], N="M^-2")
    assert sol.damping[0] > 0.0 and sol.rank == (2,)
    assert np.all(np.isfinite(sol.u))
    # the undamped pseudo-inverse would ask for ~1e7 rad/s²; the damped one stays bounded by 1/(2 eps)
    plain = np.linalg.pinv(A) @ b
    assert np.abs(plain).max() > 1e5
    assert np.abs(sol.qdd - np.linalg.solve(m.M, -m.h)).max() < 1e4
    # a well-conditioned level is not damped at all
    good = gauss_solve(m.M, -m.h, [[(m.jacobian("panda_hand")[:3].copy(), np.ones(3))]], N="M^-2")
    assert good.damping == (0.0,)


def test_nan_state_raises_named_error(panda):
    m = panda.model
    q = m.q_rest.copy()
    q[2] = np.nan
    m.compute(q, np.zeros(7))  # the tick fast path does not check; the solver must
    task = FrameAttractor("panda_hand", kp=100.0, kd=20.0)
    A, b = task.compute(m, q, np.zeros(7))
    with pytest.raises(ControlError, match=r"^M \(mass matrix\) contains NaN") as info:
        gauss_solve(m.M, -m.h, [[(A, b)]], N="M^-1")
    assert isinstance(info.value, MotorikError)
    m.compute(m.q_rest, np.zeros(7))
    A, b = task.compute(m, m.q_rest, np.zeros(7))
    bad = b.copy()
    bad[1] = np.inf
    with pytest.raises(ControlError, match=r"levels\[1\]\[0\]\.b contains NaN or inf"):
        gauss_solve(m.M, -m.h, [[(A, b)], [(A, bad)]], N="I")
    with pytest.raises(ControlError, match=r"u1 \(joint-space law\) contains NaN"):
        gauss_solve(m.M, -m.h, [[(A, b)]], u1=np.full(7, np.nan))


def test_bad_inputs_are_named():
    M = np.eye(3)
    with pytest.raises(ControlError, match=r"levels\[0\]\[1\]: A must be \(k, 3\)"):
        gauss_solve(M, np.zeros(3), [[(np.eye(3), np.zeros(3)), (np.eye(2), np.zeros(2))]])
    with pytest.raises(ControlError, match="metric 'M\\^-3' unknown"):
        GaussSolver(3, "M^-3")
    with pytest.raises(ControlError, match="not positive definite"):
        gauss_solve(-np.eye(3), np.zeros(3), [[(np.eye(3), np.zeros(3))]])
    with pytest.raises(ControlError, match="needs tau_max"):
        GaussSolver(3, "torque")


def _example15(u1_law, metric, T=20.0, dt=1e-3):
    """Example 15: two horizontal prismatic links, M = diag(m1, 0) + m2 1, F = 0, x = q1 + q2."""
    m1, m2 = 1.0, 0.5  # [kg]
    M = np.diag([m1, 0.0]) + m2 * np.ones((2, 2))
    A = np.array([[1.0, 1.0]])
    delta, kappa = 20.0, 100.0  # (4.9) task attractor gains [1/s], [1/s²]
    q2 = 0.2
    q = np.array([0.0 - q2, q2])  # q1(t0) = x_des(t0) - q2(t0)
    qd = np.array([0.15 + 0.5, 0.15 - 0.5])  # on the task (x_des' = 0.15) plus a null-space drift
    solver = GaussSolver(2, metric)
    F = np.zeros(2)
    errors = []
    for i in range(int(T / dt)):
        t = i * dt
        xd, xd_d, xdd_d = 0.3 * np.sin(0.5 * t), 0.15 * np.cos(0.5 * t), -0.075 * np.sin(0.5 * t)
        x, xdot = q.sum(), qd.sum()
        b = np.array([xdd_d + delta * (xd_d - xdot) + kappa * (xd - x)])
        sol = solver.solve(M, F, [[(A, b)]], None if u1_law is None else u1_law(M, q, qd))
        qd = qd + dt * sol.qdd  # semi-implicit Euler of the exact model
        q = q + dt * qd
        errors.append(abs(q.sum() - 0.3 * np.sin(0.5 * (t + dt))))
    return q, max(errors[-1000:])


@pytest.mark.parametrize("metric", ["M^-2", "M^-1"])
def test_example_15_null_space_term_stabilizes_joint_space(metric):
    """Without u1 the joints run apart in opposite directions; with a null-space PD they stay put."""
    q_free, err_free = _example15(None, metric)
    assert err_free < 1e-4  # task space is fine either way (Theorem 14); 1e-4 m allows the O(dt) Euler error
    assert np.abs(q_free).max() > 5.0 and np.sign(q_free[0]) == -np.sign(q_free[1])  # ~0.65 m/s drift for 20 s
    rest = np.zeros(2)
    pd = lambda M, q, qd: M @ (25.0 * (rest - q) - 10.0 * qd)  # u0 of Sec. 4.4, F = 0 so u1 = u0
    q_pd, err_pd = _example15(pd, metric)
    assert err_pd < 1e-4
    assert np.abs(q_pd).max() < 0.5


@pytest.mark.parametrize("metric", ["M^-2", "M^-1", "I", "torque"])
def test_fast_qr_path_equals_svd_recursion(panda, metric):
    """The one-QR fast path for the leading levels gives the SVD recursion's answer (1e-9)."""
    m = panda.model
    rng = np.random.default_rng(7)
    fast = GaussSolver(7, metric, tau_max=m.tau_max)
    slow = GaussSolver(7, metric, tau_max=m.tau_max, fast=False)
    for _ in range(10):
        q, qd = random_state(m, rng)
        m.compute(q, qd)
        J = m.jacobian("panda_hand")
        levels = [[(J[:3].copy(), rng.normal(size=3))], [(J[3:].copy(), rng.normal(size=3))],
                  [(np.eye(7), rng.normal(size=7))]]
        u1 = rng.normal(scale=5.0, size=7)
        for n in (1, 2, 3):
            a, b = fast.solve(m.M, -m.h, levels[:n], u1), slow.solve(m.M, -m.h, levels[:n], u1)
            np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-9 * np.abs(b.u).max())
            assert a.rank == b.rank and a.damping == b.damping
