"""A run's MCAP log: complete, self-describing, and re-simulated exactly by --resim."""
import json
import os
import subprocess
import sys

import numpy as np

from motorik.robots import load_robot
from motorik.runtime.io.log.mcap_log import McapLogger, is_complete, read_messages
from motorik.runtime.service.resim import read_metadata, resimulate
from motorik.runtime.loop.tick import Runtime
from motorik.runtime.service.run_session import run_skill_file
from motorik.runtime.io.sinks import RecordSink
from motorik.tasks import load_skill

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
REACH = os.path.join(ROOT, "skills", "reach.yaml")


def test_run_writes_a_complete_log_with_metadata_and_plot(tmp_path):
    log = str(tmp_path / "run.mcap")
    png = str(tmp_path / "run.png")
    summary = run_skill_file(REACH, fast=True, log_path=log, plot_path=png, bus=True, duration=0.5)
    assert summary.ticks == 500 and not summary.fault
    assert is_complete(log) and os.path.getsize(png) > 10_000
    meta = read_metadata(log)
    assert meta["robot"] == "panda" and "primitives:" in meta["skill_source"]
    assert meta["config"]["dt"] == 1e-3 and len(meta["q0"]) == 7
    topics = {m.topic for m in read_messages(log)}
    assert {"motorik/panda/state", "motorik/panda/tf"} <= topics
    states = [json.loads(m.data) for m in read_messages(log, topics=["motorik/panda/state"])]
    assert len(states) == 500
    assert np.allclose([s["t"] for s in states], np.arange(500) * 1e-3)


def test_resim_reproduces_the_run_exactly(tmp_path):
    log = str(tmp_path / "run.mcap")
    run_skill_file(REACH, fast=True, log_path=log, bus=False, duration=0.8)
    report = resimulate(log)
    assert report.records == 800
    assert report.max_diff == 0.0 and report.label_mismatches == 0


def test_resim_detects_a_run_that_differs_from_its_log(tmp_path):
    robot = load_robot("panda")
    skill = load_skill(REACH)
    log = str(tmp_path / "odd.mcap")
    q_logged = robot.model.q_rest
    with McapLogger(log, robot="panda", metadata={"skill_source": skill.source, "config": {"dt": 1e-3, "metric": "M^-2"},
                                                  "q0": q_logged.tolist()}) as logger:
        sink = RecordSink(robot.model, logger=logger)
        rt = Runtime(skill, robot, q0=q_logged + 0.01, on_record=sink)  # not the logged initial state
        for _ in range(100):
            rt.tick()
    report = resimulate(log)
    assert report.records == 100 and report.max_dq > 1e-3


def test_cli_replay_resim_exit_status(tmp_path):
    log = str(tmp_path / "run.mcap")
    run_skill_file(REACH, fast=True, log_path=log, bus=False, duration=0.3)
    out = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", "replay", log, "--resim"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "300 records compared" in out.stdout and "identical" in out.stdout
