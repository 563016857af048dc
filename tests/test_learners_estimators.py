"""Policy-gradient estimators against the exact gradient of a finite-horizon LQR.

J, grad J (complex step) and the Fisher matrix are closed-form for a linear Gaussian
policy (learners.systems.LinearQuadratic), so every statement below is a comparison with
the truth at a stated statistical tolerance, with fixed seeds.
"""

import numpy as np
import pytest

from motorik.learners import LinearQuadratic, RandomMDP, LearnerError
from motorik.learners import estimators as est


def _problem():
    A = np.array([[0.9, 0.2], [0.0, 0.8]])
    b = np.array([0.5, 1.0])
    return LinearQuadratic(A, b, np.eye(2), 0.5, 0.5 * np.eye(2), 0.01 * np.eye(2),
                           gamma=1.0, horizon=5, sigma_map="exp")


THETA = np.array([-0.3, -0.4, np.log(0.5)])


def _sample(p, M, seed):
    X, U, r, a = p.simulate(p.policy, np.tile(THETA, (M, 1)), np.random.default_rng(seed))
    g = p.policy.grad_log(THETA, X[:, :-1], U)
    return X, U, r, g


def test_closed_form_return_matches_simulation():
    p = _problem()
    _, _, r, _ = _sample(p, 200_000, 0)
    R = r.sum(1)
    # 5 standard errors
    assert abs(R.mean() - p.expected_return(THETA)) < 5 * R.std() / np.sqrt(len(R))


