"""The YAML format and the Python builder: shipped skills, base merges, sources, validation."""
import os
import re

import numpy as np
import pytest

from motorik.primitives import DiscreteDMP, PrimitiveLibrary, RhythmicDMP, save_primitive
from motorik.tasks import (FrameSpace, JointSpace, SkillBuilder, SkillError, Snapshot, check, load_skill,
                           loads_skill)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SKILLS = sorted(os.path.join(ROOT, "skills", f) for f in os.listdir(os.path.join(ROOT, "skills")) if f.endswith(".yaml"))


@pytest.mark.parametrize("path", SKILLS, ids=os.path.basename)
def test_shipped_skills_load_and_check_clean(path):
    from motorik.robots import load_robot

    sk = load_skill(path)
    assert sk.robot in ("panda", "fr3") and sk.path == path  # the catalogue's arms
    assert [p for p in check(path) if p.severity == "error"] == []
    assert sk.warnings == []
    robot = load_robot(sk.robot)
    model = robot.model
    assert sk.frames_used <= {robot.end_effector}  # the hand (the T-ball swing is joint space only)
    assert sk.joints_used <= set(range(model.nv))
    sk.validate_against(model.nv, model.frame_names)


def test_shipped_skill_shapes():
    fj = load_skill(os.path.join(ROOT, "skills", "fork_join.yaml"))
    assert fj.graph.kind == "petri"
    assert {n: p.priority for n, p in fj.primitives.items()} == {"reach": 0, "posture": 1, "hold": 0}
    assert isinstance(fj.primitives["posture"].space, JointSpace)
    assert isinstance(fj.primitives["reach"].space, FrameSpace)
    ts = load_skill(os.path.join(ROOT, "skills", "travelling_salesman.yaml"))
    assert ts.graph.kind == "automaton" and set(ts.parameters) == {"switch_ab", "switch_bc", "switch_cd"}
    assert ts.parameter_bounds["switch_ab"] == (0.5, 1.0)
    goals = [ts.primitives[f"to_{c}"].dmp.g for c in "abcd"]
    for g in goals:  # the points are reachable: in front of the Panda, within its workspace
        assert 0.45 <= g[0] <= 0.6 and -0.2 <= g[1] <= 0.2 and 0.3 <= g[2] <= 0.6
    assert len({tuple(g) for g in goals}) == 4
    # inherited from the abstract template, with the goal and (for to_a) the duration overridden
    assert ts.primitives["to_b"].dmp.tau == 1.2 and ts.primitives["to_a"].dmp.tau == 2.0
    assert float(np.asarray(ts.primitives["to_c"].gains.kp)) == 200.0
    assert "stroke" not in ts.primitives and "stroke" not in ts.graph.modes


def test_format_md_full_example_loads():
    text = open(os.path.join(ROOT, "tasks", "FORMAT.md"), encoding="utf-8").read()
    blocks = re.findall(r"```yaml\n(.*?)```", text, re.S)
    sk = loads_skill(blocks[0], name="FORMAT.md")
    assert sk.graph.kind == "automaton" and set(sk.parameters) == {"switch_ab"}
    # the Petri fragment, completed with the example's header and its primitives
    head = blocks[0].split("automaton:")[0].replace("\n  stroke:", "\n  reach: {frame: panda_hand, discrete: {goal: a}}\n  stroke:")
    net = loads_skill(head + blocks[1], name="FORMAT.md")
    assert net.graph.kind == "petri"


BASE = """
skill: merge
robot: panda
primitives:
  t1: {abstract: true, frame: panda_hand, gains: {kp: 50, kd: 5}, discrete: {duration: 2.0, n_basis: 7, goal: [1, 2, 3]}}
  t2: {abstract: true, priority: 3, gains: {kd: 9}, discrete: {goal: [4, 5, 6]}}
  p: {base: [t1, t2], discrete: {n_basis: 5}}
  q: {base: p, gains: null, weight: 2}
  r: {base: q, frame: other_frame}
automaton:
  modes: {m: {active: [p, q, r], final: true}}
"""


def test_base_merge_rule():
    sk = loads_skill(BASE)
    p, q, r = (sk.primitives[n] for n in "pqr")
    assert set(sk.primitives) == {"p", "q", "r"}  # abstract templates are not part of the skill
    assert (p.dmp.n_basis, p.dmp.tau) == (5, 2.0)  # mapping merged key by key
    np.testing.assert_array_equal(p.dmp.g, [4, 5, 6])  # a later base wins over an earlier one
    assert (p.gains.kp, p.gains.kd, p.priority) == (50.0, 9.0, 3)
    assert (q.gains.kp, q.gains.kd, q.weight) == (100.0, 20.0, 2.0)  # null removed the inherited gains
    assert r.space.frame == "other_frame" and r.weight == 2.0 and r.dmp.n_basis == 5


