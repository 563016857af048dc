"""Benchmark of motorik.learners: per-update overheads against peers, and the process pool.

Prints what ran, versions, medians (and IQR) over repeats, and ratios measured in the
same run:

* PI^BB ask+tell (ours) vs CMA-ES ask+tell (PyPI ``cma``) on a 10-D problem;
* eNAC / GPOMDP estimates from 50 cart-pole histories of 200 steps vs the floor of one
  ``numpy.linalg.lstsq`` of the eNAC regression's size;
* ``ProcessPoolEpisodes`` (2 workers) vs ``SerialEpisodes`` on 16 cart-pole episodes.

Run: ``.venv/bin/python bench/learners.py``.
"""

import platform
import time

import numpy as np

import motorik.learners as L


def timeit(fn, repeat=30, warm=2):
    for _ in range(warm):
        fn()
    t = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        t.append(time.perf_counter() - t0)
    t = np.array(t)
    return np.median(t), np.percentile(t, 75) - np.percentile(t, 25)


def cartpole_episode(theta, rng):
    """One cart-pole episode (module level: picklable for the pool)."""
    cp = L.CartPole(horizon=200)
    pol = L.LinearGaussianPolicy(4, sigma_map="logistic")
    X, U, r, a = cp.simulate(pol, theta[None], rng)
    return float(r.sum())


def main():
    import cma
    import scipy

    print(f"motorik.learners bench | python {platform.python_version()} numpy {np.__version__} "
          f"scipy {scipy.__version__} cma {cma.__version__} | {platform.machine()}")
    rng = np.random.default_rng(0)
    f = lambda X: -np.sum((X - 1.0) ** 2, axis=1)  # noqa: E731

    pibb = L.PIBB(np.zeros(10), 1.0, n_samples=10, seed=0)
    es = cma.CMAEvolutionStrategy(np.zeros(10), 1.0, {"seed": 1, "verbose": -9, "popsize": 10})

    def ours():
        th = pibb.ask()
        pibb.tell(f(th))

    def peer():
        X = np.array(es.ask())
        es.tell(list(X), list(-f(X)))

    a, ai = timeit(ours, 200)
    b, bi = timeit(peer, 200)
    print(f"PI^BB ask+tell (10-D, 10 samples)   {a * 1e6:8.1f} us (IQR {ai * 1e6:.1f})")
    print(f"CMA-ES ask+tell (peer, same size)   {b * 1e6:8.1f} us (IQR {bi * 1e6:.1f})   ratio ours/peer {a / b:.2f}")

    cp = L.CartPole(horizon=200)
    pol = L.LinearGaussianPolicy(4, sigma_map="logistic")
    th = np.r_[0.5 * cp.lqr_gain(), 0.0]
    hs = L.SystemEpisodes(cp, pol, seed=0).evaluate(np.tile(th, (50, 1)))
    algo_e = L.ActionPolicyGradient(pol, th, estimator="enac", n_episodes=50)
    algo_g = L.ActionPolicyGradient(pol, th, estimator="gpomdp", n_episodes=50)
    S = rng.standard_normal((50, 5))
    R = rng.standard_normal(50)
    Xf = np.hstack([S, np.ones((50, 1))])
    e, ei = timeit(lambda: algo_e.gradient(hs))
    g, gi = timeit(lambda: algo_g.gradient(hs))
    fl, fli = timeit(lambda: np.linalg.lstsq(Xf, R, rcond=None))
    print(f"eNAC gradient, 50 x 200-step hist.  {e * 1e3:8.3f} ms (IQR {ei * 1e3:.3f})   ratio to lstsq floor {e / fl:.0f}")
    print(f"GPOMDP gradient, same histories     {g * 1e3:8.3f} ms (IQR {gi * 1e3:.3f})   ratio to lstsq floor {g / fl:.0f}")
    print(f"floor: lstsq (50 x 6)               {fl * 1e6:8.1f} us")

    thetas = np.tile(th, (16, 1))
    ser = L.SerialEpisodes(cartpole_episode, returns_only=True, seed=0)
    with L.ProcessPoolEpisodes(cartpole_episode, returns_only=True, seed=0, workers=2) as pool:
        s, si = timeit(lambda: ser.evaluate(thetas), 5, 1)
        p, pi = timeit(lambda: pool.evaluate(thetas), 5, 1)
    print(f"16 cart-pole episodes, serial       {s * 1e3:8.1f} ms (IQR {si * 1e3:.1f})")
    print(f"16 cart-pole episodes, pool(2)      {p * 1e3:8.1f} ms (IQR {pi * 1e3:.1f})   speed-up {s / p:.2f}x")


if __name__ == "__main__":
    main()
