"""Force and stiffness channels of a primitive (proposal 1.2) become impedance terms in the tick."""
import numpy as np
import pytest

from motorik.primitives import DiscreteDMP, save_primitive
from motorik.robots import load_robot
from motorik.runtime.control import compiled as compiled_core
from motorik.runtime.loop.tick import Runtime, RuntimeConfig, RuntimeSetupError
from motorik.tasks import load_skill

GOAL = np.array([0.5, 0.05, 0.45])


def skill_with(tmp_path, dmp, kp=200.0):
    save_primitive(tmp_path / "press.json", dmp)
    (tmp_path / "press.yaml").write_text(f"""
skill: press
robot: panda
primitives:
  press:
    frame: panda_hand
    file: press.json
    gains: {{kp: {kp}}}
automaton:
  start: press
  modes:
    press: {{active: [press], final: true}}
""")
    return load_skill(tmp_path / "press.yaml")


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def run(skill, robot, seconds, core="auto"):
    rt = Runtime(skill, robot, config=RuntimeConfig(core=core))
    for _ in range(int(seconds / rt.config.dt)):
        r = rt.tick()
    assert not r.fault
    return rt, r


def test_force_channel_moves_the_set_point_by_the_compliance(tmp_path, panda):
    force = np.array([0.0, 0.0, -5.0])  # [N] push down
    dmp = DiscreteDMP(6, 5, tau=0.5, y0=np.zeros(6), g=np.concatenate([GOAL, force]),
                      channels={"position": 3, "force": 3})
    rt, r = run(skill_with(tmp_path, dmp), panda, 2.5)
    m = panda.model
    hand = m.frame_position(r.q, "panda_hand")
    J = m.frame_jacobian(r.q, "panda_hand")[:3]
    lam_inv = J @ np.linalg.solve(m.mass_matrix(r.q), J.T)
    expected = GOAL + lam_inv @ force / 200.0  # free space: the attractor settles Λ⁻¹F/K_P beyond the goal
    assert np.linalg.norm(expected - GOAL) > 5e-3  # the offset is large enough to see
    np.testing.assert_allclose(hand, expected, atol=2e-4)  # tolerance: DMP tail + lag after 5 tau


@pytest.mark.parametrize("core", ["reference", "compiled"])
def test_stiffness_channel_drives_the_gains(tmp_path, panda, core):
    dmp = DiscreteDMP(6, 5, tau=0.5, y0=np.array([0, 0, 0, 50.0, 50.0, 50.0]),
                      g=np.concatenate([GOAL, [400.0, 400.0, 100.0]]), channels={"position": 3, "stiffness": 3})
    if core == "compiled" and not compiled_core.bounded():
        pytest.skip("the compiled solver has no bounds yet: a skill with limits runs on the reference path")
    rt, r = run(skill_with(tmp_path, dmp), panda, 2.5, core=core)
    if core == "compiled":
        kp, kd = rt._active.compiled[1].gains("press")
    else:
        kp, kd = rt._bound["press"].constraint.kp, rt._bound["press"].constraint.kd
    np.testing.assert_allclose(kp, [400.0, 400.0, 100.0], rtol=1e-3)
    np.testing.assert_allclose(kd, 2 * np.sqrt(kp))
    np.testing.assert_allclose(panda.model.frame_position(r.q, "panda_hand"), GOAL, atol=1e-3)


def test_channel_count_must_match_the_space(tmp_path, panda):
    dmp = DiscreteDMP(5, 5, tau=0.5, channels={"position": 3, "force": 2})
    with pytest.raises(RuntimeSetupError, match="2 force channels for a 3-dimensional space"):
        Runtime(skill_with(tmp_path, dmp), panda)
