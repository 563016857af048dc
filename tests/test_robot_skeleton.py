"""A loaded robot's URDF is parsed by DART once; every world after gets a clone of that parse
(robots/simulation.robot_skeleton), which must step exactly as a fresh parse does. Real DART
worlds, the Panda with its collision meshes reaching into a table (contacts on its links)."""
import numpy as np
import pytest

from motorik.robots import load_robot
from motorik.robots import simulation as simulation_module
from motorik.runtime.learning.world_runtime import WorldRuntime
from motorik.runtime.loop.config import RuntimeConfig
from motorik.tasks import loads_skill

from test_robot_collision import REACH_INTO_TABLE


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def test_a_loaded_robot_is_parsed_once_per_geometry(panda, monkeypatch):
    parses = []
    real = simulation_module._parse_skeleton
    monkeypatch.setattr(simulation_module, "_parse_skeleton", lambda s, c: parses.append(c) or real(s, c))
    monkeypatch.setattr(simulation_module, "_TEMPLATES", type(simulation_module._TEMPLATES)())
    skill = loads_skill(REACH_INTO_TABLE)
    worlds = [WorldRuntime(skill, panda).sim for _ in range(3)] + [panda.simulation(1e-3) for _ in range(2)]
    assert parses == [True, False]  # with the collision meshes, without: once each
    skeletons = [w.skeleton for w in worlds]
    assert len({id(s) for s in skeletons}) == 5  # a skeleton of its own in every world
    other = load_robot("panda")  # another load reads its files again, and parses again
    other.simulation(1e-3)
    assert parses == [True, False, False]


def _run(panda, monkeypatch, fresh: bool, ticks: int = 1200):
    if fresh:  # DART's own parse, no clone
        monkeypatch.setattr(simulation_module, "robot_skeleton", simulation_module._parse_skeleton)
    else:
        monkeypatch.undo()
    rt = WorldRuntime(loads_skill(REACH_INTO_TABLE), panda, config=RuntimeConfig(realtime=False))
    rows, contacts = [], 0
    for _ in range(ticks):
        r = rt.tick()
        rows.append(np.concatenate([r.q, r.qd, r.u]))
        contacts += rt.sim.contacts.count
    return np.array(rows), contacts


def test_a_cloned_skeleton_steps_bit_for_bit_as_a_fresh_parse(panda, monkeypatch):
    """The arm pressing into the table (its links in contact for hundreds of steps): every
    q, q̇ and command of the world built on a clone equals, exactly, the world built on
    DART's own parse of the same URDF."""
    parsed, n_parsed = _run(panda, monkeypatch, fresh=True)
    cloned, n_cloned = _run(panda, monkeypatch, fresh=False)
    cloned_again, _ = _run(panda, monkeypatch, fresh=False)
    assert n_parsed > 100 and n_cloned == n_parsed  # the links did touch the table
    assert np.array_equal(parsed, cloned) and np.array_equal(cloned, cloned_again)
