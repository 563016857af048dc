"""Policy-gradient estimators: pure functions from sampled scores and rewards to a gradient.

Shapes: M episodes, T steps, P parameters.

* ``S`` (M, P): episode score ``sum_t gamma^t grad log pi(u_t | x_t)`` (or, for
  parameter-space exploration, ``grad log N(theta_j | mean, Sigma)``).
* ``R`` (M,): episode return.
* ``g`` (M, T, P): per-step score, zero where no action was taken.
* ``r`` (M, T): per-step reward.

Every vanilla estimator here is unbiased for ``grad J`` up to the usual O(1/M) effect of
estimating its baseline from the same samples; the natural ones estimate
``F^-1 grad J`` (3.96).
"""

from __future__ import annotations

import numpy as np

from .errors import LearnerError

__all__ = [
    "episodic_terms",
    "finite_difference",
    "reinforce",
    "parametric_baseline",
    "sum_covariance_baseline",
    "gpomdp",
    "eligibilities",
    "eligibility_weighted",
    "optimal_eligibility",
    "enac",
    "enac_closed_form",
    "gpomdp_compatible",
    "projection",
    "lstdq",
    "BASELINES_REINFORCE",
    "BASELINES_GPOMDP",
]

BASELINES_REINFORCE = ("none", "mean", "optimal", "per_parameter", "parametric", "sum_covariance")
BASELINES_GPOMDP = ("none", "time", "optimal", "per_parameter")


def _check(name, value, allowed):
    if value not in allowed:
        raise LearnerError(f"{name} must be one of {allowed}, got {value!r}")


def episodic_terms(g, r, gamma: float = 1.0):
    """Per-episode score ``S = sum_t gamma^t g_t`` (M, P) and return ``R = sum_t gamma^t r_t`` (M,)."""
    g = np.asarray(g, float)
    r = np.asarray(r, float)
    disc = gamma ** np.arange(r.shape[1])
    return np.einsum("t,mtp->mp", disc, g), r @ disc


def finite_difference(dtheta, dJ):
    """(3.19): least-squares ``g`` with ``g^T dtheta_i = J(theta + dtheta_i) - J(theta)``.

    dtheta (M, P) perturbations, dJ (M,) return differences -> g (P,).
    """
    dtheta = np.atleast_2d(np.asarray(dtheta, float))
    g, *_ = np.linalg.lstsq(dtheta, np.asarray(dJ, float), rcond=None)
    return g


def reinforce(S, R, baseline: str = "optimal", psi=None):
    """Episodic REINFORCE (3.25) with a baseline.

    ``none``: b = 0; ``mean``: b = mean R; ``optimal``: the minimum-variance scalar
    baseline of Thm 5 (3.40) ``b = <|S|^2 R> / <|S|^2>``; ``per_parameter``: one
    baseline per parameter, Thm 7 (3.48) ``b_i = <S_i^2 R> / <S_i^2>`` (minimises the
    trace of the covariance); ``sum_covariance``: the vector baseline of (3.49)
    ``b = F^-1 H 1`` that minimises the sum of *all* covariance elements
    (:func:`sum_covariance_baseline`); ``parametric``: Thm 6 (3.44)
    ``b(xi_1) = psi(xi_1)^T b_p`` with ``psi`` (M, K) the baseline features of each
    episode's start (:func:`parametric_baseline`).
    """
    _check("baseline", baseline, BASELINES_REINFORCE)
    S = np.asarray(S, float)
    R = np.asarray(R, float)
    if baseline == "none":
        b = 0.0
    elif baseline == "mean":
        b = R.mean()
    elif baseline == "optimal":
        s2 = np.einsum("mp,mp->m", S, S)
        b = (s2 @ R) / max(s2.sum(), 1e-300)
    elif baseline == "per_parameter":
        s2 = S**2
        b = (R @ s2) / np.maximum(s2.sum(0), 1e-300)  # (P,)
    elif baseline == "sum_covariance":
        b = sum_covariance_baseline(S, R)  # (P,)
    else:
        if psi is None:
            raise LearnerError("reinforce: baseline 'parametric' needs psi (M, K), the start-state features")
        psi = np.asarray(psi, float).reshape(len(R), -1)
        b = (psi @ parametric_baseline(S, R, psi))[:, None]  # (M, 1): one baseline per episode
    return np.mean(S * (R[:, None] - b), axis=0)


