"""Smoother and segmentation on synthetic demonstrations with known boundaries (issues 7, 15)."""
from __future__ import annotations

import numpy as np
import pytest

from lab.fixtures import synthetic as ps
from lab.fixtures.scoring import kind_accuracy, score_boundaries
from motorik.primitives.segmentation import segment
from motorik.primitives.smoothing import measurement_noise, smooth

TOL = 0.05  # [s] boundary tolerance of the target (F1 >= 0.9 at +-50 ms)


def prf(pred, true, tol=TOL):
    """Precision, recall, F1 with one-to-one matching within tol."""
    sc = score_boundaries(pred, true, tol)
    return sc.precision, sc.recall, sc.f1


# ---------------------------------------------------------------- smoother


def test_measurement_noise_from_third_difference():
    rng = np.random.default_rng(1)
    t = np.arange(0, 4, 0.005)
    y = np.c_[np.sin(2 * t), 0.2 * t**2] + rng.normal(0, [1e-3, 4e-3], (t.size, 2))
    sigma = np.sqrt(measurement_noise(y))
    # 800 samples: the MAD estimate is within ~10 % (seeded)
    np.testing.assert_allclose(sigma, [1e-3, 4e-3], rtol=0.1)


@pytest.mark.parametrize("model", ["acceleration", "jerk"])
def test_smoother_beats_finite_differences(model):
    rng = np.random.default_rng(2)
    dt = 0.005
    t = np.arange(0, 5, dt)
    w = 2 * np.pi * 0.8
    y = np.sin(w * t)[:, None]
    v, a = w * np.cos(w * t), -(w**2) * np.sin(w * t)
    yn = y + rng.normal(0, 2e-3, y.shape)
    s = smooth(t, yn, model=model)
    inner = slice(40, -40)
    ev = np.sqrt(np.mean((s.yd[inner, 0] - v[inner]) ** 2))
    ea = np.sqrt(np.mean((s.ydd[inner, 0] - a[inner]) ** 2))
    fd_v = np.gradient(yn[:, 0], t)
    fd_a = np.gradient(fd_v, t)
    # velocity within 2 % and acceleration within 10 % of their amplitudes (seeded), and far
    # better than differentiating the noise
    assert ev < 0.02 * w and ea < 0.1 * w**2
    assert ev < 0.2 * np.sqrt(np.mean((fd_v - v)[inner] ** 2))
    assert ea < 0.05 * np.sqrt(np.mean((fd_a - a)[inner] ** 2))
    assert np.sqrt(s.r[0]) == pytest.approx(2e-3, rel=0.15)


def test_smoother_non_uniform_sampling_and_given_noise():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.003, 0.007, 600))
    y = (t**2)[:, None] + rng.normal(0, 1e-3, (600, 1))
    s = smooth(t, y, r=1e-6, q=10.0)
    assert s.r[0] == 1e-6 and s.q[0] == 10.0
    inner = slice(30, -30)
    np.testing.assert_allclose(s.yd[inner, 0], 2 * t[inner], atol=0.05)
    np.testing.assert_allclose(s.ydd[inner, 0], 2.0, atol=0.6)


# ---------------------------------------------------------------- segmentation


SEEDS = range(6)


@pytest.mark.parametrize("coarticulation", [0.0, 0.15])
def test_multistroke_boundaries(coarticulation):
    """Minimum-jerk strokes separated by rests or overlapping by up to 15 % (co-articulation),
    2 mrad noise. One such stroke is a primitive of a few basis functions: with that stated
    capacity every junction is needed; with the default capacity (20, enough for a
    handwritten letter) one primitive bridges two overlapping reaches, and only the rests
    remain (and nothing inside a stroke is cut)."""
    f1s, accs, rest_recall, precision = [], [], [], []
    for seed in SEEDS:
        d = ps.multistroke(seed, coarticulation=coarticulation)
        seg = segment(d.t, d.y, capacity=8)
        f1s.append(prf([b.t for b in seg.boundaries], d.boundaries)[2])
        accs.append(kind_accuracy(seg.segments, d.segments))
        assert all(0.0 <= b.confidence <= 1.0 for b in seg.boundaries)
        assert seg.segments[0].i0 == 0 and seg.segments[-1].i1 == d.t.size - 1
        assert all(a.i1 == b.i0 for a, b in zip(seg.segments, seg.segments[1:]))
        wide = segment(d.t, d.y)
        rests = d.boundaries[0::2]  # the generator alternates rest, overlap, rest, overlap
        rest_recall.append(score_boundaries([b.t for b in wide.boundaries], rests, TOL).tp / len(rests))
        precision.append(score_boundaries([b.t for b in wide.boundaries], d.boundaries, TOL).precision)
    # target of the issue: F1 >= 0.9 at +-50 ms (median over 6 seeds, and the worst seed >= 0.75)
    assert np.median(f1s) >= 0.9 and min(f1s) >= 0.75, f1s
    assert np.mean(accs) == 1.0
    assert min(rest_recall) == 1.0 and min(precision) == 1.0, (rest_recall, precision)


