"""A learned T-ball skill saved as YAML is the learned skill, and its run replays with --resim identically.

The study (lab/applications/tball.py) writes its best swing with `learned_source`; here a
fixed parameter vector away from the imitation (a shorter swing, other weights, still
hitting the ball) stands for a learned one: saved, the file loads back to exactly that vector, scores exactly the same
episode, and a logged `motorik run` of it is re-simulated with a difference of 0.0.
"""
import numpy as np

from lab.applications.tball import SKILL, learned_source
from motorik.runtime.learning.world_episodes import WorldRollout
from motorik.runtime.service.resim import resimulate
from motorik.runtime.service.run_session import run_skill_file


def _learned(rollout):
    rng = np.random.default_rng(3)
    theta = rollout.theta0 + 0.05 * (rollout.high - rollout.low) / 2 * rng.standard_normal(rollout.n_params)
    theta[rollout.names.index("swing_time")] = 1.9371  # [s] a value the file did not hold
    return rollout.clip(theta)


def test_a_saved_learned_swing_loads_scores_and_resimulates_identically(tmp_path):
    rollout = WorldRollout(SKILL)
    theta = _learned(rollout)
    path = tmp_path / "tball.learned.yaml"
    path.write_text(learned_source(rollout, theta, "learned (test)"), encoding="utf-8")

    saved = WorldRollout(str(path))
    np.testing.assert_array_equal(saved.theta0, theta)  # repr floats: bit-exact round trip
    a, b = rollout.run(theta), saved.run(saved.theta0)
    assert not a.fault and a.terms["landed"]
    assert a.ret == b.ret and a.terms["distance"] == b.terms["distance"] and a.ticks == b.ticks

    log = str(tmp_path / "run.mcap")
    summary = run_skill_file(str(path), fast=True, log_path=log, bus=False)
    assert not summary.fault and summary.ticks > 3000  # the wind-up and the whole swing
    report = resimulate(log)
    assert report.records == summary.ticks
    assert report.max_diff == 0.0 and report.label_mismatches == 0
