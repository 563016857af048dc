"""Classic benchmark systems for the policy-search experiments of Sec. 3.3.2.

Each system simulates a batch of episodes at once: ``simulate(policy, thetas (B, P), rng)``
returns ``X (B, T+1, n), U (B, T, m), r (B, T), active (B, T)``; rewards are rewards
(costs enter with a minus sign). :class:`SystemEpisodes` wraps a system and a policy into
an :class:`~.episodes.Episodes` that returns histories.

* :class:`LinearQuadratic` -- LQ(G) regulation with the exact expected return, its
  gradient (complex-step, exact to rounding) and the Fisher information, for a
  :class:`~.policies.LinearGaussianPolicy`.
* :class:`RandomMDP` -- small discrete MDPs with Gibbs policies, exact gradient and Fisher.
* :class:`CartPole` -- (3.105)-(3.106), 60 Hz, cost x^T Q x + u^T R u.
* :class:`PendulumSwingUp` -- (3.108) with torque limit.
"""

from __future__ import annotations

import numpy as np

from .episodes import History
from .errors import LearnerError
from .policies import LinearGaussianPolicy, sigma_of

__all__ = ["LinearQuadratic", "RandomMDP", "CartPole", "PendulumSwingUp", "SystemEpisodes"]


def _buffers(thetas, T: int, n: int, m: int = 1):
    """The prologue every ``simulate`` shares: thetas (B, P) and the empty episode arrays
    X (B, T+1, n), U (B, T, m), r (B, T), active (B, T) (all True)."""
    thetas = np.atleast_2d(np.asarray(thetas, float))
    B = len(thetas)
    return thetas, np.empty((B, T + 1, n)), np.empty((B, T, m)), np.empty((B, T)), np.ones((B, T), bool)


def _rk4(f, s, u, h: float, substeps: int):
    """``substeps`` classical Runge-Kutta steps of length h of ``ds/dt = f(s, u)`` (u held)."""
    for _ in range(substeps):
        k1 = f(s, u)
        k2 = f(s + 0.5 * h * k1, u)
        k3 = f(s + 0.5 * h * k2, u)
        k4 = f(s + h * k3, u)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


class SystemEpisodes:
    """Episodes for a batch-simulating system and an action-space policy.

    One random stream per batch, ``SeedSequence([seed, batch_index])`` (the batch is
    simulated as one numpy computation).
    """

    returns_only = False

    def __init__(self, system, policy, *, seed: int = 0):
        self.system = system
        self.policy = policy
        self.seed = int(seed)
        self.batch_index = 0

    def evaluate(self, thetas):
        thetas = np.asarray(thetas, float)
        if thetas.ndim != 2 or thetas.shape[1] != self.policy.n_params:
            raise LearnerError(f"SystemEpisodes.evaluate: thetas must be (B, {self.policy.n_params}), got {thetas.shape}")
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, self.batch_index]))
        self.batch_index += 1
        X, U, r, a = self.system.simulate(self.policy, thetas, rng)
        return [History(X[i], U[i], r[i], a[i]) for i in range(len(thetas))]


# --------------------------------------------------------------------------- LQ(G)


