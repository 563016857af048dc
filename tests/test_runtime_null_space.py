"""runtime/loop: ``config.null_space`` selects the null-space law of the tick (runtime/control/nullspace.py).

Both paths compute both laws (the compiled core's passive law is held equal to the
reference in tests/test_core_force.py); "passive" keeps the compiled core. The reach runs without joint limits so that the law alone keeps the
redundant joints in check (with limits both laws are capped by the velocity limits)."""
import numpy as np
import pytest

from motorik.robots import load_robot
from motorik.runtime.control import compiled as compiled_core
from motorik.runtime.loop.tick import Runtime, RuntimeConfig, RuntimeSetupError
from motorik.tasks import loads_skill

REACH = """
skill: reach_null_space
robot: panda
constants:
  goal: [0.45, 0.1, 0.45]
primitives:
  reach:
    frame: panda_hand
    discrete: {goal: goal, duration: 1.0, n_basis: 10}
    gains: {kp: 150}
automaton:
  start: reach
  modes:
    reach:
      active: [reach]
      final: true
"""

# the null-space gains the figure-eight study needs for N = I (lab/control/figure_eight.py)
GAINS = dict(posture_kp=400.0, posture_kd=40.0)


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _run(panda, ticks, **config):
    records, events = [], []
    rt = Runtime(loads_skill(REACH), panda, config=RuntimeConfig(limits=False, **GAINS, **config),
                 on_record=records.append, on_event=lambda t, k, m: events.append((k, m)))
    for _ in range(ticks):
        rt.tick()
    return rt, records, events


def _max_qd(records) -> float:
    return max(float(np.abs(r.qd).max()) for r in records)


@pytest.fixture(scope="module")
def identity_runs(panda):
    return {law: _run(panda, 1500, metric="I", null_space=law, core="reference") for law in ("proposal", "passive")}


def test_the_passive_law_keeps_the_identity_metric_bounded_where_the_proposals_runs_away(identity_runs):
    # measured: proposal 133 rad/s (0.33 s), passive 4.7 rad/s (0.07 s); both reach the goal
    (_, prop, _), (_, pas, _) = identity_runs["proposal"], identity_runs["passive"]
    assert not any(r.fault for r in prop + pas)
    peak_prop, peak_pas = _max_qd(prop), _max_qd(pas)
    assert peak_prop > 50.0, f"the proposal's law should run away for N = I (peak {peak_prop:.3g} rad/s)"
    assert peak_pas < 10.0 and peak_pas < 0.1 * peak_prop, (peak_pas, peak_prop)
    # bounded and settling: the last 0.25 s are slow, and the hand is at its goal
    assert max(float(np.abs(r.qd).max()) for r in pas[-250:]) < 0.1
    assert pas[-1].errors["reach"] < 1e-4
    assert max(float(np.abs(a.u - b.u).max()) for a, b in zip(prop, pas)) > 1.0


def test_for_the_inverse_squared_metric_both_laws_give_the_same_command(panda):
    (_, a, _), (_, b, _) = (_run(panda, 300, metric="M^-2", null_space=law, core="reference")
                            for law in ("proposal", "passive"))
    worst = max(float(np.abs(x.u - y.u).max()) for x, y in zip(a, b))
    assert worst < 1e-6, worst


@pytest.mark.skipif(not compiled_core.available(), reason="compiled core not built")
def test_passive_runs_on_the_compiled_core_and_keeps_the_identity_metric_bounded(panda, identity_runs):
    """The compiled core computes the passive law: no reference path, no "core" note, and the
    identity-metric run is the reference's (the runaway the law prevents included)."""
    rt, records, events = _run(panda, 1500, metric="I", null_space="passive", core="auto")
    assert rt.config.core == "compiled" and rt._active.compiled is not None
    assert rt.reference_reason == "" and not [m for k, m in events if k == "core"]
    _, ref, _ = identity_runs["passive"]
    worst = max(float(np.abs(a.u - b.u).max()) / (1.0 + float(np.abs(a.u).max())) for a, b in zip(ref, records))
    assert worst < 1e-10, worst
    assert _max_qd(records) < 10.0


def test_passive_survives_a_hot_swap_blend(panda):
    rt, records, _ = _run(panda, 200, metric="I", null_space="passive")
    rt.swap(loads_skill(REACH.replace("[0.45, 0.1, 0.45]", "[0.4, -0.1, 0.5]")))
    for _ in range(300):
        r = rt.tick()
    assert not r.fault and np.isfinite(r.u).all() and rt._blend_k > 0


def test_an_unknown_law_is_a_located_setup_error():
    with pytest.raises(RuntimeSetupError, match=r"config.null_space: expected 'proposal' or 'passive', got 'pasive'") as e:
        RuntimeConfig(null_space="pasive")
    assert e.value.field == "null_space" and e.value.value == "pasive"


@pytest.mark.skipif(not compiled_core.available() or compiled_core.bounded(),
                    reason="needs a compiled core without joint limits")
def test_a_skill_with_limits_the_core_cannot_enforce_says_it_runs_on_the_reference_path(panda):
    events = []
    rt = Runtime(loads_skill(REACH), panda, config=RuntimeConfig(limits=True),
                 on_event=lambda t, k, m: events.append((k, m)))
    rt.tick()
    rt.tick()
    assert rt._active.compiled is None and "does not enforce joint limits" in rt.reference_reason
    assert [m for k, m in events if k == "core"] == [rt.reference_reason]
