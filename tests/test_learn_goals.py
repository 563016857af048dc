"""`motorik learn` learns what the skill asks (issue 23, items 2 and 4).

The pour skill: the Panda holds its hand in place (a position primitive) while an orientation
primitive tilts it 2 rad about the world x axis; at a learnable phase of the tilt it turns back.
The default reward used to score pose goals by their position only and orientation primitives
not at all, so learning "improved" the return by turning back early: the tilt then reached
only part of its 2 rad while the goal term stayed ~1e-13 (the hold's). Now the goal terms
cover joints, positions, orientations (the goal chart's angle) and poses, at the closest
approach and at the end of the episode, and:

- turning back at phase 0.78 scores worse than at 1.0 (it scored better with position-only
  goals, recomputed here from the same episodes);
- learning the switch never lowers the goal accuracy the reward reports (the tilt's closest
  angle and the final orientation error), and ``--explain`` prints every term;
- the learned YAML of a skill whose tilt is a ``file:`` primitive runs where it is written:
  ``motorik check`` on it exits 0 (it said "primitive file ... not found" before).
"""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from motorik.primitives import DiscreteDMP, save_primitive
from motorik.primitives.rotations import matrix_from_rotvec, rotvec_from_matrix
from motorik.robots import load_robot
from motorik.runtime.cli import main
from motorik.runtime.learning.skill_episodes import SkillRollout
from motorik.tasks import load_skill, loads_skill, relocated_skill_source

MAX_T = 4.0


def _vec(v) -> str:
    return "[" + ", ".join(f"{x:.9f}" for x in v) + "]"


@pytest.fixture(scope="module")
def pour_goals():
    robot = load_robot("panda")
    m = robot.model
    q0 = np.asarray(m.q_rest, float)
    m.compute(q0, np.zeros_like(q0))
    R0 = m.rotation("panda_hand").copy()
    poured = rotvec_from_matrix(matrix_from_rotvec(np.array([2.0, 0.0, 0.0])) @ R0)  # 2 rad about the world x axis
    return m.position("panda_hand").copy(), rotvec_from_matrix(R0), poured


def pour_text(pour_goals, tilt_file=None) -> str:
    place, up, poured = pour_goals
    tilt = ("{frame: panda_hand, position: false, orientation: true, discrete: {goal: poured, duration: 1.0}, "
            "gains: {kp: 150}}") if tilt_file is None else (
        f"{{frame: panda_hand, position: false, orientation: true, file: {tilt_file}, goal: poured, gains: {{kp: 150}}}}")
    return f"""# pour: hold the hand in place, tilt it 2 rad, tilt it back
skill: pour
robot: panda
constants:
  place: {_vec(place)}
  up: {_vec(up)}
  poured: {_vec(poured)}
learnable:
  switch: {{init: 1.0, low: 0.5, high: 1.0}}   # phase of the tilt at which it turns back
primitives:
  hold: {{frame: panda_hand, discrete: {{goal: place, duration: 0.5}}, gains: {{kp: 150}}}}
  tilt: {tilt}
  back: {{frame: panda_hand, position: false, orientation: true, discrete: {{goal: up, duration: 1.0}}, gains: {{kp: 150}}}}
automaton:
  start: pour
  modes:
    pour:
      active: [hold, tilt]
      exits: [{{to: return, when: {{phase: {{tilt: switch}}}}}}]
    return:
      active: [hold, back]
      final: true
"""


@pytest.fixture(scope="module")
def pour_file(tmp_path_factory, pour_goals):
    p = tmp_path_factory.mktemp("pour") / "pour.yaml"
    p.write_text(pour_text(pour_goals))
    return p


def test_turning_back_early_costs_the_tilt_its_goal(pour_file):
    ro = SkillRollout(pour_file, max_duration=MAX_T)
    full, early = ro.run([1.0]), ro.run([0.78])
    assert full.done and early.done and early.t_done < full.t_done - 0.15
    # the orientation primitives are scored by the angle to their goal (tilt: 2 rad less what it reached)
    assert set(full.goals) == {"hold", "tilt", "back"}
    assert set(full.goals["tilt"]) == {"angle"} and set(full.goals["hold"]) == {"distance"}
    assert full.goals["tilt"]["angle"] < 0.06 and early.goals["tilt"]["angle"] > 0.1
    assert early.via["tilt"] == pytest.approx(early.goals["tilt"]["angle"] ** 2, rel=1e-12)
    assert early.ret < full.ret - 5.0
    # with position-only goals (the reward before) the early switch scored better: the reason it was learned
    rw = ro.reward

    def position_only(r):
        return -(rw.w_time * r.t_done + rw.w_via * r.via["hold"] + rw.w_error * r.error_sq + rw.w_acc * r.acc_sq)
    assert position_only(early) > position_only(full)
    # the end term: the primitives active at the last tick, back's angle and hold's distance
    assert set(full.end) == {"hold", "back"}
    assert full.end_sq == pytest.approx(sum(v * v for p in full.end.values() for v in p.values()), rel=1e-12)


