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
    "gpomdp",
    "enac",
    "projection",
    "lstdq",
    "BASELINES_REINFORCE",
    "BASELINES_GPOMDP",
]

BASELINES_REINFORCE = ("none", "mean", "optimal", "per_parameter")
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


def reinforce(S, R, baseline: str = "optimal"):
    """Episodic REINFORCE (3.25) with a constant baseline.

    ``none``: b = 0; ``mean``: b = mean R; ``optimal``: the minimum-variance scalar
    baseline of Thm 5 (3.40) ``b = <|S|^2 R> / <|S|^2>``; ``per_parameter``: one
    baseline per parameter, Thm 7 (3.48) ``b_i = <S_i^2 R> / <S_i^2>``.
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
    else:
        s2 = S**2
        b = (R @ s2) / np.maximum(s2.sum(0), 1e-300)  # (P,)
    return np.mean(S * (R[:, None] - b), axis=0)


def gpomdp(g, r, baseline: str = "optimal", gamma: float = 1.0):
    """GPOMDP (3.28): ``< sum_k gamma^k (sum_{h<=k} g_h) (r_k - b_k) >``.

    Baselines per time step k: ``none``; ``time``: mean reward at k; ``optimal``: the
    minimum-variance scalar (Thm 5 applied at each k) ``b_k = <|Phi_k|^2 r_k> / <|Phi_k|^2>``;
    ``per_parameter``: Thm 7 (3.48) at each k, ``b_ki = <Phi_ki^2 r_k> / <Phi_ki^2>``,
    with ``Phi_k = sum_{h<=k} g_h`` the eligibility.
    """
    _check("baseline", baseline, BASELINES_GPOMDP)
    g = np.asarray(g, float)
    r = np.asarray(r, float) * (gamma ** np.arange(np.shape(r)[1]))
    Phi = np.cumsum(g, axis=1)  # (M, T, P)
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
