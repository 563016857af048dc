"""The proposal's theory of Sec. 3.2-3.4, each statement against an independent computation.

Theorem 6 and (3.49) (baselines), Theorem 8 and the lambda-eligibilities (3.52)-(3.55),
the closed forms of Theorems 10 and 11 (vs the regression on the same samples),
Theorem 12 (covariance of natural gradients under reparameterisation), the relations to
actor-critic, SARSA and Bradtke's Q-learning (3.99)-(3.104), and probability matching as
a natural gradient step (3.121). Closed forms are exact to rounding; sampled statements
state their seeds and tolerances.
"""

import numpy as np
import pytest
from scipy.optimize import minimize

from motorik.learners import LinearGaussianPolicy, LinearQuadratic, RandomMDP
from motorik.learners import estimators as est


def _lq(horizon=5, S0=0.5):
    A = np.array([[0.9, 0.2], [0.0, 0.8]])
    return LinearQuadratic(A, np.array([0.5, 1.0]), np.eye(2), 0.5, S0 * np.eye(2), 0.01 * np.eye(2),
                           gamma=1.0, horizon=horizon, sigma_map="exp")


THETA = np.array([-0.3, -0.4, np.log(0.5)])


def _sample(p, M, seed, theta=THETA):
    X, U, r, _ = p.simulate(p.policy, np.tile(theta, (M, 1)), np.random.default_rng(seed))
    return X, U, r, p.policy.grad_log(theta, X[:, :-1], U)


# ---------------------------------------------------------------- Theorem 6, (3.49)

def test_theorem6_parametric_baseline_minimises_the_sampled_variance_and_helps():
    """b_p = U^-1 v (3.44) is the minimiser of <|S (R - psi^T b)|^2> on the same samples
    (found independently by BFGS); with a random start state (S0 = 4 I) and psi(x0) the
    quadratic features, a baseline fitted on one batch of 2000 episodes cuts the trace of
    the covariance of REINFORCE over 300 fresh batches of 40 to below 0.8 x that of the best
    constant baseline (Thm 5) fitted the same way, and neither biases it (Lemma 4: the
    mean of the batches within 4 standard errors of grad J)."""
    p = _lq(S0=4.0)
    X, _, r, g = _sample(p, 2000, 0)
    S, R = est.episodic_terms(g, r)
    psi = LinearQuadratic.quadratic_features(X[:, 0])
    bp = est.parametric_baseline(S, R, psi)
    s2 = np.sum(S**2, 1)
    obj = lambda b: np.mean(s2 * (R - psi @ b) ** 2)  # noqa: E731
    res = minimize(obj, np.zeros(psi.shape[1]), method="BFGS", options={"gtol": 1e-12})
    assert obj(bp) <= res.fun * (1 + 1e-9)
    b_const = (s2 @ R) / s2.sum()  # Thm 5 (3.40), constant
    out = {"constant": [], "parametric": []}
    for k in range(300):
        X, _, r, g = _sample(p, 40, 1000 + k)
        S, R = est.episodic_terms(g, r)
        psi = LinearQuadratic.quadratic_features(X[:, 0])
        out["constant"].append(np.mean(S * (R - b_const)[:, None], 0))
        out["parametric"].append(np.mean(S * (R - psi @ bp)[:, None], 0))
    tr = {b: np.trace(np.cov(np.array(v).T)) for b, v in out.items()}
    assert tr["parametric"] < 0.8 * tr["constant"], tr
    for v in out.values():
        v = np.array(v)
        z = (v.mean(0) - p.gradient(THETA)) / (v.std(0, ddof=1) / np.sqrt(len(v)))
        assert np.all(np.abs(z) < 4), z
    # the estimator's own option fits b_p on the batch it corrects (what a learner does)
    X, _, r, g = _sample(p, 40, 7)
    S, R = est.episodic_terms(g, r)
    psi = LinearQuadratic.quadratic_features(X[:, 0])
    np.testing.assert_allclose(est.reinforce(S, R, "parametric", psi=psi),
                               np.mean(S * (R - psi @ est.parametric_baseline(S, R, psi))[:, None], 0), rtol=0,
                               atol=1e-12 * np.abs(S).max() * np.abs(R).max())  # a mean of products: its terms' scale


