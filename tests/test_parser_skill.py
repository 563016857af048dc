"""From a demonstration to library primitives and a sequential skill; the `motorik segment` CLI."""
from __future__ import annotations

import ast
import json
import re
import os

import numpy as np
import pytest

from lab.fixtures import synthetic as ps

from motorik.primitives import DiscreteDMP, PrimitiveError, PrimitiveLibrary, RhythmicDMP
from motorik.primitives.demo_io import Demonstration
from motorik.primitives.parse import parse_demonstration
from motorik.tasks import load_skill
from motorik.tasks.sequence import replay_kinematic, sequential_skill

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _demo(d, names=None):
    n = d.y.shape[1]
    return Demonstration(d.t, d.y, tuple(names or (f"q{i}" for i in range(n))), "synthetic")


def _replay_rmse(d, parsed, sk):
    """Step the emitted skill's graph and primitives kinematically from the demonstration's
    first sample, on its clock (no shift, rests included); RMSE against the clean demo."""
    assert sk.t0 == d.t[0] and sk.duration == pytest.approx(d.t[-1] - d.t[0])
    dt = float(d.t[1] - d.t[0])
    # a few ticks past the end: each mode switch happens on the tick after its guard holds
    _, yr, labels = replay_kinematic(sk.skill, parsed.segmentation.y[0], dt, sk.duration + 10 * dt)
    n = d.t.size
    return float(np.sqrt(np.mean((yr[:n] - d.clean) ** 2))), labels


def _repeat_demo(seed=0):
    """Strokes A, B, A (same shape, duration and displacement), rests between."""
    b = ps.Builder(2, y0=[0.1, -0.2])
    b.stroke([0.4, 0.3], 0.7, dwell=0.25).stroke([-0.1, -0.5], 0.6, dwell=0.25).stroke([0.4, 0.3], 0.7, dwell=0.0)
    return b.build(seed=seed)


def test_repeated_stroke_is_matched_not_added_twice(tmp_path):
    d = _repeat_demo()
    lib = PrimitiveLibrary(tmp_path / "lib")
    parsed = parse_demonstration(_demo(d), lib, threshold=0.15)
    seq = parsed.sequence
    assert [name for name, *_ in seq] == ["stroke", "stroke_2", "stroke"]
    assert [reused for *_, reused in seq] == [False, False, True]
    assert lib.names() == ["stroke", "stroke_2"]
    assert all(isinstance(dmp, DiscreteDMP) for _, _, dmp, _ in seq)
    # parsing the same demonstration again adds nothing and reuses everything
    again = parse_demonstration(_demo(d), lib, threshold=0.15)
    assert all(it.reused for it in again.items) and len(lib) == 2
    # with a zero-ish threshold every segment is novel
    lib2 = PrimitiveLibrary(tmp_path / "lib2")
    strict = parse_demonstration(_demo(d), lib2, threshold=1e-6)
    assert not any(it.reused for it in strict.items) and len(lib2) == 3


def test_reused_rhythm_takes_the_new_amplitude(tmp_path):
    """Two rhythms of the same shape at different amplitudes: the second reuses the first's
    primitive, rescaled, and still reproduces its own segment."""
    b = ps.Builder(1)
    b.rhythm([1.0], 0.2, 0.5, 8, dwell=0.3).stroke([0.3], 0.6, dwell=0.3).rhythm([1.0], 0.35, 0.5, 8, dwell=0.0)
    d = b.build(seed=1)
    lib = PrimitiveLibrary(tmp_path / "lib")
    parsed = parse_demonstration(_demo(d), lib, threshold=0.15)
    kinds = [it.segment.kind for it in parsed.items]
    assert kinds == ["rhythmic", "discrete", "rhythmic"]
    r1, r2 = parsed.items[0], parsed.items[2]
    assert r2.reused and r2.name == r1.name and isinstance(r2.dmp, RhythmicDMP)
    assert r2.dmp.amplitude / r1.dmp.amplitude == pytest.approx(0.35 / 0.2, rel=0.1)


