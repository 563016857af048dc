"""Several seeds of one action-space learner run in lockstep: one batch simulation per
update for all of them (the batch simulators are vectorised, so K seeds cost far less
than K runs). Each seed has its own algorithm; the episodes of one update share one
random stream, ``SeedSequence([stream, update])``."""
from __future__ import annotations

import numpy as np

from motorik.learners.episodes import History

__all__ = ["run_lockstep"]


def run_lockstep(system, policy, algos, n_updates: int, *, stream: int, evaluate=None, eval_every: int = 1):
    """Run ``algos`` (one per seed) for ``n_updates`` on ``system``.

    evaluate : optional callable thetas (K, P) -> (K,) noise-free returns of the means.
    Returns per algorithm a list of (episodes so far, batch mean return, evaluated return
    or NaN), starting with the start (0, NaN, evaluate(theta_0)).
    """
    K = len(algos)
    out = [[] for _ in range(K)]

    def record(u, n, batch):
        ev = np.full(K, np.nan)
        if evaluate is not None and (u % eval_every == 0 or u == n_updates):
            ev = evaluate(np.array([a.theta for a in algos]))
        for i in range(K):
            out[i].append((n[i], batch[i], float(ev[i])))

    n = np.zeros(K, int)
    record(0, n, np.full(K, np.nan))
    for u in range(1, n_updates + 1):
        asks = [a.ask() for a in algos]
        X, U, r, act = system.simulate(policy, np.vstack(asks), np.random.default_rng([stream, u]))
        i0 = 0
        batch = np.empty(K)
        for i, (a, th) in enumerate(zip(algos, asks)):
            sl = slice(i0, i0 + len(th))
            hs = [History(X[j], U[j], r[j], act[j]) for j in range(sl.start, sl.stop)]
            batch[i] = r[sl].sum(1).mean()
            a.tell(hs)
            n[i] += len(th)
            i0 = sl.stop
        record(u, n, batch)
    return out