def test_explain_prints_every_term_without_learning(pour_file, capsys):
    assert main(["learn", str(pour_file), "--explain", "--max-duration", str(MAX_T)]) == 0
    out = capsys.readouterr().out
    for text in ("w_via", "w_end", "w_error", "w_acc", "w_time", "tilt: panda_hand orientation: θ² [rad²]",
                 "hold: panda_hand position: |x - g|² [m²]", "initial episode (switch=1)", "goal of tilt: closest angle"):
        assert text in out, text
    assert main(["learn", str(pour_file)]) == 2  # learning needs --out


@pytest.fixture(scope="module")
def learned(tmp_path_factory, pour_goals):
    """`motorik learn` of the pour skill whose tilt is a file: primitive, written to another folder."""
    src = tmp_path_factory.mktemp("pour_src")
    (src / "prims").mkdir()
    save_primitive(src / "prims" / "tilt.json", DiscreteDMP(3, 10, tau=1.0))
    skill = src / "pour.yaml"
    skill.write_text(pour_text(pour_goals, tilt_file="prims/tilt.json"))
    out = tmp_path_factory.mktemp("runs") / "learn_pour"
    code = main(["learn", str(skill), "--algo", "power", "--iterations", "3", "--rollouts", "4", "--sigma", "0.3",
                 "--seed", "1", "--max-duration", str(MAX_T), "--out", str(out), "--quiet"])
    assert code == 0
    return out, json.loads((out / "result.json").read_text())


def test_learning_never_lowers_the_goal_accuracy(learned):
    _, res = learned
    first, last = res["initial_terms"], res["learned_terms"]
    assert res["learned"][0] > 0.95  # it does not turn back early (0.5-0.8 with position-only goals)
    assert last["return"] >= first["return"]
    # the tilt's closest approach and the final orientation error: never worse than where it started
    assert last["goals"]["tilt"]["angle"] <= first["goals"]["tilt"]["angle"] + 1e-4
    assert last["end"]["back"]["angle"] <= first["end"]["back"]["angle"] + 1e-4
    assert last["via_sq"] <= first["via_sq"] + 1e-6 and last["end_sq"] <= first["end_sq"] + 1e-6


def test_the_learned_skill_runs_where_it_is_written(learned, capsys):
    out, res = learned
    path = out / "pour.learned.yaml"
    assert "file: ../../" in path.read_text()  # named from --out, the source's folder untouched
    capsys.readouterr()
    assert main(["check", str(path)]) == 0, capsys.readouterr()
    sk = load_skill(path)
    assert sk.parameters["switch"] == pytest.approx(res["learned"][0], abs=0)
    assert sk.primitives["tilt"].dmp.tau == 1.0


def test_relocated_source_names_the_same_files(tmp_path):
    src, dst = tmp_path / "a" / "skills", tmp_path / "b" / "out"
    (src / "prims").mkdir(parents=True)
    dst.mkdir(parents=True)
    text = """skill: s   # a comment that stays
robot: panda
primitives:
  p: {joints: [0], file: prims/p.json}
  q:
    joints: [1]
    file: "prims/q.json"      # quoted
  r: {joints: [2], file: /abs/r.json}
  w:
    joints: [3]
    rhythmic: {shape: {demo: wave.csv}}
scene: {objects: {bowl: {file: meshes/bowl.stl, mass: 0.3}}}
"""
    out = relocated_skill_source(text, str(src), str(dst))
    assert "file: ../../a/skills/prims/p.json}" in out
    assert 'file: ../../a/skills/prims/q.json      # quoted' in out
    assert "file: /abs/r.json" in out and "demo: ../../a/skills/wave.csv" in out
    assert "file: ../../a/skills/meshes/bowl.stl" in out and "# a comment that stays" in out
    for a, b in ((src / "prims" / "p.json", "../../a/skills/prims/p.json"),):
        assert os.path.normpath(dst / b) == os.path.normpath(a)
    # a skill that names no files is unchanged
    plain = "skill: s\nrobot: panda\nprimitives:\n  p: {joints: [0], discrete: {goal: [0.1]}}\n"
    assert relocated_skill_source(plain, str(src), str(dst)) == plain


def test_a_pose_goal_counts_its_position_and_its_angle(pour_goals):
    """A pose primitive's goal term is |x - g_x|² + θ²: its parts are reported, and sum to it."""
    place, up, poured = pour_goals
    text = f"""
skill: tip
robot: panda
primitives:
  tip: {{frame: panda_hand, orientation: true, discrete: {{goal: {_vec(list(place + [0.05, 0, 0]) + list(poured))},
        duration: 0.3, n_basis: 3}}, gains: {{kp: 150}}}}
automaton:
  modes:
    tip: {{active: [tip], final: true}}
"""
    ro = SkillRollout(loads_skill(text), primitives=["tip"], max_duration=0.3)
    r = ro.run(ro.theta0)  # cut off at 0.3 s: still short of its goal in both parts
    assert not r.done
    parts = r.goals["tip"]
    assert set(parts) == {"distance", "angle"} and parts["distance"] > 1e-3 and parts["angle"] > 0.05
    assert r.via["tip"] == pytest.approx(parts["distance"] ** 2 + parts["angle"] ** 2, rel=1e-12)
    assert r.via["tip"] <= r.end_via["tip"] * (1 + 1e-12)  # the closest approach is never beyond the end
