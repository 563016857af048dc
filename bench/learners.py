"""Benchmark of motorik.learners: per-update costs against peers, and learning efficiency on a
user's problem and on dmpbbo's via-point task against CMA-ES.

Prints what ran, versions, medians with p10/p90 over repeats, and ratios measured in the
same run:

* PI^BB and PoWER ask+tell (ours) vs CMA-ES ask+tell (PyPI ``cma``), 10-D, 10 samples;
* the eNAC regression for 10 parameters and 20 episodes vs the floor of one
  ``numpy.linalg.lstsq`` of the same size;
* eNAC / GPOMDP estimates from 50 cart-pole histories of 200 steps;
* ``ProcessPoolEpisodes`` (2 workers) vs ``SerialEpisodes`` on 16 cart-pole episodes;
* learning efficiency: the point mass of ``motorik.learners.examples.point_mass`` (1000
  rollouts) and the via-point task (400 rollouts), every learner and CMA-ES at the same
  budget and the same tuning (7-point grid of the learning rate or initial exploration on
  seeds 1000-1002; reported on seeds 0..N-1): rollouts to the level, median [p10, p90],
  and the ratio to CMA-ES. Where a method loses to CMA-ES the table says so.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/learners.py [--seeds 10] [--skip-efficiency]``.
Timings on a shared machine are noisy: compare the ratios, measured in the same run.
"""

import argparse
import os
import sys
import platform
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # the checkout, for lab/

import numpy as np

import motorik.learners as L
from motorik.learners import estimators as est


def timeit(fn, repeat=30, warm=2):
    for _ in range(warm):
        fn()
    t = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        t.append(time.perf_counter() - t0)
    t = np.array(t)
    return np.median(t), np.percentile(t, 10), np.percentile(t, 90)


def fmt(t, unit=1e6, u="us"):
    m, lo, hi = t
    return f"{m * unit:8.1f} {u} [p10 {lo * unit:.1f}, p90 {hi * unit:.1f}]"


def cartpole_episode(theta, rng):
    """One cart-pole episode (module level: picklable for the pool)."""
    cp = L.CartPole(horizon=200)
    pol = L.LinearGaussianPolicy(4, sigma_map="logistic")
    X, U, r, a = cp.simulate(pol, theta[None], rng)
    return float(r.sum())


def update_costs():
    import cma

    f = lambda X: -np.sum((X - 1.0) ** 2, axis=1)  # noqa: E731
    pibb = L.PIBB(np.zeros(10), 1.0, n_samples=10, seed=0)
    power = L.RewardWeightedEM(np.zeros(10), 1.0, n_samples=10, n_best=10, weighting="exp", adapt_sigma=True, seed=0)
    es = cma.CMAEvolutionStrategy(np.zeros(10), 1.0, {"seed": 1, "verbose": -9, "popsize": 10})

    def ours(algo):
        def fn():
            th = algo.ask()
            algo.tell(f(th))
        return fn

    def peer():
        X = np.array(es.ask())
        es.tell(list(X), list(-f(X)))

    c = timeit(peer, 300)
    for name, algo in (("PI^BB", pibb), ("PoWER", power)):
        a = timeit(ours(algo), 300)
        print(f"{name} ask+tell (10-D, 10 samples)   {fmt(a)}   ratio ours/CMA-ES {a[0] / c[0]:.2f} (target <= 0.3)")
    print(f"CMA-ES ask+tell (peer, same size)   {fmt(c)}")

    rng = np.random.default_rng(0)
    S, R = rng.standard_normal((20, 10)), rng.standard_normal(20)
    Xf = np.hstack([S, np.ones((20, 1))])
    e = timeit(lambda: est.enac(S, R), 2000)
    fl = timeit(lambda: np.linalg.lstsq(Xf, R, rcond=None), 2000)
    print(f"eNAC regression (10 params, 20 ep.) {fmt(e)}   ratio to the lstsq floor {e[0] / fl[0]:.2f} (target <= 50 us)")
    print(f"floor: lstsq (20 x 11)              {fmt(fl)}")

    cp = L.CartPole(horizon=200)
    pol = L.LinearGaussianPolicy(4, sigma_map="logistic")
    th = np.r_[0.5 * cp.lqr_gain(), 0.0]
    hs = L.SystemEpisodes(cp, pol, seed=0).evaluate(np.tile(th, (50, 1)))
    algo_e = L.ActionPolicyGradient(pol, th, estimator="enac", n_episodes=50)
    algo_g = L.ActionPolicyGradient(pol, th, estimator="gpomdp", n_episodes=50)
    ge = timeit(lambda: algo_e.gradient(hs))
    gg = timeit(lambda: algo_g.gradient(hs))
    print(f"eNAC gradient, 50 x 200-step hist.  {fmt(ge, 1e3, 'ms')}")
    print(f"GPOMDP gradient, same histories     {fmt(gg, 1e3, 'ms')}   ratio GPOMDP/eNAC {gg[0] / ge[0]:.2f}")

    thetas = np.tile(th, (16, 1))
    ser = L.SerialEpisodes(cartpole_episode, returns_only=True, seed=0)
    with L.ProcessPoolEpisodes(cartpole_episode, returns_only=True, seed=0, workers=2) as pool:
        s = timeit(lambda: ser.evaluate(thetas), 5, 1)
        p = timeit(lambda: pool.evaluate(thetas), 5, 1)
    print(f"16 cart-pole episodes, serial       {fmt(s, 1e3, 'ms')}")
    print(f"16 cart-pole episodes, pool(2)      {fmt(p, 1e3, 'ms')}   speed-up {s[0] / p[0]:.2f}x")


