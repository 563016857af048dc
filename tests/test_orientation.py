"""Orientation primitives on SO(3) (issue 12): the short way, no jump at ±π, exact angular velocity.

Properties (each could fail):
- 1000 random start/goal orientations, goal rotation vectors near ±π and beyond included: the
  goal is reached along a rotation of at most π (and at most the start's angle to the goal);
- the angular velocity and acceleration a step returns are the derivatives of the orientation
  path (central differences of the quaternions, O(dt²));
- step() and rollout() run the same system; rotating start and goal by a world rotation
  rotates the whole movement;
- imitation reproduces a demonstration that swings across the ±π boundary, also with the
  sign of its quaternions flipped at random samples;
- a goal change during the execution keeps orientation and angular velocity continuous and
  the new goal is reached;
- on the Panda (DART), the tilt of issue 11 turns the hand 0.24 rad instead of ~6 rad, and
  the two rotation vectors of the same goal (−2.9 and 2π − 2.9 about x) move it identically;
- bad quaternions: close to unit norm normalised with a warning, otherwise a located error.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from motorik.primitives import DiscreteDMP, PrimitiveError, QuaternionDMP, QuaternionWarning
from motorik.primitives.rotations import (angle_between, matrix_from_rotvec, quat_conjugate, quat_from_matrix,
                                          quat_from_rotvec, quat_multiply, rotvec_from_quat)

DT = 1e-3


def _random_quaternions(rng, n):
    q = rng.standard_normal((n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _path_angle(q):
    return float(angle_between(q[1:], q[:-1]).sum())


def test_every_random_goal_is_reached_the_short_way():
    """1000 random (start, goal) pairs; a third of the goals are written as rotation vectors of
    angle in (π − 1e-3, π] or just beyond π (where the representation flips)."""
    rng = np.random.default_rng(12)
    starts = _random_quaternions(rng, 1000)
    goals = _random_quaternions(rng, 1000)
    axes = rng.standard_normal((333, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    near_pi = np.concatenate((rng.uniform(np.pi - 1e-3, np.pi, 166), rng.uniform(np.pi, np.pi + 0.2, 167)))
    signs = rng.choice((-1.0, 1.0), 333)[:, None]
    goal_rotvecs = np.vstack((signs * axes * near_pi[:, None], rotvec_from_quat(goals[333:])))
    worst_excess, worst_final = 0.0, 0.0
    chart = DiscreteDMP(3, 5, tau=0.5)
    for q0, g in zip(starts, goal_rotvecs):
        chart.g = g  # the goal as a skill gives it: any rotation vector, also |g| > π
        d = QuaternionDMP.from_chart(chart)
        d.reset(q0)
        r = d.rollout(2e-3, duration=1.5)
        gq = quat_from_rotvec(g)
        direct = float(angle_between(q0, gq))
        path = _path_angle(r.q)
        assert path <= np.pi + 1e-9
        worst_excess = max(worst_excess, path - direct)
        worst_final = max(worst_final, float(angle_between(r.q[-1], gq)))
    assert worst_excess < 1e-9  # the geodesic: never longer than the start's own angle to the goal
    assert worst_final < 1e-4  # reached (3 tau of the critically damped spring)


def _finite_difference_errors(dt):
    rng = np.random.default_rng(3)
    d = QuaternionDMP(8, tau=0.8, q0=_random_quaternions(rng, 1)[0], g=_random_quaternions(rng, 1)[0],
                      theta=rng.normal(0, 0.6, 24))  # a forcing term: the axis of rotation turns
    d.reset()
    out = [d.step(dt) for _ in range(int(round(0.8 / dt)))]
    q = np.array([o[0] for o in out])
    w = np.array([o[1] for o in out])
    wd = np.array([o[2] for o in out])
    w_fd = rotvec_from_quat(quat_multiply(q[2:], quat_conjugate(q[:-2]))) / (2 * dt)  # world frame
    yd_old = np.diff(rotvec_from_quat(q), axis=0)[1:] / dt  # the rotation-vector derivative used before
    return (np.abs(w[1:-1] - w_fd).max(), np.abs(wd[1:-1] - (w[2:] - w[:-2]) / (2 * dt)).max(),
            np.abs(w).max(), np.abs(wd).max(), np.abs(yd_old - w[1:-1]).max())


def test_angular_velocity_and_acceleration_are_exact():
    """The only difference to central differences of the path is their own O(dt²) error: it is
    small and falls 4x when dt halves (a wrong derivative would not fall to zero)."""
    ew, ea, w_max, wd_max, old = _finite_difference_errors(1e-3)
    ew2, ea2, _, _, _ = _finite_difference_errors(5e-4)
    assert w_max > 5.0 and wd_max > 50.0  # it really turns, about a turning axis
    assert ew < 1e-4 * w_max and ea < 3e-4 * wd_max
    assert 3.0 < ew / ew2 < 5.0 and 3.0 < ea / ea2 < 5.0
    assert old > 0.3  # the first-order rotation-vector derivative is visibly wrong here [rad/s]


def test_step_equals_rollout_and_world_rotations_rotate_the_movement():
    rng = np.random.default_rng(4)
    q0, g = _random_quaternions(rng, 2)
    theta = rng.normal(0, 0.3, 30)
    d = QuaternionDMP(10, tau=0.6, q0=q0, g=g, theta=theta)
    r = d.rollout(DT)
    d.reset()
    q = np.array([d.step(DT)[0] for _ in range(len(r.t) - 1)])
    assert np.abs(np.abs(np.sum(q * r.q[1:], axis=1)) - 1).max() < 1e-12
    Q = quat_from_rotvec(rng.normal(size=3))
    r2 = QuaternionDMP(10, tau=0.6, q0=quat_multiply(Q, q0), g=quat_multiply(Q, g), theta=theta).rollout(DT)
    assert angle_between(r2.q, quat_multiply(Q, r.q)).max() < 1e-12


def _demo(T=1500):
    """A 1.5 s orientation path turning 4 rad about a wobbling axis: it crosses the ±π boundary of
    the rotation-vector representation (|log q| jumps) twice."""
    t = np.arange(T) * DT
    s = t / t[-1]
    sm = 10 * s**3 - 15 * s**4 + 6 * s**5
    axis = np.stack((np.ones_like(s), 0.3 * np.sin(3 * s), 0.2 * np.cos(2 * s)), 1)
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    q = quat_from_rotvec((4.0 * sm)[:, None] * axis)
    q = quat_multiply(quat_from_rotvec(np.array([0.2, -0.4, 0.1])), q)
    return t, q


def test_imitation_reproduces_a_demo_across_pi_and_ignores_sign_flips():
    t, q = _demo()
    assert np.abs(np.diff(rotvec_from_quat(q), axis=0)).max() > 1.0  # the representation does jump
    d = QuaternionDMP.fit(t, q, n_basis=40)
    r = d.rollout(DT, duration=t[-1])
    err = angle_between(r.q, q)
    assert err.max() < 2e-3 and err.mean() < 5e-4  # [rad]
    flipped = q * np.where(np.random.default_rng(0).random(len(q)) < 0.3, -1.0, 1.0)[:, None]
    d2 = QuaternionDMP.fit(t, flipped, n_basis=40)
    np.testing.assert_allclose(d2.theta, d.theta, atol=1e-9)
    assert angle_between(d2.g, q[-1]) < 1e-12


def test_goal_change_during_execution_is_continuous_and_reached():
    rng = np.random.default_rng(5)
    q0 = _random_quaternions(rng, 1)[0]
    d = QuaternionDMP(6, tau=0.6, q0=q0, g=quat_from_rotvec([0.5, 0.0, 0.0]), theta=rng.normal(0, 0.2, 18))
    d.reset()
    for _ in range(250):
        d.step(DT)
    q_before, w_before = d.state
    new_goal = quat_from_rotvec(np.array([0.0, 0.0, np.pi - 1e-4]))  # right at the representation's flip
    d.g = new_goal
    q_after, w_after = d.state
    assert angle_between(q_before, q_after) < 1e-12
    np.testing.assert_allclose(w_after, w_before, atol=1e-12)
    q1, w1, _ = d.step(DT)
    assert angle_between(q1, q_after) < 1.5 * np.linalg.norm(w_after) * DT + 1e-6  # no jump in the next step
    for _ in range(1500):
        q1, _, _ = d.step(DT)
    assert angle_between(q1, new_goal) < 1e-4


def test_bad_quaternions_are_normalised_or_refused():
    with pytest.warns(QuaternionWarning, match="g: quaternion norm 1.002"):
        d = QuaternionDMP(3, g=[1.002, 0, 0, 0])
    assert np.linalg.norm(d.g) == pytest.approx(1.0, abs=1e-15)
    with pytest.raises(PrimitiveError, match=r"q0: norm 0.5 is not 1; expected a unit quaternion \(w, x, y, z\)"):
        QuaternionDMP(3, q0=[0.5, 0, 0, 0])
    with pytest.raises(PrimitiveError, match="g: expected a unit quaternion"):
        QuaternionDMP(3, g=[1, 0, 0])
    t, q = _demo(200)
    bad = q.copy()
    bad[57] *= 3.0
    with pytest.raises(PrimitiveError, match=r"demonstration q \(entry 57\): norm 3 is not 1"):
        QuaternionDMP.fit(t, bad, n_basis=10)
    bad[57] = np.nan
    with pytest.raises(PrimitiveError, match=r"demonstration q: entry \(57,\) contains NaN"):
        QuaternionDMP.fit(t, bad, n_basis=10)
    d = QuaternionDMP(3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        d.g = quat_from_rotvec([0.1, 0.2, 0.3]) * (1 + 1e-12)  # round-off: silently normalised


def test_a_quaternion_goal_in_a_skill_is_a_located_error_that_says_rotation_vector():
    from motorik.tasks import SkillError, loads_skill

    text = """
