"""check(): structural analysis of automata and Petri nets, every finding located; and
the `motorik check` / `motorik graph` subcommands."""
import os

import pytest

from motorik.runtime.cli import main
from motorik.tasks import Loc, SkillError, check, load_skill, loads_skill, to_dot, to_mermaid
from motorik.tasks.analysis import reachability

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HEAD = """skill: c
robot: panda
primitives:
  a: {joints: [0], discrete: {goal: [1]}}
  b: {joints: [1], discrete: {goal: [1]}}
"""


def found(problems, severity, text):
    return [p for p in problems if p.severity == severity and text in p.message]


def test_automaton_findings():
    probs = check(HEAD + """automaton:
  modes:
    m1:
      active: a
      exits:
        - {to: m2}
        - {to: m3, when: "phase('a') > 0.5"}
        - {to: m1, when: false}
    m2: {active: [a, b], exits: [{to: end, when: "1 > 2"}, {to: end, when: {done: b}}]}
    m3: {active: b, exits: [{to: end}]}
    orphan: {active: b}
    end: {final: true}
""")
    assert found(probs, "warning", "edge m1 -> m3 can never fire: the earlier edge m1 -> m2 is unconditional")
    assert found(probs, "warning", "edge m2 -> end can never fire: its guard is always false")
    assert found(probs, "warning", "mode 'm3' is unreachable") and found(probs, "warning", "mode 'orphan' is unreachable")
    orphan = found(probs, "warning", "mode 'orphan' has no exits")  # unreachable, so not an error
    assert orphan and orphan[0].loc == Loc("<string>", 16, 5)
    assert not [p for p in probs if p.severity == "error"]


def test_automaton_errors_stop_the_load():
    text = HEAD + """automaton:
  modes:
    m1: {active: a, exits: [{to: trap, when: "t > 1"}, {to: end, when: "t > 2"}]}
    trap: {active: b, exits: [{to: trap2}]}
    trap2: {active: b, exits: [{to: trap}]}
    end: {final: true}
"""
    probs = check(text)
    assert found(probs, "warning", "no final mode is reachable from mode 'trap'")
    assert not [p for p in probs if p.severity == "error"]  # a livelock is legal (e.g. wait for an event)
    with pytest.raises(SkillError, match=r"<string>:11:5: mode 'dead' has no exits and is not final"):
        loads_skill(text.replace("trap2: {active: b, exits: [{to: trap}]}", "trap2: {active: b, exits: [{to: dead}]}\n    dead: {active: a}"))
    with pytest.raises(SkillError, match="no final mode is reachable from the start mode 'm1'"):
        loads_skill(text.replace(", {to: end, when: \"t > 2\"}", ""))


def test_petri_reachability_deadlock_unbounded_dead_transitions():
    sk = load_skill(os.path.join(ROOT, "skills", "fork_join.yaml"))
    G, unbounded, complete = reachability(sk.graph)
    labels = {sk.graph.marking_label(m) for m in G.nodes}
    assert labels == {"ready", "reaching+posing", "holding"} and complete and not unbounded
    probs = check(HEAD + """petri:
  places: {s: null, pa: {active: a}, pb: {active: b}, end: null, never: {active: a}, lost: null}
  marking: [s]
  transitions:
    fork: {in: s, out: [pa, pb]}
    join: {in: [pa, pb], out: end, when: {done: [a, b]}}
    ghost: {in: never, out: end}
    leak: {in: pa, out: lost, when: "t > 9"}
  final: [end]
""")
    dl = found(probs, "error", "deadlock: marking pb+lost (after fork -> leak) enables no transition")
    assert dl and dl[0].loc == Loc("<string>", 7, 38)  # the first marked place: pb
    assert found(probs, "warning", "transition 'ghost' is dead")
    assert found(probs, "warning", "place 'never' is never marked")
    probs = check(HEAD + """petri:
  places: {s: {active: a}, pile: null, end: null}
  marking: [s]
  transitions:
    pump: {in: s, out: [s, pile], when: "t < 1"}
    stop: {in: s, out: end}
  final: [{end: 1}]
""")
    ub = found(probs, "error", "place 'pile' is unbounded")
    assert ub and ub[0].loc == Loc("<string>", 7, 28)
    # the same net with a capacity is bounded: pumping stops at 3 tokens
    probs = check(HEAD + """petri:
  places: {s: {active: a}, pile: {capacity: 3}, end: null}
  marking: [s]
  transitions:
    pump: {in: s, out: [s, pile], when: "t < 1"}
    stop: {in: s, out: end}
  final: [{end: 1}, {end: 1, pile: 1}, {end: 1, pile: 2}, {end: 1, pile: 3}]
""")
    assert not [p for p in probs if p.severity == "error"], probs


