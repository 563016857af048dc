"""The shipped travelling-salesman skill, replayed kinematically with its real DMPs: it
visits the four points, and lowering the learnable switch phases co-articulates the
strokes (shorter, cutting the corners), as in the proposal's Fig. 2.3."""
import os

import numpy as np
import pytest

from motorik.tasks import Snapshot, load_skill

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PATH = os.path.join(ROOT, "skills", "travelling_salesman.yaml")


def replay(skill, y0, dt=2e-3, t_max=12.0):
    """Hand = output of the active frame primitive (perfect tracking); returns (t_done, path, labels)."""
    dmps = {n: p.dmp.copy() for n, p in skill.primitives.items()}
    frame_prims = {n for n, p in skill.primitives.items() if hasattr(p.space, "frame")}
    g = skill.graph
    g.reset()
    y = np.array(y0, dtype=float)
    yd = np.zeros(3)
    path, labels = [], []
    S = Snapshot(q=np.zeros(7), qd=np.zeros(7), errors={n: 0.0 for n in dmps})
    for k in range(int(t_max / dt)):
        S.t = k * dt
        S.phase = {n: d.phase for n, d in dmps.items()}
        S.done = {n: d.done for n, d in dmps.items()}
        S.frames = {"panda_hand": y.copy()}
        # perfect tracking: the hand is where its primitive's output is, moving at its speed
        S.goals = {n: d.g for n, d in dmps.items()}
        S.goal_dist = {n: float(np.linalg.norm(d.g - y)) for n, d in dmps.items() if n in frame_prims}
        S.speeds = {n: float(np.linalg.norm(yd)) for n in frame_prims}
        step = g.step(S)
        for n in step.started:
            dmps[n].reset(y0=y if n in frame_prims else np.zeros(dmps[n].n_dims))
        for n, params in step.resets.items():
            for p, v in params.items():
                setattr(dmps[n], p, v)
        labels.append(step.label)
        if step.done:
            return S.t, np.array(path), labels
        hand = next(n for n in step.active if n in frame_prims)
        for n in step.active:
            out, out_d, _ = dmps[n].step(dt)
            if n == hand:
                y, yd = np.array(out), np.array(out_d)
        path.append(y.copy())
    raise AssertionError("skill did not finish")


def corner_miss(path, skill):
    """Closest approach [m] of the path to each of b and c (the inner corners)."""
    return [float(np.min(np.linalg.norm(path - skill.constants[c], axis=1))) for c in ("b", "c")]


def test_visits_the_four_points_in_order():
    sk = load_skill(PATH)
    sk.set_parameters({"switch_ab": 1.0, "switch_bc": 1.0, "switch_cd": 1.0})
    t_done, path, labels = replay(sk, [0.45, 0.0, 0.5])
    order = [l for i, l in enumerate(labels) if i == 0 or labels[i - 1] != l]
    assert order == ["to_a", "to_b", "to_c", "to_d", "hold"]
    for c in "abcd":  # each point is passed within 1 cm when the switch waits for phase 1
        # (at phase 1 a zero-forcing DMP is ~2 % short of its goal: s(tau) = 0.01 plus spring lag)
        assert np.min(np.linalg.norm(path - sk.constants[c], axis=1)) < 1e-2
    assert np.max(np.linalg.norm(np.diff(path, axis=0), axis=1)) < 3e-3  # continuous starts: no jumps


def test_lower_switch_phases_coarticulate():
    sk = load_skill(PATH)
    sk.set_parameters({"switch_ab": 1.0, "switch_bc": 1.0, "switch_cd": 1.0})
    t_full, p_full, _ = replay(sk, [0.45, 0.0, 0.5])
    sk.set_parameters({"switch_ab": 0.6, "switch_bc": 0.6, "switch_cd": 0.6})
    t_blend, p_blend, _ = replay(sk, [0.45, 0.0, 0.5])
    # to_a (tau 2.0 s), to_b and to_c (1.2 s) each hand over 40 % of their tau earlier; the
    # last stroke ends on arrival at d (reached: within 1 mm, slower than 1 cm/s), which comes
    # a few ticks sooner or later depending on how it started: 0.4 (2.0 + 1.2 + 1.2) s saved, +- 10 ms
    assert t_full - t_blend == pytest.approx(0.4 * (2.0 + 1.2 + 1.2), abs=1e-2)
    miss_full, miss_blend = corner_miss(p_full, sk), corner_miss(p_blend, sk)
    assert max(miss_full) < 1e-2 and min(miss_blend) > 2e-2  # the blended path cuts the corners
    assert max(miss_blend) < 0.1  # ... but still passes near them (the goals are unchanged)
    sk.set_parameters({"switch_ab": 0.8, "switch_bc": 0.8, "switch_cd": 0.8})
    miss_mid = corner_miss(replay(sk, [0.45, 0.0, 0.5])[1], sk)
    assert all(f < m < b for f, m, b in zip(miss_full, miss_mid, miss_blend))  # monotone in the phase
