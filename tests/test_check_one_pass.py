"""`motorik check` as far as it can see (issue 23, item 6): every stage's errors in one pass
(three typos in three stages: one run, three errors), goals the robot cannot reach as
warnings (a joint goal past the URDF's limit, a frame goal beyond the arm), unknown names
with the known ones and the nearest (``pos('boxx')`` names the scene's objects and the
robot's frames and suggests 'box'), and the same lists in the daemon's load error reply."""
import os
import subprocess
import sys

import pytest

from motorik.runtime.io import CommandError, call

from test_daemon import LOAD_TIMEOUT, daemon  # noqa: F401 (daemon: the fixture)

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))

# a user's skill with three typos, each found by a different stage: the schema (a key), the
# guards (a primitive's name), the robot (a frame); and a joint goal past panda_joint1's 2.8973 rad
THREE_TYPOS = """\
skill: three_typos
robot: panda
constants:
  goal: [0.5, 0.0, 0.4]
primitives:
  reach:
    frame: panda_hnd
    discrete: {goal: goal, duration: 2.0}
    gians: {kp: 150}
    done_when: {reached: true}
  wrist:
    joints: [0]
    discrete: {goal: [3.3], duration: 2.0}
automaton:
  modes:
    reach:
      active: [reach, wrist]
      exits:
        - to: hold
          when: "done('reahc')"
    hold:
      active: [reach]
      final: true
"""

BOXX = """\
skill: boxx
robot: panda
scene:
  objects:
    table: {shape: box, size: [0.7, 0.9, 0.05], position: [0.5, 0.0, 0.425], fixed: true}
    box: {shape: box, size: [0.08, 0.08, 0.08], mass: 0.4, position: [0.55, 0.0, 0.4901]}
primitives:
  reach:
    frame: panda_hand
    discrete: {duration: 2.0}
    done_when: {reached: true}
automaton:
  modes:
    reach:
      active: [reach]
      reset: {reach: {g: "pos('boxx') + [0, 0, 0.2]"}}
      final: true
"""

OUT_OF_REACH = """\
skill: out_of_reach
robot: panda
limits:
  position: {upper: {panda_joint7: 2.0}}
primitives:
  turn:
    joints: [0]
    discrete: {goal: [3.3], duration: 2.0}
    done_when: {reached: true}
  roll:
    joints: [6]
    discrete: {duration: 1.0}
  far:
    frame: panda_hand
    discrete: {goal: [1.5, 0.0, 0.4], duration: 2.0}
    priority: 1
  near:
    frame: panda_hand
    discrete: {goal: [0.5, 0.0, 0.4], duration: 2.0}
automaton:
  modes:
    turn:
      active: [turn, far]
      exits: [{to: roll, when: {done: turn}, reset: {roll: {g: "[2.5]"}}}]
    roll: {active: [roll, near], final: true}
"""


def _check(tmp_path, name, text, *extra):
    path = tmp_path / name
    path.write_text(text)
    proc = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", "check", name, *extra],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc.returncode, proc.stdout.splitlines()


def test_three_typos_in_three_stages_are_three_errors_in_one_run(tmp_path):
    code, lines = _check(tmp_path, "typos.yaml", THREE_TYPOS)
    assert code == 1
    errors = [ln for ln in lines if ": error: " in ln]
    assert len(errors) == 3, lines
    frame, key, guard = errors  # in source order
    assert frame.startswith("typos.yaml:7:12: error: robot 'panda' has no frame 'panda_hnd' (did you mean 'panda_hand'?)")
    assert "its frames: panda_link0, " in frame and "panda_hand_tcp" in frame
    assert key.startswith("typos.yaml:9:5: error: primitive 'reach': unknown key 'gians' (did you mean 'gains'?)")
    assert guard == ("typos.yaml:20:23: error: unknown primitive 'reahc' (did you mean 'reach'?) in expression "
                     "\"done('reahc')\"; the primitives: reach, wrist")
    # a stage that can still run does: the wrist's goal is judged against the URDF
    assert any(ln.startswith("typos.yaml:13:22: warning: primitive 'wrist': its goal 3.3 rad for panda_joint1")
               for ln in lines), lines
    assert lines[-1] == "typos.yaml: FAILED (3 errors, 1 warning)"


def test_an_unknown_place_names_the_scene_objects_and_robot_frames_and_the_nearest(tmp_path):
    code, lines = _check(tmp_path, "boxx.yaml", BOXX)
    assert code == 1
    (err,) = [ln for ln in lines if ": error: " in ln]
    assert err.startswith("boxx.yaml:16:31: error: robot 'panda' has no frame and the scene no object 'boxx' "
                          "(did you mean 'box'?); the scene's objects: table, box; the robot's frames: panda_link0, ")
    assert err.endswith("panda_hand_tcp")


