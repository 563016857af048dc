"""learners/ray_episodes.py: Ray gives the same returns as the serial run and the process pool, seed for seed."""
import sys

import numpy as np
import pytest

from motorik.learners import ProcessPoolEpisodes, SerialEpisodes
from motorik.learners.ray_episodes import RayEpisodes, _loopback_only

_loopback_only()  # before Ray is imported: every server of the test instance on 127.0.0.1
ray = pytest.importorskip("ray")


def noisy_rollout(theta, rng):
    """A stochastic episode: its return depends on the per-rollout stream."""
    return float(-np.sum((theta - 0.5) ** 2) + 0.3 * rng.standard_normal())


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    """One private Ray instance on the loopback interface for the module (RayEpisodes joins it)."""
    import ray.cloudpickle

    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import this test module
    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1", log_to_driver=False,
             configure_logging=False)
    assert ray.util.get_node_ip_address() == "127.0.0.1"
    yield
    ray.shutdown()


def test_ray_matches_serial_and_the_process_pool_batch_for_batch():
    thetas = np.random.default_rng(0).normal(size=(7, 4))
    serial = SerialEpisodes(noisy_rollout, returns_only=True, seed=11)
    with ProcessPoolEpisodes(noisy_rollout, returns_only=True, seed=11, workers=2) as pool, \
            RayEpisodes(noisy_rollout, returns_only=True, seed=11, address="local", num_cpus=2, chunk=3) as on_ray:
        for _ in range(2):  # the second batch continues the same streams
            a, b, c = serial.evaluate(thetas), pool.evaluate(thetas), on_ray.evaluate(thetas)
            np.testing.assert_array_equal(a, b)
            np.testing.assert_array_equal(a, c)
        assert on_ray.batch_index == serial.batch_index == 2
        assert not on_ray._owns  # it joined the running instance: closing it leaves that up
    assert ray.is_initialized()


def test_ray_runs_world_episodes_like_the_serial_run():
    """Two T-ball episodes on Ray: bit-identical returns to the serial run."""
    from lab.applications.tball import SKILL
    from motorik.runtime.learning.world_episodes import WorldEpisodes, WorldRollout

    rollout = WorldRollout(SKILL)
    thetas = np.stack([rollout.theta0, rollout.theta0 + 0.05 * (rollout.high - rollout.low) * 0.5])
    serial = WorldEpisodes(rollout, seed=3).evaluate(thetas)
    with WorldEpisodes(rollout, seed=3, ray="local") as on_ray:
        np.testing.assert_array_equal(on_ray.evaluate(thetas), serial)


def test_a_bad_address_is_refused():
    from motorik.learners import LearnerError

    with pytest.raises(LearnerError, match="address must be"):
        RayEpisodes(noisy_rollout, returns_only=True, address="")

