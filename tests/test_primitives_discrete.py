"""DiscreteDMP: convergence, imitation, scaling, stepping semantics, batch rollouts."""

import numpy as np
import pytest

from motorik.primitives import DiscreteDMP, PrimitiveError


def min_jerk(t, T):
    x = np.clip(t / T, 0.0, 1.0)
    return 10 * x**3 - 15 * x**4 + 6 * x**5


def reach_demo(n=7, T=1.0, dt=1e-3, seed=1):
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    t = np.arange(int(round(T / dt)) + 1) * dt
    return t, a + (b - a) * min_jerk(t, T)[:, None]


def rmse(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)))


def test_converges_to_goal_for_random_weights_and_starts():
    rng = np.random.default_rng(0)
    for _ in range(5):
        n = int(rng.integers(1, 5))
        dmp = DiscreteDMP(n, 20, tau=float(rng.uniform(0.3, 2.0)), y0=rng.normal(size=n),
                          g=rng.normal(size=n), theta=rng.normal(scale=5.0, size=n * 20))
        r = dmp.rollout(dt=1e-3, duration=4 * dmp.tau)
        # s(4 tau) = 1e-8 and the spring is critically damped: settled far below 1e-4
        assert np.abs(r.y[-1] - dmp.g).max() < 1e-4
        assert np.abs(r.yd[-1]).max() < 1e-3 / dmp.tau
    # also with a goal scaled forcing term and a goal moved mid-execution
    t, y = reach_demo(3)
    dmp = DiscreteDMP.fit(t, y)
    dmp.theta = dmp.theta + rng.normal(scale=3.0, size=dmp.n_params)
    dmp.reset(y0=rng.normal(size=3))
    for k in range(3000):
        if k == 400:
            dmp.g = dmp.g + 0.5
        out = dmp.step(1e-3)
    assert np.abs(out[0] - dmp.g).max() < 1e-4


def test_imitates_minimum_jerk_7dof():
    t, y = reach_demo(7)
    dmp = DiscreteDMP.fit(t, y, n_basis=50)
    r = dmp.rollout(dt=1e-3)
    assert r.y.shape == y.shape
    assert rmse(r.y, y) < 1e-5  # measured ~1e-6 (the peer: ~1.5e-3)
    assert dmp.tau == pytest.approx(1.0) and np.allclose(dmp.y0, y[0]) and np.allclose(dmp.g, y[-1])
    # the proposal's derivative-based regression (2.10) also imitates well
    d2 = DiscreteDMP.fit(t, y, n_basis=50, method="derivatives")
    assert rmse(d2.rollout(dt=1e-3).y, y) < 2e-5  # measured ~4e-6


def test_imitates_multi_stroke_demo():
    t = np.arange(3001) * 1e-3
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.2, 0.5]])
    y = pts[0] + sum((pts[k + 1] - pts[k]) * min_jerk(t - k, 1.0)[:, None] for k in range(3))
    dmp = DiscreteDMP.fit(t, y, n_basis=50)
    r = dmp.rollout(dt=1e-3)
    assert rmse(r.y, y) < 2e-4  # measured ~2e-5: three strokes share 50 basis functions
    assert dmp.goal_scaled.tolist() == [False, True]  # x returns most of the way: fixed amplitude


def test_imitates_noisy_demo_below_noise_level():
    t, y = reach_demo(7, seed=2)
    rng = np.random.default_rng(3)
    sigma = 5e-3
    dmp = DiscreteDMP.fit(t, y + rng.normal(scale=sigma, size=y.shape))
    # error vs. the clean movement: ~0.25 sigma measured (fit averages 1000 samples into 50
    # weights); 0.6 sigma leaves room for other seeds
    assert rmse(dmp.rollout(dt=1e-3).y, y) < 0.6 * sigma


def test_several_demonstrations_are_averaged_in_phase():
    t1, y1 = reach_demo(2, T=1.0)
    t2 = np.arange(1501) * 1e-3
    y2 = y1[0] + (y1[-1] - y1[0]) * min_jerk(t2, 1.5)[:, None]  # the same reach, slower
    dmp = DiscreteDMP.fit([t1, t2], [y1, y2])
    assert dmp.tau == pytest.approx(1.25)
    ref = DiscreteDMP.fit(t1, y1)
    ref.tau = 1.25
    assert rmse(dmp.rollout(dt=1e-3).y, ref.rollout(dt=1e-3).y) < 1e-4


def test_goal_equal_to_start_loop_is_fitted_and_reproduced():
    t = np.arange(2001) * 1e-3
    s = 2 * np.pi * min_jerk(t, 2.0)
    y = np.stack([0.2 * (1 - np.cos(s)), 0.2 * np.sin(s)], axis=1)  # closed loop, g == y0
    dmp = DiscreteDMP.fit(t, y)
    assert np.allclose(dmp.g, dmp.y0)
    assert not dmp.goal_scaled.any()
    assert rmse(dmp.rollout(dt=1e-3).y, y) < 1e-4  # measured ~3e-6


