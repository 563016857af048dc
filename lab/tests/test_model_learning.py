"""Model learning (runtime/control/model_learning.py, lab/control/model_learning.py).

Properties (each could fail):
- from random samples of the plant (payload and friction, none of which the prior knows), the
  regression learns a model whose torques, ``M`` and ``h`` match the plant's on held-out states,
  starting from a model with every link wrong;
- a sample with NaN or inf is refused with a message naming the field, joint and sample, and
  leaves the learned model unchanged;
- on the figure-eight (DART plant with friction and payload, learning online), the RMS error
  after 10 s of data is within 2x of the exact model's and far below the wrong model's (the
  full study asserts the same after 30 s: `python -m lab.control --learn`).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from motorik.robots import load_robot
from motorik.runtime.control.model_learning import LearnedDynamics, ModelLearningError
from lab.control.model_error import ModelPerturbation


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@pytest.fixture(scope="module")
def draw(panda):
    return ModelPerturbation().draw(panda.model, 1)


def _plant_torque(true, q, qd, qdd):
    """Inverse dynamics of the plant as a model: rigid body with the payload, plus friction [N m]."""
    rb = true.base
    return pin.rnea(rb.pin_model, rb.data, q, qd, qdd) + true.friction(qd)


def _samples(model, rng, n):
    q = model.q_rest + rng.uniform(-1.0, 1.0, (n, model.nv))
    qd = rng.uniform(-2.0, 2.0, (n, model.nv))
    qdd = rng.uniform(-10.0, 10.0, (n, model.nv))
    return q, qd, qdd


def test_regression_recovers_the_plant_from_a_wrong_prior(panda, draw):
    m = panda.model
    wrong, true = draw.controller(m), draw.true_model(m)
    learner = LearnedDynamics(wrong)
    rng = np.random.default_rng(0)
    for q, qd, qdd in zip(*_samples(m, rng, 600)):
        learner.add(q, qd, qdd, _plant_torque(true, q, qd, qdd))
    learner.update()
    learned = learner.model
    worst_M = worst_h = worst_M_prior = 0.0
    for q, qd, _ in zip(*_samples(m, np.random.default_rng(1), 20)):
        true.compute(q, qd)
        learned.compute(q, qd)
        wrong.compute(q, qd)
        scale_M, scale_h = np.abs(true.M).max(), np.abs(true.h).max()
        worst_M = max(worst_M, np.abs(learned.M - true.M).max() / scale_M)
        worst_h = max(worst_h, np.abs(learned.h - true.h).max() / scale_h)
        worst_M_prior = max(worst_M_prior, np.abs(wrong.M - true.M).max() / scale_M)
    assert worst_M_prior > 0.05  # the prior is really wrong
    assert worst_M < 1e-6 and worst_h < 1e-6
    k = learner.n_rigid
    np.testing.assert_allclose(learner.theta[k: k + m.nv], draw.viscous, rtol=1e-4)  # the ridge's bias: ~3e-6
    np.testing.assert_allclose(learner.theta[k + m.nv:], draw.coulomb, rtol=1e-4)


def test_non_finite_samples_are_refused_and_change_nothing(panda):
    m = panda.model
    learner = LearnedDynamics(m)
    q, qd, qdd = m.q_rest, np.zeros(m.nv), np.ones(m.nv)
    learner.add(q, qd, qdd, np.ones(m.nv))
    before = learner.update().copy()
    bad = qdd.copy()
    bad[3] = np.nan
    with pytest.raises(ModelLearningError, match=r"sample 2 refused: qdd\[3\] is nan; the model is unchanged"):
        learner.add(q, qd, bad, np.ones(m.nv))
    with pytest.raises(ModelLearningError, match=r"u\[0\] is inf"):
        learner.add(q, qd, qdd, np.r_[np.inf, np.ones(m.nv - 1)])
    with pytest.raises(ModelLearningError, match=r"q has shape \(3,\), expected \(7,\)"):
        learner.add(np.zeros(3), qd, qdd, np.ones(m.nv))
    assert learner.samples == 1 and learner.refused == 3
    np.testing.assert_array_equal(learner.update(), before)


def test_learning_online_on_the_figure_eight_reaches_the_exact_model(panda):
    from lab.control.model_learning import run_learning_study

    study = run_learning_study(panda, metrics=("M^-2",), period=4.0, cycles=2, warmup_cycles=0.5, progress=False)
    c = study.curves["M^-2"]
    assert c["refused"] == 0 and all(d is None for d in c["diverged"])
    exact, wrong, learned = np.median(c["exact"]), np.median(c["wrong"]), c["learned"][-1]
    assert c["t"][-1] == pytest.approx(10.0)  # [s] of data at the end of the last cycle
    assert learned <= 2.0 * exact  # the target, after 10 s here (30 s in the full study)
    assert wrong > 10.0 * learned  # a mm-scale error before learning