class LinearQuadratic:
    """``x' = A x + b u + w``, ``w ~ N(0, W)``, ``x_0 ~ N(0, S0)``, ``r = -(x^T Q x + R u^2)``.

    With policy ``u ~ N(k^T x, sigma^2)`` the state stays zero-mean Gaussian with
    ``Sigma_{t+1} = Acl Sigma_t Acl^T + sigma^2 b b^T + W``, ``Acl = A + b k^T``, so
    ``J = sum_t gamma^t E r_t = -sum_t gamma^t (tr((Q + R k k^T) Sigma_t) + R sigma^2)``
    in closed form (finite ``horizon`` T; or ``horizon=None`` with gamma < 1: the
    discounted sum via a Lyapunov equation).

    Parameters
    ----------
    A (n, n), b (n,), Q (n, n), R float, S0 (n, n), W (n, n) or None
    gamma : float
        Discount of the objective (1.0 allowed with a finite horizon).
    horizon : int or None
        Episode length T of the objective; simulated episodes always use ``sim_horizon``.
    sim_horizon : int
        Steps simulated per episode (defaults to ``horizon``).
    """

    def __init__(self, A, b, Q, R, S0, W=None, *, gamma=1.0, horizon=20, sim_horizon=None, sigma_map="exp"):
        self.A = np.atleast_2d(np.asarray(A, float))
        n = self.A.shape[0]
        self.b = np.asarray(b, float).reshape(n)
        self.Q = np.atleast_2d(np.asarray(Q, float))
        self.R = float(R)
        self.S0 = np.atleast_2d(np.asarray(S0, float))
        self.W = np.zeros((n, n)) if W is None else np.atleast_2d(np.asarray(W, float))
        self.gamma = float(gamma)
        self.horizon = horizon
        if horizon is None and not gamma < 1:
            raise LearnerError("LinearQuadratic: horizon=None needs gamma < 1")
        self.sim_horizon = int(sim_horizon if sim_horizon is not None else horizon)
        self.n = n
        self.policy = LinearGaussianPolicy(n, sigma_map=sigma_map)

    @classmethod
    def random(cls, n, rng, *, gamma=0.9, horizon=None, sim_horizon=80, sigma_map="exp"):
        """A random stable LQG problem (spectral radius of A below 0.95) with stabilising k."""
        A = rng.standard_normal((n, n))
        A *= rng.uniform(0.5, 0.95) / max(abs(np.linalg.eigvals(A)))
        b = rng.standard_normal(n)
        L = rng.standard_normal((n, n))
        Q = L @ L.T / n + 0.1 * np.eye(n)
        return cls(A, b, Q, rng.uniform(0.1, 1.0), np.eye(n), 0.01 * np.eye(n), gamma=gamma,
                   horizon=horizon, sim_horizon=sim_horizon, sigma_map=sigma_map)

    def _Sbar(self, k, s):
        """sum_t gamma^t Sigma_t (complex-safe)."""
        Acl = self.A + np.outer(self.b, k)
        inj = s**2 * np.outer(self.b, self.b) + self.W
        n = self.n
        if self.horizon is None:
            g = self.gamma
            rhs = self.S0 + g / (1 - g) * inj
            M = np.eye(n * n) - g * np.kron(Acl, Acl)
            return np.linalg.solve(M, rhs.reshape(-1)).reshape(n, n)
        Sig = self.S0.astype(complex if np.iscomplexobj(k) or np.iscomplexobj(s) else float)
        tot = np.zeros_like(Sig)
        for t in range(self.horizon):
            tot = tot + self.gamma**t * Sig
            Sig = Acl @ Sig @ Acl.T + inj
        return tot

    def _weight_sum(self):
        if self.horizon is None:
            return 1.0 / (1.0 - self.gamma)
        return float(np.sum(self.gamma ** np.arange(self.horizon)))

    def expected_return(self, theta):
        """Exact J(theta) for theta = [k, xi] (complex theta allowed, for complex-step)."""
        k, xi = theta[:-1], theta[-1]
        s = 1 / (1 + np.exp(-xi)) if self.policy.sigma_map == "logistic" else np.exp(xi)
        Sb = self._Sbar(k, s)
        Qk = self.Q + self.R * np.outer(k, k)
        return -(np.trace(Qk @ Sb) + self.R * s**2 * self._weight_sum())

    def gradient(self, theta):
        """Exact grad J by complex-step differentiation (no subtraction, error ~ 1e-15 rel.)."""
        theta = np.asarray(theta, float)
        h = 1e-30
        out = np.empty_like(theta)
        for i in range(theta.size):
            tc = theta.astype(complex)
            tc[i] += 1j * h
            out[i] = np.imag(self.expected_return(tc)) / h
        return out

    def fisher(self, theta):
        """F = sum_t gamma^t E[grad log pi grad log pi^T] = blockdiag(Sbar / sigma^2, 2 (ds/s)^2 sum gamma^t)."""
        theta = np.asarray(theta, float)
        k, xi = theta[:-1], theta[-1]
        s, ds = sigma_of(xi, self.policy.sigma_map)
        F = np.zeros((self.n + 1, self.n + 1))
        F[:-1, :-1] = self._Sbar(k, s) / s**2
        F[-1, -1] = 2.0 * (ds / s) ** 2 * self._weight_sum()
        return F

    def natural_gradient(self, theta):
        return np.linalg.solve(self.fisher(theta), self.gradient(theta))

    def expected_rewards(self, thetas_t):
        """E r_t (T,) when step t runs its own parameters ``thetas_t[t]`` (T, n + 1)
        (complex allowed): the per-step copies whose derivatives are the terms of the
        likelihood-ratio estimators (``E[g_h r_k] = dE r_k / dtheta_h`` for h <= k)."""
        thetas_t = np.atleast_2d(thetas_t)
        cplx = np.iscomplexobj(thetas_t)
        Sig = self.S0.astype(complex if cplx else float)
        out = np.zeros(len(thetas_t), complex if cplx else float)
        for t, th in enumerate(thetas_t):
            k, xi = th[:-1], th[-1]
            s = 1 / (1 + np.exp(-xi)) if self.policy.sigma_map == "logistic" else np.exp(xi)
            out[t] = -(np.trace((self.Q + self.R * np.outer(k, k)) @ Sig) + self.R * s**2)
            Acl = self.A + np.outer(self.b, k)
            Sig = Acl @ Sig @ Acl.T + s**2 * np.outer(self.b, self.b) + self.W
        return out

    # -- the discounted infinite-horizon problem in closed form (horizon=None)
    def _require_discounted(self, what):
        if self.horizon is not None:
            raise LearnerError(f"LinearQuadratic.{what}: needs the discounted infinite-horizon problem (horizon=None)")

    def value_matrix(self, k):
        """P (n, n) of the policy's value ``V(x) = -x^T P x - c``: ``P = Q + R k k^T + gamma Acl^T P Acl``."""
        self._require_discounted("value_matrix")
        k = np.asarray(k, float)
        Acl = self.A + np.outer(self.b, k)
        n = self.n
        rhs = (self.Q + self.R * np.outer(k, k)).reshape(-1)
        return np.linalg.solve(np.eye(n * n) - self.gamma * np.kron(Acl.T, Acl.T), rhs).reshape(n, n)

    def greedy_gain(self, k):
        """Bradtke's greedy policy improvement (3.100)-(3.101): ``argmax_k' Q^pi(x, k'^T x)``
        = ``-gamma (R + gamma b^T P b)^-1 A^T P b`` with P the value matrix of gain k.
        ((3.101) prints ``b P A`` for ``b^T P A`` and drops nothing else.)"""
        P = self.value_matrix(k)
        return -self.gamma * (self.A.T @ P @ self.b) / (self.R + self.gamma * self.b @ P @ self.b)

    def compatible_natural_gradient(self, theta):
        """The natural gradient in closed form from the compatible function approximation
        (3.102)-(3.103), for theta = [k, xi] with sigma = exp(xi) (``sigma_map="exp"``).

        The advantage of ``u = k^T x + e`` is exactly linear in the compatible features:
        ``A(x, u) = -c (e^2 - sigma^2) - 2 e x^T m`` with ``c = R + gamma b^T P b`` and
        ``m = c k + gamma A^T P b``, so ``w_k = -2 sigma^2 m`` and ``w_xi = -c sigma^2``.
        (3.102)-(3.103) print ``w_k = m sigma^2`` and ``w_sigma = c sigma^3 / 2``: the
        thesis' reward ``x^T H x + R u^2`` is a cost (sign) and its factor 2 of the
        derivative of the quadratic is missing; ``w_sigma = w_xi / sigma`` converts from
        the xi parameterisation. With the step ``alpha = 1 / (2 sigma^2 c)`` the gain lands
        on :meth:`greedy_gain` (3.104, whose last line also drops a sign).
        """
        if self.policy.sigma_map != "exp":
            raise LearnerError("compatible_natural_gradient: written for sigma_map='exp'")
        k, s = np.asarray(theta[:-1], float), float(np.exp(theta[-1]))
        P = self.value_matrix(k)
        c = self.R + self.gamma * self.b @ P @ self.b
        m = c * k + self.gamma * self.A.T @ P @ self.b
        return np.r_[-2 * s**2 * m, -c * s**2]

    def optimal_gain(self):
        """The optimal deterministic gain k* of the discounted problem (discounted Riccati:
        the DARE of ``(sqrt(gamma) A, sqrt(gamma) b)``)."""
        import scipy.linalg as sla

        self._require_discounted("optimal_gain")
        g = self.gamma
        P = sla.solve_discrete_are(np.sqrt(g) * self.A, np.sqrt(g) * self.b[:, None], self.Q, np.array([[self.R]]))
        return -g * (self.b @ P @ self.A) / (self.R + g * self.b @ P @ self.b)

    def simulate(self, policy, thetas, rng):
        thetas, X, U, r, act = _buffers(thetas, self.sim_horizon, self.n)
        B, T, n = len(thetas), self.sim_horizon, self.n
        X[:, 0] = rng.multivariate_normal(np.zeros(n), self.S0, size=B)
        Wc = np.linalg.cholesky(self.W + 1e-300 * np.eye(n)) if np.any(self.W) else None
        for t in range(T):
            x = X[:, t]
            u = policy.sample_batch(thetas, x, rng)
            U[:, t] = u
            r[:, t] = -(np.einsum("bi,ij,bj->b", x, self.Q, x) + self.R * u[:, 0] ** 2)
            xn = x @ self.A.T + u * self.b
            if Wc is not None:
                xn = xn + rng.standard_normal((B, n)) @ Wc.T
            X[:, t + 1] = xn
        return X, U, r, act

    @staticmethod
    def quadratic_features(X):
        """Value features [x_i x_j (i <= j), 1] (..., n(n+1)/2 + 1): exact for LQ value functions."""
        n = X.shape[-1]
        iu = np.triu_indices(n)
        q = (X[..., :, None] * X[..., None, :])[..., iu[0], iu[1]]
        return np.concatenate([q, np.ones(X.shape[:-1] + (1,))], axis=-1)