def test_goal_moved_towards_start_has_bounded_overshoot():
    t = np.arange(1001) * 1e-3
    # a reach that overshoots its goal by 20 % before settling (goal-scaled dimension) and a
    # stroke that goes out to 1 and returns to 0.1 (fixed-amplitude dimension)
    reach = min_jerk(t, 0.6) * 1.2 - 0.2 * min_jerk(t - 0.6, 0.4)
    stroke = np.sin(np.pi * min_jerk(t, 1.0)) + 0.1 * min_jerk(t, 1.0)
    dmp = DiscreteDMP.fit(t, np.stack([reach, stroke], axis=1))
    assert dmp.goal_scaled.tolist() == [True, False]
    demo = dmp.rollout(dt=1e-3).y
    dmp.g = dmp.y0 + 0.1 * (dmp.g - dmp.y0)  # 90 % towards the start
    moved = dmp.rollout(dt=1e-3).y
    # reach: the whole movement scales by 0.1, overshoot included (exactly, by linearity)
    assert np.allclose(moved[:, 0], 0.1 * demo[:, 0], atol=1e-9)
    assert moved[:, 0].max() <= 0.1 * demo[:, 0].max() + 1e-9
    assert demo[:, 0].max() == pytest.approx(1.2, abs=1e-4)
    # stroke: its shape keeps the demonstrated amplitude; the trajectory moves by at most
    # about the goal shift (0.09) and never exceeds the demonstrated range
    assert np.abs(moved[:, 1] - demo[:, 1]).max() < 0.1
    assert moved[:, 1].max() < demo[:, 1].max() + 1e-6


def test_goal_and_time_scaling_preserve_shape():
    t, y = reach_demo(3)
    dmp = DiscreteDMP.fit(t, y)
    base = dmp.rollout(dt=1e-3)
    norm = (base.y - dmp.y0) / (dmp.g - dmp.y0)
    scaled = dmp.copy()
    scaled.g = dmp.y0 + np.array([2.0, -0.5, 3.0]) * (dmp.g - dmp.y0)
    r = scaled.rollout(dt=1e-3)
    assert np.allclose((r.y - scaled.y0) / (scaled.g - scaled.y0), norm, atol=1e-9)
    slow = dmp.copy()
    slow.tau = 2.0 * dmp.tau
    rs = slow.rollout(dt=1e-3)
    assert rs.t[-1] == pytest.approx(2.0)
    # same path at half speed; exact integration: only O(dt^2) differences
    assert np.abs(rs.y[::2] - base.y).max() < 1e-6
    assert np.allclose(rs.yd[::2], base.yd / 2, atol=1e-4)  # peak |yd| ~2.4: 4e-5 relative


def test_step_matches_rollout_and_is_step_size_independent():
    t, y = reach_demo(4)
    dmp = DiscreteDMP.fit(t, y)
    r = dmp.rollout(dt=1e-3, duration=1.2)
    dmp.reset()
    rows = [dmp.step(1e-3) for _ in range(len(r.t) - 1)]
    ys = np.array([row[0] for row in rows])
    ydds = np.array([row[2] for row in rows])
    assert np.abs(ys - r.y[1:]).max() < 1e-10
    assert np.abs(np.array([row[1] for row in rows]) - r.yd[1:]).max() < 1e-8
    assert np.abs(ydds - r.ydd[1:]).max() < 1e-6
    # the acceleration reported is that of the ODE at the state reported
    coarse = dmp.rollout(dt=1e-2, duration=1.2)
    assert np.abs(coarse.y - r.y[::10]).max() < 2e-4  # exact spring, linear-hold attractor


def test_phase_semantics_and_coupling():
    dmp = DiscreteDMP(2, 10, tau=0.5)
    assert dmp.phase == 0.0 and not dmp.done
    phases = []
    for _ in range(500):
        dmp.step(1e-3)
        phases.append(dmp.phase)
    assert np.all(np.diff(phases) >= 0) and dmp.phase == 1.0 and dmp.done
    assert phases[249] == pytest.approx(0.5)
    dmp.step(1e-3)
    assert dmp.phase == 1.0
    slowed = DiscreteDMP(2, 10, tau=0.5)
    for _ in range(500):
        slowed.step(1e-3, coupling=1.0)  # tau ds/dt = -alpha_s s / 2: half speed
    assert slowed.phase == pytest.approx(0.5)
    held = DiscreteDMP(2, 10, tau=0.5, g=[1.0, 1.0])
    for _ in range(100):
        held.step(1e-3)
    p = held.phase
    for _ in range(100):
        held.step(1e-3, coupling=1e12)
    assert held.phase == pytest.approx(p, abs=1e-9)


