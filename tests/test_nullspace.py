"""The null-space laws (runtime/control/nullspace.py): the passive law is passive under every metric.

Properties (each could fail), on random Panda states with an exact model:
- under the passive law, the null-space acceleration the Gauss solver returns is
  ``N_E (K_P0 e − K_D0 q̇)`` (``N_E = I − J⁺J``) under every metric, and for ``N = M⁻²`` both laws
  give the same command;
- the passive law's damping never injects energy into the null-space velocity
  ``v = N_E q̇`` (``vᵀ a ≤ 0`` for its damping acceleration ``a``), under every metric and any
  task velocity; the proposal's law does for ``N = I`` (the finding of issue 12);
- an unknown law name is refused with the names that exist.
"""
from __future__ import annotations

import numpy as np
import pytest

from motorik.robots import load_robot
from motorik.runtime.control.errors import ControlError
from motorik.runtime.control.gauss import GaussSolver
from motorik.runtime.control.nullspace import PassivePostureLaw, PostureLaw, null_space_law, stacked_rows

METRICS = ("M^-2", "M^-1", "I")


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _state(model, rng):
    q = model.q_rest + rng.uniform(-0.6, 0.6, model.nv)
    qd = rng.uniform(-1.5, 1.5, model.nv)
    model.compute(q, qd)
    J = model.jacobian("panda_hand")[:3].copy()
    return q, qd, J, rng.normal(size=3) * 5.0


def _null_accel(model, metric, law, q, qd, J, b, kp=0.0):
    """q̈ of the solve minus the same solve without the null-space PD: what the law adds [rad/s²]."""
    solver = GaussSolver(model.nv, metric)
    M, F = model.M, -model.h
    u1 = law.u1(model, q, qd, J)
    with_law = solver.solve(M, F, [[(J, b)]], u1=u1).qdd
    without = solver.solve(M, F, [[(J, b)]], u1=model.h.copy()).qdd
    return with_law - without


@pytest.mark.parametrize("metric", METRICS)
def test_the_passive_law_adds_the_same_null_space_acceleration_under_every_metric(panda, metric):
    m = panda.model
    rng = np.random.default_rng(1)
    law = PassivePostureLaw(m.q_rest, 25.0, 10.0)
    for _ in range(10):
        q, qd, J, b = _state(m, rng)
        NE = np.eye(m.nv) - np.linalg.pinv(J) @ J
        expected = NE @ (25.0 * (m.q_rest - q) - 10.0 * qd)
        np.testing.assert_allclose(_null_accel(m, metric, law, q, qd, J, b), expected, atol=1e-8 * (1 + np.abs(expected).max()))


def test_for_resolved_acceleration_both_laws_give_the_same_command(panda):
    m = panda.model
    rng = np.random.default_rng(2)
    solver = GaussSolver(m.nv, "M^-2")
    for _ in range(5):
        q, qd, J, b = _state(m, rng)
        u_prop = solver.solve(m.M, -m.h, [[(J, b)]], u1=PostureLaw(m.q_rest, 25, 10).u1(m, q, qd)).u
        u_pass = solver.solve(m.M, -m.h, [[(J, b)]], u1=PassivePostureLaw(m.q_rest, 25, 10).u1(m, q, qd, J)).u
        np.testing.assert_allclose(u_pass, u_prop, rtol=1e-9, atol=1e-9)


def _damping_power(panda, metric, law_cls, n=200, seed=3):
    """``vᵀ a`` for the damping-only law (K_P0 = 0) on random states: the power on ``½|v|²``."""
    m = panda.model
    rng = np.random.default_rng(seed)
    law = law_cls(m.q_rest, 0.0, 10.0)
    out = []
    for _ in range(n):
        q, qd, J, b = _state(m, rng)
        v = (np.eye(m.nv) - np.linalg.pinv(J) @ J) @ qd
        out.append(float(v @ _null_accel(m, metric, law, q, qd, J, b)))
    return np.array(out)


@pytest.mark.parametrize("metric", METRICS)
def test_the_passive_damping_never_injects_energy(panda, metric):
    assert _damping_power(panda, metric, PassivePostureLaw).max() <= 1e-9


def test_the_proposals_damping_injects_energy_for_the_identity_metric(panda):
    power = _damping_power(panda, "I", PostureLaw)
    assert power.max() > 1.0  # [rad²/s³]: the projected damping accelerates the null-space velocity
    assert _damping_power(panda, "M^-2", PostureLaw).max() <= 1e-9  # there it is the same as the passive law


def test_stacked_rows_and_an_unknown_law(panda):
    A1, A2 = np.ones((3, 7)), np.zeros((2, 7))
    assert stacked_rows([[(A1, np.zeros(3))], [(A2, np.zeros(2))]]).shape == (5, 7)
    assert stacked_rows([]).size == 0
    np.testing.assert_allclose(PassivePostureLaw(np.zeros(7), 1, 1).projector(np.zeros((0, 0))), np.eye(7))
    with pytest.raises(ControlError, match="null-space law 'nope' unknown; expected one of proposal, passive"):
        null_space_law("nope", np.zeros(7), 1, 1)
    with pytest.raises(ControlError, match="task rows must have 7 columns"):
        PassivePostureLaw(np.zeros(7), 1, 1).projector(np.ones((3, 6)))
