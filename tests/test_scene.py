"""robots/: scenes in DART — objects, contact physics against closed forms, tools, errors."""
import math
import os

import numpy as np
import pytest

from motorik.robots import RobotError, SceneObject, load_robot
from motorik.robots.scene import rpy_matrix

G = 9.81


@pytest.fixture(scope="module")
def planar():
    return load_robot("planar2")


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def hold(robot, sim, steps):
    """Gravity compensation of the arm for ``steps`` steps (the arm stays out of the way)."""
    m = robot.model
    for _ in range(steps):
        q, _ = sim.state()
        sim.step(m.gravity(q))


def test_a_world_without_a_scene_is_the_robot_alone(planar):
    sim = planar.simulation(1e-3)
    assert sim.objects == {} and sim.contacts is None and sim.sensors == {}
    assert sim.world.getNumSkeletons() == 1


def test_box_rests_on_the_ground_and_reports_its_weight(planar):
    """A 2 kg box on a plane: it stays put and the plane pushes it up with m g, even after DART
    would have put it to sleep (deactivation is off)."""
    m = 2.0
    scene = [SceneObject("ground", "plane"),
             SceneObject("box", "box", size=(0.2, 0.3, 0.1), mass=m, position=(2.0, 0.0, 0.05 + 1e-5))]
    sim = planar.simulation(1e-3, scene=scene)
    hold(planar, sim, 2000)
    p = sim.object_position("box")
    assert abs(p[2] - 0.05) < 1e-3 and np.hypot(p[0] - 2.0, p[1]) < 1e-4
    w = sim.contacts.wrench_on({"box"}, p)
    np.testing.assert_allclose(w[:3], [0.0, 0.0, m * G], atol=1e-6)
    np.testing.assert_allclose(w[3:], 0.0, atol=1e-6)  # symmetric support: no torque about the centre
    assert sim.contacts.touching("box", "ground") and ("box", "ground") in sim.contacts.pairs
    assert not sim.contacts.touching("box", "nothing")


@pytest.mark.parametrize("e", [0.5, 0.8])
def test_ball_bounces_to_restitution_squared_of_its_drop_height(planar, e):
    """Dropped from h = 1 m onto a plane (restitution 1), a ball of restitution e rises to e² h
    (DART multiplies the two coefficients)."""
    r, h = 0.05, 1.0
    scene = [SceneObject("ground", "plane", restitution=1.0),
             SceneObject("ball", "sphere", size=(r,), mass=0.2, position=(2.0, 0.0, r + h), restitution=e)]
    sim = planar.simulation(1e-3, scene=scene)
    z = []
    for _ in range(1500):
        q, _ = sim.state()
        sim.step(planar.model.gravity(q))
        z.append(sim.object_position("ball")[2])
    z = np.array(z)
    first = int(np.argmin(z[:700]))
    apex = z[first:].max() - r
    assert apex == pytest.approx(e * e * h, rel=0.03)


@pytest.mark.parametrize("mu,theta", [(0.5, 0.40), (0.5, 0.50), (0.3, 0.20), (0.3, 0.35)])
def test_box_on_an_incline_sticks_or_slides_as_coulomb_says(planar, mu, theta):
    """On a plane tilted by theta a box stays if tan(theta) < mu, else slides with
    a = g (sin theta - mu cos theta): 1 s travels a/2."""
    n = np.array([math.sin(theta), 0.0, math.cos(theta)])
    t = np.array([math.cos(theta), 0.0, -math.sin(theta)])
    p0 = 2.0 * t + (0.05 + 1e-5) * n
    scene = [SceneObject("ramp", "plane", rpy=(0, theta, 0), friction=mu),
             SceneObject("box", "box", size=(0.1, 0.1, 0.1), mass=1.0, position=p0, rpy=(0, theta, 0), friction=mu)]
    sim = planar.simulation(1e-3, scene=scene)
    hold(planar, sim, 1000)
    a = G * (math.sin(theta) - mu * math.cos(theta))
    moved = np.linalg.norm(sim.object_position("box") - p0)
    if a <= 0:
        assert moved < 1e-3
    else:
        assert moved == pytest.approx(a / 2, rel=0.02)


