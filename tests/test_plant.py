"""The plant seam (robots/plant.py) as the loop sees it, on DART behind a plant that owns its
clock and cannot reset (what a real arm is): the runtime starts where the plant stands, lets the
plant pace it, counts the plant's missed cycles as overruns, and ends with one fault event when
the plant fails. The same protocol is what tests/test_franka_plant.py drives through pylibfranka."""
from __future__ import annotations

import numpy as np
import pytest

from motorik.robots import Plant, PlantCapabilities, PlantFault, load_robot
from motorik.runtime.loop.config import RuntimeConfig
from motorik.runtime.loop.tick import Runtime
from motorik.tasks import load_skill

SKILL = "skills/reach_fr3.yaml"


class ArmLikePlant:
    """DART behind a robot's interface: no reset, its own clock (each read is one cycle; every
    ``miss_every``-th read reports a cycle it missed), failing at read ``fail_at``."""

    capabilities = PlantCapabilities(reset=False, world=False, owns_clock=True, brakes=False, real=True)

    def __init__(self, sim, miss_every=0, fail_at=None):
        self.sim, self.dt, self.nv = sim, sim.dt, sim.nv
        self.miss_every, self.fail_at = miss_every, fail_at
        self.reads = 0
        self.missed_cycles = 0

    t = property(lambda self: self.sim.t)

    def configure(self):
        pass

    def activate(self):
        pass

    def deactivate(self):
        pass

    def state(self):
        return self.sim.state()

    def read(self):
        self.reads += 1
        if self.fail_at is not None and self.reads >= self.fail_at:
            raise PlantFault("robot gone: no state for 9 cycles", cycles=9)
        if self.miss_every and self.reads % self.miss_every == 0:
            self.missed_cycles += 1
        return self.sim.state()

    def step(self, u):
        return self.sim.step(u)

    def set_state(self, q, qd=None):
        raise AssertionError("a plant that cannot reset was reset")


def test_dart_and_an_arm_like_plant_are_plants():
    robot = load_robot("fr3")
    assert isinstance(robot.simulation(), Plant)
    assert isinstance(ArmLikePlant(robot.simulation()), Plant)
    assert robot.simulation().capabilities.reset and robot.simulation().capabilities.world


def test_the_runtime_starts_where_the_plant_stands_and_counts_its_missed_cycles():
    robot = load_robot("fr3")
    sim = robot.simulation()
    stand = robot.model.q_rest + 0.05
    sim.set_state(stand)  # the arm stands somewhere else than the rest posture
    plant = ArmLikePlant(sim, miss_every=100)
    rt = Runtime(load_skill(SKILL), robot, config=RuntimeConfig(realtime=False), plant=plant, q0=robot.model.q_rest)
    assert np.allclose(rt._q0, stand)
    ticks = rt.run(0.5, until_done=False)
    assert ticks == 500 and plant.reads == 500
    assert rt.realtime.ticks == 500  # paced by the plant's clock although config.realtime is off
    assert rt.realtime.overruns == 5  # its missed cycles are the loop's overruns


def test_a_failing_plant_is_one_fault_event_and_the_end_of_the_run():
    robot = load_robot("fr3")
    events = []
    plant = ArmLikePlant(robot.simulation(), fail_at=50)
    rt = Runtime(load_skill(SKILL), robot, plant=plant, on_event=lambda t, k, m: events.append((k, m)))
    ticks = rt.run(5.0)
    assert ticks == 50
    assert rt.ended.startswith("plant fault: robot gone")
    assert [m for k, m in events if k == "fault"] == ["plant fault: robot gone: no state for 9 cycles"]


def test_the_shaper_keeps_any_command_inside_the_torque_and_rate_limits():
    from motorik.robots import FR3_LIMITS, TorqueShaper

    shaper = TorqueShaper(FR3_LIMITS, 1e-3)
    rng = np.random.default_rng(3)
    tau_max, step_max = np.array(FR3_LIMITS.tau_max), np.array(FR3_LIMITS.dtau_max) * 1e-3
    last = np.zeros(7)
    for _ in range(2000):
        wanted = rng.normal(0.0, 60.0, 7) * rng.integers(0, 2)  # jumps and rests, often beyond the limits
        out = shaper.shape(wanted).copy()
        assert np.all(np.abs(out) <= tau_max + 1e-12)
        assert np.all(np.abs(out - last) <= step_max + 1e-12)
        assert np.array_equal(shaper.mask, out != wanted)
        last = out
    small = last + 0.1 * step_max  # a command inside both limits passes unchanged
    assert np.array_equal(shaper.shape(small), small) and not shaper.mask.any()


def test_the_stream_check_names_a_torque_rate_beyond_the_limit():
    from motorik.robots import FR3_LIMITS, check_stream

    t = np.arange(100) * 1e-3
    q = np.tile(load_robot("fr3").model.q_rest, (100, 1))
    qd = np.zeros((100, 7))
    tau = np.zeros((100, 7))
    assert check_stream(t, q, qd, tau, FR3_LIMITS).ok
    tau[50:, 4] = 2.0  # 2 N m in one millisecond: 2000 N m/s on joint 5
    check = check_stream(t, q, qd, tau, FR3_LIMITS, [f"joint{i + 1}" for i in range(7)])
    assert not check.ok and check.torque_rate == pytest.approx(2.0)
    assert check.violations == ["joint5 torque rate 2000 N m/s > 1000"]


def test_a_world_skill_is_refused_on_a_real_robot_before_anything_connects():
    # the real robot's world is not modelled: a scene or a force primitive runs in simulation only
    import os

    from motorik.runtime.control.errors import RuntimeSetupError
    from motorik.runtime.service.run_session import run_skill_file

    skills = os.path.join(os.path.dirname(__file__), "..", "skills")
    for name in ("wipe_table", "tumble_box"):
        with pytest.raises(RuntimeSetupError, match="simulated world only") as info:
            run_skill_file(os.path.join(skills, f"{name}.yaml"), fast=False, robot_ip="127.0.0.1", bus=False,
                           log_path=None, plot_path=None)
        assert info.value.field == "--robot-ip"