def test_base_errors_are_located():
    with pytest.raises(SkillError, match=r"<string>:\d+:\d+: primitive 'p': unknown base 'tt2' \(did you mean 't2'\?\)"):
        loads_skill(BASE.replace("base: [t1, t2]", "base: [t1, tt2]"))
    with pytest.raises(SkillError, match=r"'base' cycle"):
        loads_skill(BASE.replace("t1: {abstract: true,", "t1: {base: r, abstract: true,"))


def test_primitive_sources_file_library_rhythmic(tmp_path):
    d = DiscreteDMP(3, 8, tau=1.5, g=np.array([0.5, 0.1, 0.4]), theta=np.linspace(0, 0.01, 24))
    save_primitive(str(tmp_path / "stroke.json"), d)
    PrimitiveLibrary(str(tmp_path / "lib")).add("stroke3", d)
    (tmp_path / "s.yaml").write_text("""
skill: sources
robot: panda
primitives:
  f: {frame: panda_hand, file: stroke.json, goal: [0.5, 0.0, 0.45], duration: 2.0}
  l: {frame: panda_hand, library: lib, name: stroke3}
  r: {joints: [5, 6], priority: 1, rhythmic: {period: 0.8, amplitude: 0.1, anchor: [1.5, 0.7], n_basis: 4,
      weights: [[0, 1, 0, 0], [0, 0, 1, 0]]}}
automaton:
  modes:
    a: {active: [f, r], exits: [{to: b, when: {done: f}}]}
    b: {active: [l, r], reset: {r: {amplitude: 0.2, period: 1.0}}, exits: [{to: c, when: {done: l}}]}
    c: {final: true}
""")
    sk = load_skill(tmp_path / "s.yaml")
    f, l, r = sk.primitives["f"].dmp, sk.primitives["l"].dmp, sk.primitives["r"].dmp
    np.testing.assert_array_equal(f.g, [0.5, 0.0, 0.45])
    assert f.tau == 2.0
    np.testing.assert_array_equal(f.theta, d.theta)  # the saved weights, round trip
    np.testing.assert_array_equal(l.theta, d.theta)
    assert isinstance(r, RhythmicDMP) and r.period == 0.8 and sk.primitives["r"].kind == "rhythmic"
    np.testing.assert_array_equal(r.theta, [0, 1, 0, 0, 0, 0, 1, 0])
    with pytest.raises(SkillError, match=r"s2.yaml:6:46: primitive 'l': library 'lib' has no primitive 'stroke4' "
                                         r"\(did you mean 'stroke3'\?\); it has: stroke3$"):
        (tmp_path / "s2.yaml").write_text((tmp_path / "s.yaml").read_text().replace("stroke3", "stroke4"))
        load_skill(tmp_path / "s2.yaml")


def test_validate_against_robot():
    sk = loads_skill("""
skill: v
robot: panda
primitives:
  j: {joints: [0, 7], discrete: {goal: [0, 0]}}
  h: {frame: panda_hnd, discrete: {goal: [0, 0, 0]}}
automaton:
  modes: {m: {active: [j, h], exits: [{to: n, when: "q[9] > 0 and dist('panda_hand', 'panda_link7') < 1"}]},
          n: {final: true}}
""", name="v.yaml")
    assert sk.joints_used == {0, 7, 9} and sk.frames_used == {"panda_hnd", "panda_hand", "panda_link7"}
    frames = ["panda_link0", "panda_link7", "panda_hand"]
    with pytest.raises(SkillError) as info:
        sk.validate_against(7, frames)
    msgs = [str(p) for p in info.value.problems]
    assert msgs == [
        "v.yaml:5:19: error: joint index 7 out of range: robot 'panda' has 7 joints (0..6)",
        "v.yaml:8:56: error: joint index 9 out of range: robot 'panda' has 7 joints (0..6)",
        "v.yaml:6:14: error: robot 'panda' has no frame 'panda_hnd' (did you mean 'panda_hand'?); "
        "its frames: panda_link0, panda_link7, panda_hand",
    ]
    sk.validate_against(10, frames + ["panda_hnd"])