@pytest.mark.parametrize("graph", ["automaton", "petri"])
def test_emitted_skill_reproduces_the_demonstration(tmp_path, graph):
    """Multi-stroke with co-articulation and a mixed discrete/rhythmic demonstration: run the
    emitted skill (graph.step + dmp.step, no robot) and compare with the noiseless movement."""
    for gen, seed, tol in [(ps.multistroke, 1, 0.01), (ps.mixed, 2, 0.03)]:
        d = gen(seed)
        lib = PrimitiveLibrary(tmp_path / f"lib_{gen.__name__}")
        parsed = parse_demonstration(_demo(d), lib, threshold=0.15)
        sk = sequential_skill(parsed.sequence, name=f"{gen.__name__}_{graph}", out_dir=tmp_path, graph=graph)
        # the text validates and loads from disk with its primitive files
        path = tmp_path / f"{gen.__name__}_{graph}.yaml"
        path.write_text(sk.text)
        loaded = load_skill(path)
        assert graph in sk.spec and set(loaded.primitives) == set(sk.skill.primitives)
        assert all(os.path.exists(f) for f in sk.files)
        rmse, labels = _replay_rmse(d, parsed, sk)
        # tol: 1 cm-rad for strokes, 3 for rhythms (the rhythmic DMP's onset transient)
        assert rmse < tol, (gen.__name__, rmse)
        assert labels[-1] == "end"
        # every step's primitive ran, in order
        order = [lab for k, lab in enumerate(labels) if k == 0 or labels[k - 1] != lab]
        assert order[:-1] == [n for n in sk.skill.primitives]


def test_switch_phases_are_learnable(tmp_path):
    d = _repeat_demo(3)
    parsed = parse_demonstration(_demo(d), PrimitiveLibrary(tmp_path / "lib"), 0.15)
    sk = sequential_skill(parsed.sequence, name="sw", out_dir=tmp_path, switch=0.9)
    params = sk.skill.parameters
    assert params == {"switch_1": 0.9, "switch_2": 0.9, "switch_3": 0.9}
    assert sk.skill.parameter_bounds["switch_1"] == (0.5, 1.0)


def test_sequential_skill_refuses_empty_and_bad_graph(tmp_path):
    from motorik.tasks import SkillError

    with pytest.raises(SkillError, match="no steps"):
        sequential_skill([], name="x", out_dir=tmp_path)
    d = _repeat_demo()
    parsed = parse_demonstration(_demo(d), PrimitiveLibrary(tmp_path / "lib"), 0.15)
    with pytest.raises(SkillError, match="expected 'automaton' or 'petri'"):
        sequential_skill(parsed.sequence, name="x", out_dir=tmp_path, graph="fsm")


def test_parse_flat_demo_is_empty_with_reason(tmp_path):
    t = np.arange(0, 2, 0.005)
    parsed = parse_demonstration(Demonstration(t, np.full((t.size, 2), 0.4), ("a", "b")),
                                 PrimitiveLibrary(tmp_path / "lib"), 0.15)
    assert parsed.items == [] and "flat" in parsed.reason
    with pytest.raises(PrimitiveError, match="expected a Demonstration"):
        parse_demonstration((t, t), PrimitiveLibrary(tmp_path / "lib"), 0.15)


# ---------------------------------------------------------------- CLI


def _write_csv(path, d, names):
    with open(path, "w") as fh:
        fh.write("t," + ",".join(names) + "\n")
        for ti, yi in zip(d.t, d.y):
            fh.write(f"{ti:.5f}," + ",".join(f"{v:.6f}" for v in yi) + "\n")


def test_cli_segment_csv(tmp_path, capsys):
    from motorik.runtime.cli import main

    d = ps.mixed(1)
    demo = tmp_path / "demo.csv"
    _write_csv(demo, d, ["joint1", "joint2"])
    out, js, png = tmp_path / "out" / "wave.yaml", tmp_path / "b.json", tmp_path / "p.png"
    os.makedirs(out.parent)
    rc = main(["segment", str(demo), "--library", str(tmp_path / "lib"), "--out", str(out),
               "--boundaries", str(js), "--plot", str(png), "--robot", "planar2"])
    assert rc == 0
    rows = json.loads(js.read_text())
    assert [r["kind"] for r in rows] == [k for _, _, k in d.segments]
    assert set(rows[0]) == {"start", "end", "kind", "primitive", "confidence"}
    assert all(0 <= r["confidence"] <= 1 for r in rows)
    starts = [r["start"] for r in rows[1:]]
    assert np.max(np.abs(np.array(starts) - np.array(d.boundaries))) <= 0.05
    skill = load_skill(out)
    assert skill.robot == "planar2" and len(skill.primitives) >= len(rows)
    assert png.stat().st_size > 10_000  # a real figure
    assert "segments" in capsys.readouterr().out


