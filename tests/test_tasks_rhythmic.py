"""Rhythmic primitives that move by default: ``shape: sine | figure_eight | {demo: file}`` with
amplitude and period, a warning for one that cannot move, located errors for bad shapes."""
import math
import re

import numpy as np
import pytest

from motorik.tasks import SkillError, check, loads_skill

HEAD = """skill: r
robot: panda
constants: {centre: [0.5, 0.0, 0.5]}
primitives:
"""
GRAPH = """automaton:
  modes:
    a: {active: [wave], final: true}
"""


def skill(prim: str, **kw):
    return loads_skill(HEAD + "  wave: " + prim + "\n" + GRAPH, **kw)


def limit_cycle(dmp, period, cycles=4):
    """Rollout from the anchor at rest; the last cycle (the transient from rest is over)."""
    r = dmp.rollout(dt=1e-3, duration=cycles * period)
    last = r.t >= (cycles - 1) * period
    return r.t[last], r.y[last]


@pytest.mark.parametrize("period", [1.0, 3.0])
def test_sine_and_figure_eight_follow_their_waveform_at_any_period(period):
    sine = skill(f"{{frame: panda_hand, rhythmic: {{period: {period}, amplitude: [0.05, 0, 0.02], anchor: centre, "
                 "shape: sine}}").primitives["wave"].dmp
    t, y = limit_cycle(sine, period)
    phi = 2 * math.pi * t / period
    want = np.array([0.5, 0.0, 0.5]) + np.array([0.05, 0.0, 0.02]) * np.sin(phi)[:, None]
    assert np.abs(y - want).max() < 0.005 * 0.05  # 0.5 % of the amplitude (n_basis 30)
    eight = skill(f"{{frame: panda_hand, rhythmic: {{period: {period}, amplitude: [0, 0.1, 0.05], anchor: centre, "
                  "shape: figure_eight}}").primitives["wave"].dmp
    t, y = limit_cycle(eight, period)
    phi = 2 * math.pi * t / period
    want = np.column_stack([np.full_like(t, 0.5), 0.1 * np.sin(2 * phi), 0.5 + 0.05 * np.sin(phi)])
    assert np.abs(y - want).max() < 0.005 * 0.1


def test_amplitude_and_period_resets_keep_the_shape():
    dmp = skill("{frame: panda_hand, rhythmic: {amplitude: 0.02, anchor: centre, shape: sine}}").primitives["wave"].dmp
    dmp.amplitude, dmp.period = 0.04, 2.0  # what a reset of 'amplitude'/'period' does
    t, y = limit_cycle(dmp, 2.0)
    want = 0.5 + 0.04 * np.sin(2 * math.pi * t / 2.0)
    assert np.abs(y[:, 0] - want).max() < 0.005 * 0.04


def test_a_demonstrated_shape_is_reproduced_with_its_estimated_period(tmp_path):
    T = 0.8  # [s] the demonstration's period, to be estimated
    t = np.arange(0, 3 * T, 2e-3)
    phi = 2 * math.pi * t / T
    y = np.column_stack([0.3 + 0.2 * np.sin(phi) + 0.05 * np.sin(3 * phi), -0.1 + 0.1 * np.cos(phi)])
    np.savetxt(tmp_path / "wave.csv", np.column_stack([t, y]), delimiter=",", header="t,j1,j3", comments="")
    yaml_text = HEAD + "  wave: {joints: [1, 3], rhythmic: {shape: {demo: wave.csv}}}\n" + GRAPH
    dmp = loads_skill(yaml_text, name=str(tmp_path / "s.yaml"), base_dir=str(tmp_path)).primitives["wave"].dmp
    assert dmp.period == pytest.approx(T, rel=1e-3)
    np.testing.assert_allclose(dmp.g, y.mean(axis=0), atol=2e-3)  # anchor: the demonstration's mean
    tt, yy = limit_cycle(dmp, T)
    ph = 2 * math.pi * tt / T
    want = np.column_stack([0.3 + 0.2 * np.sin(ph) + 0.05 * np.sin(3 * ph), -0.1 + 0.1 * np.cos(ph)])
    # the rollout starts at rest at the anchor, the demo on its cycle: compare shapes up to a phase
    lag = np.argmax([np.dot(np.roll(yy[:, 0], -k) - yy[:, 0].mean(), want[:, 0] - want[:, 0].mean())
                     for k in range(len(tt))])
    assert np.abs(np.roll(yy, -lag, axis=0) - want).max() < 0.02 * 0.2
    # period and anchor given beside the shape replay it slower, about another centre
    text2 = yaml_text.replace("{shape: {demo: wave.csv}}", "{shape: {demo: wave.csv, period: 0.8}, period: 1.6, anchor: [0, 0]}")
    d2 = loads_skill(text2, name=str(tmp_path / "s.yaml"), base_dir=str(tmp_path)).primitives["wave"].dmp
    assert d2.period == 1.6 and np.all(d2.g == 0.0)


