"""The pacer's spin margin reaches the loop from `motorik run` / `motorik daemon` (issue 21).

On a VM a vCPU that idles between ticks comes back cold: a tball tick took 556 us (p50) paced
by sleeping to 200 us before each deadline against 179 us spinning the whole period
(`bench/overruns.py --spin-margin`). The margin is the user's choice of a warm, dedicated core."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from motorik.runtime.loop import tick
from motorik.runtime.service.run_session import run_skill_file

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
REACH = os.path.join(ROOT, "skills", "reach.yaml")


def test_a_run_paces_with_the_margin_it_was_given(monkeypatch):
    margins = []

    class Recording(tick.Pacer):
        def __init__(self, dt, stats, margin=2e-4):
            margins.append(margin)
            super().__init__(dt, stats, margin)

    monkeypatch.setattr(tick, "Pacer", Recording)
    run_skill_file(REACH, fast=False, duration=0.02, log_path=None, plot_path=None, bus=False, spin_margin=1e-3)
    run_skill_file(REACH, fast=False, duration=0.02, log_path=None, plot_path=None, bus=False)
    assert margins == [1e-3, 2e-4]


@pytest.mark.parametrize("command", ["run", "daemon"])
def test_a_negative_margin_is_refused_naming_the_field(command):
    args = (["reach", "--no-log", "--no-bus", "--no-plot", "--duration", "0.01"] if command == "run"
            else ["--listen", "tcp/127.0.0.1:1", "--skills", os.path.join(ROOT, "skills")])
    out = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", command, *args, "--spin-margin", "-1"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode != 0 and "spin_margin" in out.stderr and "-1" in out.stderr, (out.returncode, out.stderr)