def parametric_baseline(S, R, psi):
    """Thm 6 (3.44)-(3.46): the minimum-variance parameters ``b_p = U^-1 v`` of a baseline
    ``b(xi_1) = psi(xi_1)^T b_p``, with ``U = <psi |S|^2 psi^T>``, ``v = <psi |S|^2 R>``.

    S (M, P) scores, R (M,) returns, psi (M, K) -> b_p (K,). The estimate minimises the
    sampled ``<|S (R - psi^T b_p)|^2>``, i.e. the trace of the estimator's covariance.
    """
    S, R, psi = (np.asarray(a, float) for a in (S, R, psi))
    s2 = np.einsum("mp,mp->m", S, S)
    U = (psi * s2[:, None]).T @ psi / len(R)
    v = psi.T @ (s2 * R) / len(R)
    return np.linalg.lstsq(U, v, rcond=None)[0]


def sum_covariance_baseline(S, R):
    """(3.49): the vector baseline ``b = F^-1 H 1`` minimising ``sum_ih Sigma_ih`` of the
    estimator ``Delta_i = <S_i (R - b_i)>``, with ``F = <S S^T>`` and ``H = <S S^T R>``
    (the thesis calls H "the Hessian"; what the proof uses is this reward-weighted second
    moment of the score, Thm 7's proof). S (M, P), R (M,) -> b (P,)."""
    S, R = np.asarray(S, float), np.asarray(R, float)
    F = S.T @ S / len(R)
    H = (S * R[:, None]).T @ S / len(R)
    return np.linalg.lstsq(F, H.sum(1), rcond=None)[0]


def gpomdp(g, r, baseline: str = "optimal", gamma: float = 1.0, lam: float = 1.0):
    """GPOMDP (3.28): ``< sum_k gamma^k (sum_{h<=k} lam^(k-h) g_h) (r_k - b_k) >``.

    Baselines per time step k: ``none``; ``time``: mean reward at k; ``optimal``: the
    minimum-variance scalar (Thm 5 applied at each k) ``b_k = <|Phi_k|^2 r_k> / <|Phi_k|^2>``;
    ``per_parameter``: Thm 7 (3.48) at each k, ``b_ki = <Phi_ki^2 r_k> / <Phi_ki^2>``,
    with ``Phi_k`` the eligibility.

    ``lam`` < 1: exponentially weighted eligibilities (3.52), ``Phi_k = sum_{h<=k}
    lam^(k-h) g_h`` -- less variance, biased towards a short planning horizon (Fig. 3.2).
    (3.52) prints a factor ``(1 - lam)`` in front, the stationary normalisation of a
    running average; it would make ``lam = 1`` (unbiased GPOMDP) the zero vector, so it is
    left out here: ``lam = 1`` is GPOMDP exactly.
    """
    _check("baseline", baseline, BASELINES_GPOMDP)
    g = np.asarray(g, float)
    r = np.asarray(r, float) * (gamma ** np.arange(np.shape(r)[1]))
    Phi = eligibilities(g, lam)  # (M, T, P)
    if baseline == "none":
        adv = r[..., None]
    elif baseline == "time":
        adv = (r - r.mean(0))[..., None]
    elif baseline == "optimal":
        p2 = np.einsum("mtp,mtp->mt", Phi, Phi)
        b = (p2 * r).sum(0) / np.maximum(p2.sum(0), 1e-300)  # (T,)
        adv = (r - b)[..., None]
    else:
        p2 = Phi**2
        b = np.einsum("mtp,mt->tp", p2, r) / np.maximum(p2.sum(0), 1e-300)  # (T, P)
        adv = r[..., None] - b
    return np.mean(np.sum(Phi * adv, axis=1), axis=0)


def eligibilities(g, lam: float = 1.0):
    """``Phi_k = sum_{h<=k} lam^(k-h) g_h`` (M, T, P) for per-step scores g (M, T, P)."""
    g = np.asarray(g, float)
    if lam == 1.0:
        return np.cumsum(g, axis=1)
    Phi = np.empty_like(g)
    acc = np.zeros(g.shape[::2])
    for t in range(g.shape[1]):
        acc = lam * acc + g[:, t]
        Phi[:, t] = acc
    return Phi


def eligibility_weighted(g, R, Lam, b=0.0):
    """(3.53): ``Delta_i = < sum_k Lam_ki g_ki (R - b) >`` for weights Lam (T, P).

    g (M, T, P) per-step scores, R (M,) returns -> (P,). ``Lam = 1`` is REINFORCE (3.25);
    ``Lam_ki = lam^(n-1-k)`` exponential forgetting.
    """
    g = np.asarray(g, float)
    adv = np.asarray(R, float) - b
    return np.einsum("mtp,tp,m->p", g, np.asarray(Lam, float), adv) / len(adv)