# --------------------------------------------------------------------------- discrete MDP


class GibbsPolicy:
    """``pi(u | x) proportional to exp(theta[x, u])`` for one-hot-coded states/actions."""

    def __init__(self, n_states, n_actions):
        self.nS, self.nA = n_states, n_actions
        self.n_params = n_states * n_actions

    def probs(self, theta):
        T = np.asarray(theta, float).reshape(self.nS, self.nA)
        e = np.exp(T - T.max(1, keepdims=True))
        return e / e.sum(1, keepdims=True)

    def sample_batch(self, thetas, X, rng):
        s = X[:, 0].astype(int)
        P = np.stack([self.probs(th)[si] for th, si in zip(thetas, s)])
        u = (rng.random(len(s))[:, None] > np.cumsum(P, 1)).sum(1).clip(max=self.nA - 1)
        return u[:, None].astype(float)

    def grad_log(self, theta, X, U):
        pi = self.probs(theta)
        s = np.asarray(X)[..., 0].astype(int)
        u = np.asarray(U)[..., 0].astype(int)
        g = np.zeros(s.shape + (self.nS, self.nA))
        idx = np.indices(s.shape)
        g[(*idx, s)] = -pi[s]
        g[(*idx, s, u)] += 1.0
        return g.reshape(s.shape + (-1,))


