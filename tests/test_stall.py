"""A stall is an outcome (issue 23, item 3): ``stalled``, the companion of ``reached``, in
guards and ``done_when``; the runtime's ``stalled`` event; and a `motorik run` that reaches no
final state within its cap says ``not done`` and exits 4.

The skills are the ones a user wrote: a push of a box along a table that friction holds short
of its goal (DART contact, a real MCAP log), and a planar arm told to turn a joint past its
URDF limit (the runtime keeps the limit, so the goal is never reached).
"""
import json
import os
import subprocess
import sys
import textwrap

import pytest

from motorik.robots import load_robot
from motorik.runtime.io.log.mcap_log import read_messages
from motorik.runtime.learning.world_runtime import make_runtime
from motorik.runtime.loop.config import RuntimeConfig
from motorik.tasks import SkillError, loads_skill
from motorik.tasks.criteria import STALL_TIME

ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}

PUSH_BOX = """\
# a user's skill: push a box 10 cm along a table with a finger on the hand, then stop
skill: push_box
robot: panda
constants:
  rest: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
scene:
  objects:
    table: {shape: box, size: [0.7, 0.9, 0.05], position: [0.5, 0.0, 0.425], fixed: true, friction: 0.9}
    box: {shape: box, size: [0.08, 0.08, 0.08], mass: 1.5, position: [0.55, 0.0, 0.4901], friction: 0.9}
    finger: {shape: capsule, radius: 0.012, length: 0.06, mass: 0.05, attach: panda_hand,
             position: [0.05, 0.0, 0.06], rpy: [0.0, 1.5708, 0.0], friction: 0.5}
primitives:
  approach:
    frame: panda_hand
    discrete: {duration: 1.5}
    gains: {kp: 200, kd: 28}
    done_when: {reached: true}
  push:
    frame: panda_hand
    discrete: {duration: 1.5}
    gains: {kp: 60}
    done_when: {reached: true}
  posture:
    joints: [0, 1, 2, 3, 4, 5, 6]
    discrete: {goal: rest, duration: 1.0}
    gains: {kp: 25}
    priority: 1
automaton:
  modes:
    approach:
      active: [approach, posture]
      reset: {approach: {g: "pos('box') + [-0.147, 0, 0.09]"}}
      exits:
        - to: push
          when: {done: approach}
          reset: {push: {g: "pos('panda_hand') + [0.10, 0, 0]"}}
    push:
      active: [push, posture]
      final: true
"""

# the same push, told what to do when it stalls
PUSH_OR_GIVE_UP = PUSH_BOX.replace("skill: push_box", "skill: push_or_give_up").replace(
    """    push:
      active: [push, posture]
      final: true
""", """    push:
      active: [push, posture]
      exits:
        - to: give_up
          when: {stalled: push}
    give_up:
      final: true
""")

# a planar arm asked to turn its elbow past the URDF's 3.1 rad
PAST_THE_LIMIT = """\
skill: past_the_limit
robot: planar2
primitives:
  turn:
    joints: [1]
    discrete: {goal: [3.3], duration: 1.0}
    done_when: {reached: true}
automaton:
  modes:
    turn:
      active: [turn]
      exits:
        - {to: stuck, when: {stalled: {turn: {time: 0.3}}}}
    stuck: {final: true}
"""


def _run(text, seconds, tmp_path=None, name="skill.yaml"):
    skill = loads_skill(text, name=name)
    robot = load_robot(skill.robot)
    events = []
    rt = make_runtime(skill, robot, config=RuntimeConfig(realtime=False), on_record=lambda r: None,
                      on_event=lambda t, kind, message: events.append((t, kind, message)))
    rt.run(seconds)
    return rt, events


# -- the criterion -------------------------------------------------------------------------
@pytest.mark.parametrize("criterion, self_prim, text", [
    ("{stalled: true}", "reach",
     "since_progress('reach') >= 1.0 and speed('reach') < 0.01 and not goal_dist('reach') < 0.001"),
    ("{stalled: true}", "pose", "since_progress('pose') >= 1.0 and speed('pose') < 0.01 and "
                                "not (goal_dist('pose') < 0.001 and goal_angle('pose') < 0.005)"),
    ("{stalled: {time: 0.3, tol: 0.01}}", "posture",
     "since_progress('posture') >= 0.3 and speed('posture') < 0.05 and not goal_dist('posture') < 0.01"),
    ("{stalled: [reach, posture]}", None,
     "(since_progress('reach') >= 1.0 and speed('reach') < 0.01 and not goal_dist('reach') < 0.001) and "
     "(since_progress('posture') >= 1.0 and speed('posture') < 0.05 and not goal_dist('posture') < 0.005)"),
])
def test_stalled_is_no_progress_at_low_speed_short_of_the_goal(criterion, self_prim, text):
    from motorik.tasks.criteria import criteria_text
    from motorik.tasks.yamlsrc import parse_yaml

    node = parse_yaml(f"c: {criterion}\n", "c.yaml").v["c"]
    spaces = {"reach": "position", "pose": "pose", "posture": "joints"}
    assert criteria_text(node, self_prim, [], spaces) == text
    assert STALL_TIME == 1.0


