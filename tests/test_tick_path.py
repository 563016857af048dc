"""The Python around the compiled tick (issue 21): the plant's step path, fast mode that does only
what was asked, the world's readouts (object poses, the sensor wrench) in the record and the log."""
from __future__ import annotations

import os

import numpy as np
import pytest

from motorik.robots import RobotError, load_robot
from motorik.runtime.learning.world_runtime import WorldRuntime
from motorik.runtime.loop.active_skill import ActiveSkill
from motorik.runtime.loop.config import RuntimeConfig
from motorik.runtime.loop.tick import Runtime
from motorik.tasks import load_skill

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
SKILLS = os.path.join(ROOT, "skills")


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


# -- the plant's step path -----------------------------------------------------------------
def test_step_reuses_its_clamp_mask_and_clamps_to_a_changed_limit(panda):
    sim = panda.simulation(1e-3)
    q0 = panda.model.q_rest.copy()
    sim.set_state(q0)
    g = panda.model.gravity(q0)
    first = sim.step(g)
    assert not first.any()
    sim.tau_max = np.full(7, 1.0)  # the lower bound follows the upper one
    u = np.array([5.0, -5.0, 0.5, -0.5, 1.0, -1.0, 0.0])
    second = sim.step(u)
    assert second is first  # one preallocated mask: the step allocates none
    assert second.tolist() == [True, True, False, False, False, False, False]
    assert sim.clamp_count == 1


def test_step_refuses_a_non_finite_command_once_and_changes_nothing(panda):
    sim = panda.simulation(1e-3)
    sim.set_state(panda.model.q_rest)
    q_before, qd_before = sim.state()
    t_before = sim.t
    for bad in (np.nan, np.inf):
        u = np.zeros(7)
        u[3] = bad
        with pytest.raises(RobotError, match="NaN or inf"):
            sim.step(u)
    q, qd = sim.state()
    assert sim.t == t_before and np.array_equal(q, q_before) and np.array_equal(qd, qd_before)


def test_state_hands_out_arrays_that_the_next_step_does_not_change(panda):
    sim = panda.simulation(1e-3)
    sim.set_state(panda.model.q_rest)
    q1, qd1 = sim.state()
    keep_q, keep_qd = q1.copy(), qd1.copy()
    for _ in range(20):
        sim.step(np.zeros(7))  # falls under gravity: the state moves
    q2, qd2 = sim.state()
    assert np.abs(qd2).max() > 1e-3
    assert np.array_equal(q1, keep_q) and np.array_equal(qd1, keep_qd)  # a record keeps what it got
    before = q2[0]
    q2[0] += 1.0
    assert sim.state()[0][0] == before  # and its array is not the world's


def test_a_nan_command_still_ends_in_the_safe_hold(panda):
    rt = Runtime(load_skill(os.path.join(SKILLS, "reach.yaml")), panda, config=RuntimeConfig(realtime=False))
    rt.tick()
    t = rt.sim.t
    rt._control = lambda t, q, qd: (np.full(7, np.nan), (), (), 0.0, ())  # a solve that yields NaN
    r = rt.tick()
    assert rt.fault.startswith("non-finite torque") and r.label == "safe_hold"
    assert np.isfinite(r.u).all() and np.all(np.abs(r.u) <= panda.model.tau_max)
    assert rt.sim.t == pytest.approx(t + 1e-3, abs=1e-12)  # the plant stepped once, with the hold


# -- the world: readouts as hooks ----------------------------------------------------------
def test_a_world_skill_runs_a_plain_active_skill_with_the_readout_hook(panda):
    skill = load_skill(os.path.join(SKILLS, "wipe_table.yaml"))
    rt = WorldRuntime(skill, panda, config=RuntimeConfig(realtime=False))
    assert type(rt._active) is ActiveSkill and rt._active.readout is not None
    rt.swap(skill)
    rt.tick()
    assert type(rt._active) is ActiveSkill and rt._active.readout is not None  # a hot swap keeps the world
    plain = Runtime(load_skill(os.path.join(SKILLS, "reach.yaml")), panda)
    assert plain._active.readout is None
