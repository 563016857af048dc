"""skills/tumble_box.yaml: a push that is too short fails, a long enough one tips the box on random poses."""
import pickle

import numpy as np
import pytest

from lab.applications.tumble import BoxPose, _rollout, evaluate_poses


@pytest.fixture(scope="module")
def rollout():
    return _rollout()


def test_the_initial_push_is_too_short(rollout):
    """The hand-set stroke (6 cm) tilts the box ~26 deg, to its balance point, and it falls back."""
    (ok, tip, _), = evaluate_poses(rollout, rollout.theta0, 1)
    assert not ok and tip < 0.3


def test_a_longer_push_tumbles_the_box_on_random_poses(rollout):
    """With a 10 cm stroke the box ends on its next face (90 deg, at rest) on two random poses."""
    theta = rollout.theta0.copy()
    theta[rollout.names.index("push_length")] = 0.10
    runs = evaluate_poses(rollout, theta, 2, record=True)
    assert all(ok for ok, _, _ in runs)
    for ok, tip, (t, trace) in runs:
        assert abs(tip - np.pi / 2) < 0.25 and trace.max() < np.pi / 2 + 0.3


def test_box_poses_are_random_but_reproducible():
    pose = pickle.loads(pickle.dumps(BoxPose()))
    from motorik.robots import load_robot, SceneObject

    robot = load_robot("planar2")
    sims = [robot.simulation(scene=[SceneObject("box", "box", size=(0.1, 0.1, 0.1), mass=1, position=(2, 0, 0.05))])
            for _ in range(3)]
    for sim, seed in zip(sims, (1, 1, 2)):
        pose(sim, np.random.default_rng(seed))
    p = [s.object_states()[0, :7] for s in sims]
    np.testing.assert_array_equal(p[0], p[1])
    assert np.abs(p[0] - p[2]).max() > 1e-3
    assert np.abs(p[0][:2] - [2, 0]).max() <= 0.03