def test_349_vector_baseline_minimises_the_sum_of_all_covariance_elements():
    """(3.49): b = F^-1 H 1 minimises sum_ih E{Delta_i Delta_h} = <(sum_i S_i (R - b_i))^2>
    -- BFGS on the same samples agrees to 1e-6 --, while Thm 7's per-parameter baseline
    (3.48) minimises the trace. Over 400 batches of 50 episodes each wins its own criterion
    (1^T Cov 1 and tr Cov respectively; 0.3 % slack for the sampling of the criteria)."""
    p = _lq()
    _, _, r, g = _sample(p, 2000, 2)
    S, R = est.episodic_terms(g, r)
    b = est.sum_covariance_baseline(S, R)
    obj = lambda bb: np.mean((S * (R[:, None] - bb)).sum(1) ** 2)  # noqa: E731
    res = minimize(obj, np.zeros(3), method="BFGS", options={"gtol": 1e-12})
    np.testing.assert_allclose(b, res.x, rtol=1e-6, atol=1e-8)
    est_ = {"per_parameter": [], "sum_covariance": []}
    for k in range(400):
        _, _, r, g = _sample(p, 50, 5000 + k)
        S, R = est.episodic_terms(g, r)
        for name in est_:
            est_[name].append(est.reinforce(S, R, name))
    C = {k: np.cov(np.array(v).T) for k, v in est_.items()}
    one = np.ones(3)
    assert one @ C["sum_covariance"] @ one < 1.003 * one @ C["per_parameter"] @ one
    assert np.trace(C["per_parameter"]) < 1.003 * np.trace(C["sum_covariance"])


# ---------------------------------------------------------------- eligibilities: (3.52), Theorem 8

def _lambda_expectation(p, theta, lam):
    """E[lambda-GPOMDP without baseline] = sum_k sum_{h<=k} lam^(k-h) dE r_k / dtheta_h,
    the derivatives by complex step on per-step copies of theta (exact to rounding)."""
    T, P = p.horizon, theta.size
    D = np.zeros((T, T, P))  # D[k, h] = dE r_k / dtheta_h
    for h in range(T):
        for i in range(P):
            th = np.tile(theta.astype(complex), (T, 1))
            th[h, i] += 1e-30j
            D[:, h, i] = np.imag(p.expected_rewards(th)) / 1e-30
    w = np.array([[lam ** (k - h) if h <= k else 0.0 for h in range(T)] for k in range(T)])
    return np.einsum("kh,khp->p", w, D)


def test_lambda_eligibility_estimator_has_the_predicted_bias_and_less_variance():
    """(3.52): with lam < 1 GPOMDP estimates sum_k sum_{h<=k} lam^(k-h) dE r_k/dtheta_h
    (computed in closed form), not grad J: 100 000 episodes put the sample mean within 4
    standard errors of that prediction for lam = 0.5, and lam = 1 is the true gradient. The
    price: the angle to grad J grows as lam falls; the gain: the variance falls."""
    p = _lq(horizon=8)
    _, _, r, g = _sample(p, 100_000, 3)
    grad = p.gradient(THETA)
    np.testing.assert_allclose(_lambda_expectation(p, THETA, 1.0), grad, rtol=0, atol=1e-10 * np.abs(grad).max())
    angles, variances = [], []
    for lam in (1.0, 0.5, 0.0):
        per = np.sum(est.eligibilities(g, lam) * r[..., None], axis=1)  # per-episode terms, no baseline
        pred = _lambda_expectation(p, THETA, lam)
        z = (per.mean(0) - pred) / (per.std(0) / np.sqrt(len(per)))
        assert np.all(np.abs(z) < 4), (lam, z)
        np.testing.assert_allclose(est.gpomdp(g, r, "none", lam=lam), per.mean(0), rtol=0,
                                   atol=1e-12 * np.abs(per).max())  # two summation orders of the same terms
        angles.append(np.degrees(np.arccos(np.clip(pred @ grad / np.linalg.norm(pred) / np.linalg.norm(grad), -1, 1))))
        variances.append(np.trace(np.cov(per.T)))
    assert angles[0] < 1e-6 < angles[1] < angles[2], angles
    assert variances[0] > variances[1] > variances[2], variances