def test_cli_segment_bad_inputs(tmp_path, capsys):
    from motorik.runtime.cli import main

    d = _repeat_demo()
    demo = tmp_path / "demo.csv"
    _write_csv(demo, d, ["shoulder", "elbow"])
    args = ["--library", str(tmp_path / "lib"), "--out", str(tmp_path / "s.yaml")]
    # channel names that are not the robot's joints
    assert main(["segment", str(demo), *args, "--robot", "planar2"]) == 2
    assert "are not joints of robot 'planar2'" in capsys.readouterr().err
    # degrees instead of radians
    deg = tmp_path / "deg.csv"
    d.y *= 180 / np.pi * 20
    _write_csv(deg, d, ["joint1", "joint2"])
    assert main(["segment", str(deg), *args, "--robot", "planar2"]) == 2
    assert "expected radians" in capsys.readouterr().err
    # a NaN run: one line naming file and lines
    lines = demo.read_text().splitlines()
    for k in range(40, 46):
        c = lines[k].split(",")
        lines[k] = ",".join([c[0], "nan", c[2]])
    nan = tmp_path / "nan.csv"
    nan.write_text("\n".join(lines) + "\n")
    assert main(["segment", str(nan), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("motorik: ") and "nan.csv: 41..46: column 'shoulder'" in err and err.count("\n") == 1
    # a flat demonstration: exit 1 with the reason, an empty JSON with the reason
    flat = tmp_path / "flat.csv"
    flat.write_text("t,a\n" + "\n".join(f"{i * 0.01:.2f},0.5" for i in range(200)) + "\n")
    js = tmp_path / "flat.json"
    assert main(["segment", str(flat), *args, "--boundaries", str(js)]) == 1
    assert "flat signal" in capsys.readouterr().err
    assert json.loads(js.read_text())["segments"] == []
    assert not (tmp_path / "s.yaml").exists()


def test_cli_segment_mcap_log(tmp_path):
    """A recorded run (real MCAP written by motorik's logger) parsed like any demonstration."""
    from motorik.runtime.cli import main
    from motorik.runtime.io.log.mcap_log import McapLogger
    from motorik.runtime.io.wire.schemas import StateEncoder

    d = _repeat_demo(5)
    enc = StateEncoder()
    log = tmp_path / "run.mcap"
    zero = np.zeros(2)
    with McapLogger(log, robot="planar2") as lg:
        for ti, qi in zip(d.t, d.y):
            lg.log_state(enc.encode(ti, "m", [], qi, zero, zero, {}, None, 0, 0), ti)
    js = tmp_path / "b.json"
    rc = main(["segment", str(log), "--library", str(tmp_path / "lib"), "--out", str(tmp_path / "s.yaml"),
               "--boundaries", str(js), "--robot", "planar2"])
    assert rc == 0
    rows = json.loads(js.read_text())
    assert [r["primitive"] for r in rows] == ["stroke", "stroke_2", "stroke"]


# ---------------------------------------------------------------- layering


def _imports(path):
    tree = ast.parse(open(path).read())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] if not a.name.startswith("motorik") else ".".join(a.name.split(".")[:2]) for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            m = node.module
            out.add(".".join(m.split(".")[:2]) if m.startswith("motorik") else m.split(".")[0])
    return out


def test_parser_modules_respect_the_layering():
    allowed_prim = {"__future__", "numpy", "scipy", "filterpy", "csv", "os", "dataclasses"}
    for f in ("demo_io.py", "smoothing.py", "segmentation.py", "parse.py"):
        imps = _imports(os.path.join(ROOT, "primitives", f))
        assert imps <= allowed_prim, (f, imps - allowed_prim)
    imps = _imports(os.path.join(ROOT, "tasks", "sequence.py"))
    assert imps <= {"__future__", "os", "dataclasses", "typing", "numpy", "yaml", "motorik.primitives"}, imps


def test_emitted_skill_keeps_the_rests_and_the_timing(tmp_path):
    """Issue 15: a joint-space demonstration of three recorded strokes with a leading rest
    (0.83 s), rests between and a trailing rest. The skill holds for each rest (hold modes
    with durations), lasts as long as the demonstration, and its replay overlays the
    demonstration on the demonstration's own clock (no shift)."""
    from lab.fixtures.handwriting import lasa_stroke, stroke_sequence

    strokes = [lasa_stroke(name, 2, scale=0.008) for name in ("Angle", "Sshape", "Leaf_1")]
    d = stroke_sequence(strokes, join="rest", rest=(0.4, 0.7), lead=0.83, tail=0.6, seed=3)
    parsed = parse_demonstration(_demo(d, ("joint1", "joint2")), PrimitiveLibrary(tmp_path / "lib"), 0.15)
    assert len(parsed.items) == 3
    sk = sequential_skill(parsed.sequence, name="three", robot="planar2", out_dir=tmp_path, joints=(0, 1))
    rmse, labels = _replay_rmse(d, parsed, sk)
    # measured 3e-4 rad; without the leading hold the replay runs 0.83 s early: 0.098 rad
    assert rmse < 1e-2, rmse
    modes = list(sk.spec["automaton"]["modes"])
    assert modes[0] == "hold_start" and modes[-2:] == ["hold_end", "end"]
    assert sum(m.endswith("_hold") for m in modes) == 2
    lead = sk.spec["automaton"]["modes"]["hold_start"]["exits"][0]["when"]["timeout"]
    # the smoothed speed rises a little before the recorded onset (the RTS smoother looks ahead)
    assert lead == pytest.approx(0.83, abs=0.1)
    assert labels[d.t.size - 1] == "hold_end" and labels[-1] == "end"


def test_cli_segment_help_documents_the_csv_layout(tmp_path, capsys):
    """`motorik segment --help` shows the CSV layout with an example, and the example is what
    the reader accepts."""
    from motorik.primitives.demo_io import read_csv
    from motorik.runtime.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["segment", "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "t,<joint or axis name>" in text and "--topic" in text and "sensor_msgs/msg/JointState" in text
    example = [ln.strip() for ln in text.splitlines() if re.match(r"^ {12}(t,|[0-9])", ln)]
    path = tmp_path / "example.csv"
    path.write_text("\n".join(example) + "\n")
    demo = read_csv(path)
    assert demo.names == ("joint1", "joint2") and demo.y.shape == (3, 2)


def test_cli_segment_ros2_bag(tmp_path):
    """A ROS 2 MCAP (sensor_msgs/JointState in CDR) parsed by `motorik segment --topic`; the
    joint names in the messages select the robot's joints."""
    from lab.fixtures.handwriting import lasa_stroke, stroke_sequence
    from motorik.runtime.cli import main
    from test_parser_io import _ros2_joint_states

    strokes = [lasa_stroke(n, 0, scale=0.008) for n in ("Angle", "Sshape")]
    d = stroke_sequence(strokes, join="rest", rest=(0.5, 0.5), y0=[0.3, -0.4], seed=2)
    bag = tmp_path / "bag.mcap"
    _ros2_joint_states(bag, d.t, d.y, ("joint1", "joint2"))
    js = tmp_path / "b.json"
    rc = main(["segment", str(bag), "--topic", "/joint_states", "--robot", "planar2", "--library", str(tmp_path / "lib"),
               "--out", str(tmp_path / "s.yaml"), "--boundaries", str(js)])
    assert rc == 0
    rows = json.loads(js.read_text())
    assert [r["kind"] for r in rows] == ["discrete", "discrete"]
    assert abs(rows[1]["start"] - (d.boundaries[0] - d.t[0])) <= 0.3  # inside the 0.5 s rest
    assert load_skill(tmp_path / "s.yaml").robot == "planar2"