def test_unused_primitive_learnable_and_missing_goal_are_warnings():
    probs = check("learnable: {unused: 0.5}\n" + HEAD.replace("b: {joints: [1], discrete: {goal: [1]}}", "b: {joints: [1], discrete: {duration: 2}}\n  c: {joints: [2], discrete: null}")
                  + "automaton:\n  modes: {m: {active: [a, b], final: true}}\n")
    assert found(probs, "warning", "primitive 'c' is never active")
    assert found(probs, "warning", "primitive 'b' has no goal and no reset sets its 'g'")
    unused = found(probs, "warning", "learnable 'unused' is declared but no guard or reset uses it")
    assert unused and unused[0].loc == Loc("<string>", 1, 13)


def test_mermaid_and_dot_name_every_mode_edge_and_guard():
    sk = load_skill(os.path.join(ROOT, "skills", "travelling_salesman.yaml"))
    mm, dot = to_mermaid(sk), to_dot(sk)
    assert mm.startswith("stateDiagram-v2") and dot.startswith('digraph "travelling_salesman"')
    for m in ("to_a", "to_b", "to_c", "to_d", "hold"):
        assert f"m_{m}" in mm and f'"{m}"' in dot
    assert "phase('to_b') >= switch_bc" in mm and "[*] --> m_to_a" in mm
    net = to_mermaid(load_skill(os.path.join(ROOT, "skills", "fork_join.yaml")))
    assert net.startswith("flowchart LR") and "p_reaching --> t_join" in net and "t_fork --> p_posing" in net


# -- the CLI ---------------------------------------------------------------------------------
def test_cli_check_exit_codes_and_output(capsys):
    assert main(["check", os.path.join(ROOT, "skills", "reach.yaml"), os.path.join(ROOT, "skills", "fork_join.yaml")]) == 0
    bad = os.path.join(ROOT, "tests", "skills_broken", "unknown_target.yaml")
    assert main(["check", bad]) == 1
    out = capsys.readouterr()
    assert f"{bad}:8:43: error: mode 'reach' exit 1: unknown target mode 'dne' (did you mean 'done'?)" in out.out
    assert "FAILED (1 error, 0 warnings)" in out.out and out.err == ""  # the verdict is output, not an error
    assert main(["check", os.path.join(ROOT, "no", "such.yaml")]) == 1
    assert "cannot read skill file" in capsys.readouterr().out


def test_cli_check_reports_ok_on_stdout(capsys):
    assert main(["check", os.path.join(ROOT, "skills", "reach.yaml")]) == 0
    out = capsys.readouterr()
    assert out.out.endswith("reach.yaml: ok (0 errors, 0 warnings)\n") and out.err == ""


def test_cli_check_uses_the_skills_robot_for_frames_and_joints_unless_told_not_to(tmp_path, capsys):
    f = tmp_path / "hnd.yaml"
    f.write_text("""skill: hnd
robot: panda
primitives:
  reach: {frame: panda_hnd, discrete: {goal: [0.5, 0, 0.4]}}
  p: {joints: [0, 9], discrete: {goal: [0, 0]}}
automaton:
  modes:
    a: {active: [reach, p], final: true}
""")
    assert main(["check", str(f)]) == 1
    out = capsys.readouterr().out
    assert f"{f}:4:18: error: robot 'panda' has no frame 'panda_hnd' (did you mean 'panda_hand'?)" in out
    assert f"{f}:5:19: error: joint index 9 out of range: robot 'panda' has 7 joints (0..6)" in out
    assert main(["check", "--no-robot", str(f)]) == 0
    assert "ok (0 errors" in capsys.readouterr().out
    f.write_text(f.read_text().replace("robot: panda", "robot: pandaa").replace("panda_hnd", "panda_hand").replace("9", "6"))
    assert main(["check", str(f)]) == 1
    assert f"{f}:2:8: error: robot 'pandaa': unknown robot 'pandaa'; the catalogue has: fr3, panda, planar2" in capsys.readouterr().out


def test_cli_check_strict_fails_on_warnings(tmp_path, capsys):
    f = tmp_path / "w.yaml"
    f.write_text(HEAD + "automaton:\n  modes: {m: {active: [a], final: true}}\n")
    assert main(["check", str(f)]) == 0
    assert main(["check", "--strict", str(f)]) == 1
    assert "primitive 'b' is never active" in capsys.readouterr().out


def test_cli_graph_writes_png_svg_and_text(tmp_path, capsys):
    src = os.path.join(ROOT, "skills", "fork_join.yaml")
    png, svg, dot = tmp_path / "g.png", tmp_path / "g.svg", tmp_path / "g.dot"
    assert main(["graph", src, "-o", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["graph", src, "-o", str(svg)]) == 0
    assert b"<svg" in svg.read_bytes()[:400]
    assert main(["graph", src, "-o", str(dot)]) == 0
    assert dot.read_text().startswith('digraph "fork_join"')
    capsys.readouterr()
    assert main(["graph", src, "--format", "mermaid"]) == 0
    assert capsys.readouterr().out.startswith("flowchart LR")


def test_cli_graph_of_a_broken_skill_is_one_line_not_a_traceback(capsys):
    bad = os.path.join(ROOT, "tests", "skills_broken", "guard_syntax.yaml")
    assert main(["graph", bad, "--format", "dot"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"motorik: {bad}:8:56: bad expression")
