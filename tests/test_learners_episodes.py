"""Episodes implementations and the resumable learning session."""

import csv

import numpy as np
import pytest

from motorik.learners import (EpisodicPolicyGradient, History, LearnerError, LearningSession,
                              ProcessPoolEpisodes, SerialEpisodes, ActionPolicyGradient, stack_histories)


def noisy_sphere(theta, rng):
    """Module level, so worker processes can unpickle it."""
    return -float(theta @ theta) + 0.1 * rng.standard_normal()


def toy_history(theta, rng):
    T = 4
    x = rng.standard_normal((T + 1, 1))
    u = x[:-1] * theta[0] + rng.standard_normal((T, 1))
    return History(x, u, -(u[:, 0] ** 2))


def test_process_pool_equals_serial():
    thetas = np.random.default_rng(0).standard_normal((7, 3))
    ser = SerialEpisodes(noisy_sphere, returns_only=True, seed=5)
    with ProcessPoolEpisodes(noisy_sphere, returns_only=True, seed=5, workers=2) as pool:
        for _ in range(2):  # two batches: the per-batch streams advance identically
            np.testing.assert_array_equal(ser.evaluate(thetas), pool.evaluate(thetas))
        hp = ProcessPoolEpisodes(toy_history, returns_only=False, seed=1, workers=2)
        hs = SerialEpisodes(toy_history, returns_only=False, seed=1)
        a, b = hp.evaluate(thetas[:, :1]), hs.evaluate(thetas[:, :1])
        hp.close()
    assert all(np.array_equal(x.actions, y.actions) for x, y in zip(a, b))


def test_history_and_evaluate_validation():
    with pytest.raises(LearnerError, match="states \\(T\\+1, n\\)"):
        History(np.zeros((3, 1)), np.zeros((3, 1)), np.zeros(3))
    ep = SerialEpisodes(noisy_sphere, returns_only=True)
    with pytest.raises(LearnerError, match="thetas must be \\(B, P\\)"):
        ep.evaluate(np.zeros(3))
    bad = SerialEpisodes(noisy_sphere, returns_only=False)
    with pytest.raises(LearnerError, match="must return a History"):
        bad.evaluate(np.zeros((2, 3)))
    with pytest.raises(LearnerError, match="same length"):
        stack_histories([History(np.zeros((3, 1)), np.zeros((2, 1)), np.zeros(2)),
                         History(np.zeros((4, 1)), np.zeros((3, 1)), np.zeros(3))])


def test_session_needs_histories_check():
    from motorik.learners import LinearGaussianPolicy

    algo = ActionPolicyGradient(LinearGaussianPolicy(1), np.zeros(2), estimator="gpomdp")
    with pytest.raises(LearnerError, match="needs histories"):
        LearningSession(algo, SerialEpisodes(noisy_sphere, returns_only=True), progress=False)


def _make(tmp):
    algo = EpisodicPolicyGradient(np.ones(3), 0.2, estimator="enac", n_samples=6, learning_rate=0.1, seed=3)
    ep = SerialEpisodes(noisy_sphere, returns_only=True, seed=9)
    return LearningSession(algo, ep, directory=tmp, evaluate=lambda th: -float(th @ th), progress=False)


def test_session_saves_every_update_and_resumes_identically(tmp_path):
    full = _make(tmp_path / "full").run(10)
    part = _make(tmp_path / "part").run(4)
    assert part.n_updates_done == 4
    resumed = _make(tmp_path / "part")  # a new process would do exactly this
    assert resumed.n_updates_done == 4
    resumed.run(10)
    np.testing.assert_array_equal(full.algorithm.theta, resumed.algorithm.theta)
    np.testing.assert_array_equal(np.array(full.rows), np.array(resumed.rows))  # NaN == NaN here
    with open(tmp_path / "full" / "learning_curve.csv") as f:
        rows = list(csv.DictReader(f))
    # the start (update 0, no rollouts, noise-free return of the initial mean) and 10 updates
    assert len(rows) == 11 and rows[0]["rollouts"] == "0" and rows[-1]["rollouts"] == "60"
    assert float(rows[0]["return_eval"]) == -3.0
    assert float(rows[-1]["return_eval"]) > float(rows[0]["return_eval"])  # it learned
    assert (tmp_path / "full" / "learning_curve.png").stat().st_size > 1000
