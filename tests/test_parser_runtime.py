"""Issue 7's end-to-end claim on a real robot: a demonstration parsed into a skill, run by the
runtime on DART (planar2, joint space), reproduces the demonstration."""
from __future__ import annotations


import numpy as np
import pytest

from motorik.primitives import synthetic as ps

from motorik.primitives import PrimitiveLibrary
from motorik.primitives.demo_io import Demonstration
from motorik.primitives.parse import parse_demonstration
from motorik.robots import load_robot
from motorik.runtime.runtime import Runtime
from motorik.tasks import load_skill
from motorik.tasks.sequence import sequential_skill


@pytest.mark.parametrize("graph", ["automaton", "petri"])
def test_parsed_skill_run_on_dart_reproduces_the_demonstration(tmp_path, graph):
    d = ps.multistroke(3, n=2, strokes=4)  # joint-space strokes of 0.3-0.7 rad, rests and co-articulation
    demo = Demonstration(d.t, d.y, ("joint1", "joint2"), "synthetic")
    parsed = parse_demonstration(demo, PrimitiveLibrary(tmp_path / "lib"), threshold=0.15)
    assert len(parsed.sequence) == 4
    sk = sequential_skill(parsed.sequence, name=f"demo_{graph}", robot="planar2", out_dir=tmp_path,
                          joints=(0, 1), graph=graph)
    path = tmp_path / f"demo_{graph}.yaml"
    path.write_text(sk.text)
    skill = load_skill(path)

    robot = load_robot("planar2")
    i0 = int(np.searchsorted(d.t, sk.t0))
    records = []
    rt = Runtime(skill, robot, q0=d.clean[i0], on_record=records.append)
    duration = float(d.t[-1] - d.t[i0])
    for _ in range(int(duration / rt.config.dt)):
        rt.tick()
    assert not any(r.fault for r in records)
    t_run = np.array([r.t for r in records]) + d.t[i0]
    q_run = np.array([r.q for r in records])
    # compare at the demonstration's own samples
    mask = d.t[i0:] <= t_run[-1]
    ref = d.clean[i0:][mask]
    got = np.column_stack([np.interp(d.t[i0:][mask], t_run, q_run[:, j]) for j in range(2)])
    rmse = float(np.sqrt(np.mean((got - ref) ** 2)))
    # measured 2.2e-3 rad; tolerance 1e-2 rad: DMP reproduction plus the joint attractor's lag on DART
    assert rmse < 1e-2, rmse
    assert records[-1].label == "end" and records[-1].done  # the sequence ran to its final mode/marking