def _trace(sk, n=400):
    g = sk.graph
    g.reset()
    out = []
    for i in range(n):
        miss = 0.1 * max(0, 1 - i / 190)
        S = Snapshot(t=i * 0.01, phase={"reach": i / 200, "hold": 0.0},
                     frames={"panda_hand": np.array([0.5, 0.0, 0.4 + miss])},
                     errors={"reach": 0.0}, goals={"reach": np.array([0.5, 0.0, 0.4])},
                     goal_dist={"reach": miss}, speeds={"reach": 0.0})
        s = g.step(S)
        out.append((s.active, s.started, s.stopped, s.events, s.done, s.label))
    return out


def test_builder_builds_the_same_skill_as_the_yaml():
    b = SkillBuilder("reach", robot="panda")
    b.constant("goal", [0.5, 0.0, 0.4])
    b.primitive("reach", frame="panda_hand", discrete={"goal": "goal", "duration": 2.0, "n_basis": 10},
                gains={"kp": 150}, done_when={"reached": True})
    b.primitive("hold", base="reach", discrete={"duration": 0.5}, done_when={"timeout": 1.0})
    b.mode("reach", active=["reach"]).edge("reach", "hold", when={"done": "reach"},
                                           reset={"hold": {"g": "goal('reach')"}})
    b.mode("hold", active="hold", final=True)
    built = b.build()
    yaml_skill = load_skill(os.path.join(ROOT, "skills", "reach.yaml"))
    trace = _trace(built)
    assert trace == _trace(yaml_skill)
    labels = [s[-1] for s in trace]
    # switched on arrival (the first tick within 1 mm: 0.1 (1 - i/190) < 1e-3 from i = 189); the final hold ended
    assert labels.index("hold") == 189 and trace[-1][4]
    assert "reach" in built.source and built.path is None


def test_builder_errors_point_at_the_calling_line():
    b = SkillBuilder("x", robot="panda")
    b.primitive("a", joints=[0], dmp=DiscreteDMP(1, 5))
    b.mode("m", active="a", final=True)
    line = __import__("inspect").currentframe().f_lineno + 1
    b.edge("m", "nowhere", when="phase('a') > 0.5")
    with pytest.raises(SkillError, match=rf"test_tasks_loader.py:{line}:1: mode 'm' exit 1: unknown target mode 'nowhere'"):
        b.build()
    b2 = SkillBuilder("x", robot="panda")
    b2.primitive("a", joints=[0, 1], dmp=DiscreteDMP(3, 5))
    b2.mode("m", active="a", final=True)
    with pytest.raises(SkillError, match="the primitive has 3 position dimensions but its space has 2"):
        b2.build()
    b3 = SkillBuilder("x", robot="panda")
    b3.primitive("a", joints=[0], dmp=DiscreteDMP(1, 5))
    b3.place("p", active="a")
    with pytest.raises(SkillError, match="already builds a petri"):
        b3.mode("m")
        b3.build()


def test_builder_petri_net():
    b = SkillBuilder("fj", robot="panda")
    b.primitive("a", joints=[0], dmp=DiscreteDMP(1, 5, g=np.array([0.3])))
    b.primitive("b", frame="panda_hand", discrete={"goal": [0.5, 0, 0.4]}, priority=1)
    b.place("s").place("pa", active="a").place("pb", active="b").place("end")
    b.transition("fork", inputs="s", outputs=["pa", "pb"])
    b.transition("join", inputs=["pa", "pb"], outputs="end", when={"done": ["a", "b"]})
    b.marking(["s"]).final("end")
    sk = b.build()
    g = sk.graph
    g.reset()
    labels = [g.step(Snapshot(t=i * 1e-3, done={"a": i > 2, "b": i > 4})).label for i in range(7)]
    assert labels == ["s", "pa+pb", "pa+pb", "pa+pb", "pa+pb", "end", "end"]


def test_tasks_layering_imports_nothing_above_it():
    """tasks/ imports only motorik.primitives (+ networkx, pyyaml, numpy): never robots,
    learners, runtime, or the heavy simulation/plotting stacks."""
    import subprocess
    import sys
    code = ("import sys, motorik.tasks; from motorik.tasks import load_skill; "
            f"load_skill({os.path.join(ROOT, 'skills', 'fork_join.yaml')!r}); "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('matplotlib', 'pinocchio', 'dartpy', 'zenoh', 'mcap')"
            " or m.startswith(('motorik.robots', 'motorik.runtime', 'motorik.learners'))]; print(bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