def test_theorem8_optimal_eligibilities_minimise_the_single_episode_error_only():
    """Thm 8 (3.55): Lam = <V V^T>^-1 <V> dJ/dtheta per parameter (fitted with the true
    gradient on 20 000 episodes) minimises the mean-squared error of a *single-episode*
    estimate: on 20 000 fresh episodes it beats REINFORCE (Lam = 1) and exponential
    forgetting (lam^(n-1-k), lam = 0.8). It is a shrinkage: the MSE it minimises is
    bias^2 + variance of one episode, so averaged over batches of 50 episodes -- where the
    variance term is 50x smaller -- its bias makes it *worse* than REINFORCE (measured
    24.6 vs 12.1 when written, against 29 vs 595 for single episodes); the theorem's optimum is not a batch estimator's."""
    p = _lq(horizon=6)
    grad = p.gradient(THETA)
    _, _, r, g = _sample(p, 20_000, 4)
    R = r.sum(1)
    b = R.mean()
    Lam = est.optimal_eligibility(g, R, grad, b)
    T = r.shape[1]
    weightings = {"optimal": Lam, "reinforce": np.ones((T, 3)),
                  "forgetting": np.tile(0.8 ** (T - 1 - np.arange(T))[:, None], (1, 3))}
    _, _, r, g = _sample(p, 20_000, 44)
    R = r.sum(1)
    per = {k: np.einsum("mtp,tp,m->mp", g, L, R - b) for k, L in weightings.items()}
    single = {k: np.mean(np.sum((v - grad) ** 2, 1)) for k, v in per.items()}
    assert single["optimal"] < single["reinforce"] and single["optimal"] < single["forgetting"], single
    batch = {k: np.mean(np.sum((v.reshape(400, 50, 3).mean(1) - grad) ** 2, 1)) for k, v in per.items()}
    assert batch["optimal"] > batch["reinforce"], batch


# ---------------------------------------------------------------- Theorems 10, 11: closed forms

def test_theorem10_closed_form_equals_the_enac_regression():
    p = _lq()
    _, _, r, g = _sample(p, 60, 5)
    S, R = est.episodic_terms(g, r)
    w, b = est.enac(S, R)
    wc, bc = est.enac_closed_form(S, R)
    np.testing.assert_allclose(wc, w, rtol=1e-9)
    assert bc == pytest.approx(b, rel=1e-9)


def test_theorem11_closed_form_equals_the_regression_on_the_same_samples():
    """(3.81)-(3.84) against lstsq of r_k on [Phi_k, e_k] (3.79)-(3.80), same 60 episodes."""
    p = _lq()
    _, _, r, g = _sample(p, 60, 6)
    M, T, P = g.shape
    Phi = np.cumsum(g, 1)
    X = np.concatenate([Phi.reshape(M * T, P), np.tile(np.eye(T), (M, 1))], axis=1)
    beta = np.linalg.lstsq(X, r.reshape(-1), rcond=None)[0]
    w2, b2 = est.gpomdp_compatible(g, r)
    np.testing.assert_allclose(w2, beta[:P], rtol=1e-8)
    np.testing.assert_allclose(b2, beta[P:], rtol=1e-8)


# ---------------------------------------------------------------- Theorem 12: covariance

def _normal_to_info(theta):
    """theta = [k, xi] (sigma = e^xi) -> h = [eta, lam] = [k / sigma^2, 1 / sigma^2] (Kakade's
    information form) and the Jacobian J = d theta / d h (2, 2)."""
    k, s2 = theta[0], np.exp(2 * theta[1])
    eta, lam = k / s2, 1 / s2
    J = np.array([[1 / lam, -eta / lam**2], [0.0, -0.5 / lam]])
    return np.array([eta, lam]), J


def test_theorem12_fisher_transforms_covariantly_against_the_empirical_score_covariance():
    """F(h) = J^T F(theta) J with J = d theta/d h (Thm 12's proof; the thesis writes
    grad_h theta F grad_h theta^T for the transpose convention): against the empirical
    covariance of the information-form score, computed from its own log-density
    log pi_h = eta x u - lam u^2 / 2 - (eta x)^2 / (2 lam) + log(lam) / 2, over 10^4
    episodes of a 1-D LQG (every element within 4 standard errors)."""
    p = LinearQuadratic([[0.9]], [1.0], [[1.0]], 1.0, [[1.0]], [[0.01]], gamma=1.0, horizon=10, sigma_map="exp")
    theta = np.array([-0.5, np.log(0.7)])
    h, J = _normal_to_info(theta)
    X, U, r, _ = p.simulate(p.policy, np.tile(theta, (10_000, 1)), np.random.default_rng(7))
    x, u = X[:, :-1, 0], U[..., 0]
    eta, lam = h
    gh = np.stack([x * u - eta * x**2 / lam, -u**2 / 2 + (eta * x) ** 2 / (2 * lam**2) + 1 / (2 * lam)], -1)
    Sh = gh.sum(1)
    F_emp = Sh.T @ Sh / len(Sh)
    F_pred = J.T @ p.fisher(theta) @ J
    se = np.sqrt(np.var(Sh[:, :, None] * Sh[:, None, :], axis=0) / len(Sh))
    assert np.all(np.abs(F_emp - F_pred) < 4 * se), (F_emp, F_pred, se)
    # the chain rule holds sample by sample: the h-score is J^T times the theta-score
    gth = p.policy.grad_log(theta, X[:, :-1], U)
    np.testing.assert_allclose(gh, gth @ J, rtol=1e-9, atol=1e-9)


