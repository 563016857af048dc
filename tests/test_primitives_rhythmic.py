"""RhythmicDMP: period recovery, imitation, amplitude/period changes, phase semantics."""

import numpy as np
import pytest

from motorik.primitives import PrimitiveError, RhythmicDMP, estimate_period


def periodic_demo(period=0.8, cycles=5, dt=1e-3):
    t = np.arange(int(round(cycles * period / dt)) + 1) * dt
    w = 2 * np.pi * t / period
    y = np.stack([np.sin(w) + 0.3 * np.cos(2 * w), 0.5 * np.cos(w) + 0.2 + 0.1 * np.sin(3 * w)], axis=1)
    return t, y


@pytest.mark.parametrize("period, cycles, noise", [(0.8, 5, 0.0), (1.13, 2.3, 0.0), (0.37, 8, 0.05)])
def test_fit_recovers_period_within_one_percent(period, cycles, noise):
    t, y = periodic_demo(period, cycles)
    y = y + np.random.default_rng(0).normal(scale=noise, size=y.shape)
    dmp = RhythmicDMP.fit(t, y)
    # requirement 1 %; measured < 1e-4 relative even with 5 % noise
    assert dmp.period == pytest.approx(period, rel=1e-2)
    assert dmp.period == pytest.approx(period, rel=1e-3)


def test_period_from_non_uniform_samples():
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0.0, 3.0, 2500))
    y = np.sin(2 * np.pi * t / 0.7)[:, None]
    assert estimate_period(t, y) == pytest.approx(0.7, rel=1e-3)


def test_imitation_and_step_equivalence():
    t, y = periodic_demo()
    dmp = RhythmicDMP.fit(t, y)
    r = dmp.rollout(dt=1e-3, duration=t[-1])
    assert np.sqrt(np.mean((r.y - y) ** 2)) < 2e-3  # measured ~2e-4 (amplitude ~1)
    dmp.reset()
    ys = np.array([dmp.step(1e-3)[0] for _ in range(len(t) - 1)])
    assert np.abs(ys - r.y[1:]).max() < 1e-9
    assert dmp.cycles == 5 and dmp.phase == pytest.approx(0.0, abs=1e-6)


def test_amplitude_anchor_and_period_changes_keep_the_limit_cycle_shape():
    t, y = periodic_demo()
    dmp = RhythmicDMP.fit(t, y)
    g = dmp.g
    ref = dmp.rollout(dt=1e-3, duration=4 * dmp.period)
    last = slice(3 * 800, 4 * 800)  # the fourth cycle: start transient long gone
    big = dmp.copy()
    big.amplitude = 2.0
    big.g = g + 1.0
    big.reset(y0=g + 1.0 + 2.0 * (dmp.y0 - g), yd0=2.0 * dmp.yd0)
    rb = big.rollout(dt=1e-3, duration=4 * dmp.period)
    assert np.allclose(rb.y[last] - (g + 1.0), 2.0 * (ref.y[last] - g), atol=1e-9)
    fast = dmp.copy()
    fast.period = dmp.period / 2
    fast.reset(yd0=2 * dmp.yd0)
    rf = fast.rollout(dt=5e-4, duration=4 * fast.period)
    assert np.abs(rf.y[last] - ref.y[last]).max() < 1e-6


def test_phase_cycles_and_done():
    dmp = RhythmicDMP(1, 10, period=0.5)
    assert not dmp.done and dmp.cycles == 0
    for _ in range(1250):
        dmp.step(1e-3)
    assert dmp.cycles == 2 and dmp.phase == pytest.approx(0.5) and not dmp.done
    counted = RhythmicDMP(1, 10, period=0.5, n_cycles=2)
    for k in range(1000):
        assert not counted.done
        counted.step(1e-3)
    assert counted.done
    held = RhythmicDMP(1, 10, period=0.5)
    for _ in range(100):
        held.step(1e-3, coupling=1.0)  # half speed
    assert held.phase == pytest.approx(0.1)


def test_rhythmic_bad_inputs():
    t = np.arange(1000) * 1e-3
    with pytest.raises(PrimitiveError, match="at least two cycles"):
        RhythmicDMP.fit(t, np.sin(2 * np.pi * t / 3.0)[:, None])  # a third of a cycle
    with pytest.raises(PrimitiveError, match="less than one period"):
        RhythmicDMP.fit(t, np.sin(2 * np.pi * t)[:, None], period=2.0)
    with pytest.raises(PrimitiveError, match="n_cycles"):
        RhythmicDMP(1, n_cycles=0)
    with pytest.raises(PrimitiveError, match="period"):
        RhythmicDMP(1, period=-1.0)
