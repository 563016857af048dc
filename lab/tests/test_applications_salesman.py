"""The motorized travelling salesman from imitation: demonstration -> motorik segment -> learnable sequential skill."""
import numpy as np
import pytest

from motorik.robots import load_robot
from lab.applications.salesman_study import POINTS, demonstration, learning_skill, segmented_skill
from motorik.runtime.learning.world_episodes import WorldRollout
from motorik.tasks import load_skill


@pytest.fixture(scope="module")
def rollout(tmp_path_factory):
    out = tmp_path_factory.mktemp("salesman")
    robot = load_robot("panda")
    path = segmented_skill(str(out), robot)
    skill = load_skill(path)
    assert len([n for n, p in skill.primitives.items() if "stroke" in n and not n.endswith("_hold")]) == 4  # four strokes
    return WorldRollout(learning_skill(path, str(out / "learn.yaml")))


def test_the_demonstration_visits_the_four_points_with_stops():
    robot = load_robot("panda")
    t, q = demonstration(robot.model, noise=0.0)
    hand = np.array([robot.model.frame_position(qi, "panda_hand") for qi in q[::10]])
    for p in POINTS.values():
        assert np.min(np.linalg.norm(hand - np.array(p), axis=1)) < 1e-4
    speed = np.linalg.norm(np.diff(q, axis=0), axis=1) / (t[1] - t[0])
    assert (speed < 1e-9).sum() >= 4 * 40  # it rests at each point (0.5 s at 100 Hz)


def test_the_imitation_stops_and_cutting_corners_is_faster(rollout):
    """The segmented skill as is stops at every point (switch phases 1.0, the demonstrated
    rests) and passes each within 2 mm; switching at phase 0.8 without the rests, strokes
    20 % shorter, finishes > 30 % sooner and still passes every point within 3 cm
    (co-articulation, Fig. 2.3)."""
    names = rollout.names
    assert names[:4] == ["switch_1", "switch_2", "switch_3", "switch_4"]
    assert {"tau_1", "rest_1", "tau_4", "rest_5"} <= set(names)  # rests: the leading one, three stops, the trailing one
    base = rollout.run(rollout.theta0)
    assert base.terms["done"] and max(base.terms["via"]) < 2e-3
    theta = rollout.theta0.copy()
    for i, n in enumerate(names):
        theta[i] = 0.8 if n.startswith("switch") else (0.0 if n.startswith("rest") else 0.8 * theta[i])
    fast = rollout.run(theta)
    assert fast.terms["done"] and fast.terms["time"] < 0.7 * base.terms["time"]
    assert max(fast.terms["via"]) < 0.03
    # the price: a switch starts the next primitive from position and velocity, not from the
    # acceleration, so the jerk integral grows (the reward weighs it against the time saved)
    assert fast.terms["jerk"] > base.terms["jerk"]


def test_the_tour_reward_measures_every_tick_not_only_the_starts(rollout):
    """The closest approach of each point is the minimum over every tick's hand position,
    here recomputed with Pinocchio on a data object of its own; corners cut (switch at phase
    0.8, no rests) put it mid-stroke, where no primitive starts. (The reward once read the
    Python model, which the compiled path computes at no tick.)"""
    import pinocchio as pin

    robot = load_robot("panda")
    model = robot.model.pin_model
    data, fid = model.createData(), model.getFrameId("panda_hand")
    names = rollout.names
    theta = rollout.theta0.copy()
    for i, n in enumerate(names):
        theta[i] = 0.8 if n.startswith("switch") else (0.0 if n.startswith("rest") else 0.8 * theta[i])
    qs = []
    res = rollout.run(theta, on_tick=lambda rt, r: qs.append(r.q.copy()))
    hand = []
    for q in qs:
        pin.framesForwardKinematics(model, data, q)
        hand.append(data.oMf[fid].translation.copy())
    points = np.asarray(rollout.spec.reward["points"], float)
    closest = np.sqrt(((np.array(hand)[:, None, :] - points[None]) ** 2).sum(-1).min(0))
    np.testing.assert_allclose(res.terms["via"], closest, rtol=0, atol=1e-12)  # [m], values ~1e-2