def test_set_object_pose_gives_a_ballistic_flight(planar):
    """Thrown with v0 (and spinning), the ball follows p0 + v0 t + g t²/2; the pose and the
    velocities read back in the world frame."""
    scene = [SceneObject("ball", "sphere", size=(0.03,), mass=0.1)]
    sim = planar.simulation(1e-3, scene=scene)
    p0, v0, w0 = np.array([1.0, -2.0, 3.0]), np.array([0.7, 0.2, 1.5]), np.array([0.3, -2.0, 1.0])
    sim.set_object_pose("ball", p0, rpy=(0.2, 0.1, -0.4), velocity=np.concatenate((v0, w0)))
    np.testing.assert_allclose(sim.object_velocity("ball"), np.concatenate((v0, w0)), atol=1e-12)
    state = sim.object_states()[0]
    R = rpy_matrix((0.2, 0.1, -0.4))
    x, y, z, w = state[3:7]
    Rq = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                   [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                   [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    np.testing.assert_allclose(Rq, R, atol=1e-12)
    hold(planar, sim, 500)
    t = 0.5
    expected = p0 + v0 * t + 0.5 * np.array([0, 0, -G]) * t * t
    np.testing.assert_allclose(sim.object_position("ball"), expected, atol=5e-3)  # semi-implicit Euler: O(dt)
    np.testing.assert_allclose(sim.object_states()[0, 10:13], w0, atol=1e-9)  # a sphere spins freely


def test_reset_scene_puts_objects_back(planar):
    scene = [SceneObject("ground", "plane"), SceneObject("ball", "sphere", size=(0.05,), mass=0.2, position=(2, 0, 0.5))]
    sim = planar.simulation(1e-3, scene=scene)
    hold(planar, sim, 300)
    assert sim.object_position("ball")[2] < 0.2
    sim.reset_scene()
    np.testing.assert_allclose(sim.object_position("ball"), [2, 0, 0.5], atol=1e-12)
    np.testing.assert_allclose(sim.object_velocity("ball"), 0.0, atol=1e-12)
    assert sim.contacts.count == 0


def test_an_attached_tool_joins_the_dynamics_and_the_tool_model_matches(panda):
    """A 0.5 kg bat welded to the hand: DART's M and C q̇ + G with the bat equal Pinocchio's
    tool model; without the tool model they differ (the bat is really there)."""
    bat = SceneObject("bat", "cylinder", size=(0.025, 0.5), mass=0.5, attach="panda_hand", position=(0, 0, 0.3),
                      rpy=(0.1, 0.0, 0.2))
    sim = panda.simulation(1e-3, scene=[bat])
    model = panda.tool_model([bat])
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(model.q_lower + 0.1, model.q_upper - 0.1)
        qd = rng.uniform(-1, 1, 7)
        sim.set_state(q, qd)
        np.testing.assert_allclose(sim.mass_matrix(), model.mass_matrix(q), atol=1e-9)
        np.testing.assert_allclose(sim.nonlinear_effects(), model.nonlinear_effects(q, qd), atol=1e-8)
        p, _ = sim.object_pose("bat")
        np.testing.assert_allclose(p, model.frame_position(q, "bat"), atol=1e-12)
    assert np.abs(sim.mass_matrix() - panda.model.mass_matrix(q)).max() > 1e-3


def test_penetrations_lists_overlaps_not_resting_contact(planar):
    scene = [SceneObject("ground", "plane"),
             SceneObject("a", "box", size=(0.2, 0.2, 0.2), mass=1, position=(2, 0, 0.1)),  # resting
             SceneObject("b", "box", size=(0.2, 0.2, 0.2), mass=1, position=(2.05, 0, 0.25))]  # in a, 5 cm deep
    sim = planar.simulation(1e-3, scene=scene)
    found = sim.penetrations(1e-3)
    assert [(x, y) for x, y, _ in found] == [("a", "b")]
    assert found[0][2] == pytest.approx(0.05, abs=2e-3)


def test_a_urdf_object_and_a_mesh_object(planar, tmp_path):
    """A table from a URDF (fixed) and a box from an STL mesh rest where they should."""
    urdf = tmp_path / "table.urdf"
    urdf.write_text("""<robot name="table"><link name="top">
      <inertial><mass value="10"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
      <collision><origin xyz="0 0 0.4"/><geometry><box size="1 1 0.04"/></geometry></collision>
      <visual><origin xyz="0 0 0.4"/><geometry><box size="1 1 0.04"/></geometry></visual></link></robot>""")
    stl = tmp_path / "cube.stl"
    stl.write_text(_cube_stl(0.1))
    scene = [SceneObject("table", "urdf", file=str(urdf), position=(2, 0, 0), fixed=True),
             SceneObject("cube", "mesh", file=str(stl), mass=0.5, position=(2, 0, 0.42 + 0.05 + 1e-4))]
    sim = planar.simulation(1e-3, scene=scene)
    hold(planar, sim, 1000)
    p = sim.object_position("cube")
    assert p[2] == pytest.approx(0.47, abs=2e-3)
    np.testing.assert_allclose(sim.contacts.wrench_on({"cube"}, p)[:3], [0, 0, 0.5 * G], atol=1e-4)
    assert sim.contacts.touching("cube", "table")


def _cube_stl(edge: float) -> str:
    h = edge / 2
    v = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)])
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4),
             (1, 5, 7), (1, 7, 3)]
    out = ["solid cube"]
    for a, b, c in faces:
        n = np.cross(v[b] - v[a], v[c] - v[a])
        n = n / np.linalg.norm(n)
        if n @ (v[a] + v[b] + v[c]) < 0:  # outward normals, counter-clockwise seen from outside
            b, c, n = c, b, -n
        out += [f" facet normal {n[0]} {n[1]} {n[2]}", "  outer loop",
                *(f"   vertex {v[i][0]} {v[i][1]} {v[i][2]}" for i in (a, b, c)), "  endloop", " endfacet"]
    return "\n".join(out + ["endsolid cube", ""])