def test_theta_layout_and_batch_rollout():
    rng = np.random.default_rng(4)
    t, y = reach_demo(3)
    dmp = DiscreteDMP.fit(t, y, n_basis=20)
    assert dmp.n_params == 60 and dmp.theta.shape == (60,)
    th = dmp.theta
    th[1 * 20 + 5] += 1.0  # weight 5 of dimension 1
    dmp2 = dmp.copy()
    dmp2.theta = th
    diff = np.abs(dmp2.rollout().y - dmp.rollout().y).max(axis=0)
    assert diff[1] > 1e-3 and diff[0] == 0.0 and diff[2] == 0.0
    thetas = dmp.theta + rng.normal(scale=0.5, size=(6, 60))
    goals = dmp.g + rng.normal(scale=0.3, size=(6, 3))
    rb = dmp.rollout_batch(thetas=thetas, goals=goals, dt=2e-3)
    assert rb.y.shape == (6, 501, 3) and rb.ydd.shape == (6, 501, 3)
    for b in (0, 5):
        single = dmp.copy()
        single.theta, single.g = thetas[b], goals[b]
        r = single.rollout(dt=2e-3)
        assert np.allclose(rb.y[b], r.y, atol=1e-12) and np.allclose(rb.yd[b], r.yd, atol=1e-10)
    only_goals = dmp.rollout_batch(goals=goals[:2])
    assert only_goals.y.shape[0] == 2


def test_copy_is_independent_and_steps_like_the_original():
    t, y = reach_demo(3)
    dmp = DiscreteDMP.fit(t, y)
    for _ in range(100):
        dmp.step(1e-3)
    twin = dmp.copy()
    a = [dmp.step(1e-3)[0] for _ in range(200)]
    b = [twin.step(1e-3)[0] for _ in range(200)]
    assert np.array_equal(a, b)
    twin.g = twin.g + 1.0
    twin.theta = np.zeros(twin.n_params)
    assert not np.array_equal(dmp.g, twin.g) and np.abs(dmp.theta).max() > 0
    twin.reset()
    rng = np.random.default_rng(7)
    th, gs = rng.normal(size=(2, twin.n_params)), rng.normal(size=(2, 3))
    rb = twin.rollout_batch(thetas=th, goals=gs)
    twin.theta, twin.g = th[1], gs[1]
    twin.reset()
    ys = np.array([twin.step(1e-3)[0] for _ in range(1000)])
    assert np.abs(ys - rb.y[1, 1:]).max() < 1e-10


def test_rollout_does_not_touch_step_state():
    dmp = DiscreteDMP(1, 5, g=[1.0])
    for _ in range(10):
        dmp.step(1e-3)
    state = dmp.state
    dmp.rollout()
    assert dmp.state[0] == state[0] and dmp.phase == pytest.approx(0.01)


def test_f_zero_reaches_95_percent_at_tau():
    # proposal 2.10: tau is chosen so that the DMP with f = 0 reaches 95 % at t = T
    dmp = DiscreteDMP(1, 5, tau=1.3, y0=[0.0], g=[1.0])
    r = dmp.rollout(dt=1e-3)
    assert 0.95 <= r.y[-1, 0] < 1.0


def test_extra_channels_fit_and_replay():
    t, y = reach_demo(9, seed=5)
    dmp = DiscreteDMP.fit(t, y, channels={"position": 3, "force": 3, "stiffness": 3})
    assert dmp.channel_kinds == ("position",) * 3 + ("force",) * 3 + ("stiffness",) * 3
    assert dmp.channels == {"position": [0, 1, 2], "force": [3, 4, 5], "stiffness": [6, 7, 8]}
    assert rmse(dmp.rollout().y, y) < 1e-5
    with pytest.raises(PrimitiveError, match="unknown kind 'torgue'"):
        DiscreteDMP(2, channels=["position", "torgue"])
    with pytest.raises(PrimitiveError, match="describe 3 dimensions"):
        DiscreteDMP(2, channels={"position": 3})



def test_jittering_step_lengths_integrate_exactly():
    # a real-time loop may pass the measured tick length; the cheap update of the cached
    # exponential must give the same result as a fresh exact discretisation
    rng = np.random.default_rng(9)
    dmp = DiscreteDMP(3, 20, theta=rng.normal(size=60), g=rng.normal(size=3))
    exact = dmp.copy()
    for dt in 1e-3 + rng.uniform(-2e-5, 2e-5, 300):
        a = dmp.step(float(dt))[0]
        exact._M_ref, exact._M_key = None, (None, None)  # force a full matrix exponential
        b = exact.step(float(dt))[0]
        assert np.abs(a - b).max() < 1e-12