class RandomMDP:
    """Random discrete MDP (3 states x 3 actions in Fig. 3.5) with a Gibbs policy.

    Discounted objective ``J = E sum_t gamma^t r(x_t, u_t)``, x_0 ~ d0; exact gradient
    by the policy-gradient theorem and exact Fisher ``sum_x d(x) (diag pi - pi pi^T)``.
    States are stored as a float column (one entry: the state index).
    """

    def __init__(self, P, Rw, d0, *, gamma=0.9, sim_horizon=80):
        self.P = np.asarray(P, float)  # (S, A, S)
        self.Rw = np.asarray(Rw, float)  # (S, A)
        self.d0 = np.asarray(d0, float)
        self.gamma = gamma
        self.sim_horizon = sim_horizon
        self.nS, self.nA = self.Rw.shape
        self.policy = GibbsPolicy(self.nS, self.nA)

    @classmethod
    def random(cls, rng, n_states=3, n_actions=3, **kw):
        P = rng.random((n_states, n_actions, n_states)) ** 2
        P /= P.sum(-1, keepdims=True)
        d0 = rng.random(n_states)
        return cls(P, rng.random((n_states, n_actions)), d0 / d0.sum(), **kw)

    def _solve(self, theta):
        pi = self.policy.probs(theta)
        Ppi = np.einsum("sa,sat->st", pi, self.P)
        rpi = (pi * self.Rw).sum(1)
        Minv = np.linalg.inv(np.eye(self.nS) - self.gamma * Ppi)
        V = Minv @ rpi
        Qv = self.Rw + self.gamma * self.P @ V
        d = self.d0 @ Minv
        return pi, V, Qv, d

    def expected_return(self, theta):
        return float(self.d0 @ self._solve(theta)[1])

    def gradient(self, theta):
        pi, V, Qv, d = self._solve(theta)
        return (d[:, None] * pi * (Qv - V[:, None])).reshape(-1)

    def fisher(self, theta):
        pi, _, _, d = self._solve(theta)
        F = np.zeros((self.nS * self.nA,) * 2)
        for s in range(self.nS):
            sl = slice(s * self.nA, (s + 1) * self.nA)
            F[sl, sl] = d[s] * (np.diag(pi[s]) - np.outer(pi[s], pi[s]))
        return F

    def q_values(self, theta):
        """Q^pi (S, A) and V^pi (S,) of the Gibbs policy theta."""
        _, V, Qv, _ = self._solve(theta)
        return Qv, V

    def advantages(self, theta):
        """A^pi(x, u) = Q^pi(x, u) - V^pi(x), (S, A); zero-mean under pi in every state."""
        Qv, V = self.q_values(theta)
        return Qv - V[:, None]

    def natural_gradient(self, theta):
        # F is singular along "add a constant to one state's logits"; take the minimum-norm solution
        return np.linalg.pinv(self.fisher(theta)) @ self.gradient(theta)

    def project(self, v):
        """Remove the Fisher null space (per-state constant shifts) from a parameter vector."""
        v = np.asarray(v, float).reshape(self.nS, self.nA)
        return (v - v.mean(1, keepdims=True)).reshape(-1)

    def simulate(self, policy, thetas, rng):
        thetas, X, U, r, act = _buffers(thetas, self.sim_horizon, 1)
        B, T = len(thetas), self.sim_horizon
        s = (rng.random(B)[:, None] > np.cumsum(self.d0)).sum(1).clip(max=self.nS - 1)
        X[:, 0, 0] = s
        for t in range(T):
            u = policy.sample_batch(thetas, X[:, t], rng)[:, 0].astype(int)
            U[:, t, 0] = u
            r[:, t] = self.Rw[s, u]
            s = (rng.random(B)[:, None] > np.cumsum(self.P[s, u], axis=1)).sum(1).clip(max=self.nS - 1)
            X[:, t + 1, 0] = s
        return X, U, r, act

    def onehot_features(self, X):
        return np.eye(self.nS)[np.asarray(X)[..., 0].astype(int)]