def _table(title, reach, finals, budget, level_text):
    cma = reach["cma-es"]
    cm = np.median(np.where(np.isfinite(cma), cma, 2 * budget))
    print(f"\n{title}: rollouts to {level_text} (budget {budget}; 'never' = not within the budget)")
    print(f"{'method':<24} {'reached':>8}  {'median':>7} {'p10':>6} {'p90':>6}  {'vs CMA-ES':>10}  final return (median)")
    losers = []
    for m, r in reach.items():
        ok = np.isfinite(r)
        rc = np.where(ok, r, 2 * budget)
        med = np.median(rc)
        ratio = med / cm
        tag = f"{ratio:9.2f}x"
        if m != "cma-es" and ratio > 1.0:
            losers.append((m, ratio))
        show = lambda v: f"{v:6.0f}" if v <= budget else " never"  # noqa: E731
        print(f"{m:<24} {ok.sum():>3}/{len(r):<4}  {show(med):>7} {show(np.percentile(rc, 10))} "
              f"{show(np.percentile(rc, 90))}  {tag}  {np.median(finals[m]):.5g}")
    if losers:
        print("slower than CMA-ES (median rollouts to the level): " +
              ", ".join(f"{m} ({r:.1f}x)" for m, r in sorted(losers, key=lambda x: -x[1])))


def efficiency(seeds, workers, out):
    from lab.learners import dmp_studies, pointmass
    from lab.learners.common import curves

    t0 = time.time()
    pointmass.run(seeds=seeds, out=out, workers=workers)
    tab, level = pointmass.table(out)
    _table(f"point mass (2-D, 50 steps), {seeds} seeds", {m: r for m, (r, _) in tab.items()},
           {m: f for m, (_, f) in tab.items()}, pointmass.BUDGET, f"95 % of the way from -6.25 to R* (level {level:.4g})")
    dmp_studies.run_viapoint(seeds=seeds, out=out, workers=workers)
    reach, lv = dmp_studies.rollouts_to_level(out, "viapoint")
    finals = {m: y[:, -1] for m, (e, y, _) in curves(dmp_studies._rows(out, "viapoint")).items()}
    _table(f"via-point (dmpbbo), {seeds} seeds", reach, finals, 400, f"PI^BB's median cost after 400 rollouts "
                                                                     f"({-lv:.4g})")
    print(f"(efficiency runs: {time.time() - t0:.0f} s wall, tuning included; CSVs and PNGs in {out})")


def main():
    import cma
    import scipy

    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="runs/bench_learners")
    ap.add_argument("--skip-efficiency", action="store_true")
    a = ap.parse_args()
    print(f"motorik.learners bench | python {platform.python_version()} numpy {np.__version__} "
          f"scipy {scipy.__version__} cma {cma.__version__} | {platform.machine()} | "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')} | load {os.getloadavg()[0]:.1f}")
    update_costs()
    if not a.skip_efficiency:
        efficiency(a.seeds, a.workers, a.out)


if __name__ == "__main__":
    main()
