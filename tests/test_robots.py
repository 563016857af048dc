"""robots/: Pinocchio and DART agree on the dynamics of every catalogue robot."""
import os

import numpy as np
import pytest

from motorik.robots import CATALOGUE, RobotError, load_robot

ROBOTS = sorted(CATALOGUE)


def random_state(model, rng, margin=0.1):
    lo, hi = model.q_lower + margin, model.q_upper - margin
    q = rng.uniform(lo, hi)
    qd = rng.uniform(-1.0, 1.0, model.nv)
    return q, qd


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return load_robot(request.param)


def test_catalogue_sizes():
    assert load_robot("panda").model.nv == 7
    assert load_robot("planar2").model.nq == 2
    assert load_robot("planar3").model.nv == 3


def test_mass_matrix_and_nonlinear_effects_agree(robot):
    rng = np.random.default_rng(0)
    sim = robot.simulation(1e-3)
    for _ in range(20):
        q, qd = random_state(robot.model, rng)
        sim.set_state(q, qd)
        np.testing.assert_allclose(sim.mass_matrix(), robot.model.mass_matrix(q), atol=1e-8, rtol=0)
        np.testing.assert_allclose(sim.nonlinear_effects(), robot.model.nonlinear_effects(q, qd), atol=1e-8, rtol=0)


def test_forward_dynamics_agree(robot):
    """One semi-implicit Euler step of DART: (qd1 - qd0)/dt is DART's qdd; compare with ABA."""
    rng = np.random.default_rng(1)
    dt = 1e-3
    sim = robot.simulation(dt)
    m = robot.model
    for _ in range(20):
        q, qd = random_state(m, rng)
        u = rng.uniform(-0.5, 0.5, m.nv) * m.tau_max
        sim.set_state(q, qd)
        clamped = sim.step(u)
        assert not clamped.any()
        _, qd1 = sim.state()
        np.testing.assert_allclose((qd1 - qd) / dt, m.forward_dynamics(q, qd, u), atol=1e-8, rtol=0)


def test_gravity_compensation_holds_still(robot):
    """From rest, u = G(q) every step keeps the arm where it is: < 1e-9 rad over 1 s."""
    sim = robot.simulation(1e-3)
    m = robot.model
    q0 = m.q_rest.copy()
    sim.set_state(q0, np.zeros(m.nv))
    for _ in range(1000):
        q, _ = sim.state()
        sim.step(m.gravity(q))
    q, qd = sim.state()
    assert sim.t == pytest.approx(1.0)
    assert np.abs(q - q0).max() < 1e-9


def test_without_gravity_compensation_the_arm_falls():
    robot = load_robot("planar2")
    sim = robot.simulation(1e-3)
    for _ in range(200):
        sim.step(np.zeros(2))
    q, _ = sim.state()
    assert np.abs(q - robot.model.q_rest).max() > 1e-2


def test_jacobian_matches_finite_differences(robot):
    rng = np.random.default_rng(2)
    m = robot.model
    frame = robot.end_effector
    q, qd = random_state(m, rng)
    J = m.frame_jacobian(q, frame)
    assert J.shape == (6, m.nv)
    eps = 1e-7
    fd = np.column_stack([(m.frame_position(q + eps * e, frame) - m.frame_position(q - eps * e, frame)) / (2 * eps)
                          for e in np.eye(m.nv)])
    np.testing.assert_allclose(J[:3], fd, atol=1e-6)
    # J̇ q̇ = d/dt (J q̇) at constant q̇, by central differences along q(t) = q + t q̇
    jd = (m.frame_jacobian(q + eps * qd, frame) - m.frame_jacobian(q - eps * qd, frame)) @ qd / (2 * eps)
    np.testing.assert_allclose(m.frame_jdot_qd(q, qd, frame), jd, atol=1e-5)