def test_a_misspelt_stall_option_is_located_with_the_nearest_name():
    text = PAST_THE_LIMIT.replace("{time: 0.3}", "{tmie: 0.3}")
    with pytest.raises(SkillError) as info:
        loads_skill(text, name="limit.yaml")
    assert str(info.value).startswith("limit.yaml:13:47: ")
    assert "stalled: unknown tolerance 'tmie' (did you mean 'time'?)" in str(info.value)


# -- the runtime ---------------------------------------------------------------------------
def test_a_joint_held_at_its_limit_stalls_and_the_guard_takes_the_way_out():
    rt, events = _run(PAST_THE_LIMIT, 5.0)
    assert rt.skill_done and rt.label == "stuck"
    stalls = [m for _, kind, m in events if kind == "stalled"]
    assert len(stalls) == 0  # the guard's 0.3 s came before the default 1 s: left before the event
    (switch,) = [m for _, kind, m in events if kind == "transition" and m.startswith("turn->stuck")]
    assert "since_progress('turn') >= 0.3" in switch
    t_switch = float(switch.split("t=")[1].split(" s")[0])
    assert 0.8 < t_switch < 3.0  # after the 1 s movement has run into the limit, not at its start


def test_the_runtime_reports_a_stall_once_as_an_event():
    rt, events = _run(PAST_THE_LIMIT.replace("{time: 0.3}", "{time: 3.0}"), 6.0)
    stalls = [(t, m) for t, kind, m in events if kind == "stalled"]
    assert len(stalls) == 1, events
    t, message = stalls[0]
    assert message.startswith("turn stalled 0.2") and "rad short of its goal" in message and "no progress for 1.00 s" in message
    assert rt.label == "stuck"  # 3 s later the skill's own guard


def test_an_overshoot_that_comes_back_is_progress_not_a_stall():
    # tball's swing passes its goal, swings 17 mrad past it and comes back: arrival, no stall
    # (progress counted against the best distance ever would report a stall at t = 5.7 s)
    rt, events = _run(open(os.path.join(os.path.dirname(__file__), "..", "skills", "tball.yaml")).read(), 7.0,
                      name=os.path.join(os.path.dirname(__file__), "..", "skills", "tball.yaml"))
    assert rt.skill_done
    assert [m for _, kind, m in events if kind == "stalled"] == []


def test_a_push_that_friction_holds_short_gives_up_through_its_stall_guard():
    rt, events = _run(PUSH_OR_GIVE_UP, 10.0)
    assert rt.skill_done and rt.label == "give_up"
    (stall,) = [m for _, kind, m in events if kind == "stalled"]
    assert stall.startswith("push stalled ") and "mm short of its goal" in stall
    short = float(stall.split("push stalled ")[1].split(" mm")[0])
    assert 1.0 < short < 100.0  # a push of 10 cm held short by the box's friction


# -- motorik run: not done -----------------------------------------------------------------
def test_run_at_its_cap_without_a_final_state_says_not_done_and_exits_4(tmp_path):
    path = tmp_path / "push_box.yaml"
    path.write_text(PUSH_BOX)
    log = tmp_path / "push.mcap"
    proc = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", "run", str(path), "--fast", "--no-bus",
                           "--no-plot", "--log", str(log), "--max-duration", "9"],
                          capture_output=True, text=True, timeout=300, env=ENV)
    assert proc.returncode == 4, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    final = [ln for ln in proc.stdout.splitlines() if ln.startswith("final state: ")]
    assert final and final[0].startswith("final state: push; not done: no final state within the 9 s cap"), proc.stdout
    assert "last stall: push stalled" in final[0]
    events = [json.loads(m.data) for m in read_messages(str(log)) if m.topic.endswith("/events")]
    stalls = [e for e in events if e["kind"] == "stalled"]
    assert len(stalls) == 1 and stalls[0]["message"].startswith("push stalled ")
    assert 2.0 < stalls[0]["t"] < 9.0


def test_a_run_for_a_duration_is_not_a_failure_when_it_does_not_finish(tmp_path):
    path = tmp_path / "limit.yaml"
    path.write_text(PAST_THE_LIMIT.replace("{time: 0.3}", "{time: 30}"))
    args = [sys.executable, "-m", "motorik.runtime.cli", "run", str(path), "--fast", "--no-bus", "--no-log"]
    capped = subprocess.run(args + ["--max-duration", "2"], capture_output=True, text=True, timeout=120, env=ENV)
    assert capped.returncode == 4 and "not done: no final state within the 2 s cap" in capped.stdout, capped
    quiet = subprocess.run(args + ["--max-duration", "2", "--quiet"], capture_output=True, text=True, timeout=120, env=ENV)
    assert quiet.returncode == 4 and quiet.stdout == "" and quiet.stderr.startswith("motorik run: not done: "), quiet
    asked = subprocess.run(args + ["--duration", "2"], capture_output=True, text=True, timeout=120, env=ENV)
    assert asked.returncode == 0 and "not done" not in asked.stdout, asked


def test_the_exit_statuses_are_in_every_help():
    for argv in (["--help"], ["run", "--help"], ["check", "--help"]):
        out = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", *argv], capture_output=True, text=True,
                             timeout=60, env=ENV).stdout
        assert "exit status:" in out and "\n  4    run: not done" in out and "\n  2    bad input" in out, argv
