"""Local adapter: a 1-D ``motorik.primitives.DiscreteDMP`` whose forcing term gets
exploration noise at every step (action-space exploration on a motor primitive, as in
Fig. 3.8 and Peters & Schaal 2008).

The contract's ``rollout_batch`` takes one weight vector per rollout; a per-step
perturbation of the forcing term needs the attractor-point sequence itself. The DMP
(primitives/discrete.py, FORMULATION.md) is ``tau^2 y'' = K (u - y) - D tau y'`` driven by
``u_t = g + s_t ((y0 - g) + a w_t)`` with forcing value ``w_t = feat_t . theta``; we draw
``w_t ~ N(feat_t . theta, sigma^2)`` and integrate u with the primitives' own exact
integrator (``motorik.primitives.spring.simulate``) and basis
(``motorik.primitives.basis``). With sigma = 0 this equals ``DiscreteDMP.rollout_batch``
(checked by tests/test_learners_studies.py). The "state" handed to the policy is the basis
feature vector feat_t, so :class:`~motorik.learners.policies.LinearGaussianPolicy` with
``n_states = n_basis`` is exactly this policy.
"""

from __future__ import annotations

import math

import numpy as np

from motorik.primitives import DiscreteDMP
from motorik.primitives import basis, spring

from ..policies import sigma_of


class ForcingNoiseDMP:
    """Batch simulator ``simulate(policy, thetas (B, nb + 1), rng)`` for a 1-D DMP.

    ``reward(y, yd, ydd) -> (B, T-1)``: the rewards of samples 1 .. T-1 from the (B, T)
    trajectories.
    """

    def __init__(self, dmp: DiscreteDMP, dt: float, duration: float, reward):
        if dmp.n_dims != 1:
            raise ValueError("ForcingNoiseDMP: 1-D DMPs only")
        self.dmp, self.dt, self.reward = dmp, float(dt), reward
        self.T = int(math.floor(duration / dt + 1e-9)) + 1
        p = np.arange(self.T) * (dt / dmp.tau)
        self.s = np.exp(-dmp.alpha_s * p)
        c, h = basis.gaussian_basis(dmp.n_basis)
        self.feat = basis.gaussian_features(p, c, h)  # (T, nb)
        self.K = dmp.alpha_z * dmp.beta_z
        self.D = dmp.alpha_z
        self.sim_horizon = self.T - 1

    def trajectories(self, W):
        """y, yd, ydd (B, T) for forcing values W (B, T)."""
        d = self.dmp
        y0, g = float(d.y0[0]), float(d.g[0])
        U = g + self.s * ((y0 - g) + W)  # fixed amplitude a = 1 (no scale_reference)
        y, yd = spring.simulate(np.ascontiguousarray(U), y0, 0.0, self.dt, d.tau, self.K, self.D)
        ydd = (self.K * (U - y) - self.D * d.tau * yd) / d.tau**2
        return y, yd, ydd

    def simulate(self, policy, thetas, rng):
        thetas = np.atleast_2d(thetas)
        B = len(thetas)
        sig, _ = sigma_of(thetas[:, -1], policy.sigma_map)
        eps = rng.standard_normal((B, self.T))
        # The exact integrator holds u first-order between samples, so the forcing value at
        # sample k already moves sample k. Actions are therefore the forcing values at
        # samples 1 .. T-1 (sample 0 stays noise-free) and the reward of action k is the
        # cost at sample k + 1: every reward depends only on earlier actions (GPOMDP's
        # causality holds).
        eps[:, 0] = 0.0
        W = thetas[:, :-1] @ self.feat.T + sig[:, None] * eps
        y, yd, ydd = self.trajectories(W)
        nb = self.feat.shape[1]
        X = np.empty((B, self.T, nb))
        X[:, : self.T - 1] = self.feat[1:]
        X[:, self.T - 1] = self.feat[-1]  # x_T: not used by the policy
        r = self.reward(y, yd, ydd)
        U = W[:, 1:, None]
        return X, U, r, np.ones((B, self.T - 1), bool)