def test_theorem12_natural_steps_agree_to_first_order_only():
    """The natural gradient is covariant: J w_h = w_theta exactly (analytically, and for
    eNAC on the same samples to rounding, since the scores transform linearly). A finite
    step is not: theta(h + a w_h) - (theta + a w_theta) shrinks like a^2 (condition iii,
    the source of Kakade's non-covariance observation): slope 2.00 +- 0.05 in log-log."""
    p = LinearQuadratic([[0.9]], [1.0], [[1.0]], 1.0, [[1.0]], [[0.01]], gamma=1.0, horizon=10, sigma_map="exp")
    theta = np.array([-0.5, np.log(0.7)])
    h, J = _normal_to_info(theta)
    w_th = p.natural_gradient(theta)
    F_h = J.T @ p.fisher(theta) @ J
    w_h = np.linalg.solve(F_h, J.T @ p.gradient(theta))
    np.testing.assert_allclose(J @ w_h, w_th, rtol=0, atol=1e-10 * np.abs(w_th).max())  # two linear solves
    _, _, r, g = _sample(p, 200, 8, theta)
    S, R = est.episodic_terms(g, r)
    np.testing.assert_allclose(J @ est.enac(S @ J, R)[0], est.enac(S, R)[0], rtol=1e-8)

    def info_to_normal(hh):
        return np.array([hh[0] / hh[1], -0.5 * np.log(hh[1])])

    alphas = np.array([1e-1, 1e-2, 1e-3])
    gap = [np.linalg.norm(info_to_normal(h + a * w_h) - (theta + a * w_th)) for a in alphas]
    slope = np.polyfit(np.log(alphas), np.log(gap), 1)[0]
    assert abs(slope - 2.0) < 0.05, (gap, slope)


# ---------------------------------------------------------------- relations (3.99)-(3.104)

def test_actor_critic_natural_gradient_is_the_advantage_table():
    """(3.99): for a tabular Gibbs policy the natural gradient is the advantage table
    A^pi(x, u) (up to the per-state constants the Fisher cannot see), so the Actor-Critic's
    TD(0) actor update, whose expectation given (x, u) is A^pi(x, u), is a natural
    gradient step. Exact on 5 random MDPs; the sampled TD errors of 20 000 transitions per
    pair average to A^pi within 4 standard errors; NAC-LSTD-Q(0) with the tabular critic
    finds the same direction (within 5 degrees on 4000 episodes)."""
    for seed in range(5):
        rng = np.random.default_rng(seed)
        m = RandomMDP.random(rng)
        th = rng.standard_normal(9)
        Adv = m.advantages(th)
        np.testing.assert_allclose(m.project(m.natural_gradient(th)), m.project(Adv.reshape(-1)), atol=1e-10)
        pi = m.policy.probs(th)
        np.testing.assert_allclose((pi * Adv).sum(1), 0.0, atol=1e-12)
    Qv, V = m.q_values(th)
    rng = np.random.default_rng(11)
    for x in range(3):
        for u in range(3):
            xn = rng.choice(3, size=20_000, p=m.P[x, u])
            td = m.Rw[x, u] + m.gamma * V[xn] - V[x]
            assert abs(td.mean() - Adv[x, u]) < 4 * td.std() / np.sqrt(len(td))
    Xs, Us, r, _ = m.simulate(m.policy, np.tile(th, (4000, 1)), np.random.default_rng(12))
    g = m.policy.grad_log(th, Xs[:, :-1], Us)
    w = m.project(est.lstdq(g, m.onehot_features(Xs), r, gamma=m.gamma))
    a = m.project(Adv.reshape(-1))
    assert np.degrees(np.arccos(w @ a / np.linalg.norm(w) / np.linalg.norm(a))) < 5


