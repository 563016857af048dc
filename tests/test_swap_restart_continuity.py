"""A hot swap restarts the new skill's primitives from the robot's current position *and
velocity* (Runtime.swap's promise), on the reference and on the compiled path.

Break-and-see (issue 10): making the restart begin from rest left test_runtime's blended-jerk
assertion green (the 50 ms torque blend hides it); only its blend-off guard failed. Here the
blend is off, so the restart itself is what is measured: mid-motion (joint 0 at ~1.8 rad/s)
the skill is swapped for one whose *other* primitive has a new goal; the running primitive
restarts towards the same goal. Its tracking error over the 30 ticks after the swap stays
within 5x of the 20 ticks before (measured: 1.75e-3 vs 5.7e-4 rad, 3.1x; from rest it is
3.9e-2 rad, 69x).
"""
from __future__ import annotations

import numpy as np
import pytest

from motorik.robots import load_robot
from motorik.runtime.control import compiled as compiled_core
from motorik.runtime.loop.tick import Runtime, RuntimeConfig
from motorik.tasks import loads_skill
from test_runtime import TWO_STEP  # the hot-swap test's skill, shared



CORES = ["reference", pytest.param("compiled", marks=pytest.mark.skipif(
    not compiled_core.available(), reason="the compiled core is not built"))]


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@pytest.mark.parametrize("core", CORES)
def test_swap_restarts_the_running_primitive_at_the_robots_velocity(panda, core):
    rt = Runtime(loads_skill(TWO_STEP), panda, config=RuntimeConfig(blend_time=0.0, core=core))
    err, qd0 = [], []
    for k in range(130):
        if k == 100:
            rt.swap(loads_skill(TWO_STEP.replace("goal: [-0.2]", "goal: [-0.1]")))
        r = rt.tick()
        assert r.label == "first" and not r.fault
        err.append(r.errors["first"])
        qd0.append(r.qd[0])
    assert rt.skill.name == "two_step" and rt.config.core == core
    before, after = max(err[80:100]), max(err[100:130])
    assert qd0[99] > 0.5  # the swap lands mid-motion [rad/s]
    assert after <= 5.0 * before, (after, before)  # [rad]