skill: tilt
robot: panda
primitives:
  pose:
    frame: panda_hand
    orientation: true
    discrete: {goal: [0.4, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0], duration: 1.0}
automaton:
  start: pose
  modes:
    pose: {active: [pose], final: true}
"""
    with pytest.raises(SkillError, match=r"<string>:8:22: primitive 'pose' goal: expected 6 values .* got 7; "
                                         r"an orientation is given as a rotation vector") as e:
        loads_skill(text)
    assert e.value.line == 8
    # the same count mismatch on a joint primitive gets no orientation hint
    joints = text.replace("frame: panda_hand\n    orientation: true", "joints: [0, 1, 2, 3, 4, 5]")
    with pytest.raises(SkillError, match=r"expected 6 values \(the primitive's space has 6 dimensions\), got 7$"):
        loads_skill(joints)


# -- on the robot --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def panda():
    from motorik.robots import load_robot

    return load_robot("panda")


def _hand_path(text, panda, seconds, **config):
    from motorik.runtime import Runtime, RuntimeConfig
    from motorik.tasks import loads_skill

    m = panda.model
    records = []
    rt = Runtime(loads_skill(text), panda, config=RuntimeConfig(**config), on_record=records.append)
    rt.run(seconds, until_done=False)
    quats = []
    for r in records:
        m.compute(r.q, r.qd)
        quats.append(quat_from_matrix(m.rotation("panda_hand").copy()))
    return np.array(quats), records


def test_the_tilt_of_issue_11_turns_the_short_way(panda):
    from test_limits import TILT

    q, records = _hand_path(TILT, panda, 2.5)
    goal = quat_from_matrix(matrix_from_rotvec(np.array([-2.9, 0.0, 0.0])))
    assert _path_angle(q) == pytest.approx(0.2416, abs=0.01)  # was ~6 rad the long way round
    assert angle_between(q[-1], goal) < 3e-3  # 0.5 s after the 2 s primitive's nominal end
    assert not any(r.limits for r in records)  # nowhere near a limit now
    # the same goal written as the other rotation vector (2π − 2.9 about x): the same movement
    q2, records2 = _hand_path(TILT.replace("[-2.9, 0.0, 0.0]", f"[{2 * np.pi - 2.9!r}, 0.0, 0.0]"), panda, 0.5)
    np.testing.assert_allclose(np.array([r.q for r in records2]), np.array([r.q for r in records[:len(records2)]]),
                               atol=1e-9)


def test_the_compiled_core_takes_the_same_short_way(panda):
    from motorik.runtime.control import compiled as compiled_core
    from test_limits import TILT

    if not compiled_core.available():
        pytest.skip(f"compiled core not built: {compiled_core.import_error()}")
    q_ref, rec_ref = _hand_path(TILT, panda, 0.6, core="reference", limits=False)
    q_cmp, rec_cmp = _hand_path(TILT, panda, 0.6, core="compiled", limits=False)
    np.testing.assert_allclose(np.array([r.u for r in rec_cmp]), np.array([r.u for r in rec_ref]), rtol=1e-10, atol=1e-9)
    assert _path_angle(q_cmp) < 0.25 and np.abs(q_cmp - q_ref).max() < 1e-9