# --------------------------------------------------------------------------- cart-pole


class CartPole:
    """Cart-pole of Sec. 3.3.2.2, (3.105)-(3.106); theta = 0 is upright.

    l = 0.75 m, m = 0.15 kg, m_c = 1 kg, g = 9.81, sampled at 60 Hz (RK4, ``substeps``
    per sample), state x = [x, xd, th, thd], action F [N], reward
    ``-(x^T Q x + R F^2)`` with Q = diag(1.25, 1, 12, 0.25), R = 0.01. An episode ends
    early when |th| > ``th_fail`` or |x| > ``x_fail``; the remaining steps are charged
    the failure state's cost (so falling is never cheaper than balancing).
    """

    def __init__(self, *, horizon=200, dt=1 / 60, substeps=4, x0_range=(0.2, 0.0, 0.2, 0.0),
                 th_fail=0.7, x_fail=3.0):
        self.l, self.m, self.mc, self.g = 0.75, 0.15, 1.0, 9.81
        self.Q = np.diag([1.25, 1.0, 12.0, 0.25])
        self.R = 0.01
        self.sim_horizon = int(horizon)
        self.dt = dt
        self.substeps = substeps
        self.x0_range = np.asarray(x0_range, float)
        self.th_fail, self.x_fail = th_fail, x_fail

    def _f(self, s, F):
        x, xd, th, thd = s.T
        m, mc, l, g = self.m, self.mc, self.l, self.g
        c, sn = np.cos(th), np.sin(th)
        d = np.empty_like(s)
        d[:, 0] = xd
        d[:, 1] = (F - m * g * sn * c + m * l * thd**2 * sn) / (m + mc - m * c**2)
        d[:, 2] = thd
        d[:, 3] = (g * sn - d[:, 1] * c) / l  # from (3.105)
        return d

    def step(self, s, F):
        """State (B, 4) one sample period later under force F (B,) [N] held."""
        return _rk4(self._f, s, F, self.dt / self.substeps, self.substeps)

    def linearization(self):
        """Discrete-time (A, b) at the upright equilibrium, by central differences."""
        eps = 1e-6
        A = np.zeros((4, 4))
        for i in range(4):
            e = np.zeros((1, 4))
            e[0, i] = eps
            A[:, i] = (self.step(e, np.zeros(1)) - self.step(-e, np.zeros(1)))[0] / (2 * eps)
        b = (self.step(np.zeros((1, 4)), np.array([eps])) - self.step(np.zeros((1, 4)), np.array([-eps])))[0] / (2 * eps)
        return A, b

    def lqr_gain(self):
        """Optimal deterministic gain k (u = k^T x) of the linearised, undiscounted problem."""
        import scipy.linalg as sla

        A, b = self.linearization()
        Bm = b[:, None]
        P = sla.solve_discrete_are(A, Bm, self.Q, np.array([[self.R]]))
        K = np.linalg.solve(self.R + Bm.T @ P @ Bm, Bm.T @ P @ A)
        return -K[0]

    def simulate(self, policy, thetas, rng):
        thetas, X, U, r, act = _buffers(thetas, self.sim_horizon, 4)
        B, T = len(thetas), self.sim_horizon
        X[:, 0] = rng.uniform(-1, 1, (B, 4)) * self.x0_range
        alive = np.ones(B, bool)
        last_cost = np.zeros(B)
        for t in range(T):
            x = X[:, t]
            u = policy.sample_batch(thetas, x, rng)
            u[~alive] = 0.0
            U[:, t] = u
            cost = np.einsum("bi,ij,bj->b", x, self.Q, x) + self.R * u[:, 0] ** 2
            cost = np.where(alive, cost, last_cost)
            last_cost = cost
            r[:, t] = -cost
            act[:, t] = alive
            xn = self.step(x, u[:, 0])
            X[:, t + 1] = np.where(alive[:, None], xn, x)
            alive = alive & (np.abs(X[:, t + 1, 2]) < self.th_fail) & (np.abs(X[:, t + 1, 0]) < self.x_fail)
        return X, U, r, act


