"""The compiled tick core equals the pure-Python reference implementation.

Each case runs the same skill twice on DART, once with ``core="reference"`` (Python DMP steps,
constraints, GaussSolver) and once with ``core="compiled"`` (runtime/control/core), from the
same random start, and compares every tick's command, state, mode, limits and errors: equal
to 1e-10 relative. Cases cover every metric, 1-3 priority levels, every constraint the core
computes (joint, frame position / orientation / pose, weighted superposition, stiffness and
force channels, a rhythmic primitive), phase stopping, mid-run resets (of an orientation goal too), a
hot-swap blend, and
active joint limits. The model terms (M, h, g, J, J̇q̇, poses) are compared on random states
directly.
"""
from __future__ import annotations

import numpy as np
import pytest

from motorik.primitives import DiscreteDMP
from motorik.robots import load_robot
from motorik.runtime import Runtime, RuntimeConfig
from motorik.runtime.control import compiled as compiled_core
from motorik.tasks import SkillBuilder, loads_skill

pytestmark = pytest.mark.skipif(not compiled_core.available(), reason=f"compiled core not built: {compiled_core.import_error()}")

METRICS = ("M^-2", "M^-1", "I", "torque")

ONE_LEVEL = """
skill: one
robot: panda
primitives:
  hand:
    frame: panda_hand
    orientation: true
    discrete: {goal: [0.35, 0.1, 0.5, 3.0, 0.1, 0.2], duration: 0.6, n_basis: 6,
               weights: [[0.01, -0.02, 0.03, 0.0, 0.01, 0.0], [0, 0, 0, 0, 0, 0], [0.02, 0, 0, 0, 0, 0.01],
                         [0.1, 0, 0, 0, 0, 0], [0, 0.1, 0, 0, 0, 0], [0, 0, 0.1, 0, 0, 0]]}
automaton:
  modes:
    go: {active: [hand], final: true}
"""

THREE_LEVELS = """
skill: three
robot: panda
primitives:
  reach:
    frame: panda_hand
    discrete: {goal: [0.4, -0.1, 0.45], duration: 0.5}
    gains: {kp: [150, 120, 180]}
  tilt:
    frame: panda_hand
    position: false
    orientation: true
    discrete: {goal: [3.0, 0.2, 0.0], duration: 0.5}
    priority: 1
  elbow:
    joints: [2, 3]
    discrete: {goal: [0.1, -2.0], duration: 0.4}
    priority: 2
    weight: 2.0
  wrist:
    joints: [3, 6]
    discrete: {goal: [-2.2, 0.5], duration: 0.4}
    priority: 2
automaton:
  modes:
    go:
      active: [reach, tilt, elbow, wrist]
      exits: [{to: move, when: "phase('reach') > 0.5", reset: {reach: {g: "[0.35, 0.1, 0.5]", tau: 0.7}}}]
    move: {active: [reach, tilt, elbow, wrist], final: true}
"""

RHYTHMIC = """
skill: wave
robot: panda
primitives:
  wave:
    joints: [0, 1]
    rhythmic: {period: 0.8, amplitude: 0.3, anchor: [0.0, -0.785], n_basis: 4, weights: [[0.2, 0, -0.2, 0], [0, 0.1, 0, -0.1]]}
    gains: {kp: 400}
  hand:
    frame: panda_hand
    discrete: {goal: [0.35, 0.0, 0.55], duration: 0.6}
    priority: 1
automaton:
  modes:
    go: {active: [wave, hand], final: true}
"""


ORIENTATION_RESET = """
skill: turn
robot: panda
primitives:
  keep:
    frame: panda_hand
    discrete: {goal: [0.32, 0.02, 0.57], duration: 0.5}
  turn:
    frame: panda_hand
    position: false
    orientation: true
    discrete: {goal: [-2.9, 0.3, 0.1], duration: 0.5, n_basis: 3, weights: [[0.1, -0.1, 0.05], [0, 0.2, 0], [0.1, 0, 0]]}
    priority: 1
automaton:
  modes:
    go:
      active: [keep, turn]
      exits: [{to: move, when: "phase('turn') > 0.4", reset: {turn: {g: "[0.2, -3.1, 0.0]"}}}]
    move: {active: [keep, turn], final: true}
"""


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _pair(make_skill, robot, n, q0=None, swap_at=None, make_swap=None, **config):
    out = []
    for core in ("reference", "compiled"):
        records, events = [], []
        rt = Runtime(make_skill(), robot, config=RuntimeConfig(core=core, **config), q0=q0,
                     on_record=records.append, on_event=lambda t, k, m: events.append((k, m)))
        assert rt.config.core == core
        for k in range(n):
            if swap_at is not None and k == swap_at:
                rt.swap(make_swap())
            rt.tick()
        compiled_used = rt._active.compiled is not None
        out.append((records, events, compiled_used))
    (a, ea, used_a), (b, eb, used_b) = out
    assert not used_a and used_b, "the compiled case must run on the compiled core"
    return a, b, ea, eb


def _assert_equal(a, b, rel=1e-10):
    assert len(a) == len(b)
    worst = 0.0
    for x, y in zip(a, b):
        scale = 1.0 + np.abs(x.u).max()
        worst = max(worst, np.abs(x.u - y.u).max() / scale, np.abs(x.q - y.q).max(), np.abs(x.qd - y.qd).max())
        assert x.label == y.label and x.limits == y.limits and x.fault == y.fault == ""
        assert x.errors.keys() == y.errors.keys()
        for n in x.errors:
            assert y.errors[n] == pytest.approx(x.errors[n], rel=1e-9, abs=1e-12)
    assert worst < rel, worst
    return worst