def test_non_finite_object_state_is_detected(planar):
    sim = planar.simulation(1e-3, scene=[SceneObject("ball", "sphere", size=(0.05,), mass=0.2)])
    assert sim.objects_finite()
    sim.objects["ball"].skeleton.setVelocities(np.array([0, 0, 0, np.nan, 0, 0]))
    assert not sim.objects_finite()


@pytest.mark.parametrize("kwargs,message", [
    (dict(name="x", shape="cone"), "unknown shape 'cone'"),
    (dict(name="x", shape="box", size=(1, 1)), "size"),
    (dict(name="x", shape="sphere", size=(-0.1,)), "size must be positive"),
    (dict(name="x", shape="box", size=(1, 1, 1), mass=-1.0), "mass must be > 0"),
    (dict(name="x", shape="box", size=(1, 1, 1), mass=0.0), "mass must be > 0"),
    (dict(name="x", shape="sphere", size=(0.1,), friction=-0.1), "friction"),
    (dict(name="x", shape="sphere", size=(0.1,), restitution=1.5), "restitution"),
    (dict(name="x", shape="plane", fixed=False), "a plane cannot move"),
    (dict(name="x", shape="urdf", file="/no/such/file.urdf"), "does not exist"),
    (dict(name="x", shape="sphere", size=(0.1,), attach="panda_hand", fixed=True), "cannot also be fixed"),
    (dict(name="a/b", shape="sphere", size=(0.1,)), "without '/'"),
])
def test_bad_scene_objects_are_refused_with_the_field(kwargs, message):
    with pytest.raises(RobotError, match=message):
        SceneObject(**kwargs)


def test_bad_worlds_are_refused(panda):
    with pytest.raises(RobotError, match="attach link 'hand' is not a link of the robot"):
        panda.simulation(scene=[SceneObject("bat", "sphere", size=(0.1,), attach="hand")])
    with pytest.raises(RobotError, match="name of a robot link"):
        panda.simulation(scene=[SceneObject("panda_link3", "sphere", size=(0.1,))])
    with pytest.raises(RobotError, match="declared twice"):
        panda.simulation(scene=[SceneObject("b", "sphere", size=(0.1,)), SceneObject("b", "sphere", size=(0.1,))])
    broken = os.path.join(os.path.dirname(__file__), "test_scene.py")  # not a URDF
    with pytest.raises(RobotError, match="could not read urdf file"):
        panda.simulation(scene=[SceneObject("t", "urdf", file=broken, fixed=True)])