def optimal_eligibility(g, R, grad, b=0.0):
    """Thm 8 (3.55): the eligibility weights Lam (T, P) of minimum mean-squared error.

    With ``V_ki = g_ki (R - b)`` (per episode), each parameter's column is
    ``Lam_i = <V_i V_i^T>^-1 <V_i> dJ/dtheta_i``: the least-squares fit of the true
    gradient component by a weighted sum of the per-step terms. It needs the true gradient
    ``grad`` (P,) -- the reason the thesis calls it "rather useless" in practice -- so it is
    a yardstick for how much any eligibility weighting can gain.
    """
    g = np.asarray(g, float)
    V = g * (np.asarray(R, float) - b)[:, None, None]  # (M, T, P)
    M, T, P = V.shape
    Lam = np.empty((T, P))
    for i in range(P):
        Vi = V[:, :, i]
        Lam[:, i] = np.linalg.lstsq(Vi.T @ Vi / M, Vi.mean(0) * grad[i], rcond=None)[0]
    return Lam


def enac(S, R, *, psi0=None, ridge: float = 0.0):
    """Episodic Natural Actor-Critic (Thm 10, 3.93): regress R on [S, 1].

    Returns ``(w, b)``: w (P,) the natural gradient estimate, b the baseline (value of
    the start state; with ``psi0`` the mean fitted start value). (3.92)-(3.93) print
    ``gamma^n`` inside the sum over t; the published form (Peters & Schaal 2008) weights
    step t by ``gamma^t``, which is what :func:`episodic_terms` computes.

    ``psi0`` (M, K): start-state features for the ``psi(x_0)^T v`` term of (3.92) (the
    value of the start state when it is random; default: the constant only). Columns
    that are constant are fine: the constant is always included. ``ridge`` adds
    ``ridge * I`` on the w block.
    """
    S = np.asarray(S, float)
    R = np.asarray(R, float)
    M, P = S.shape
    X = np.hstack([S, np.ones((M, 1))] + ([] if psi0 is None else [np.asarray(psi0, float)]))
    A = X.T @ X
    if ridge:
        A[:P, :P] += ridge * np.eye(P)
    beta = np.linalg.lstsq(A, X.T @ R, rcond=None)[0]
    return beta[:P], float(X[:, P:] @ beta[P:] @ np.ones(M) / M)


def enac_closed_form(S, R):
    """Thm 10 (3.71)-(3.74): eNAC's ``(w_1, b_1)`` from its sufficient statistics.

    ``w_1 = F_1^-1 g_1``, ``b_1 = m^-1 (1 + Phi^T (m F_1 - Phi Phi^T)^-1 Phi) (r - Phi^T F_1^-1 g)``
    with ``F_1 = sum_j S_j S_j^T``, ``Phi = sum_j S_j``, ``r = sum_j R_j``,
    ``g = sum_j S_j R_j`` and ``g_1 = g - Phi b_1``: the partitioned solution (Thm 17) of
    the regression :func:`enac` solves, the same numbers to rounding.
    """
    S, R = np.asarray(S, float), np.asarray(R, float)
    m = len(R)
    F1 = S.T @ S
    Phi = S.sum(0)
    g = S.T @ R
    Fi_g = np.linalg.solve(F1, g)
    b1 = (1.0 + Phi @ np.linalg.solve(m * F1 - np.outer(Phi, Phi), Phi)) * (R.sum() - Phi @ Fi_g) / m
    return np.linalg.solve(F1, g - Phi * b1), float(b1)