def test_a_rhythmic_primitive_that_cannot_move_is_a_check_warning():
    for block in ("{period: 1, amplitude: 0.1, anchor: centre}",  # the skill: no weights, no shape
                  "{amplitude: 0, anchor: centre, shape: sine}"):
        probs = check(HEAD + f"  wave: {{frame: panda_hand, rhythmic: {block}}}\n" + GRAPH)
        warns = [p for p in probs if p.severity == "warning" and "rhythmic primitive 'wave'" in p.message]
        assert len(warns) == 1 and "holds still" in warns[0].message and warns[0].loc.line == 5, probs
    moving = check(HEAD + "  wave: {frame: panda_hand, rhythmic: {amplitude: 0.1, anchor: centre, shape: sine}}\n" + GRAPH)
    assert not [p for p in moving if "holds still" in p.message]


@pytest.mark.parametrize("block, at, message", [
    ("{amplitude: 0.1, shape: sin}", "sin}", "unknown shape 'sin' (did you mean 'sine'?)"),
    ("{shape: sine}", "sine", "shape 'sine' needs 'amplitude'"),
    ("{amplitude: 0.1, shape: figure_eight}", "0.1", "figure_eight draws in two dimensions"),
    ("{amplitude: [0.1, 0.1], shape: sine}", "[0.1", "'amplitude' has 2 values for 3 dimensions"),
    ("{amplitude: 0.1, shape: sine, weights: [1, 2]}", "[1, 2]", "give 'shape' or 'weights', not both"),
    ("{shape: {demo: nowhere.csv}}", "nowhere", "demonstration 'nowhere.csv' not found"),
    ("{shape: {demo: w.csv, perod: 1}}", "perod", "unknown key 'perod' (did you mean 'period'?)"),
    ("{shape: [1]}", "[1]", "'shape' must be a shape name (sine, figure_eight) or {demo: file.csv}"),
    ("{amplitude: -1, shape: sine}", "-1", "'amplitude' must be a number in [0, 1000]"),
])
def test_bad_shapes_are_located_errors(block, at, message):
    prefix = "  wave: {frame: panda_hand, rhythmic: "
    with pytest.raises(SkillError) as info:
        skill(f"{{frame: panda_hand, rhythmic: {block}}}", name="s.yaml")
    assert message in str(info.value)
    col = len(prefix) + block.index(at) + 1
    assert str(info.value).startswith(f"s.yaml:5:{col}:"), str(info.value)


def test_a_demo_with_the_wrong_number_of_channels_is_located(tmp_path):
    t = np.arange(0, 2.0, 0.01)
    np.savetxt(tmp_path / "w.csv", np.column_stack([t, np.sin(2 * math.pi * t)]), delimiter=",", header="t,x", comments="")
    with pytest.raises(SkillError, match=re.escape("the demonstration has 1 channels (x), the primitive's space has 3")):
        loads_skill(HEAD + "  wave: {frame: panda_hand, rhythmic: {shape: {demo: w.csv}}}\n" + GRAPH,
                    name=str(tmp_path / "s.yaml"), base_dir=str(tmp_path))


def test_a_figure_eight_skill_draws_an_eight_with_the_hand_on_dart():
    from motorik.robots import load_robot
    from motorik.runtime import Runtime
    from motorik.runtime.loop.config import RuntimeConfig

    robot = load_robot("panda")
    robot.model.compute(np.asarray(robot.model.q_rest, float), np.zeros(7))
    c = robot.model.position("panda_hand").copy()
    sk = loads_skill(f"""skill: eight
robot: panda
primitives:
  wave: {{frame: panda_hand, rhythmic: {{period: 2.0, amplitude: [0, 0.08, 0.04], anchor: {c.tolist()},
          shape: figure_eight}}, gains: {{kp: 400}}}}
automaton:
  modes:
    a: {{active: [wave], exits: [{{to: b, when: "time_in_mode > 6"}}]}}
    b: {{final: true}}
""")
    hand = []
    rt = Runtime(sk, robot, config=RuntimeConfig(realtime=False),
                 on_record=lambda r: hand.append(robot.model.frame_position(r.q, "panda_hand")))
    rt.run(6.0, until_done=False)
    assert not rt.fault
    h = np.array(hand[4000:])  # the last two periods
    phi = 2 * math.pi * np.arange(4000, 4000 + len(h)) * 1e-3 / 2.0
    y, z = h[:, 1] - c[1], h[:, 2] - c[2]
    assert np.ptp(y) == pytest.approx(0.16, rel=0.1) and np.ptp(z) == pytest.approx(0.08, rel=0.1)
    # the shape of an eight: y follows sin 2φ, z follows sin φ (up to the tracking lag)
    assert np.corrcoef(y, np.sin(2 * phi))[0, 1] > 0.95 and np.corrcoef(z, np.sin(phi))[0, 1] > 0.95
