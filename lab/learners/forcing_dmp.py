"""A 1-D ``motorik.primitives.DiscreteDMP`` whose forcing term gets exploration noise at every
step: action-space exploration on a motor primitive (Fig. 3.8, Peters & Schaal 2008).

Only the primitives' public API is used: ``DiscreteDMP.rollout_batch(forcing_noise=...)``
adds per-sample noise to the forcing value ``w_k = forcing_basis[k] . theta``, which is the
mean action of the policy ``w_k ~ N(feat_k . theta, sigma^2)``. The "state" handed to the
policy is the basis feature vector ``feat_k``, so
:class:`~motorik.learners.policies.LinearGaussianPolicy` with ``n_inputs = n_basis`` is
exactly this policy. With sigma = 0 the rollout is ``DiscreteDMP.rollout_batch``
(tests/test_learners_studies.py).
"""

from __future__ import annotations

import numpy as np

from motorik.primitives import DiscreteDMP

from motorik.learners.errors import LearnerError
from motorik.learners.policies import sigma_of


class ForcingNoiseDMP:
    """Batch simulator ``simulate(policy, thetas (B, nb + 1), rng)`` for a 1-D DMP.

    ``reward(y, yd, ydd) -> (B, T-1)``: the rewards of samples 1 .. T-1 from the (B, T)
    trajectories.
    """

    def __init__(self, dmp: DiscreteDMP, dt: float, duration: float, reward):
        if dmp.n_dims != 1:
            raise LearnerError("ForcingNoiseDMP: 1-D DMPs only", field="dmp")
        self.dmp, self.dt, self.duration, self.reward = dmp, float(dt), float(duration), reward
        self.feat = dmp.forcing_basis(dt=self.dt, duration=self.duration)  # (T, nb)
        self.T = self.feat.shape[0]
        self.sim_horizon = self.T - 1

    def trajectories(self, weights, noise=None):
        """y, yd, ydd (B, T) for weights (B, nb) and forcing noise (B, T) (None: none)."""
        W = np.atleast_2d(weights)
        eps = None if noise is None else np.asarray(noise, float)[..., None]
        rb = self.dmp.rollout_batch(thetas=W, dt=self.dt, duration=self.duration, forcing_noise=eps)
        return rb.y[..., 0], rb.yd[..., 0], rb.ydd[..., 0]

    def simulate(self, policy, thetas, rng):
        thetas = np.atleast_2d(thetas)
        B = len(thetas)
        sig, _ = sigma_of(thetas[:, -1], policy.sigma_map)
        eps = sig[:, None] * rng.standard_normal((B, self.T))
        # The exact integrator holds u first-order between samples, so the forcing value at
        # sample k already moves sample k. Actions are therefore the forcing values at
        # samples 1 .. T-1 (sample 0 stays noise-free) and the reward of action k is the
        # cost at sample k + 1: every reward depends only on earlier actions (GPOMDP's
        # causality holds).
        eps[:, 0] = 0.0
        y, yd, ydd = self.trajectories(thetas[:, :-1], eps)
        nb = self.feat.shape[1]
        X = np.empty((B, self.T, nb))
        X[:, : self.T - 1] = self.feat[1:]
        X[:, self.T - 1] = self.feat[-1]  # x_T: not used by the policy
        U = (thetas[:, :-1] @ self.feat.T + eps)[:, 1:, None]
        return X, U, self.reward(y, yd, ydd), np.ones((B, self.T - 1), bool)
