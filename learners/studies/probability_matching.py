"""Fig. 3.10: single-step probability matching.

Policy ``pi(u) = N(u | theta, 1)``, reward ``r(u) = c exp(-0.5 (u - 2)^2)`` (c = 1),
theta_0 = -2. Each iteration samples ``n`` actions and sets theta to the reward-weighted
mean (the EM step of Sec. 3.4.2). Exact EM would map theta -> (theta + 2) / 2, so the
distance to the optimum halves per iteration: after 9 iterations it is 4 / 2^9 ~ 0.008.
The return recorded is the exact J(theta) = exp(-(theta - 2)^2 / 4) / sqrt(2); the best
achievable is J(2) = 1/sqrt(2). Also compared: eNAC and REINFORCE in the same
single-step setting (same samples per iteration; step ``fisher`` alpha = 1).
"""

from __future__ import annotations

import numpy as np

from ..algorithms import EpisodicPolicyGradient, RewardWeightedEM
from .common import command_line, run_jobs, summarise

N_ITER = 20


def J(m):
    return float(np.exp(-((m - 2.0) ** 2) / 4) / np.sqrt(2))


def _job(method, seed, n):
    if method == "probability-matching":
        algo = RewardWeightedEM([-2.0], 1.0, n_samples=n, seed=seed)
    else:
        algo = EpisodicPolicyGradient([-2.0], 1.0, estimator=method, baseline="optimal", n_samples=n,
                                      learning_rate=1.0, step="fisher", seed=seed)
    rows = [(method, seed, 0, J(algo.theta[0]))]
    for i in range(N_ITER):
        u = algo.ask()
        algo.tell(np.exp(-0.5 * (u[:, 0] - 2.0) ** 2))
        rows.append((method, seed, (i + 1) * n, J(algo.theta[0])))
    return rows


def run(seeds=10, out="runs/studies", workers=2, quick=False):
    n = 100
    jobs = [(m, s, n) for m in ("probability-matching", "enac", "reinforce") for s in range(seeds)]
    rows = [r for res in run_jobs(_job, jobs, 1) for r in res]  # tiny jobs: no pool
    text = summarise("probability-matching", rows, 1 / np.sqrt(2), out, command_line("probability-matching", seeds, out),
                     note=f"{n} samples per iteration; episode = samples used")
    pm = np.array([[r[3] for r in rows if r[0] == "probability-matching" and r[1] == s] for s in range(seeds)])
    theta9 = 2.0 - 2.0 * np.sqrt(np.maximum(-np.log(np.sqrt(2) * pm[:, 9]), 0.0))
    return text + f"\n# probability matching after 9 iterations: |theta - 2| median {np.median(np.abs(theta9 - 2)):.3f} " \
                  f"(exact EM: {4 / 2**9:.3f})"
