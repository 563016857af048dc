"""runtime/skill_episodes.py + `motorik learn`: learning a skill's switch phases on DART.

The skill: three 0.4 s joint-space strokes of planar2, the switch to the next stroke at a
learnable phase of the current one (init 1.0 = no blending, bounds [0.4, 1.0]). With the
reward below, switching at 1.0 wastes time and switching very early misses the goals, so
the optimum lies inside the box, around switch_ab ~ 0.75, switch_bc ~ 0.85 (return
~ -1.25 against -1.36 at the initial phases; landscape sampled on a 7 x 4 grid when the
test was written).
"""
import csv
import json

import numpy as np
import pytest

from motorik.learners import RewardWeightedEM, SerialEpisodes
from motorik.learners import LearningSession
from motorik.runtime.cli import main
from motorik.learners import BoundedSearch
from motorik.runtime.learning.skill_episodes import SkillEpisodes, SkillEpisodesError, SkillReward, SkillRollout
from motorik.tasks import SkillError, learned_skill_source
from motorik.tasks import load_skill, loads_skill
from motorik.errors import MotorikError

SKILL = """\
skill: three_strokes
robot: planar2
description: Three short joint-space strokes; the switches are learnable.
constants:
  a: [0.9, 0.1]
  b: [0.2, 1.0]
  c: [0.7, 0.4]
learnable:
  switch_ab: {init: 1.0, low: 0.4, high: 1.0}   # phase of to_a at which to_b starts
  switch_bc: {init: 1.0, low: 0.4, high: 1.0}
primitives:
  to_a: {joints: [0, 1], discrete: {goal: a, duration: 0.4, n_basis: 4}, gains: {kp: 400}}
  to_b: {joints: [0, 1], discrete: {goal: b, duration: 0.4, n_basis: 4}, gains: {kp: 400}}
  to_c: {joints: [0, 1], discrete: {goal: c, duration: 0.4, n_basis: 4}, gains: {kp: 400}}
automaton:
  start: to_a
  modes:
    to_a:
      active: [to_a]
      exits: [{to: to_b, when: {phase: {to_a: switch_ab}}}]
    to_b:
      active: [to_b]
      exits: [{to: to_c, when: {phase: {to_b: switch_bc}}}]
    to_c:
      active: [to_c]
      final: true
"""

# time vs. missed goals (w_via per rad²) vs. smoothness (w_acc per rad²/s³)
REWARD = SkillReward(w_time=1.0, w_via=10.0, w_error=100.0, w_acc=1e-4)
MAX_T = 3.0


@pytest.fixture(scope="module")
def skill_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("learn") / "three.yaml"
    p.write_text(SKILL)
    return p


@pytest.fixture(scope="module")
def episodes(skill_file):
    return SkillEpisodes(skill_file, reward=REWARD, max_duration=MAX_T)


def test_layout_bounds_and_initial_episode(episodes):
    assert episodes.names == ["switch_ab", "switch_bc"]  # declaration order
    np.testing.assert_array_equal(episodes.low, [0.4, 0.4])
    np.testing.assert_array_equal(episodes.high, [1.0, 1.0])
    np.testing.assert_array_equal(episodes.theta0, [1.0, 1.0])
    r = episodes.rollout.run(episodes.theta0)
    assert r.done and not r.fault
    # three 0.4 s strokes run back to back: done at ~1.2 s (the DMP phase reaches 1 at tau)
    assert 1.15 < r.t_done < 1.25
    # the return is exactly the documented sum of its terms
    expect = -(REWARD.w_time * r.t_done + REWARD.w_via * r.via_sq + REWARD.w_end * r.end_sq + REWARD.w_error * r.error_sq
               + REWARD.w_acc * r.acc_sq + REWARD.w_torque * r.torque_sq)
    assert r.ret == pytest.approx(expect, rel=1e-12)
    # switching earlier finishes earlier but passes the first goal further away
    early = episodes.rollout.run([0.6, 1.0])
    assert early.t_done < r.t_done - 0.1
    assert early.via["to_a"] > 4 * r.via["to_a"]


def test_identical_parameters_identical_returns_serial_and_parallel(skill_file, episodes):
    thetas = np.array([[0.8, 0.9], [0.8, 0.9], [0.55, 0.7]])
    R1 = episodes.evaluate(thetas)
    R2 = episodes.evaluate(thetas)
    assert R1.shape == (3,)
    assert R1[0] == R1[1]  # bit-identical: fast mode is deterministic, every episode starts afresh
    np.testing.assert_array_equal(R1, R2)
    assert R1[2] != R1[0]
    with SkillEpisodes(skill_file, reward=REWARD, max_duration=MAX_T, workers=2) as pool:
        np.testing.assert_array_equal(pool.evaluate(thetas), R1)  # each worker loads its own robot


def test_rows_are_clipped_to_the_bounds(episodes):
    # outside the box the skill itself would refuse the value (SkillError): the row is clipped first
    R = episodes.evaluate(np.array([[1.3, -2.0], [1.0, 0.4]]))
    assert R[0] == R[1]


