"""robots/: the wrist force/torque sensor against the wrench the arm is commanded to exert."""
import numpy as np
import pytest

from motorik.robots import ForceTorqueSensorSpec, RobotError, SceneObject, load_robot

# held by the fingers: its face 1.7 cm beyond their tips (the robot's links collide with the table too)
SPONGE = SceneObject("sponge", "box", size=(0.12, 0.08, 0.04), mass=0.2, attach="panda_hand", position=(0, 0, 0.11),
                     friction=0.8)


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def table_under_the_sponge(panda, gap=1e-3):
    """A fixed table whose top lies ``gap`` below the sponge at the rest posture."""
    model = panda.tool_model([SPONGE])
    q = model.q_rest
    bottom = model.frame_position(q, "sponge")[2] - 0.02  # the hand points down: the sponge's lowest face
    top = bottom - gap
    xy = model.frame_position(q, "sponge")[:2]
    # small enough to stay clear of the shoulder (the robot's links collide with it too)
    return SceneObject("table", "box", size=(0.3, 0.3, 0.05), position=(xy[0], xy[1], top - 0.025), fixed=True,
                       friction=0.8), model


def press(panda, sim, model, wrench, steps, kd=5.0):
    """Joint torques ``G(q) + Jᵀ w - kd q̇`` (w: the wrench [F; M] the hand exerts at its origin)."""
    for _ in range(steps):
        q, qd = sim.state()
        model.compute(q, qd)
        J = model.jacobian("panda_hand")
        sim.step(model.g + J.T @ wrench - kd * qd)


def test_sensor_reads_the_reaction_to_the_commanded_wrench(panda):
    """The hand pushes down with 10 N and twists with 0.2 N m about y: at rest the table pushes
    back, and the sensor (world axes at the hand) reads the opposite wrench: [0, 0, +10; 0, -0.2, 0]."""
    table, model = table_under_the_sponge(panda)
    sim = panda.simulation(1e-3, scene=[SPONGE, table], sensors=[ForceTorqueSensorSpec("wrist", "panda_hand")])
    w = np.array([0, 0, -10.0, 0, 0.2, 0])
    press(panda, sim, model, w, 1500)
    reading = sim.sensors["wrist"].wrench
    np.testing.assert_allclose(reading, -w, atol=0.02)
    assert sim.contacts.touching("sponge", "table")
    assert sim.contacts.touching("wrist", "table")  # the sensor stands for everything beyond its link
    assert not sim.contacts.touching("wrist", "sponge")


def test_sensor_reads_nothing_in_free_space(panda):
    sim = panda.simulation(1e-3, scene=[SPONGE], sensors=[ForceTorqueSensorSpec("wrist", "panda_hand")])
    press(panda, sim, panda.tool_model([SPONGE]), np.zeros(6), 50)
    np.testing.assert_array_equal(sim.sensors["wrist"].wrench, np.zeros(6))


def test_noise_has_the_declared_spread_and_repeats_after_a_reset(panda):
    """sigma_F = 0.5 N, sigma_tau = 0.02 N m: over 1500 readings of a steady press the sample
    standard deviation is within 6 % of sigma and the mean within 4 sigma/sqrt(n) of the true
    reading; the same seed after a reset gives the same readings."""
    table, model = table_under_the_sponge(panda)
    spec = ForceTorqueSensorSpec("wrist", "panda_hand", noise_force=0.5, noise_torque=0.02, seed=7)
    sim = panda.simulation(1e-3, scene=[SPONGE, table], sensors=[spec])
    w = np.array([0, 0, -8.0, 0, 0, 0])
    sensor = sim.sensors["wrist"]
    press(panda, sim, model, w, 800)  # settle
    noisy, true = [], []
    for _ in range(1500):
        press(panda, sim, model, w, 1)
        noisy.append(sensor.wrench.copy())
        true.append(sensor.true_wrench.copy())
    err = np.array(noisy) - np.array(true)
    sigma = np.array([0.5] * 3 + [0.02] * 3)
    np.testing.assert_allclose(err.std(axis=0), sigma, rtol=0.06)
    assert np.all(np.abs(err.mean(axis=0)) < 4 * sigma / np.sqrt(len(err)))
    def noise_after_settling(s):
        press(panda, s, model, w, 800)
        out = []
        for _ in range(5):
            press(panda, s, model, w, 1)
            out.append(s.sensors["wrist"].wrench - s.sensors["wrist"].true_wrench)
        return np.array(out)

    sim.reset_scene()  # re-seeds: the noise sequence starts over
    np.testing.assert_allclose(noise_after_settling(sim), err[:5], atol=1e-12)
    sim2 = panda.simulation(1e-3, scene=[SPONGE, table], sensors=[spec])  # same seed, same sequence
    np.testing.assert_allclose(noise_after_settling(sim2), err[:5], atol=1e-12)


def test_sensor_specs_are_checked(panda):
    with pytest.raises(RobotError, match="noise_force must be a number >= 0"):
        ForceTorqueSensorSpec("w", "panda_hand", noise_force=-1.0)
    with pytest.raises(RobotError, match="'hand' is not a link of the robot"):
        panda.simulation(sensors=[ForceTorqueSensorSpec("w", "hand")])
    with pytest.raises(RobotError, match="already taken"):
        panda.simulation(scene=[SPONGE], sensors=[ForceTorqueSensorSpec("sponge", "panda_hand")])