# --------------------------------------------------------------------------- pendulum swing-up


class PendulumSwingUp:
    """Underactuated pendulum of Sec. 3.3.2.3, (3.108): ``m l^2 thdd = -mu thd + m g l sin th + tau``.

    theta = 0 is upright; m = 1 kg, l = 1 m, mu = 0.05, tau_max = 5 N m; the action is
    clipped to [-tau_max, tau_max] (the printed ``max{min{tau, tau_max} - tau_max}`` is read
    as ``max{min{tau, tau_max}, -tau_max}``). Per-step cost (the printed "reward" is a
    cost: it is smallest upright)
    ``c = (th/pi)^2 - 0.01 (2/pi)^2 log cos(pi tau / (2 tau_max))``, times dt; reward = -c.
    State [th wrapped to [-pi, pi), thd]; episodes start hanging (th = pi).
    """

    def __init__(self, *, horizon=150, dt=0.05, substeps=5, th0_noise=0.1):
        self.m, self.l, self.g, self.mu, self.tau_max = 1.0, 1.0, 9.81, 0.05, 5.0
        self.sim_horizon = int(horizon)
        self.dt, self.substeps = dt, substeps
        self.th0_noise = th0_noise

    def _f(self, s, tau):
        d = np.empty_like(s)  # written in place: np.stack was half the cost of a simulation
        d[:, 0] = s[:, 1]
        a = d[:, 1]
        np.sin(s[:, 0], out=a)
        a *= self.m * self.g * self.l
        a -= self.mu * s[:, 1]
        a += tau
        a /= self.m * self.l**2
        return d

    def simulate(self, policy, thetas, rng):
        thetas, X, U, r, act = _buffers(thetas, self.sim_horizon, 2)
        B, T = len(thetas), self.sim_horizon
        s = np.stack([np.pi + self.th0_noise * rng.standard_normal(B), np.zeros(B)], axis=1)
        wrap = lambda a: (a + np.pi) % (2 * np.pi) - np.pi  # noqa: E731
        X[:, 0] = np.stack([wrap(s[:, 0]), s[:, 1]], 1)
        for t in range(T):
            u = policy.sample_batch(thetas, X[:, t], rng)
            U[:, t] = u
            tau = np.clip(u[:, 0], -self.tau_max, self.tau_max)
            # keep log cos finite at the limit
            c = (X[:, t, 0] / np.pi) ** 2 - 0.01 * (2 / np.pi) ** 2 * np.log(
                np.cos(np.pi * np.clip(tau / self.tau_max, -0.999, 0.999) / 2))
            r[:, t] = -c * self.dt
            s = _rk4(self._f, s, tau, self.dt / self.substeps, self.substeps)
            X[:, t + 1] = np.stack([wrap(s[:, 0]), s[:, 1]], 1)
        return X, U, r, act
