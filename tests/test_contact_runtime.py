"""runtime: skills acting in a world — scene guards in the tick, pressing primitives, contact explosions."""
import numpy as np
import pytest

from motorik.robots import load_robot
from motorik.runtime.control.errors import RuntimeSetupError
from motorik.runtime.learning.world_runtime import WorldRuntime, WorldTickRecord, make_runtime
from motorik.runtime.loop.tick import Runtime
from motorik.tasks import SkillError, loads_skill

REST = "[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]"
# the sponge is held by the fingers, its face 7 mm beyond their tips (the robot's links collide
# with the table too); the touch goal puts that face 2 cm into the table
SCENE = """scene:
  objects:
    table: {shape: box, size: [0.7, 0.9, 0.05], position: [0.5, 0.0, 0.425], fixed: true, friction: 0.5}
    sponge: {shape: box, size: [0.09, 0.06, 0.03], mass: 0.05, attach: panda_hand, position: [0, 0, 0.105]}
    ball: {shape: sphere, radius: 0.03, mass: 0.1, position: [0.75, 0.3, 0.4801]}
  sensors:
    hand: {link: panda_hand}
"""


def press_skill(law="hybrid", target="8", extra=""):
    return f"""skill: press
robot: panda
{extra}{SCENE}primitives:
  touch: {{frame: panda_hand, discrete: {{goal: [0.40, 0.0, 0.55], duration: 1.5}}}}
  press:
    frame: panda_hand
    discrete: {{duration: 1.0}}
    force: {{law: {law}, sensor: hand, target: {target}}}
  posture: {{joints: [0, 1, 2, 3, 4, 5, 6], discrete: {{goal: {REST}}}, gains: {{kp: 25}}, priority: 1}}
automaton:
  modes:
    touch:
      active: [touch, posture]
      exits:
        - to: press
          when: "contact('hand', 'table')"
          reset: {{press: {{g: "pos('panda_hand')"}}}}
    press: {{active: [press, posture], final: true}}
"""


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def run_press(panda, text, ticks=3500):
    skill = loads_skill(text, "<press>")
    records, events = [], []
    rt = WorldRuntime(skill, panda, on_record=records.append, on_event=lambda t, k, m: events.append((t, k, m)))
    forces = []
    for _ in range(ticks):
        r = rt.tick()
        if r.label == "press":
            forces.append(rt.sim.sensors["hand"].true_wrench[2])
    return rt, records, events, np.array(forces)


@pytest.mark.parametrize("law,tol", [("hybrid", 0.005), ("impedance", 0.05)])
def test_a_pressing_primitive_exerts_its_target_on_the_table(panda, law, tol):
    """The guard contact('hand', 'table') fires in the tick (the sensor's group touches the
    table), the pressing primitive starts, and the table pushes back with the 8 N commanded:
    hybrid within 0.5 % (the measured-force loop), impedance within 5 % (its set-point is
    computed from the arm's apparent mass at the start)."""
    rt, records, events, F = run_press(panda, press_skill(law))
    assert not rt.fault and len(F) > 1500
    assert abs(F[-1000:].mean() - 8.0) < tol * 8.0
    assert F[-1000:].std() < 0.05
    assert isinstance(records[-1], WorldTickRecord) and records[-1].objects.shape == (3, 13)
    np.testing.assert_allclose(records[-1].objects[2, :3], [0.75, 0.3, 0.48], atol=1e-3)  # the ball rests on the table


def test_the_force_target_may_be_a_learnable(panda):
    text = press_skill(target="push").replace("primitives:", "learnable:\n  push: {init: 5.0, low: 0.0, high: 20.0}\nprimitives:")
    skill = loads_skill(text, "<press>")
    skill.set_parameter("push", 12.0)
    rt = WorldRuntime(skill, panda, on_record=None)
    F = []
    for _ in range(3500):
        r = rt.tick()
        if r.label == "press":
            F.append(rt.sim.sensors["hand"].true_wrench[2])
    assert abs(np.mean(F[-1000:]) - 12.0) < 0.06


def test_a_contact_explosion_is_a_fault_and_the_robot_holds(panda):
    """A NaN in an object's state (what an exploding contact leaves): the object is taken out,
    a fault event names it, the robot goes to the safe hold and stays finite; a reset puts the
    object back and the skill runs again."""
    skill = loads_skill(press_skill(), "<press>")
    events = []
    rt = WorldRuntime(skill, panda, on_record=None, on_event=lambda t, k, m: events.append((k, m)))
    for _ in range(200):
        rt.tick()
    rt.sim.objects["ball"].skeleton.setVelocities(np.array([0, 0, 0, np.nan, 0, 0]))
    r = rt.tick()
    assert r.label == "safe_hold" and "non-finite object state (ball)" in r.fault
    assert any(k == "fault" and "contact explosion" in m for k, m in events)
    for _ in range(300):
        r = rt.tick()
    assert r.label == "safe_hold" and np.isfinite(r.q).all() and np.isfinite(r.u).all()
    assert rt.sim.objects_finite()
    rt.reset()
    r = rt.tick()
    assert not r.fault and r.label == "touch"
    np.testing.assert_allclose(rt.sim.object_position("ball"), [0.75, 0.3, 0.4801], atol=1e-3)


