"""A world the robot is part of (issue 24 item 5): in a world with a scene the robot's links
collide with the objects (their URDF collision geometry), so a reach into a table stops at
its surface. Real DART worlds and Pinocchio models; runs of <= 3 s simulated.
"""
import numpy as np
import pytest

from motorik.robots import SceneObject, load_robot
from motorik.runtime.learning.world_runtime import WorldRuntime
from motorik.runtime.loop.config import RuntimeConfig
from motorik.tasks import loads_skill

TABLE_TOP = 0.45  # [m]


REACH_INTO_TABLE = """
skill: reach_into_table
robot: panda
scene:
  objects:
    table:
      shape: box
      size: [0.7, 0.9, 0.05]
      position: [0.5, 0.0, 0.425]
      fixed: true
primitives:
  down:
    frame: panda_hand
    discrete: {goal: [0.5, 0.0, 0.0], duration: 1.0}
    gains: {kp: 200, kd: 28}
    done_when: {reached: true}
automaton:
  start: down
  modes:
    down: {active: [down], final: true}
"""


@pytest.fixture(scope="module")


def panda():
    return load_robot("panda")


def _deepest(sim) -> float:
    pen = sim.penetrations(0.0)
    return max((d for a, b, d in pen if "table" in (a, b)), default=0.0)


def test_a_reach_into_a_fixed_table_stops_at_its_surface(panda):
    """The hand is sent to z = 0 through a table whose top is at 0.45 m: with the robot's
    collision geometry the arm stops on the table (penetration <= 5 mm, the issue's target),
    the skill does not report done, and the contact names the robot's links."""
    skill = loads_skill(REACH_INTO_TABLE)
    rt = WorldRuntime(skill, panda, config=RuntimeConfig(core="reference"))
    assert rt.sim.robot_collision
    deepest, lowest, touching, done = 0.0, np.inf, set(), False
    for _ in range(1500):
        r = rt.tick()
        deepest = max(deepest, _deepest(rt.sim))
        lowest = min(lowest, float(rt.model.position("panda_hand")[2]))
        touching |= {p for p in rt.sim.contacts.pairs if isinstance(p, tuple)}
        done = done or r.done
    assert deepest <= 5e-3, deepest
    assert lowest > TABLE_TOP, lowest  # the hand frame itself never reaches the table's top
    assert not done
    links = {a if b == "table" else b for a, b in touching if "table" in (a, b)}
    assert links and all(n.startswith("panda_") for n in links), touching


def test_without_the_robots_collision_geometry_the_hand_goes_through(panda):
    """The old world (only tools collide): the same reach ends below the table's top and done;
    the floor the first test stands on."""
    skill = loads_skill(REACH_INTO_TABLE)
    objects = [SceneObject("table", "box", size=(0.7, 0.9, 0.05), position=(0.5, 0.0, 0.425), fixed=True)]
    sim = panda.simulation(1e-3, scene=objects, robot_collision=False)
    rt = WorldRuntime(skill, panda, config=RuntimeConfig(core="reference"), sim=sim)
    rt.run(3.0)
    assert not sim.robot_collision
    assert rt.model.position("panda_hand")[2] < TABLE_TOP - 0.1


def test_self_collision_is_off_unless_asked(panda):
    """A sponge held between the fingers overlaps them by design: by default the robot and its
    tools never collide with each other (no pair, no impulse: the arm stays at rest under
    gravity compensation); asked for, self-collision reports exactly that overlap."""
    sponge = SceneObject("sponge", "box", size=(0.09, 0.06, 0.03), mass=0.05, attach="panda_hand",
                         position=(0.0, 0.0, 0.105))
    model = panda.tool_model([sponge])
    sim = panda.simulation(1e-3, scene=[sponge])
    for _ in range(20):
        q, qd = sim.state()
        sim.step(model.gravity(q))
    assert sim.robot_collision and not sim.skeleton.getSelfCollisionCheck()
    assert sim.contacts.count == 0 and np.abs(sim.state()[1]).max() < 1e-6
    asked = panda.simulation(1e-3, scene=[sponge], self_collision=True)
    assert asked.skeleton.getSelfCollisionCheck()
    pairs = {(a, b) for a, b, _ in asked.penetrations(0.0)}
    assert ("panda_leftfinger", "sponge") in pairs and ("panda_rightfinger", "sponge") in pairs, pairs