def test_bad_theta_shape_is_a_clear_error(episodes):
    for bad in (np.zeros(2), np.zeros((3, 3)), np.zeros((0, 2))):
        with pytest.raises(SkillEpisodesError, match=r"thetas: expected shape \(B, 2\) .*switch_ab, switch_bc") as e:
            episodes.evaluate(bad)
        assert isinstance(e.value, MotorikError)
    with pytest.raises(SkillEpisodesError, match="finite"):
        episodes.evaluate(np.array([[np.nan, 0.9]]))
    with pytest.raises(SkillEpisodesError, match=r"theta: expected shape \(2,\)"):
        episodes.rollout.run([0.9])


def test_dmp_weights_join_the_vector(skill_file):
    ro = SkillRollout(skill_file, primitives=["to_b"], reward=REWARD, max_duration=MAX_T)
    assert ro.names[:2] == ["switch_ab", "switch_bc"] and ro.names[2:] == [f"to_b.theta[{i}]" for i in range(8)]
    th = ro.theta0.copy()
    base = ro.run(th).ret
    th[2:6] = 0.3  # bend dimension 0 of to_b (units: rad offsets of the attractor)
    bent = ro.run(th)
    assert bent.done and bent.ret != base
    with pytest.raises(SkillEpisodesError, match="no primitive 'nope'"):
        SkillRollout(skill_file, primitives=["nope"])


def test_power_raises_the_return_inside_the_bounds(episodes):
    ro = episodes.rollout
    R0 = ro.run(ro.theta0).ret
    # PoWER: importance sampling over the 6 best episodes so far, sigma 0.06 (10 % of the range)
    algo = BoundedSearch(RewardWeightedEM(ro.theta0, 0.06, n_samples=6, n_best=6, weighting="exp",
                                          adapt_sigma=True, n_best_sigma=6, seed=1), ro.low, ro.high)
    serial = SerialEpisodes(ro, returns_only=True, seed=0)  # the learners' own Episodes, our rollout
    session = LearningSession(algo, serial, evaluate=ro, progress=False).run(5)
    theta = algo.theta
    assert np.all(theta >= ro.low) and np.all(theta <= ro.high)
    R = ro.run(theta).ret
    # seeds fixed, episodes deterministic: the gain was 0.099 when written (0.10, 0.066, 0.097
    # with learner seeds 0, 2, 3); 0.05 leaves room for float differences across platforms
    assert R > R0 + 0.05, (R0, R, theta)
    assert np.all(theta < 0.97)  # it learned to blend: both switches moved off "no blending"
    _, _, evals = session.curve()
    assert evals[-1] > evals[0]


def test_learned_source_rewrites_in_place():
    text = learned_skill_source(SKILL, {"switch_ab": 0.75, "switch_bc": 0.5})
    sk = loads_skill(text)
    assert sk.parameters == {"switch_ab": 0.75, "switch_bc": 0.5}
    assert "# phase of to_a at which to_b starts" in text  # comments survive
    inline = SKILL.replace("{phase: {to_b: switch_bc}}", '"phase(\'to_b\') >= learn(late, 0.9, 0.5, 1.0)"')
    sk2 = loads_skill(learned_skill_source(inline, {"late": 0.625}))
    assert sk2.parameters["late"] == 0.625
    with pytest.raises(SkillError, match="no learnable parameter 'other'"):
        learned_skill_source(SKILL, {"other": 1.0})


def test_cli_learn_writes_curve_png_and_a_learned_skill(skill_file, tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["learn", str(skill_file), "--algo", "power", "--iterations", "2", "--rollouts", "4", "--seed", "3",
                 "--workers", "2", "--out", str(out), "--w-via", "10", "--w-acc", "1e-4", "--max-duration", "3",
                 "--quiet"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "initial: switch_ab=1.0000, switch_bc=1.0000" in printed and "learned:" in printed
    rows = list(csv.DictReader(open(out / "learning_curve.csv")))
    assert [int(r["rollouts"]) for r in rows] == [0, 4, 8]  # the start first
    assert (out / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    res = json.loads((out / "result.json").read_text())
    learned = load_skill(out / "three.learned.yaml")
    assert learned.name == "three_strokes"
    assert list(learned.parameters.values()) == pytest.approx(res["learned"], abs=0)
    assert learned.parameter_bounds == {"switch_ab": (0.4, 1.0), "switch_bc": (0.4, 1.0)}
    assert main(["check", str(out / "three.learned.yaml")]) == 0  # runnable where it is written (issue 23)
    assert main(["learn", str(skill_file), "--out", str(tmp_path / "x"), "--rollouts", "0"]) == 2


def test_fault_and_unfinished_episodes_get_the_penalties(skill_file):
    # an invariant without a fallback raises in the tick: the runtime faults into safe hold
    faulty = SKILL.replace("      active: [to_b]\n", "      active: [to_b]\n      invariant: \"q[0] > 0.6\"\n")
    ro = SkillRollout(loads_skill(faulty), reward=REWARD, max_duration=MAX_T)
    r = ro.run([0.9, 0.9])
    assert r.fault and not r.done
    assert r.ticks < 1000  # stopped at the fault, not ticked on in safe hold for MAX_T
    assert r.ret <= -(REWARD.w_time * MAX_T + REWARD.fault_penalty)
    short = SkillRollout(skill_file, reward=REWARD, max_duration=0.5).run([1.0, 1.0])
    assert not short.done and not short.fault and short.ticks == 500
    assert short.ret <= -(REWARD.w_time * 0.5 + REWARD.unfinished_penalty)