def test_a_hot_swap_into_another_scene_is_refused(panda):
    skill = loads_skill(press_skill(), "<press>")
    rt = WorldRuntime(skill, panda, on_record=None)
    other = loads_skill(press_skill().replace("mass: 0.1,", "mass: 0.2,"), "<other>")
    with pytest.raises(RuntimeSetupError, match="its scene differs"):
        rt.swap(other)
    rt.swap(loads_skill(press_skill(), "<same>"))  # the same world: fine


def test_make_runtime_picks_the_world_only_for_skills_with_one(panda):
    assert isinstance(make_runtime(loads_skill(press_skill(), "<press>"), panda), WorldRuntime)
    plain = loads_skill(f"""skill: r
robot: panda
primitives:
  hold: {{joints: [0, 1, 2, 3, 4, 5, 6], discrete: {{goal: {REST}}}}}
automaton:
  modes:
    hold: {{active: [hold], final: true}}
""", "<plain>")
    rt = make_runtime(plain, panda)
    assert type(rt) is Runtime


@pytest.mark.parametrize("change,message", [
    (("sensor: hand", "sensor: hnd"), "unknown sensor 'hnd' (did you mean 'hand'?)"),
    (("law: hybrid", "law: hybird"), "unknown law 'hybird' (did you mean 'hybrid'?)"),
    (("target: 8", "target: -3"), "'target' must be a force in [0, 1000] N (limit tasks.value_limits.FORCE_MAX = 1000) or a learnable's name"),
    (("target: 8", "target: pushh"), "'target' names no learnable parameter 'pushh'"),
    (("frame: panda_hand\n    discrete: {duration: 1.0}", "joints: [0, 1, 2]\n    discrete: {duration: 1.0}"),
     "only a frame-position primitive"),
])
def test_broken_force_blocks_are_located(change, message):
    text = press_skill().replace(*change)
    with pytest.raises(SkillError) as info:
        loads_skill(text, "<press>")
    assert message in str(info.value)
    assert str(info.value).startswith("<press>:")


def test_a_force_block_needs_a_scene():
    text = press_skill().replace(SCENE, "").replace("contact('hand', 'table')", "t > 1")
    with pytest.raises(SkillError, match="needs a world with a force sensor"):
        loads_skill(text, "<press>")


def test_a_run_logs_the_world_for_a_3d_panel(tmp_path):
    """motorik run of a skill with a scene: the MCAP log has the objects' frames on tf (the
    ball where it rests) and a foxglove.SceneUpdate with one entity per object."""
    import json

    from motorik.runtime.io.log.mcap_log import read_messages
    from motorik.runtime.service.run_session import run_skill_file

    path = tmp_path / "press.yaml"
    path.write_text(press_skill())
    log = tmp_path / "run.mcap"
    summary = run_skill_file(str(path), fast=True, duration=0.3, log_path=str(log), plot_path=None, bus=False,
                             progress=False)
    assert not summary.fault
    frames, scenes = {}, []
    for m in read_messages(str(log)):
        if m.topic.endswith("/tf"):
            for tr in json.loads(m.data)["transforms"]:
                frames[tr["child_frame_id"]] = tr["translation"]
        elif m.topic.endswith("/scene"):
            scenes.append(json.loads(m.data))
    assert {"table", "sponge", "ball", "panda_hand"} <= set(frames)
    np.testing.assert_allclose([frames["ball"][k] for k in "xyz"], [0.75, 0.3, 0.48], atol=1e-3)
    entities = {e["id"]: e for e in scenes[0]["entities"]}
    assert set(entities) == {"table", "sponge", "ball"}
    assert entities["ball"]["spheres"][0]["size"]["x"] == pytest.approx(0.06)
    assert entities["table"]["cubes"][0]["size"] == {"x": 0.7, "y": 0.9, "z": 0.05}


def test_a_push_superimposes_its_force_on_the_stroke(panda):
    """law: push — a stroke that ends 1 cm inside the table presses with what its attractor
    gives (~4.8 N, target 0); with a target of 6 N superimposed, the loop on the measured force
    makes the contact force 6 N whatever the stroke contributes."""
    text = press_skill("push", "6").replace('reset: {press: {g: "pos(\'panda_hand\')"}}',
                                            'reset: {press: {g: "pos(\'panda_hand\') - [0, 0, 0.01]"}}')
    _, _, _, F6 = run_press(panda, text)
    _, _, _, F0 = run_press(panda, text.replace("target: 6", "target: 0"))
    assert abs(F6[-500:].mean() - 6.0) < 0.05
    assert abs(F0[-500:].mean() - 6.0) > 1.0 and F0[-500:].mean() > 1.0  # the stroke alone presses, but not 6 N
