"""What the torque limits can carry and press (issue 24 item 5): a tool the arm cannot hold is
refused at its line, one it can hold enters the controller's model, and `motorik check` warns
about a force target the torques cannot produce. Real DART worlds and Pinocchio models.
"""
import os

import numpy as np
import pytest

from motorik.errors import MotorikError
from motorik.robots import load_robot
from motorik.robots.payload import CARRY_FRACTION, check_payload
from motorik.runtime.learning.world_runtime import WorldRuntime
from motorik.tasks import SkillError, check, loads_skill

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")


def panda():
    return load_robot("panda")


HEAVY_TOOL = """
skill: heavy
robot: panda
scene:
  objects:
    anvil:
      shape: box
      size: [0.1, 0.1, 0.1]
      mass: {mass}
      attach: panda_hand
      position: [0.0, 0.0, 0.1]
primitives:
  hold:
    joints: [0, 1, 2, 3, 4, 5, 6]
    discrete: {{goal: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785], duration: 1.0}}
automaton:
  start: hold
  modes:
    hold: {{active: [hold], final: true}}
"""


@pytest.mark.parametrize("mass", ["100.0", "5000.0"])


def test_a_tool_the_arm_cannot_carry_is_refused_at_its_mass(panda, mass):
    """The tool enters the controller's model, and one whose gravity torque at the rest
    posture exceeds 90 % of a torque limit is refused: a located SkillError at its ``mass:``
    line naming the tool and the joint (not a run at 82 rad/s, not q̇ = 1e161 in the hold)."""
    skill = loads_skill(HEAVY_TOOL.format(mass=mass))
    with pytest.raises(SkillError) as exc:
        WorldRuntime(skill, panda)
    text = str(exc.value)
    assert "'anvil'" in text and "cannot carry" in text and "panda_joint" in text, text
    assert exc.value.problems[0].loc.line == 9, text  # the mass: line
    with pytest.raises(MotorikError):
        panda.tool_model(list(_objects(skill)))


def test_an_absurd_tool_mass_is_refused_by_the_format_at_its_mass():
    """1e12 kg (the issue's q̇ = 1e161 in the hold) never reaches the payload check: the loader
    refuses it at its ``mass:`` line, naming the format's bound."""
    with pytest.raises(SkillError) as exc:
        loads_skill(HEAVY_TOOL.format(mass="1.0e+12"))
    assert exc.value.problems[0].loc.line == 9 and "OBJECT_MASS_MAX" in str(exc.value), str(exc.value)


def _objects(skill):
    from motorik.runtime.control.scene_binding import robot_scene

    return robot_scene(skill.scene)[0]


def test_a_tool_it_can_carry_enters_the_model(panda):
    """A 2 kg tool passes, and the controller's model then holds it exactly as DART does:
    its gravity torque equals DART's at the rest posture (closed-form agreement of the two
    engines, scaled to the torque's magnitude)."""
    skill = loads_skill(HEAVY_TOOL.format(mass="2.0"))
    rt = WorldRuntime(skill, panda)
    q = panda.model.q_rest
    rt.sim.set_state(q)
    g_model = rt.model.gravity(q)
    g_dart = rt.sim.nonlinear_effects()
    scale = np.abs(g_model).max()
    np.testing.assert_allclose(g_model, g_dart, atol=1e-9 * scale)
    assert np.abs(g_model - panda.model.gravity(q)).max() > 1.0  # the tool is in it
    # the refusal threshold is what check_payload says: the limit fraction, not zero margin
    assert 0 < CARRY_FRACTION < 1
    check_payload(panda.model, _objects(skill))


def _robot_problems(text: str, robots: dict) -> list:
    """``motorik check``'s robot pass over a skill text (the loader's declarations included)."""
    from motorik.runtime.cli.check import _robot_problems as robot_pass
    from motorik.tasks.loader import loads_with_problems

    skill, P = loads_with_problems(text)
    return robot_pass(skill, P.declared, robots)


def test_check_warns_about_a_force_target_the_torques_cannot_produce():
    """``motorik check``'s robot pass warns, at the target's line, about a force the torque
    limits cannot press with (1000 N, the format's largest target), and says nothing about the
    shipped 10 N."""
    path = os.path.join(ROOT, "skills", "wipe_table.yaml")
    text = open(path, encoding="utf-8").read()
    assert "target: 10," in text
    robots = {}
    shipped = _robot_problems(text, robots)
    assert not [p for p in shipped if "force target" in p.message], shipped
    big_text = text.replace("target: 10,", "target: 1000,")
    big = loads_skill(big_text)
    warned = [p for p in _robot_problems(big_text, robots) if "force target" in p.message]
    assert len(warned) == 1 and warned[0].severity == "warning", warned
    line = next(i for i, s in enumerate(text.splitlines(), 1) if "target: 10," in s)
    assert warned[0].loc.line == line and "'wipe'" in warned[0].message and "panda_joint" in warned[0].message
    assert not [p for p in check(big) if "force target" in p.message]  # the text-only check cannot know


def test_check_warns_about_a_tool_the_arm_cannot_hold_everywhere(panda):
    """A 6 kg tool can be held at the rest posture (no error) but not in part of the joint box:
    a warning at the tool's line with the fraction and the worst sampled joint; the T-ball's
    0.3 kg bat gets none."""
    problems = _robot_problems(HEAVY_TOOL.format(mass="6.0"), {})
    assert [p.severity for p in problems] == ["warning"], problems
    text = problems[0].message
    assert "'anvil' (6 kg)" in text and "% of its joint box" in text and "panda_joint" in text, text
    assert problems[0].loc.line == 6  # the object's line
    fraction = float(text.split("% of its joint box")[0].rsplit(" ", 1)[1])
    assert 0 < fraction < 100
    assert not _robot_problems(open(os.path.join(ROOT, "skills", "tball.yaml"), encoding="utf-8").read(), {})
