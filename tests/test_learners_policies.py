"""Scores of the action-space policies against finite differences of their log-density."""

import numpy as np
import pytest

from motorik.learners import GatedMixturePolicy, LearnerError, LinearGaussianPolicy
from motorik.learners.policies import sigma_of


def _fd(logp, th, e=1e-6):
    return np.array([(logp(th + e * v) - logp(th - e * v)) / (2 * e) for v in np.eye(th.size)]).T


@pytest.mark.parametrize("sigma_map", ["logistic", "exp"])
def test_linear_gaussian_score(sigma_map):
    p = LinearGaussianPolicy(3, sigma_map=sigma_map)
    rng = np.random.default_rng(0)
    th = rng.standard_normal(4)
    X = rng.standard_normal((6, 3))
    U = p.sample_batch(np.tile(th, (6, 1)), X, rng)

    def logp(t):
        s, _ = sigma_of(t[-1], sigma_map)
        return -0.5 * ((U[:, 0] - X @ t[:3]) / s) ** 2 - np.log(s)

    np.testing.assert_allclose(p.grad_log(th, X, U), _fd(logp, th), atol=1e-7)


def test_gated_mixture_score_and_gates():
    p = GatedMixturePolicy(2, [-np.pi, 0.0, np.pi], 1.0)
    rng = np.random.default_rng(1)
    th = rng.standard_normal(p.n_params)
    X = rng.standard_normal((5, 2))
    U = p.sample_batch(np.tile(th, (5, 1)), X, rng)

    def logp(t):
        K = t[:9].reshape(3, 3)
        s = np.exp(t[9:])
        mu = np.c_[X, np.ones(5)] @ K.T
        return np.log((p.gates(X) * np.exp(-0.5 * ((U - mu) / s) ** 2) / s).sum(1))

    np.testing.assert_allclose(p.grad_log(th, X, U), _fd(logp, th), atol=1e-7)
    g = p.gates(np.array([[0.0, 0.0], [np.pi, 0.0]]))
    np.testing.assert_allclose(g.sum(1), 1.0)
    assert g[0].argmax() == 1 and g[1].argmax() == 2


def test_bad_theta_shape_and_sigma_map():
    with pytest.raises(LearnerError, match="theta must have shape \\(4,\\)"):
        LinearGaussianPolicy(3).grad_log(np.zeros(3), np.zeros((1, 3)), np.zeros((1, 1)))
    with pytest.raises(LearnerError, match="sigma_map must be one of"):
        LinearGaussianPolicy(3, sigma_map="softplus")
