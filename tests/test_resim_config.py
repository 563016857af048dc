"""--resim reproduces a run with non-default settings: every config field the tick uses is in the log.

Issue 11: gains, hold, phase stopping and an array metric (then stored as ``str(...)``) were
not all written, so a re-simulation of such a run differed. Here a run with every setting
changed is logged to a real MCAP file and re-simulated: the difference is exactly 0, and the
config read back equals the one that ran.
"""
from __future__ import annotations

import os

import numpy as np

from motorik.robots import load_robot
from motorik.runtime import Runtime, RuntimeConfig
from motorik.runtime.io.log.mcap_log import McapLogger
from motorik.runtime.io.log.metadata import read_metadata, run_metadata
from motorik.runtime.io.sinks import RecordSink
from motorik.runtime.service.resim import logged_config, resimulate
from motorik.tasks import load_skill

SKILL = os.path.join(os.path.dirname(__file__), "..", "skills", "fork_join.yaml")


def test_resim_of_non_default_settings_is_identical(tmp_path):
    robot = load_robot("panda")
    skill = load_skill(SKILL)
    rng = np.random.default_rng(7)
    A = rng.standard_normal((7, 7))
    N = A @ A.T + 7 * np.eye(7)  # an SPD metric
    config = RuntimeConfig(dt=2e-3, metric=N, posture_kp=40.0, posture_kd=9.0, hold_kd=15.0, clamp_storm=50,
                           phase_stop_gain=30.0, limits=True, blend_time=0.02)
    q0 = robot.model.q_rest + rng.uniform(-0.2, 0.2, 7)
    path = tmp_path / "run.mcap"
    with McapLogger(path, robot=robot.name, metadata=run_metadata(skill, config, q0)) as logger:
        sink = RecordSink(robot.model, logger=logger)
        rt = Runtime(skill, robot, config=config, q0=q0, on_record=sink, on_event=sink.event)
        rt.run(3.0)
    meta = read_metadata(path)
    back = logged_config(meta["config"])
    np.testing.assert_array_equal(back.metric, N)
    for field in ("dt", "posture_kp", "posture_kd", "hold_kd", "clamp_storm", "phase_stop_gain", "limits", "blend_time"):
        assert getattr(back, field) == getattr(config, field), field
    report = resimulate(path)
    assert report.records > 1000
    assert report.max_diff == 0.0 and report.label_mismatches == 0, report.line()


def test_resim_with_another_setting_is_not_identical(tmp_path):
    """The comparison can fail: the same log re-simulated with a changed gain differs."""
    robot = load_robot("panda")
    skill = load_skill(SKILL)
    config = RuntimeConfig(posture_kp=40.0)
    path = tmp_path / "run.mcap"
    wrong = RuntimeConfig(posture_kp=41.0)  # what the metadata claims
    with McapLogger(path, robot=robot.name, metadata=run_metadata(skill, wrong, robot.model.q_rest)) as logger:
        sink = RecordSink(robot.model, logger=logger)
        Runtime(skill, robot, config=config, on_record=sink).run(1.0)
    report = resimulate(path)
    assert report.max_diff > 0.0
