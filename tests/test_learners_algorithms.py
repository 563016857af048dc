"""The ask/tell algorithms on problems with known optima."""

import numpy as np
import pytest

from motorik.learners import (PIBB, ActionPolicyGradient, EpisodicPolicyGradient, FiniteDifference, LearnerError,
                              LinearGaussianPolicy, RewardWeightedEM, SerialEpisodes)


def _reward(theta, rng):
    """Single-step problem of Fig. 3.10: r(u) = c exp(-0.5 (u - 2)^2), c = 1."""
    return float(np.exp(-0.5 * (theta[0] - 2.0) ** 2))


def _J(m):
    """J(m) = int N(u | m, 1) r(u) du = exp(-(m - 2)^2 / 4) / sqrt(2)."""
    return np.exp(-((m - 2.0) ** 2) / 4) / np.sqrt(2)


def test_probability_matching_monotone_and_nine_iterations():
    """Reward-weighted EM on the single-step problem: with 2000 samples per iteration
    J(theta_n) never decreases by more than 1e-3 (the sampling noise of the M-step), and
    after 9 iterations theta is within 0.05 of the optimum 2 (Fig. 3.10)."""
    algo = RewardWeightedEM([-2.0], 1.0, n_samples=2000, seed=0)
    ep = SerialEpisodes(_reward, returns_only=True, seed=0)
    Js = [_J(algo.theta[0])]
    for _ in range(9):
        algo.tell(ep.evaluate(algo.ask()))
        Js.append(_J(algo.theta[0]))
    assert np.all(np.diff(Js) > -1e-3), Js
    assert abs(algo.theta[0] - 2.0) < 0.05


def test_probability_matching_step_is_the_exact_em_map_and_halves_the_distance():
    """The EM step of Fig. 3.10 is exactly theta -> (theta + 2) / 2 (the mean of
    N(u | theta, 1) r(u), a product of two unit Gaussians), so the distance to the optimum
    halves per step. Each sampled step must land on that map within 4 of its own standard
    errors (the self-normalised importance-sampling error of the weighted mean), and while
    the distance is large against that error (first 5 steps, distance >= 0.25 vs errors
    <= 0.05) the distance ratio must lie in [0.45, 0.55]."""
    algo = RewardWeightedEM([-2.0], 1.0, n_samples=2000, seed=1)
    rng = np.random.default_rng(1)
    for k in range(9):
        th = algo.theta[0]
        u = algo.ask()
        w = np.exp(-0.5 * (u[:, 0] - 2.0) ** 2)
        algo.tell(w)
        new = algo.theta[0]
        se = np.sqrt(np.sum(w**2 * (u[:, 0] - new) ** 2)) / w.sum()
        assert abs(new - (th + 2.0) / 2.0) < 4 * se, (k, th, new, se)
        if k < 5:
            assert 0.45 < abs(new - 2.0) / abs(th - 2.0) < 0.55, (k, th, new)


def test_reward_weighted_em_rejects_negative_rewards():
    algo = RewardWeightedEM([0.0], 1.0, n_samples=3)
    algo.ask()
    with pytest.raises(LearnerError, match="returns must be >= 0"):
        algo.tell(np.array([1.0, -1.0, 0.5]))


def _quadratic(theta, rng):
    return -float(np.sum((theta - np.arange(1.0, theta.size + 1)) ** 2))


@pytest.mark.parametrize("make", [
    lambda: EpisodicPolicyGradient(np.zeros(3), 0.3, estimator="enac", n_samples=10, learning_rate=0.1, seed=1),
    lambda: EpisodicPolicyGradient(np.zeros(3), 0.3, estimator="reinforce", n_samples=10, learning_rate=0.1, seed=1),
    lambda: FiniteDifference(np.zeros(3), 0.1, n_perturbations=6, learning_rate=0.1, seed=1),
    lambda: RewardWeightedEM(np.zeros(3), 0.5, n_samples=1, n_best=10, weighting="exp", adapt_sigma=True, seed=1),
    lambda: PIBB(np.zeros(3), 0.5, n_samples=10, seed=1),
], ids=["enac", "reinforce", "fd", "power", "pibb"])
def test_parameter_space_methods_find_quadratic_optimum(make):
    """Every parameter-space method gets within 0.3 of the optimum [1, 2, 3] of a
    deterministic quadratic within 120 updates (seeded)."""
    algo = make()
    ep = SerialEpisodes(_quadratic, returns_only=True, seed=0)
    for _ in range(120):
        algo.tell(ep.evaluate(algo.ask()))
    assert np.linalg.norm(algo.theta - [1, 2, 3]) < 0.3, algo.theta


def test_tell_checks_shapes_and_options():
    algo = EpisodicPolicyGradient(np.zeros(2), 0.1, n_samples=4)
    with pytest.raises(LearnerError, match="tell\\(\\) before ask\\(\\)"):
        algo.tell(np.zeros(4))
    algo.ask()
    with pytest.raises(LearnerError, match="expected 4 returns"):
        algo.tell(np.zeros(3))
    with pytest.raises(LearnerError, match="estimator must be"):
        EpisodicPolicyGradient(np.zeros(2), 0.1, estimator="enak")
    with pytest.raises(TypeError):
        EpisodicPolicyGradient(np.zeros(2), 0.1, learnin_rate=0.1)  # typos are errors, never ignored


def test_action_space_needs_lstdq_basis():
    with pytest.raises(LearnerError, match="needs value_features"):
        ActionPolicyGradient(LinearGaussianPolicy(2), np.zeros(3), estimator="lstdq")


def test_fisher_step_has_fixed_length_in_the_fisher_metric():
    """step='fisher': the update d satisfies d^T F_hat d = alpha^2 with F_hat = <S S^T>
    from the same batch, whatever the scale of the parameters."""
    from motorik.learners.steps import step as _step

    rng = np.random.default_rng(0)
    S = rng.standard_normal((40, 3)) * [1.0, 10.0, 0.1]
    g = rng.standard_normal(3)
    d = _step(g, 0.7, "fisher", S)
    assert np.isclose(d @ (S.T @ S / len(S)) @ d, 0.49)
    assert np.allclose(d / np.linalg.norm(d), g / np.linalg.norm(g))  # direction unchanged