def test_sarsa_soft_greedy_step_is_the_limit_of_a_long_natural_step():
    """epsilon-soft SARSA: for pi ~ exp(theta / eps) the natural gradient is eps A^pi, and
    a natural step with a large learning rate lands on the policy greedy in Q^pi (Kakade's
    observation the thesis cites): with alpha = 1e3 the policy puts > 0.999 on
    argmax_u Q^pi(x, u) in every state of 5 random MDPs."""
    eps = 0.5
    for seed in range(5):
        rng = np.random.default_rng(100 + seed)
        m = RandomMDP.random(rng)
        th = rng.standard_normal(9)  # the Gibbs logits are theta / eps
        Adv = m.advantages(th / eps)
        w = eps * m.project(m.natural_gradient(th / eps))  # chain rule: d(th/eps)/dth = 1/eps, F scales 1/eps^2
        np.testing.assert_allclose(m.project(w), eps * m.project(Adv.reshape(-1)), atol=1e-10)
        Qv, _ = m.q_values(th / eps)
        pi_new = m.policy.probs((th + 1e3 * w) / eps)
        assert np.all(pi_new[np.arange(3), Qv.argmax(1)] > 0.999)


def test_bradtke_greedy_update_is_a_natural_gradient_step():
    """(3.100)-(3.104) on random discounted LQR problems: the closed-form natural gradient
    from the compatible function approximation equals F^-1 grad J (computed independently
    by Lyapunov sums and complex-step derivatives) to 1e-8, and the step alpha =
    1 / (2 sigma^2 (R + gamma b^T P b)) lands on Bradtke's greedy gain to 1e-10; it also
    shrinks sigma by e^-1/2, which Bradtke's greedy update cannot do."""
    for seed in range(4):
        rng = np.random.default_rng(seed)
        p = LinearQuadratic.random(3, rng, gamma=0.9, horizon=None)
        k = 0.1 * rng.standard_normal(3)
        theta = np.r_[k, np.log(0.4)]
        w = p.compatible_natural_gradient(theta)
        np.testing.assert_allclose(w, p.natural_gradient(theta), rtol=1e-8)
        P = p.value_matrix(k)
        c = p.R + p.gamma * p.b @ P @ p.b
        alpha = 1 / (2 * 0.4**2 * c)
        np.testing.assert_allclose(k + alpha * w[:-1], p.greedy_gain(k), rtol=1e-10, atol=1e-12)
        assert np.exp(theta[-1] + alpha * w[-1]) == pytest.approx(0.4 * np.exp(-0.5), rel=1e-12)


# ---------------------------------------------------------------- probability matching (3.121)

def test_probability_matching_step_is_a_natural_gradient_step():
    """For a Gaussian N(u | theta, Sigma) the exact EM step of probability matching is
    Sigma grad J / J = F^-1 grad J / J: the natural gradient with learning rate 1/J (the
    direction 3.121 predicts near the optimum holds everywhere for the mean). With an
    anisotropic Sigma, 200 000 samples put the sampled EM step within 1 degree of the
    natural gradient, while the vanilla gradient is 30+ degrees away."""
    Sigma = np.diag([4.0, 0.25])
    theta = np.array([-1.0, 1.0])
    c = np.array([1.0, -0.5])  # r(u) = exp(-|u - c|^2 / 2): J and its gradient in closed form
    Sr = Sigma + np.eye(2)
    J = np.exp(-0.5 * (theta - c) @ np.linalg.solve(Sr, theta - c)) / np.sqrt(np.linalg.det(Sr))
    grad = -J * np.linalg.solve(Sr, theta - c)
    nat = Sigma @ grad
    rng = np.random.default_rng(13)
    u = theta + rng.standard_normal((200_000, 2)) @ np.sqrt(Sigma)
    wts = np.exp(-0.5 * np.sum((u - c) ** 2, 1))
    step = wts @ (u - theta) / wts.sum()
    np.testing.assert_allclose(Sigma @ grad / J, (np.linalg.solve(np.linalg.inv(Sigma) + np.eye(2),
                                                                 np.linalg.solve(Sigma, theta) + c) - theta),
                               rtol=0, atol=1e-10 * (1.0 + np.abs(theta).max() + np.abs(c).max()))  # the exact EM mean, a product of Gaussians
    ang = lambda a, b: np.degrees(np.arccos(a @ b / np.linalg.norm(a) / np.linalg.norm(b)))  # noqa: E731
    assert ang(step, nat) < 1.0
    assert ang(grad, nat) > 30.0
