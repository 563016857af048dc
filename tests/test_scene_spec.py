"""tasks/: the ``scene:`` section and the guard terms over the world; runtime: building it with located errors."""
import os
import textwrap

import numpy as np
import pytest

from motorik.robots import load_robot
from motorik.runtime.control.scene_binding import PENETRATION_TOLERANCE, SceneReadout, build_world, robot_scene
from motorik.tasks import Loc, SkillError, Snapshot, check, load_skill, loads_skill

HEAD = """skill: s
robot: panda
"""
TAIL = """primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.3]}}
automaton:
  modes:
    a:
      active: [reach]
      exits:
        - {to: b, when: "GUARD"}
    b: {active: [reach], final: true}
"""
SCENE = """scene:
  objects:
    ground: {shape: plane}
    table: {shape: box, size: [0.6, 0.8, 0.04], position: [0.6, 0.0, 0.18], fixed: true, friction: 0.7}
    ball: {shape: sphere, radius: 0.03, mass: 0.1, position: [0.6, 0.0, 0.2301], restitution: 0.5}
    sponge: {shape: box, size: [0.1, 0.06, 0.03], mass: 0.1, attach: panda_hand, position: [0, 0, 0.03]}
  sensors:
    hand: {link: panda_hand, noise_force: 0.1, seed: 3}
"""


def skill_text(scene=SCENE, guard="t > 1"):
    return HEAD + scene + TAIL.replace("GUARD", guard)


