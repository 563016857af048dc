"""Task-space demonstrations (issue 23, item 8): a CSV of hand positions becomes a skill of frame
primitives for that robot, and the robot's hand follows the recorded strokes on DART."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from lab.fixtures.handwriting import lasa_stroke, stroke_sequence
from motorik.robots import load_robot
from motorik.runtime.loop.tick import Runtime
from motorik.tasks import load_skill

HAND = "panda_hand"


def _segment(tmp_path, *args):
    return subprocess.run([sys.executable, "-m", "motorik.runtime.cli", "segment", *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=240)


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _write_csv(path, t, xyz, order="t,y,x,z"):
    cols = {"t": t, "x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]}
    names = order.split(",")
    np.savetxt(path, np.column_stack([cols[n] for n in names]), delimiter=",", header=order, comments="", fmt="%.7f")


def test_a_hand_path_demonstration_becomes_frame_primitives_the_hand_follows(tmp_path, panda):
    # three recorded LASA letters drawn 4-6 cm tall in the y-z plane in front of the robot's hand
    # at rest, joined by rests; the CSV's columns out of order (the reader puts them in x, y, z)
    strokes = [lasa_stroke(name, 1, scale=6e-4) for name in ("Angle", "Sshape", "Leaf_1")]
    start = panda.model.frame_position(panda.model.q_rest, HAND)  # where a run starts (at rest)
    d = stroke_sequence(strokes, join="rest", rest=(0.4, 0.6), lead=0.5, tail=0.5, y0=[0.0, 0.0], seed=5)
    xyz = np.column_stack([np.full(len(d.t), start[0]), start[1] + d.clean[:, 0], start[2] + d.clean[:, 1]])
    _write_csv(tmp_path / "hand.csv", d.t, xyz)
    out = _segment(tmp_path, "hand.csv", "--robot", "panda", "--frame", HAND, "--library", "lib",
                   "--out", "hand_skill.yaml")
    assert out.returncode == 0, out.stdout + out.stderr
    skill = load_skill(tmp_path / "hand_skill.yaml")
    assert skill.robot == "panda"
    assert all(getattr(p.space, "frame", None) == HAND for p in skill.primitives.values())
    assert sum(1 for n in skill.primitives if not n.startswith("hold") and "_hold" not in n) == 3
    records = []
    rt = Runtime(skill, panda, on_record=records.append)
    for _ in range(int(round((d.t[-1] - d.t[0] + 0.02) / rt.config.dt))):
        rt.tick()
    assert not any(r.fault for r in records) and records[-1].done
    t_run = np.array([r.t for r in records]) + d.t[0]
    hand = np.array([panda.model.frame_position(np.asarray(r.q), HAND) for r in records])
    got = np.column_stack([np.interp(d.t, t_run, hand[:, j]) for j in range(3)])
    err = np.linalg.norm(got - xyz, axis=1)
    # the letters are 4-6 cm; measured rms 0.02 mm, max 0.09 mm (DMP reproduction and the frame
    # attractor's lag on DART); the bound leaves 50x for other machines' arithmetic
    assert float(np.sqrt(np.mean(err ** 2))) < 1e-3 and float(err.max()) < 3e-3, (np.sqrt(np.mean(err ** 2)), err.max())


@pytest.mark.parametrize("args, header, what", [
    (("--frame", HAND), "t,x,y,z", "--frame names a frame of a robot: give --robot too"),
    (("--robot", "panda", "--frame", "panda_hnd"), "t,x,y,z", "has no frame 'panda_hnd' (did you mean 'panda_hand'"),
    (("--robot", "panda", "--frame", HAND), "t,x,y,q", "has the channels x, y, z"),
])
def test_task_space_input_errors_are_located(tmp_path, args, header, what):
    t = np.linspace(0, 1, 101)
    (tmp_path / "d.csv").write_text(header + "\n" + "\n".join(f"{a:.3f},0.4,{0.1 * a:.4f},0.5" for a in t) + "\n")
    out = _segment(tmp_path, "d.csv", *args, "--library", "lib", "--out", "s.yaml")
    assert out.returncode == 2 and what in out.stderr and "Traceback" not in out.stderr, out.stderr


def test_millimetres_are_refused_with_the_unit_named(tmp_path):
    t = np.linspace(0, 1, 101)
    (tmp_path / "d.csv").write_text("t,x,y,z\n" + "\n".join(f"{a:.3f},400,{100 * a:.2f},500" for a in t) + "\n")
    out = _segment(tmp_path, "d.csv", "--robot", "panda", "--frame", HAND, "--library", "lib", "--out", "s.yaml")
    assert out.returncode == 2 and "expected metres, not millimetres" in out.stderr, out.stderr
