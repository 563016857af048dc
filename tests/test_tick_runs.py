"""The tick's bookkeeping across runs, found by the daemon's state machine (issue 17): a second run
of a skill takes as long as the first, a restart or load clears the last run's done flag, a load
drops a hot swap that has not happened yet, and a hold asked for from outside has its own label."""
import numpy as np
import pytest

from motorik.robots import load_robot
from motorik.runtime.control import compiled as compiled_core
from motorik.runtime.loop.tick import HOLDING, IDLE, SAFE_HOLD, Runtime, RuntimeConfig
from motorik.tasks import loads_skill

# the final mode starts a primitive of its own: on a second run its DMP still says "done" from the first
# (strokes the joint's velocity limit does not slow: a stroke it binds takes longer, issue 23, and the
# second run starts where the first ended, so its first stroke is longer)
TWO_STEP = """
skill: two_step
robot: panda
primitives:
  first:
    joints: [0]
    discrete: {goal: [0.1], duration: 0.2, n_basis: 5}
  second:
    joints: [0]
    discrete: {goal: [-0.05], duration: 0.2, n_basis: 5}
automaton:
  start: first
  modes:
    first:
      active: [first]
      exits:
        - {to: second, when: "phase('first') >= 1"}
    second:
      active: [second]
      final: true
"""
OTHER = TWO_STEP.replace("skill: two_step", "skill: other")
CORES = ["reference"] + (["compiled"] if compiled_core.available() else [])


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def ticks_to_done(rt, limit=3000):
    for k in range(1, limit + 1):
        if rt.tick().done:
            return k
    raise AssertionError(f"not done within {limit} ticks (label {rt.label})")


@pytest.mark.parametrize("core", CORES)
def test_a_second_run_takes_as_long_as_the_first(panda, core):
    rt = Runtime(loads_skill(TWO_STEP), panda, config=RuntimeConfig(core=core))
    first = ticks_to_done(rt)
    assert first > 350  # two primitives of 0.2 s each
    rt.restart()
    # its DMP still says done from the first run when 'second' starts again: the graph reports a
    # final mode done only from the tick after it is entered, when the primitive has restarted
    assert abs(ticks_to_done(rt) - first) <= 5
    rt.load(rt.skill)
    assert abs(ticks_to_done(rt) - first) <= 5


@pytest.mark.parametrize("again", ["restart", "load"])
def test_a_restart_or_a_load_clears_the_done_flag_of_the_last_run(panda, again):
    rt = Runtime(loads_skill(TWO_STEP), panda)
    ticks_to_done(rt)
    assert rt.skill_done
    rt.restart() if again == "restart" else rt.load(rt.skill)
    assert not rt.skill_done  # before the next tick too: a daemon reads it at the safe point
    r = rt.tick()
    assert not r.done and r.label == "first" and not rt.skill_done


def test_a_load_drops_a_hot_swap_that_has_not_happened(panda):
    rt = Runtime(loads_skill(TWO_STEP), panda)
    rt.tick()
    rt.swap(loads_skill(OTHER))
    rt.load(None)  # stopped before the next tick: the swap must not bring a skill back
    r = rt.tick()
    assert rt.skill is None and r.label == IDLE
    rt.load(loads_skill(TWO_STEP))
    rt.swap(loads_skill(OTHER))
    mine = loads_skill(TWO_STEP)
    rt.load(mine)  # the last load wins over an earlier swap
    rt.tick()
    assert rt.skill is mine


def test_a_hold_has_its_own_label_and_reason_and_release_goes_on(panda):
    events = []
    rt = Runtime(loads_skill(TWO_STEP), panda, on_event=lambda t, k, m: events.append((k, m)))
    for _ in range(50):
        rt.tick()
    phase = rt._active.phase["first"]
    rt.hold("log stopped: disk full")
    rt.hold("again")  # a hold is not stacked
    records = [rt.tick() for _ in range(20)]
    assert {r.label for r in records} == {HOLDING} and {r.fault for r in records} == {"log stopped: disk full"}
    assert [e for e in events if e[0] == "fault"] == [("fault", "log stopped: disk full")]
    assert rt._active.phase["first"] == phase and rt.label == HOLDING  # the skill waits
    last = records[-1]  # the safe hold's torque: damped gravity compensation at the tick's state
    rt.model.compute(last.q, last.qd)
    tau = rt.robot_limits.tau_max
    # the same formula through numpy here and in the hold: equal up to the rounding of M @ qd
    # (a BLAS reduction), so the tolerance is absolute, scaled to the torques' size
    expected = np.clip(rt.model.g - rt.config.hold_kd * (rt.model.M @ last.qd), -tau, tau)
    np.testing.assert_allclose(last.u, expected, rtol=0, atol=1e-12 * (1.0 + np.abs(expected).max()))
    assert rt.release() and not rt.release()
    r = rt.tick()
    assert r.label == "first" and r.fault == "" and rt._active.phase["first"] > phase
    # a fault of the tick during a hold replaces it; restart clears either
    rt.hold("operator")
    q = np.array(rt.sim.skeleton.getPositions())
    q[2] = np.nan
    rt.sim.skeleton.setPositions(q)
    r = rt.tick()
    assert r.label == SAFE_HOLD and "non-finite state" in r.fault and not rt.release()
    rt.reset()
    assert rt.tick().label == "first"
