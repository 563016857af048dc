"""runtime/: the tick loop on DART + Pinocchio with real skills."""
import numpy as np
import pytest

from motorik.robots import load_robot
from motorik.runtime.loop.tick import IDLE, SAFE_HOLD, Runtime, RuntimeConfig, RuntimeSetupError
from motorik.tasks import load_skill, loads_skill

REACH = """
skill: reach_test
robot: panda
constants:
  goal: [0.45, 0.1, 0.45]
primitives:
  reach:
    frame: panda_hand
    discrete: {goal: goal, duration: 1.0, n_basis: 10}
    gains: {kp: 150}
automaton:
  start: reach
  modes:
    reach:
      active: [reach]
      final: true
"""

TWO_STEP = """
skill: two_step
robot: panda
primitives:
  first:
    joints: [0]
    discrete: {goal: [0.3], duration: 0.3, n_basis: 5}
  second:
    joints: [0]
    discrete: {goal: [-0.2], duration: 0.3, n_basis: 5}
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


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def run_records(skill, robot, ticks, **kw):
    records = []
    rt = Runtime(skill, robot, on_record=records.append, **kw)
    for _ in range(ticks):
        rt.tick()
    return rt, records


def test_reach_converges_to_goal(panda):
    skill = loads_skill(REACH)
    rt, records = run_records(skill, panda, 1500)
    hand = panda.model.frame_position(records[-1].q, "panda_hand")
    np.testing.assert_allclose(hand, [0.45, 0.1, 0.45], atol=1e-3)
    assert records[-1].label == "reach" and records[-1].done
    assert not any(r.fault for r in records)
    # the desired trajectory starts at the current hand position: no initial jerk
    assert records[0].errors["reach"] < 1e-6


def test_sequence_starts_second_primitive_continuously(panda):
    skill = loads_skill(TWO_STEP)
    rt, records = run_records(skill, panda, 900)
    labels = [r.label for r in records]
    i = labels.index("second")
    assert 250 < i < 400  # the switch happens when phase('first') reaches 1 at t = 0.3 s
    # continuous start: the tracking error right after the switch is as small as before it
    assert records[i].errors["second"] < 1e-3
    assert records[-1].q[0] == pytest.approx(-0.2, abs=2e-2)


def test_fast_runs_are_deterministic(panda):
    a = run_records(loads_skill(TWO_STEP), panda, 400)[1]
    b = run_records(loads_skill(TWO_STEP), panda, 400)[1]
    assert all(np.array_equal(x.u, y.u) and np.array_equal(x.q, y.q) for x, y in zip(a, b))


def test_realtime_mode_gives_identical_records(panda):
    fast = []
    Runtime(loads_skill(TWO_STEP), panda, on_record=fast.append).run(0.15, until_done=False)
    real = []
    rt = Runtime(loads_skill(TWO_STEP), panda, config=RuntimeConfig(realtime=True), on_record=real.append)
    rt.run(0.15, until_done=False)
    assert len(fast) == len(real) == 150
    assert all(np.array_equal(x.u, y.u) for x, y in zip(fast, real))
    assert rt.realtime.ticks == 150 and len(rt.realtime.lateness) == 150


def test_nan_state_switches_to_safe_hold_and_loop_lives(panda):
    events = []
    rt = Runtime(loads_skill(TWO_STEP), panda, on_event=lambda t, k, m: events.append((k, m)))
    for _ in range(10):
        rt.tick()
    q_good = rt.sim.state()[0]  # the state of the next tick, the last good one before the NaN
    rt.tick()
    q = np.array(rt.sim.skeleton.getPositions())
    q[2] = np.nan
    rt.sim.skeleton.setPositions(q)
    r = rt.tick()
    assert r.label == SAFE_HOLD and "non-finite state" in r.fault
    assert ("fault", r.fault) in events
    g_last = panda.model.gravity(q_good)  # the gravity torque of the last good state
    r = rt.tick()  # still ticking: a NaN state gives no gravity, so the last good one is held
    assert r.label == SAFE_HOLD and np.allclose(r.u, g_last, rtol=1e-12, atol=1e-12) and np.abs(r.u).max() > 1.0
    assert any(k == "fault" and "last good gravity torque" in m for k, m in events)
    rt.reset()
    r = rt.tick()
    assert r.label == "first" and not r.fault


def test_guard_that_raises_switches_to_safe_hold(panda):
    bad = TWO_STEP.replace("phase('first') >= 1", "1 / (t - t) > 0")
    events = []
    rt = Runtime(loads_skill(bad), panda, on_event=lambda t, k, m: events.append(k))
    records = [rt.tick() for _ in range(5)]
    assert records[0].label == "first"
    assert records[-1].label == SAFE_HOLD
    assert "fault" in events
    # safe hold is damped gravity compensation: the arm does not fall
    for _ in range(300):
        r = rt.tick()
    assert np.abs(r.q - records[0].q).max() < 0.05


def test_clamp_storm_is_a_fault(panda):
    skill = loads_skill(TWO_STEP)
    rt = Runtime(skill, panda, config=RuntimeConfig(clamp_storm=5))
    rt.sim.tau_max = np.full(7, 1e-3)  # a plant far weaker than the model thinks
    r = [rt.tick() for _ in range(10)][-1]
    assert "clamp storm" in r.fault and r.label == SAFE_HOLD


def _jerk_around_swap(panda, blend_time):
    """Max jerk |q̈(k) − q̈(k−1)| [rad/s³·dt] of the 100 ticks before a swap and of the 60 after,
    from the plant's state *after* each tick (q̈ by finite differences of q̇)."""
    rt = Runtime(loads_skill(TWO_STEP), panda, config=RuntimeConfig(blend_time=blend_time))
    qd = []
    for k in range(200):
        if k == 100:
            rt.swap(loads_skill(TWO_STEP.replace("goal: [0.3]", "goal: [0.1]")))
        r = rt.tick()
        qd.append(rt.sim.state()[1].copy())
    acc = np.diff(np.array(qd), axis=0) / rt.config.dt
    jerk = np.abs(np.diff(acc, axis=0)).max(axis=1)  # jerk[j] spans the states after ticks j .. j+2
    return jerk[:97].max(), jerk[97:160].max(), rt, r