def test_compute_fast_path_matches_plain_functions(robot):
    rng = np.random.default_rng(3)
    m = robot.model
    q, qd = random_state(m, rng)
    frame = robot.end_effector
    m.compute(q, qd)
    np.testing.assert_allclose(m.M, m.mass_matrix(q), atol=1e-12)
    np.testing.assert_allclose(m.M, m.M.T, atol=0)
    np.testing.assert_allclose(m.g, m.gravity(q), atol=1e-12)
    m.compute(q, qd)
    np.testing.assert_allclose(m.h, m.nonlinear_effects(q, qd), atol=1e-12)
    m.compute(q, qd)
    np.testing.assert_allclose(m.jacobian(frame), m.frame_jacobian(q, frame), atol=1e-12)
    m.compute(q, qd)
    np.testing.assert_allclose(m.jdot_qd(frame), m.frame_jdot_qd(q, qd, frame), atol=1e-12)
    m.compute(q, qd)
    np.testing.assert_allclose(m.position(frame), m.frame_position(q, frame), atol=1e-12)


def test_inertia_scaling_scales_dynamics_linearly():
    """M and G are linear in the inertial parameters: scaling all of them by 1.3 scales both."""
    m = load_robot("panda").model
    scaled = m.with_inertia_scaled(1.3)
    q = m.q_rest + 0.2
    np.testing.assert_allclose(scaled.mass_matrix(q), 1.3 * m.mass_matrix(q), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(scaled.gravity(q), 1.3 * m.gravity(q), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(m.mass_matrix(q), load_robot("panda").model.mass_matrix(q), atol=0)  # original untouched


def test_torque_clamp_is_reported():
    robot = load_robot("planar2")
    sim = robot.simulation(1e-3)
    u = np.array([1000.0, -5.0])
    clamped = sim.step(u)
    assert clamped.tolist() == [True, False]
    assert sim.clamp_count == 1


def test_joint_damping_is_an_explicit_model_error():
    robot = load_robot("panda")
    m = robot.model
    q, qd = m.q_rest, np.full(m.nv, 1.0)
    exact, damped = robot.simulation(1e-3), robot.simulation(1e-3, joint_damping=True)
    for sim in (exact, damped):
        sim.set_state(q, qd)
        sim.step(m.gravity(q))
    qdd_exact = (exact.state()[1] - qd) / 1e-3
    qdd_damped = (damped.state()[1] - qd) / 1e-3
    np.testing.assert_allclose(qdd_exact, m.forward_dynamics(q, qd, m.gravity(q)), atol=1e-8)
    assert np.abs(qdd_damped - qdd_exact).max() > 1e-3


def test_unknown_robot_lists_catalogue():
    with pytest.raises(RobotError, match=r"unknown robot 'pandaa'.*panda, planar2, planar3"):
        load_robot("pandaa")


def test_missing_urdf_names_file(tmp_path):
    path = tmp_path / "nope.urdf"
    with pytest.raises(RobotError, match="nope.urdf' does not exist"):
        load_robot(str(path))


def test_malformed_urdf_names_line(tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text('<robot name="x">\n  <link name="a">\n</robot>\n')
    with pytest.raises(RobotError, match=r"bad.urdf:3:\d+: malformed URDF XML"):
        load_robot(str(path))


def test_urdf_without_joints(tmp_path):
    path = tmp_path / "empty.urdf"
    path.write_text('<robot name="x"><link name="a"><inertial><mass value="1"/>'
                    '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>')
    with pytest.raises(RobotError, match="no movable joints"):
        load_robot(str(path))


def test_any_urdf_path_loads():
    path = os.path.join(os.path.dirname(__file__), "..", "robots", "urdf", "planar3.urdf")
    robot = load_robot(path)
    assert robot.name == "planar3" and robot.model.nv == 3


def test_unknown_frame_lists_frames():
    m = load_robot("planar2").model
    with pytest.raises(RobotError, match=r"unknown frame 'hand' of robot 'planar2'; frames: .*tool"):
        m.frame_position(m.q_rest, "hand")


def test_bad_state_is_named():
    m = load_robot("planar2").model
    with pytest.raises(RobotError, match="q contains NaN"):
        m.mass_matrix(np.array([np.nan, 0.0]))
    with pytest.raises(RobotError, match=r"qd has shape \(3,\), expected \(2,\)"):
        m.nonlinear_effects(np.zeros(2), np.zeros(3))
    sim = load_robot("planar2").simulation()
    with pytest.raises(RobotError, match="NaN"):
        sim.step(np.array([np.nan, 0.0]))