def test_other_unknown_names_come_with_the_known_ones(tmp_path):
    text = THREE_TYPOS.replace("gians", "gains").replace("panda_hnd", "panda_hand").replace("reahc", "reach")
    text = text.replace("to: hold", "to: hodl").replace("goal: goal,", "goal: gaol,")
    code, lines = _check(tmp_path, "names.yaml", text, "--no-robot")
    assert code == 1
    assert any(ln.endswith("unknown constant 'gaol' (did you mean 'goal'?); the constants: goal") for ln in lines), lines
    assert any(ln.endswith("unknown target mode 'hodl' (did you mean 'hold'?); the modes: reach, hold") for ln in lines), lines


def test_a_broken_scene_does_not_make_its_objects_unknown_frames(tmp_path):
    code, lines = _check(tmp_path, "broken.yaml", BOXX.replace("pos('boxx')", "pos('box')").replace("mass: 0.4", "mass: -1"))
    assert code == 1
    errors = [ln for ln in lines if ": error: " in ln]
    assert len(errors) == 1 and errors[0].startswith("broken.yaml:6:") and "mass" in errors[0], lines


def test_goals_the_robot_cannot_reach_are_warnings(tmp_path):
    code, lines = _check(tmp_path, "reach.yaml", OUT_OF_REACH)
    assert code == 0, lines
    warnings = [ln for ln in lines if ": warning: " in ln]
    assert any(ln.startswith("reach.yaml:8:22: warning: primitive 'turn': its goal 3.3 rad for panda_joint1 (joint 0) "
                             "is outside its position limits [-2.8973, 2.8973] (the URDF): the joint stops at the limit")
               for ln in warnings), warnings
    # a constant reset is a goal too, judged against the skill's own tighter limit
    assert any(ln.startswith("reach.yaml:24:65: warning: primitive 'roll': the goal a reset sets 2.5 rad for panda_joint7 "
                             "(joint 6) is outside its position limits [-2.8973, 2] (the skill's limits:)")
               for ln in warnings), warnings
    (far,) = [ln for ln in warnings if "'far'" in ln]
    assert far.startswith("reach.yaml:15:22: warning: primitive 'far': its goal [1.5, 0, 0.4] is 1.501 m from where "
                          "panda_hand's chain starts") and "the goal is out of reach" in far
    assert not [ln for ln in warnings if "'near'" in ln]  # 0.5 m in front of the robot: no warning
    assert _check(tmp_path, "reach.yaml", OUT_OF_REACH, "--strict")[0] == 1


def test_the_shipped_skills_ask_for_nothing_out_of_reach(tmp_path):
    skills = sorted(os.path.join(ROOT, "skills", f) for f in os.listdir(os.path.join(ROOT, "skills")) if f.endswith(".yaml"))
    proc = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", "check", *skills], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stdout
    assert "out of reach" not in proc.stdout and "outside its position limits" not in proc.stdout


def test_the_daemon_replies_every_problem_with_the_known_names(daemon):
    proc, session = daemon
    with pytest.raises(CommandError) as info:
        call(session, "panda", "load", {"yaml": THREE_TYPOS}, timeout=LOAD_TIMEOUT)
    exc = info.value
    assert exc.code == "bad_request"
    errors = [p for p in exc.problems if ": error: " in p]
    assert len(errors) == 3, exc.problems
    assert any("has no frame 'panda_hnd' (did you mean 'panda_hand'?); its frames: panda_link0, " in p for p in errors)
    assert any("unknown key 'gians' (did you mean 'gains'?)" in p for p in errors)
    assert any("unknown primitive 'reahc' (did you mean 'reach'?)" in p for p in errors)
    assert all(p.startswith("<cmd/load>:") for p in exc.problems)
    with pytest.raises(CommandError) as info:
        call(session, "panda", "load", {"yaml": BOXX.replace("scene:", "scene_:")}, timeout=LOAD_TIMEOUT)
    assert info.value.problems  # a second bad load: the daemon goes on answering
    assert call(session, "panda", "status")["state"] in ("idle", "loaded")


def test_an_error_reply_lists_at_most_max_problems_and_counts_the_rest():
    from motorik.runtime.io.wire.rpc import MAX_PROBLEMS, problems_of
    from motorik.tasks import loads_skill, SkillError

    many = THREE_TYPOS.replace("      exits:\n", "      exits:\n" + "".join(
        f"        - {{to: hold, when: \"done('x{i}')\"}}\n" for i in range(MAX_PROBLEMS + 20)))
    with pytest.raises(SkillError) as info:
        loads_skill(many, name="many.yaml")
    lines = problems_of(info.value)
    assert len(info.value.problems) > MAX_PROBLEMS + 20
    assert len(lines) == MAX_PROBLEMS + 1 and lines[-1].startswith("... and ") and lines[-1].endswith(
        " more (`motorik check` lists all)")
    assert lines[0].startswith("many.yaml:")