def gpomdp_compatible(g, r):
    """Thm 11 (3.81)-(3.84): the compatible reward prediction of GPOMDP.

    Regress every reward r_k on ``[Phi_k, e_k]`` (the eligibility ``Phi_k = sum_{h<=k} g_h``
    and a unit vector per time step, i.e. a time-variant baseline b_k); the partitioned
    solution is ``w_2 = F_2^-1 g_2``,
    ``b_2 = m^-1 (I_n + Phibar^T (m F_2 - Phibar Phibar^T)^-1 Phibar) (rbar - Phibar^T F_2^-1 g)``
    with ``F_2 = sum_jk Phi_k Phi_k^T``, ``Phibar = sum_jk Phi_k e_k^T`` (P, n),
    ``rbar = sum_jk r_k e_k``, ``g = sum_jk Phi_k r_k``, ``g_2 = g - Phibar b_2``.
    (3.82) prints ``F_1^-1`` where the derivation (3.85)-(3.87) has ``F_2^-1``; we use F_2.

    g (M, T, P) per-step scores, r (M, T) rewards (all steps active) -> ``(w_2 (P,), b_2 (T,))``.
    """
    g, r = np.asarray(g, float), np.asarray(r, float)
    m = len(r)
    Phi = np.cumsum(g, axis=1)
    F2 = np.einsum("mtp,mtq->pq", Phi, Phi)
    Pb = Phi.sum(0).T  # (P, T)
    rb = r.sum(0)
    gv = np.einsum("mtp,mt->p", Phi, r)
    Fi_g = np.linalg.solve(F2, gv)
    Qi = (np.eye(r.shape[1]) + Pb.T @ np.linalg.solve(m * F2 - Pb @ Pb.T, Pb)) / m
    b2 = Qi @ (rb - Pb.T @ Fi_g)
    return np.linalg.solve(F2, gv - Pb @ b2), b2


def projection(g, r, *, psi=None, gamma: float = 1.0, ridge: float = 0.0, n_steps=None):
    """The Q -> A projection (3.34 with compatible features; the Monte Carlo form 3.89-3.90).

    Regress the reward-to-go ``Q_k = sum_{h>=k} gamma^(h-k) r_h`` of every active step
    on ``[g_k, psi_k]`` (compatible features plus baseline features; default ``psi = 1``).
    The w block estimates the natural gradient (Konda & Tsitsiklis 2000; Sutton et al. 2000).

    g (M, T, P), r (M, T), psi (M, T, K) or None -> w (P,). ``n_steps``: regress on the
    first n_steps steps only (their reward-to-go still runs to T), which keeps the
    truncation of an infinite-horizon problem out of the targets.
    """
    g = np.asarray(g, float)
    r = np.asarray(r, float)
    M, T, P = g.shape
    disc = gamma ** np.arange(T)
    # reward-to-go, discounted from step k on
    Q = np.cumsum((r * disc)[:, ::-1], axis=1)[:, ::-1] / disc
    if psi is None:
        psi = np.ones((M, T, 1))
    act = np.any(g != 0.0, axis=-1)
    if n_steps is not None:
        act[:, int(n_steps):] = False
    X = np.concatenate([g, psi], axis=-1)[act]
    y = Q[act]
    A = X.T @ X
    if ridge:
        A[:P, :P] += ridge * np.eye(P)
    beta = np.linalg.lstsq(A, X.T @ y, rcond=None)[0]
    return beta[:P]


def lstdq(g, psi, r, *, gamma: float, lam: float = 0.0, ridge: float = 0.0):
    """Natural Actor-Critic critic: LSTD-Q(lambda) with compatible features
    (Peters, Vijayakumar & Schaal 2003; 3.91).

    Features ``phi~_t = [g_t, psi(x_t)]``, ``phi^_t = [0, psi(x_{t+1})]``; per episode,
    ``z_{t+1} = lam z_t + phi~_t``, ``A += z (phi~_t - gamma phi^_t)^T``, ``b += z r_t``;
    ``[w, v] = A^-1 b`` and w is the natural gradient.

    g (M, T, P) scores; psi (M, T + 1, K) value features of x_0 .. x_T; r (M, T).
    Steps with g == 0 (inactive) are skipped.
    """
    g = np.asarray(g, float)
    psi = np.asarray(psi, float)
    r = np.asarray(r, float)
    M, T, P = g.shape
    K = psi.shape[-1]
    D = P + K
    A = np.zeros((D, D))
    b = np.zeros(D)
    z = np.zeros((M, D))
    act = np.any(g != 0.0, axis=-1)
    for t in range(T):
        ft = np.concatenate([g[:, t], psi[:, t]], axis=1)
        fn = np.concatenate([np.zeros((M, P)), psi[:, t + 1]], axis=1)
        z = lam * z + ft
        m = act[:, t]
        A += z[m].T @ (ft - gamma * fn)[m]
        b += z[m].T @ r[m, t]
    if ridge:
        A[:P, :P] += ridge * np.eye(P)
    beta = np.linalg.lstsq(A, b, rcond=None)[0]
    return beta[:P]