def _random_q0(robot, seed):
    rng = np.random.default_rng(seed)
    return robot.model.q_rest + rng.uniform(-0.3, 0.3, robot.model.nv)


def test_model_terms_equal_robot_model(panda):
    m = panda.model
    frames = ["panda_hand", "panda_link4", "panda_hand_tcp"]
    cm = compiled_core.CompiledModel(m, frames)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = m.q_rest + rng.uniform(-1, 1, m.nv)
        qd = rng.uniform(-2, 2, m.nv)
        m.compute(q, qd)
        cm.compute(q, qd)
        np.testing.assert_allclose(cm.M, m.M, rtol=0, atol=1e-12)
        np.testing.assert_allclose(cm.h, m.h, rtol=0, atol=1e-12)
        np.testing.assert_allclose(cm.g, m.g, rtol=0, atol=1e-12)
        for f, i in cm.slots.items():
            np.testing.assert_allclose(cm.core.jacobian(i), m.jacobian(f), atol=1e-12)
            np.testing.assert_allclose(cm.core.jdot_qd(i), m.jdot_qd(f), atol=1e-12)
            np.testing.assert_allclose(cm.positions[f], m.position(f), atol=1e-13)
            np.testing.assert_allclose(cm.core.rotation(i), m.rotation(f), atol=1e-13)


@pytest.mark.parametrize("metric", METRICS)
def test_one_level_pose_equals_the_reference(panda, metric):
    a, b, _, _ = _pair(lambda: loads_skill(ONE_LEVEL), panda, 400, q0=_random_q0(panda, 1), metric=metric, limits=False)
    _assert_equal(a, b)


@pytest.mark.parametrize("metric", METRICS)
def test_three_levels_with_resets_and_weights_equal_the_reference(panda, metric):
    a, b, _, _ = _pair(lambda: loads_skill(THREE_LEVELS), panda, 500, q0=_random_q0(panda, 2), metric=metric,
                       limits=False, phase_stop_gain=50.0)
    _assert_equal(a, b)
    assert any(r.label == "move" for r in a)  # the reset edge fired


@pytest.mark.parametrize("metric", ("M^-2", "I"))
def test_an_orientation_goal_reset_equals_the_reference(panda, metric):
    """The goal of an orientation primitive moves mid-run: both paths re-express the DMP state
    about the new goal (binding.rechart) and go on equal."""
    a, b, _, _ = _pair(lambda: loads_skill(ORIENTATION_RESET), panda, 450, q0=_random_q0(panda, 5), metric=metric,
                       limits=False)
    _assert_equal(a, b)
    assert any(r.label == "move" for r in a)


def test_rhythmic_and_two_levels_equal_the_reference(panda):
    a, b, _, _ = _pair(lambda: loads_skill(RHYTHMIC), panda, 600, q0=_random_q0(panda, 3), limits=False)
    _assert_equal(a, b)


def channels_skill():
    """A force-channel frame primitive over a stiffness/damping-channel joint primitive (two levels)."""
    goal = np.array([0.4, 0.05, 0.45])
    force = DiscreteDMP(6, 5, tau=0.4, y0=np.zeros(6), g=np.concatenate([goal, [0, 0, -5.0]]),
                        channels={"position": 3, "force": 3})
    stiff = DiscreteDMP(9, 5, tau=0.4, y0=np.r_[np.zeros(3), 50, 50, 50, 10, 10, 10],
                        g=np.r_[0.1, -2.0, 0.5, 300, 200, 100, 30, 20, 10],
                        channels={"position": 3, "stiffness": 3, "damping": 3})
    b = SkillBuilder("channels", robot="panda")
    b.primitive("press", frame="panda_hand", dmp=force, gains={"kp": 200})
    b.primitive("joints", joints=[2, 3, 5], dmp=stiff, priority=1)
    b.mode("go", active=["press", "joints"], final=True)
    return b.build()


def test_channels_equal_the_reference(panda):
    a, b, _, _ = _pair(channels_skill, panda, 500, limits=False)
    _assert_equal(a, b)


def test_hot_swap_blend_equals_the_reference(panda):
    a, b, _, _ = _pair(lambda: loads_skill(THREE_LEVELS), panda, 300, swap_at=120,
                       make_swap=lambda: loads_skill(THREE_LEVELS.replace("[0.4, -0.1, 0.45]", "[0.3, 0.1, 0.5]")),
                       limits=False)
    _assert_equal(a, b)
    assert any(r.blend < 1.0 for r in a) and any(r.blend < 1.0 for r in b)


@pytest.mark.skipif(not compiled_core.bounded(), reason="the compiled solver has no bounds yet")
@pytest.mark.parametrize("metric", METRICS)
def test_active_limits_equal_the_reference(panda, metric):
    from test_limits import WHIRL

    a, b, ea, eb = _pair(lambda: loads_skill(WHIRL), panda, 1500, q0=_random_q0(panda, 4), metric=metric)
    _assert_equal(a, b, rel=1e-9)
    assert any(r.limits for r in a)
    assert [e for e in ea if e[0] == "limit"] == [e for e in eb if e[0] == "limit"]
