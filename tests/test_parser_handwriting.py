"""The parser on real human strokes (issue 15): LASA handwriting letters joined by rests or
co-articulation (lab/fixtures/handwriting.py), a few sequences each; the full evaluation with
calibration is bench/segment.py."""
from __future__ import annotations

import numpy as np
import pytest

from lab.fixtures.handwriting import lasa_sequence, lasa_shapes, lasa_stroke, stroke_sequence
from lab.fixtures.scoring import kind_accuracy, score_boundaries
from motorik.primitives.segmentation import segment

TOL = 0.05  # [s]
HELD_OUT = lasa_shapes()[1::2]  # the shapes the confidences were not calibrated on


@pytest.mark.parametrize("speed", [0.5, 2.0])
def test_real_strokes_joined_by_rests(speed):
    """Every rest between two recorded letters is found inside the rest; the letters' own
    speed dips (down to a fifth of their peak) are not cut; every segment is discrete."""
    Ps, Rs = [], []
    for seed in range(3):
        d = lasa_sequence(seed, shapes=HELD_OUT, join="rest", speed=speed)
        seg = segment(d.t, d.y)
        sc = score_boundaries([b.t for b in seg.boundaries], d.boundaries, TOL, d.windows)
        Ps.append(sc.precision)
        Rs.append(sc.recall)
        assert kind_accuracy(seg.segments, d.segments) == 1.0
    # measured 1.0 / 1.0 on these seeds; the bench reports 0.9+ precision over 60 sequences
    assert min(Rs) == 1.0 and np.mean(Ps) >= 0.9, (Ps, Rs)


def test_wavy_letters_are_discrete():
    """A W and the three-bump Multi_Models_3 repeat their velocity over two 'periods'
    (autocorrelation > 0.9): not enough evidence for a rhythm (the repetition must be seen
    over two full periods of overlap), so each is one discrete segment."""
    for name in ("WShape", "Multi_Models_3"):
        for demo in range(3):
            t, y = lasa_stroke(name, demo)
            d = stroke_sequence([(t, y)])
            seg = segment(d.t, d.y)
            assert [s.kind for s in seg.segments] == ["discrete"], (name, demo)


def test_real_strokes_with_coarticulation():
    """Letters that overlap by 5 % of the shorter one: boundaries inside the overlap (the
    stretch where both strokes act) +- 50 ms."""
    tp = n_pred = n_true = 0
    for seed in range(4):
        d = lasa_sequence(seed, shapes=HELD_OUT, join="coarticulation")
        seg = segment(d.t, d.y)
        sc = score_boundaries([b.t for b in seg.boundaries], d.boundaries, TOL, d.windows)
        tp, n_pred, n_true = tp + sc.tp, n_pred + sc.n_pred, n_true + sc.n_true
        assert all(b.cause == "coarticulation" for b in seg.boundaries)
    P, R = tp / n_pred, tp / n_true
    # measured P 0.87, R 0.68 on these seeds (bench/segment.py: the figures over 60 sequences)
    assert P >= 0.8 and R >= 0.6, (P, R)