def load(text, tmp_path, name="s.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return load_skill(str(path))


def error_at(text, tmp_path, name="s.yaml"):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(SkillError) as info:
        load_skill(str(path))
    return info.value, str(path)


def test_scene_parses_into_plain_data(tmp_path):
    skill = load(skill_text(), tmp_path)
    scene = skill.scene
    assert [o.name for o in scene.objects] == ["ground", "table", "ball", "sponge"]
    ground, table, ball, sponge = scene.objects
    assert ground.shape == "plane" and ground.fixed and not ground.moves
    assert table.size == (0.6, 0.8, 0.04) and table.fixed and table.friction == 0.7
    assert ball.size == (0.03,) and ball.mass == 0.1 and ball.restitution == 0.5 and ball.moves
    assert ball.friction == 1.0 and ball.rpy == (0.0, 0.0, 0.0)  # defaults
    assert sponge.attach == "panda_hand" and not sponge.moves
    (hand,) = scene.sensors
    assert (hand.link, hand.noise_force, hand.noise_torque, hand.seed) == ("panda_hand", 0.1, 0.0, 3)
    assert scene.names == {"ground": "object", "table": "object", "ball": "object", "sponge": "object", "hand": "sensor"}
    assert ball.loc.line == 7 and ball.locs["mass"].line == 7


def test_a_scene_file_is_read_relative_to_the_skill_and_its_errors_point_into_it(tmp_path):
    (tmp_path / "scenes").mkdir()
    (tmp_path / "scenes" / "w.yaml").write_text("objects:\n  ground: {shape: plane}\n  ball: {shape: sphere, radius: 0.1, mass: 1}\n")
    skill = load(skill_text(scene="scene: scenes/w.yaml\n"), tmp_path)
    assert [o.name for o in skill.scene.objects] == ["ground", "ball"]
    assert skill.scene.file.endswith(os.path.join("scenes", "w.yaml"))
    (tmp_path / "scenes" / "bad.yaml").write_text("objects:\n  ball: {shape: sphere, radius: 0.1, mass: -2}\n")
    exc, _ = error_at(skill_text(scene="scene: scenes/bad.yaml\n"), tmp_path)
    assert str(exc).startswith(f"{tmp_path / 'scenes' / 'bad.yaml'}:2:44: ") and "mass must be a number in [0, 10000] kg" in str(exc)
    exc, path = error_at(skill_text(scene="scene: scenes/none.yaml\n"), tmp_path)
    assert str(exc).startswith(f"{path}:3:8: scene file 'scenes/none.yaml' not found (looked in {tmp_path})")


def where(text, marker):
    """1-based (line, col) of the first occurrence of ``marker`` in ``text``."""
    i = text.index(marker)
    return text.count("\n", 0, i) + 1, i - text.rfind("\n", 0, i)


OBJ = "scene:\n  objects:\n    b: "
# (scene block, the text the first error points at, message)
BROKEN = [
    (OBJ + "{shape: cone, radius: 1}\n", "cone", "unknown shape 'cone'"),
    (OBJ + "{shape: box, size: [1, 1, 1], mass: -1}\n", "-1", "mass must be a number in [0, 10000] kg"),
    (OBJ + "{shape: box, size: [1, 1, 1]}\n", "b: {", "missing 'mass' [kg]"),
    (OBJ + "{shape: box, size: [1, 1, 1], mass: 0}\n", "0}", "mass must be > 0 kg for an object that moves"),
    (OBJ + "{shape: box, radius: 1, mass: 1}\n", "radius", "a box takes no 'radius'"),
    (OBJ + "{shape: box, mass: 1}\n", "b: {", "a box needs 'size'"),
    (OBJ + "{shape: box, size: [1, 1], mass: 1}\n", "[1, 1]", "size (x, y, z) [m] must be a list of 3 numbers"),
    (OBJ + "{shape: sphere, radius: -0.1, mass: 1}\n", "-0.1", "radius [m] must be a positive number"),
    (OBJ + "{shape: sphere, radius: 0.1, mass: 1, restitution: 1.5}\n", "1.5", "restitution must be a number in [0, 1]"),
    (OBJ + "{shape: sphere, radius: 0.1, mass: 1, friction: -1}\n", "-1}", "friction must be a number >= 0"),
    (OBJ + "{shape: sphere, radius: 0.1, masss: 1}\n", "masss", "unknown key 'masss' (did you mean 'mass'?)"),
    (OBJ + "{file: table.urdf, fixed: true}\n", "table.urdf", "file 'table.urdf' not found"),
    (OBJ + "{file: table.xyz, fixed: true}\n", "table.xyz", "cannot tell the kind of file 'table.xyz'"),
    (OBJ + "{shape: plane, fixed: false}\n", "false", "a plane cannot move"),
    (OBJ + "{shape: sphere, radius: 1, attach: panda_hand, fixed: true}\n", "panda_hand", "cannot also be fixed"),
    (OBJ + "{shape: sphere, radius: 0.1, mass: 1}\n  sensors:\n    b: {link: panda_hand}\n", "b: {link",
     "scene name 'b' used twice"),
    ("scene:\n  sensors:\n    w: {noise_force: 1}\n", "{noise_force", "missing required key 'link'"),
    ("scene:\n  objects: {}\n", "objects", "declares no objects and no sensors"),
    (OBJ + "{shape: sphere, radius: 0.1, mass: 1, position: [0, 0]}\n", "[0, 0]", "'position' must be a list of 3 numbers"),
]


@pytest.mark.parametrize("scene,marker,message", BROKEN, ids=[b[2][:30] for b in BROKEN])
def test_broken_scenes_give_located_errors(tmp_path, scene, marker, message):
    text = skill_text(scene=scene)
    line, col = where(text, marker)
    exc, path = error_at(text, tmp_path)
    assert str(exc).startswith(f"{path}:{line}:{col}: "), str(exc)
    assert message in str(exc)
    assert any(p.loc == Loc(path, line, col) and message in p.message for p in check(path) if p.severity == "error")


GUARDS_BROKEN = [
    ("contact('sponge', 'tabel')", "unknown object or sensor 'tabel' (did you mean 'table'?)"),
    ("force('nothing')[2] > 5", "unknown sensor or object 'nothing'"),
    ("contact('ball', 'ball')", "an object does not touch itself"),
    ("force('hand') > 5", "a comparison needs a number, got a vector"),
    ("contact(ball)", "contact() expects a scene object or a scene sensor as a quoted name"),
]


@pytest.mark.parametrize("guard,message", GUARDS_BROKEN)
def test_guards_naming_what_the_scene_lacks_are_located_errors(tmp_path, guard, message):
    exc, path = error_at(skill_text(guard=guard), tmp_path)
    assert str(exc).startswith(f"{path}:18:"), str(exc)
    assert message in str(exc)


def test_world_terms_need_a_scene(tmp_path):
    exc, path = error_at(skill_text(scene="", guard="contact('ball')"), tmp_path)
    assert "contact() needs a world: the skill declares no 'scene:'" in str(exc)


def test_world_guards_evaluate_on_the_snapshot(tmp_path):
    skill = load(skill_text(guard="contact('table', 'sponge') and force('hand')[2] > 5 and pos('ball')[2] > 0.2 "
                                  "and dist('panda_hand', 'ball') < 0.5 and norm(torque('ball')) < 1"), tmp_path)
    assert skill.objects_used == {"ball"} and skill.forces_used == {"hand", "ball"}
    assert skill.contacts_used == {"table", "sponge"} and skill.frames_used == {"panda_hand"}
    guard = skill.graph.modes["a"].exits[0].guard
    S = Snapshot(t=0.5, frames={"panda_hand": np.array([0.6, 0.0, 0.5])}, objects={"ball": np.array([0.6, 0.0, 0.23])},
                 contacts=frozenset({("sponge", "table"), "sponge", "table"}),
                 forces={"hand": np.array([0.0, 0.0, 6.0]), "ball": np.zeros(3)},
                 torques={"hand": np.zeros(3), "ball": np.zeros(3)})
    assert guard(S)
    for change in (dict(contacts=frozenset({("ball", "table")})), dict(forces={"hand": np.array([0, 0, 4.0]), "ball": np.zeros(3)}),
                   dict(objects={"ball": np.array([0.6, 0.0, 0.1])}), dict(frames={"panda_hand": np.array([2.0, 0, 0])})):
        S2 = Snapshot(**{**{k: getattr(S, k) for k in ("t", "frames", "objects", "contacts", "forces", "torques")}, **change})
        assert not guard(S2), change


def test_validate_against_the_robot_checks_tool_and_sensor_links(tmp_path):
    text = skill_text(scene=SCENE.replace("attach: panda_hand", "attach: panda_hnd").replace("link: panda_hand", "link: wrist"))
    skill = load(text, tmp_path)
    robot = load_robot("panda")
    with pytest.raises(SkillError) as info:
        skill.validate_against(robot.model.nv, robot.model.frame_names)
    problems = [str(p) for p in info.value.problems]
    assert any(":8:" in p and "no link 'panda_hnd' (did you mean 'panda_hand'?)" in p for p in problems), problems
    assert any(":10:" in p and "no link 'wrist'" in p for p in problems), problems


def test_build_world_makes_the_scene_and_the_readout_fills_the_snapshot(tmp_path):
    skill = load(skill_text(guard="contact('hand', 'table') or pos('ball')[2] < 0 or force('hand')[2] > 100"), tmp_path)
    robot = load_robot("panda")
    sim = build_world(robot, skill, 1e-3)
    assert sim.object_names == ["ground", "table", "ball", "sponge"] and list(sim.sensors) == ["hand"]
    objects, sensors = robot_scene(skill.scene)
    model = robot.tool_model(objects)
    for _ in range(200):
        q, qd = sim.state()
        model.compute(q, qd)
        sim.step(model.g - 2.0 * model.M @ qd)
    S = Snapshot()
    readout = SceneReadout(skill, sim)
    readout.fill(S)
    assert S.objects["ball"][2] == pytest.approx(0.23, abs=1e-3)  # resting on the table
    assert ("ball", "table") in S.contacts and "hand" not in S.contacts
    assert set(S.forces) == {"hand"} and abs(S.forces["hand"][2]) < 0.5  # only noise: the sponge is in the air


def test_build_world_locates_interpenetration_and_unreadable_files(tmp_path):
    robot = load_robot("panda")
    overlap = SCENE.replace("position: [0.6, 0.0, 0.2301]", "position: [0.6, 0.0, 0.21]")  # 2 cm into the table
    skill = load(skill_text(scene=overlap), tmp_path)
    with pytest.raises(SkillError) as info:
        build_world(robot, skill, 1e-3)
    text = str(info.value)
    assert text.startswith(f"{tmp_path / 's.yaml'}:7:5: scene objects 'ball' and 'table' interpenetrate by 20.0 mm")
    assert PENETRATION_TOLERANCE < 0.02
    (tmp_path / "junk.urdf").write_text("<robot name='x'><link name='a'><inertial><mass value='oops'/></inertial></link>")
    bad = "scene:\n  objects:\n    ground: {shape: plane}\n    junk: {file: junk.urdf, fixed: true}\n"
    skill = load(skill_text(scene=bad), tmp_path)
    with pytest.raises(SkillError) as info:
        build_world(robot, skill, 1e-3)
    line, col = where(skill_text(scene=bad), "junk.urdf")
    assert str(info.value).startswith(f"{tmp_path / 's.yaml'}:{line}:{col}: ") and "could not read urdf file" in str(info.value)


def test_a_skill_without_a_scene_is_unchanged(tmp_path):
    skill = load(skill_text(scene=""), tmp_path)
    assert skill.scene is None and skill.objects_used == frozenset()
    sim = build_world(load_robot("panda"), skill, 1e-3)
    assert sim.objects == {} and sim.contacts is None


def test_motorik_check_with_robot_builds_the_world(tmp_path, capsys):
    from motorik.runtime.cli import main

    overlap = SCENE.replace("position: [0.6, 0.0, 0.2301]", "position: [0.6, 0.0, 0.21]")
    path = tmp_path / "s.yaml"
    path.write_text(skill_text(scene=overlap))
    assert main(["check", "--no-robot", str(path)]) == 0  # without the robot: nothing wrong that the text shows
    capsys.readouterr()
    assert main(["check", str(path)]) == 1  # the robot (and its world) is checked by default
    out = capsys.readouterr().out
    assert f"{path}:7:5: error: scene objects 'ball' and 'table' interpenetrate by 20.0 mm" in out


LEARN_OK = """learning:
  reward: {kind: ball_distance, object: ball, direction: [0, 1], contacts: [[sponge, table]], contact_penalty: 1}
  weights: [reach]
  start: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
"""


def test_the_learning_block_parses_into_plain_data(tmp_path):
    skill = load(skill_text() + LEARN_OK, tmp_path)
    spec = skill.learning
    assert spec.reward == {"kind": "ball_distance", "object": "ball", "direction": (0.0, 1.0),
                           "contacts": (("sponge", "table"),), "contact_penalty": 1.0}
    assert spec.weights == ("reach",) and spec.start[3] == -2.356 and spec.max_duration == 5.0


@pytest.mark.parametrize("change,marker,message", [
    (("kind: ball_distance", "kind: ball_distanse"), "ball_distanse", "unknown kind 'ball_distanse' (did you mean 'ball_distance'?)"),
    (("object: ball", "object: bal"), "bal,", "'object' must be a scene object"),
    (("direction: [0, 1]", "directon: [0, 1]"), "directon", "takes no 'directon' (did you mean 'direction'?)"),
    (("[[sponge, table]]", "[[sponge, tabel]]"), "[sponge, tabel]", "names 'tabel', which the scene lacks"),
    (("weights: [reach]", "weights: [reech]"), "[reech]", "'weights' names no primitive 'reech' (did you mean 'reach'?)"),
    (("start: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]", "start: rest"), "rest\n", "'start' names no vector constant 'rest'"),
])
def test_a_broken_learning_block_is_located(tmp_path, change, marker, message):
    text = skill_text() + LEARN_OK.replace(*change)
    line, col = where(text, marker)
    exc, path = error_at(text, tmp_path)
    assert message in str(exc), str(exc)
    assert any(p.loc == Loc(path, line, col) and message in p.message for p in exc.problems), \
        [str(p) for p in exc.problems]