def test_a_shallow_speed_dip_inside_a_stroke_is_no_boundary():
    """Issue 15: one stroke whose speed dips to an eighth of its peak mid-way (two minimum-jerk
    halves overlapping by 14 %, as a hand slows for a sharp bend) stays one segment: one
    primitive reproduces it, so the data need no boundary there (the dip alone, by its depth,
    would make one)."""
    for seed in range(4):
        b = ps.Builder(2, y0=[0.0, 0.0])
        b.stroke([0.3, 0.1], 0.7, dwell=-0.1).stroke([0.1, 0.35], 0.7, dwell=0.0)
        d = b.build(seed=seed)
        seg = segment(d.t, d.y)
        assert seg.boundaries == [], [(x.t, x.cause) for x in seg.boundaries]
        assert any(not c.kept for c in seg.candidates)  # the dip was a candidate, and was dropped
        # the same two halves with a rest between are two segments, at the rest
        b = ps.Builder(2, y0=[0.0, 0.0])
        b.stroke([0.3, 0.1], 0.7, dwell=0.3).stroke([0.1, 0.35], 0.7, dwell=0.0)
        d = b.build(seed=seed)
        seg = segment(d.t, d.y)
        assert [x.cause for x in seg.boundaries] == ["rest"]
        assert abs(seg.boundaries[0].t - d.boundaries[0]) <= TOL


def test_mixed_discrete_rhythmic_boundaries_and_kinds():
    """Strokes and rhythms; one rhythm changes amplitude or frequency midway."""
    f1s, accs, causes = [], [], set()
    for seed in SEEDS:
        d = ps.mixed(seed)
        seg = segment(d.t, d.y)
        f1s.append(prf([b.t for b in seg.boundaries], d.boundaries)[2])
        accs.append(kind_accuracy(seg.segments, d.segments))
        causes |= {b.cause for b in seg.boundaries}
    assert np.median(f1s) >= 0.9 and min(f1s) >= 0.75, f1s
    assert np.mean(accs) >= 0.9, accs  # discrete/rhythmic classification accuracy
    # both cues were used: rests and rhythmic changes
    assert "rest" in causes and causes & {"amplitude", "frequency"}


def test_rhythm_period_is_estimated():
    b = ps.Builder(1)
    b.stroke([0.4], 0.6, dwell=0.25).rhythm([1.0], 0.2, 0.55, 10, dwell=0.25).stroke([-0.4], 0.6, dwell=0.0)
    d = b.build(seed=4)
    seg = segment(d.t, d.y)
    kinds = [s.kind for s in seg.segments]
    assert kinds == ["discrete", "rhythmic", "discrete"]
    assert seg.segments[1].period == pytest.approx(0.55, rel=0.03)
    assert seg.segments[1].periodicity > 0.8


def test_superimposed_rhythm_reveals_the_discrete_movement():
    """A stroke under an oscillation: one rhythmic segment whose Fourier-subtracted trend
    recovers the stroke."""
    for seed in range(3):
        d = ps.superimposed(seed)
        seg = segment(d.t, d.y)
        assert seg.boundaries == [] and len(seg.segments) == 1
        s = seg.segments[0]
        assert s.kind == "rhythmic" and s.superimposed
        # compared one period away from the ends (there the trend also takes up the step from
        # the rest, at an extremum, to the oscillation's centre) and up to a constant offset
        sl = slice(s.i0, s.i1 + 1)
        inner = (d.t[sl] >= s.start + s.period) & (d.t[sl] <= s.end - s.period)
        diff = (s.trend - d.superimposed_drift[sl])[inner]
        want = d.superimposed_drift[-1] - d.superimposed_drift[0]
        # the trend moves with the stroke: RMS deviation below 10 % of its displacement (seeded)
        err = diff - diff.mean(axis=0)
        assert np.sqrt(np.mean(np.sum(err**2, axis=1))) < 0.1 * np.linalg.norm(want)


def test_plain_rhythm_is_not_superimposed():
    b = ps.Builder(2)
    b.rhythm([1.0, 0.5], 0.25, 0.5, 14, dwell=0.0)
    seg = segment(*(lambda d: (d.t, d.y))(b.build(seed=5)))
    assert [s.kind for s in seg.segments] == ["rhythmic"] and not seg.segments[0].superimposed


def test_non_uniform_sampling_gives_the_same_boundaries():
    d = ps.multistroke(2)
    rng = np.random.default_rng(7)
    keep = np.sort(rng.choice(d.t.size, int(0.8 * d.t.size), replace=False))
    keep = np.unique(np.r_[0, keep, d.t.size - 1])
    seg = segment(d.t[keep], d.y[keep], capacity=8)
    assert prf([b.t for b in seg.boundaries], d.boundaries)[2] >= 0.75


def test_given_derivatives_skip_the_smoother():
    b = ps.Builder(1)
    b.stroke([0.5], 0.6, dwell=0.3).stroke([-0.3], 0.5, dwell=0.0)
    d = b.build(noise=0.0)
    yd = np.gradient(d.clean, d.t, axis=0)
    ydd = np.gradient(yd, d.t, axis=0)
    seg = segment(d.t, d.clean, yd=yd, ydd=ydd)
    assert prf([x.t for x in seg.boundaries], d.boundaries)[2] == 1.0
    assert seg.boundaries[0].cause == "rest" and seg.boundaries[0].confidence > 0.9


def test_minimum_duration_merges_short_segments():
    b = ps.Builder(1)
    b.stroke([0.5], 0.6, dwell=0.2).stroke([0.05], 0.12, dwell=0.2).stroke([0.5], 0.6, dwell=0.0)
    d = b.build(noise=5e-4, seed=3)
    fine = segment(d.t, d.y, min_duration=0.1)
    coarse = segment(d.t, d.y, min_duration=0.5)
    assert len(coarse.segments) < len(fine.segments)
    assert all(s.duration >= 0.5 - 1e-9 for s in coarse.segments)