def test_complex_step_gradient_matches_central_differences():
    p = _problem()
    e = 1e-6
    fd = [(p.expected_return(THETA + e * v) - p.expected_return(THETA - e * v)) / (2 * e) for v in np.eye(3)]
    np.testing.assert_allclose(p.gradient(THETA), fd, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("which", ["reinforce", "gpomdp"])
def test_likelihood_ratio_unbiased_no_baseline(which):
    """Per-episode terms are i.i.d. without a baseline: mean within 4 standard errors of
    the analytic gradient in every component (false-alarm rate ~ 2e-4 per component)."""
    p = _problem()
    X, U, r, g = _sample(p, 100_000, 1)
    if which == "reinforce":
        S, R = est.episodic_terms(g, r)
        per = S * R[:, None]
    else:
        per = np.sum(np.cumsum(g, 1) * r[..., None], axis=1)
    se = per.std(0) / np.sqrt(len(per))
    z = (per.mean(0) - p.gradient(THETA)) / se
    assert np.all(np.abs(z) < 4), z


@pytest.mark.parametrize("which,baseline", [("reinforce", "optimal"), ("reinforce", "per_parameter"),
                                            ("gpomdp", "optimal"), ("gpomdp", "time"),
                                            ("gpomdp", "per_parameter")])
def test_likelihood_ratio_unbiased_with_baselines(which, baseline):
    """Baselines estimated from the batch: 40 independent batches of 2000 episodes;
    their mean lies within 4 standard errors (across batches) of the analytic gradient."""
    p = _problem()
    ests = []
    for k in range(40):
        _, _, r, g = _sample(p, 2000, 100 + k)
        if which == "reinforce":
            ests.append(est.reinforce(*est.episodic_terms(g, r), baseline))
        else:
            ests.append(est.gpomdp(g, r, baseline))
    ests = np.array(ests)
    z = (ests.mean(0) - p.gradient(THETA)) / (ests.std(0, ddof=1) / np.sqrt(len(ests)))
    assert np.all(np.abs(z) < 4), z


def test_optimal_baselines_reduce_variance():
    """Trace of the covariance of the estimate over 200 batches of 50 episodes: the
    minimum-variance baselines (Thm 5, Thm 7) beat no baseline by a wide margin
    (measured ratios 0.16-0.18 with these seeds; we require < 0.5)."""
    p = _problem()
    out = {k: [] for k in ["r_none", "r_opt", "r_pp", "g_none", "g_opt", "g_pp"]}
    for k in range(200):
        _, _, r, g = _sample(p, 50, 1000 + k)
        S, R = est.episodic_terms(g, r)
        out["r_none"].append(est.reinforce(S, R, "none"))
        out["r_opt"].append(est.reinforce(S, R, "optimal"))
        out["r_pp"].append(est.reinforce(S, R, "per_parameter"))
        out["g_none"].append(est.gpomdp(g, r, "none"))
        out["g_opt"].append(est.gpomdp(g, r, "optimal"))
        out["g_pp"].append(est.gpomdp(g, r, "per_parameter"))
    tr = {k: np.trace(np.cov(np.array(v).T)) for k, v in out.items()}
    assert tr["r_opt"] < 0.5 * tr["r_none"]
    assert tr["r_pp"] < 0.5 * tr["r_none"]
    assert tr["g_opt"] < 0.5 * tr["g_none"]
    assert tr["g_pp"] < 0.5 * tr["g_none"]
    # GPOMDP's credit assignment (rewards do not depend on later actions) helps further
    assert tr["g_opt"] < tr["r_opt"]


def test_enac_w_is_natural_gradient():
    """eNAC's w (Thm 10) estimates F^-1 grad J: with 100k episodes the angle to the
    analytic natural gradient is below 3 degrees and the relative error below 5 %."""
    p = _problem()
    _, _, r, g = _sample(p, 100_000, 7)
    w, b = est.enac(*est.episodic_terms(g, r))
    nat = p.natural_gradient(THETA)
    cos = w @ nat / np.linalg.norm(w) / np.linalg.norm(nat)
    assert np.degrees(np.arccos(min(cos, 1.0))) < 3.0
    assert np.linalg.norm(w - nat) < 0.05 * np.linalg.norm(nat)
    # the fitted constant is the expected return (baseline = value of the start)
    assert abs(b - p.expected_return(THETA)) < 0.02 * abs(p.expected_return(THETA))


def test_fisher_closed_form_matches_score_outer_products():
    p = _problem()
    _, _, r, g = _sample(p, 200_000, 3)
    S, _ = est.episodic_terms(g, r)
    np.testing.assert_allclose(S.T @ S / len(S), p.fisher(THETA), atol=0.05 * np.abs(p.fisher(THETA)).max())


def test_lstdq_and_projection_natural_gradient_on_discounted_lqg():
    """Infinite-horizon discounted LQG: NAC-LSTD-Q with the exact (quadratic) critic basis
    and the Q->A projection both point within 10 degrees of F^-1 grad J."""
    rng = np.random.default_rng(4)
    p = LinearQuadratic.random(2, rng, gamma=0.8, horizon=None, sim_horizon=50)
    th = np.r_[np.zeros(2), np.log(0.5)]
    X, U, r, a = p.simulate(p.policy, np.tile(th, (4000, 1)), np.random.default_rng(5))
    g = p.policy.grad_log(th, X[:, :-1], U)
    nat = p.natural_gradient(th)
    ang = lambda v: np.degrees(np.arccos(v @ nat / np.linalg.norm(v) / np.linalg.norm(nat)))  # noqa: E731
    w_lstd = est.lstdq(g, LinearQuadratic.quadratic_features(X), r, gamma=0.8)
    w_proj = est.projection(g, r, psi=LinearQuadratic.quadratic_features(X[:, :-1]), gamma=0.8, n_steps=30)
    assert ang(w_lstd) < 10, ang(w_lstd)
    assert ang(w_proj) < 10, ang(w_proj)


def test_mdp_exact_gradient_and_finite_difference_estimator():
    rng = np.random.default_rng(0)
    m = RandomMDP.random(rng)
    th = rng.standard_normal(9)
    e = 1e-6
    fd = np.array([(m.expected_return(th + e * v) - m.expected_return(th - e * v)) / (2 * e) for v in np.eye(9)])
    np.testing.assert_allclose(m.gradient(th), fd, rtol=1e-5, atol=1e-9)
    # (3.19) on exact returns of a smooth function recovers the gradient
    d = 1e-4 * rng.standard_normal((30, 9))
    dJ = np.array([m.expected_return(th + di) - m.expected_return(th) for di in d])
    np.testing.assert_allclose(est.finite_difference(d, dJ), m.gradient(th), rtol=1e-2, atol=1e-4)


def test_unknown_baseline_is_rejected():
    with pytest.raises(LearnerError, match="baseline must be one of"):
        est.reinforce(np.zeros((3, 2)), np.zeros(3), "optimall")
