"""Issues 7 and 15 end to end on a real robot: a joint-space demonstration of recorded strokes
with rests, parsed into a skill and run by the runtime on DART (planar2), overlays the
demonstration on its own clock, rests included."""
from __future__ import annotations

import numpy as np
import pytest

from motorik.primitives import PrimitiveLibrary
from motorik.primitives.demo_io import Demonstration
from lab.fixtures.handwriting import lasa_stroke, stroke_sequence
from motorik.primitives.parse import parse_demonstration
from motorik.robots import load_robot
from motorik.runtime.loop.tick import Runtime
from motorik.tasks import load_skill
from motorik.tasks.sequence import sequential_skill


@pytest.mark.parametrize("graph", ["automaton", "petri"])
def test_parsed_skill_run_on_dart_reproduces_the_demonstration(tmp_path, graph):
    # three LASA letters as joint angles of 0.3-0.4 rad, a 0.83 s leading rest, rests between
    strokes = [lasa_stroke(name, 2, scale=0.008) for name in ("Angle", "Sshape", "Leaf_1")]
    d = stroke_sequence(strokes, join="rest", rest=(0.4, 0.7), lead=0.83, tail=0.6, y0=[0.3, -0.4], seed=3)
    demo = Demonstration(d.t, d.y, ("joint1", "joint2"), "lasa")
    parsed = parse_demonstration(demo, PrimitiveLibrary(tmp_path / "lib"), threshold=0.15)
    assert len(parsed.sequence) == 3
    sk = sequential_skill(parsed.sequence, name=f"demo_{graph}", robot="planar2", out_dir=tmp_path,
                          joints=(0, 1), graph=graph)
    assert sk.t0 == d.t[0] and sk.duration == pytest.approx(d.t[-1] - d.t[0])
    path = tmp_path / f"demo_{graph}.yaml"
    path.write_text(sk.text)
    skill = load_skill(path)

    robot = load_robot("planar2")
    records = []
    rt = Runtime(skill, robot, q0=d.clean[0], on_record=records.append)
    for _ in range(int(round((sk.duration + 0.02) / rt.config.dt))):
        rt.tick()
    assert not any(r.fault for r in records)
    t_run = np.array([r.t for r in records]) + d.t[0]  # the run's clock is the demonstration's: no shift
    q_run = np.array([r.q for r in records])
    got = np.column_stack([np.interp(d.t, t_run, q_run[:, j]) for j in range(2)])
    rmse = float(np.sqrt(np.mean((got - d.clean) ** 2)))
    # measured 2.9e-4 rad; the tolerance is 1e-2 rad over the whole demonstration, rests
    # included (DMP reproduction plus the joint attractor's lag on DART)
    assert rmse < 1e-2, rmse
    assert records[-1].label == "end" and records[-1].done  # the sequence ran to its final mode/marking