def test_hot_swap_blends_the_command_without_a_jolt(panda):
    """Issue 11: a swap restarted the new primitive as if the arm were at rest, and the
    acceleration jumped (20x the jerk before it). With the blend the jerk of every tick
    around the swap stays within 2x the largest of the 100 ticks before."""
    before, around, rt, r = _jerk_around_swap(panda, 0.05)
    assert around <= 2.0 * before, (around, before)
    assert r.label == "first" and rt.skill.name == "two_step"
    before0, around0, _, _ = _jerk_around_swap(panda, 0.0)  # the finding, with the blend off
    assert around0 > 5.0 * before0
    for _ in range(600):
        r = rt.tick()
    assert r.q[0] == pytest.approx(-0.2, abs=2e-2)


def test_swap_of_a_bad_skill_raises_and_keeps_the_old_one(panda):
    rt = Runtime(loads_skill(TWO_STEP), panda)
    rt.tick()
    bad = loads_skill(TWO_STEP.replace("joints: [0]\n    discrete: {goal: [0.3]", "frame: no_such_frame\n    discrete: {goal: [0.3, 0, 0]"))
    with pytest.raises(Exception, match="no_such_frame"):
        rt.swap(bad)
    assert rt.tick().label == "first"


def test_skill_for_another_robot_is_refused(panda):
    other = loads_skill(TWO_STEP.replace("robot: panda", "robot: planar2"))
    with pytest.raises(RuntimeSetupError, match="planar2"):
        Runtime(other, panda)


def test_idle_runtime_holds_still(panda):
    rt = Runtime(None, panda)
    q0 = rt.sim.state()[0]
    for _ in range(500):
        r = rt.tick()
    assert r.label == IDLE
    assert np.abs(r.q - q0).max() < 1e-9


def test_shipped_skills_run_to_completion(panda):
    import glob
    import os

    here = os.path.join(os.path.dirname(__file__), "..", "skills")
    paths = sorted(glob.glob(os.path.join(here, "*.yaml")))
    assert paths
    for path in paths:
        skill = load_skill(path)
        if skill.robot != "panda":
            continue
        from motorik.runtime.learning.world_runtime import make_runtime

        rt = make_runtime(skill, panda)  # a skill with a scene runs in its world
        n = rt.run(20.0)
        r = rt.tick()
        assert not r.fault, f"{path}: {r.fault}"
        assert n < 20000, f"{path}: did not finish in 20 s (label {r.label})"


def test_rt_priority_is_applied_during_a_realtime_run_and_restored(panda):
    import os

    before = os.sched_getscheduler(0)
    rt = Runtime(loads_skill(TWO_STEP), panda, config=RuntimeConfig(realtime=True, rt_priority=10))
    seen = []
    if os.geteuid() != 0:  # without CAP_SYS_NICE the switch is refused, clearly
        with pytest.raises(RuntimeSetupError, match="cannot switch to SCHED_FIFO"):
            rt.run(0.01, until_done=False)
        return
    rt.run(0.02, until_done=False, between_ticks=lambda: seen.append(os.sched_getscheduler(0)))
    assert seen and set(seen) == {os.SCHED_FIFO}
    assert os.sched_getscheduler(0) == before


def test_rt_priority_out_of_range_is_refused():
    with pytest.raises(RuntimeSetupError, match="1-99"):
        RuntimeConfig(rt_priority=0)


def test_a_hold_whose_model_fails_keeps_the_last_gravity_torque_and_says_why(panda):
    """Issue 11: a model error inside the hold became zero torque with no event (the arm fell)."""
    from motorik.robots import RobotError
    from motorik.robots.model import RobotModel

    class FailingModel(RobotModel):
        fail = False

        def compute(self, q, qd):
            if self.fail:
                raise RobotError("model lost")
            super().compute(q, qd)

    model = FailingModel(panda.model.pin_model, "panda")
    model.q_rest = panda.model.q_rest.copy()
    events = []
    # the reference path: the skill's own model.compute is what fails (the compiled core has its own model)
    rt = Runtime(loads_skill(TWO_STEP), panda, controller_model=model, config=RuntimeConfig(core="reference"),
                 on_event=lambda t, k, m: events.append((k, m)))
    for _ in range(50):
        rt.tick()
    g_good = rt.model.g.copy()
    model.fail = True
    r = rt.tick()  # the skill's compute raises -> fault -> hold, whose compute raises too
    assert r.fault and r.label == SAFE_HOLD
    np.testing.assert_allclose(r.u, g_good, rtol=0, atol=1e-12 * np.abs(g_good).max())  # not zero: the last good gravity torque
    assert any(k == "fault" and "holding the last good gravity torque" in m and "model lost" in m for k, m in events)
    for _ in range(5):
        r = rt.tick()
    assert sum("last good gravity" in m for _, m in events) == 1  # said once, not every tick
