"""Motor-primitive tasks: Fig. 3.8 (``dmp1d``), dmpbbo's via-point task (``viapoint``)
and Kober's PoWER sample problem (``power1d``), all on ``motorik.primitives.DiscreteDMP``
(fixed-amplitude forcing, so the weights are in position units).

* ``viapoint`` -- dmpbbo's demo_bbo_of_dmps (1-D): tau = 0.5 s, y0 = 1.8, g = 4.0,
  10 basis functions, dt = 0.01, integrated to 1.5 tau; cost = max(|y(0.3 s) - 3| - 0.1, 0)
  + 5e-5 sum(ydd^2) / n_steps; weights start at 0. Peer: PI^BB with dmpbbo's settings
  (10 samples x 40 updates, eliteness 10, covariance adaptation with learning rate 0.5 and
  an eigenvalue floor at 1e-3 of the initial variance -- dmpbbo's 1.0 of 1000), and CMA-ES
  (PyPI ``cma``, default population 10). The cost is convex in the weights (the DMP is
  affine in them), so the optimum is computed exactly (:func:`viapoint_optimum`).
* ``power1d`` -- Kober's PoWER sample: dt = 0.005, T = 1 s, 10 basis functions, y0 = 0,
  g = 1, weights start at 0, return = mean_t exp(-(1 - y_t)^2) (the issue's per-step
  reward; Kober's file uses exp(-|1 - y|)); PoWER with one rollout per iteration and
  importance sampling over the 10 best rollouts.
* ``dmp1d`` -- Fig. 3.8: y0 = 0, g = 1, tau = 1 s, dt = 0.01, 10 basis functions; cost
  sum_i c1 yd_i^2 + c2 (y_N - g)^2 with c1 = 1, c2 = 1000, N the nominal end. Exploration
  in action space (noise on the forcing value at every step, :mod:`.forcing_dmp`) for
  eNAC, GPOMDP and the projection; parameter-space PoWER and CMA-ES as peers.

Recorded return: the noise-free return of the current mean after each update, against
the number of rollouts used so far. For every parameter-space method the same initial
exploration std dev is used per task.
"""

from __future__ import annotations

import numpy as np

from motorik.primitives import DiscreteDMP

from ..algorithms import PIBB, ActionPolicyGradient, EpisodicPolicyGradient, FiniteDifference, RewardWeightedEM
from ..policies import LinearGaussianPolicy
from ..systems import SystemEpisodes
from .common import command_line, run_jobs, summarise
from .forcing_dmp import ForcingNoiseDMP


# ------------------------------------------------------------------ tasks (deterministic, batched)


class ViaPointTask:
    """dmpbbo's 1-D via-point task; ``__call__(thetas (B, 10)) -> returns (B,)`` (= -cost)."""

    def __init__(self):
        self.dmp = DiscreteDMP(1, 10, tau=0.5, y0=[1.8], g=[4.0])
        self.dt, self.duration = 0.01, 0.75
        self.viapoint, self.t_via, self.radius, self.w_acc = 3.0, 0.3, 0.1, 5e-5
        rb = self.dmp.rollout_batch(thetas=np.zeros((1, 10)), dt=self.dt, duration=self.duration)
        self.i_via = int(np.argmax(rb.t >= self.t_via))  # dmpbbo's rule
        self.n_steps = rb.t.size

    def costs(self, thetas):
        rb = self.dmp.rollout_batch(thetas=np.atleast_2d(thetas), dt=self.dt, duration=self.duration)
        d = np.maximum(np.abs(rb.y[:, self.i_via, 0] - self.viapoint) - self.radius, 0.0)
        return d + self.w_acc * np.sum(rb.ydd[..., 0] ** 2, axis=1) / self.n_steps

    def __call__(self, thetas):
        return -self.costs(thetas)


def viapoint_optimum(task: ViaPointTask):
    """Exact minimum of the convex via-point cost.

    y(t_via) = c + a.theta and ydd = d + B theta are affine (DMP linear in theta), so the
    cost is hinge(|c + a.theta - 3| - r) + lam |d + B theta|^2: minimise the quadratic on the
    line a.theta = v in closed form, then over the scalar v. Returns (cost*, theta*).
    """
    from scipy.optimize import minimize_scalar

    P = 10
    rb0 = task.dmp.rollout_batch(thetas=np.zeros((1, P)), dt=task.dt, duration=task.duration)
    rbE = task.dmp.rollout_batch(thetas=np.eye(P), dt=task.dt, duration=task.duration)
    c = rb0.y[0, task.i_via, 0]
    a = rbE.y[:, task.i_via, 0] - c
    d = rb0.ydd[0, :, 0]
    B = (rbE.ydd[..., 0] - d).T  # (T, P)
    lam = task.w_acc / task.n_steps
    H = B.T @ B
    Hi = np.linalg.inv(H)

    def theta_for(v):  # min |d + B th|^2 s.t. a.th = v - c  (KKT)
        th_free = -Hi @ (B.T @ d)
        return th_free + Hi @ a * ((v - c) - a @ th_free) / (a @ Hi @ a)

    def total(v):
        th = theta_for(v)
        return max(abs(v - task.viapoint) - task.radius, 0.0) + lam * np.sum((d + B @ th) ** 2)

    res = minimize_scalar(total, bounds=(task.viapoint - 1.0, task.viapoint + 1.0), method="bounded",
                          options={"xatol": 1e-12})
    th = theta_for(res.x)
    return float(task.costs(th[None])[0]), th


class Power1DTask:
    """Kober's PoWER sample problem; returns (B,) in (0, 1]."""

    def __init__(self):
        self.dmp = DiscreteDMP(1, 10, tau=1.0, y0=[0.0], g=[1.0])
        self.dt, self.duration = 0.005, 1.0

    def __call__(self, thetas):
        rb = self.dmp.rollout_batch(thetas=np.atleast_2d(thetas), dt=self.dt, duration=self.duration)
        return np.mean(np.exp(-((1.0 - rb.y[..., 0]) ** 2)), axis=1)


class DMP1DTask:
    """Fig. 3.8 point-to-point task; deterministic return of weights (B, 10) (= -cost)."""

    c1, c2 = 1.0, 1000.0

    def __init__(self):
        self.dmp = DiscreteDMP(1, 10, tau=1.0, y0=[0.0], g=[1.0])
        self.dt, self.duration = 0.01, 1.0
        self.goal = 1.0
        self.sim = ForcingNoiseDMP(self.dmp, self.dt, self.duration, self.rewards)

    def rewards(self, y, yd, ydd):
        """Per-sample rewards of samples 1 .. T-1 (B, T-1): -c1 yd^2, plus -c2 (y_N - g)^2 at the end."""
        r = -self.c1 * yd[:, 1:] ** 2
        r[:, -1] -= self.c2 * (y[:, -1] - self.goal) ** 2
        return r

    def __call__(self, thetas):
        thetas = np.atleast_2d(thetas)
        y, yd, ydd = self.sim.trajectories(thetas)
        return self.rewards(y, yd, ydd).sum(1)


def numerical_optimum(task, P=10, x0=None):
    """Best return by L-BFGS-B on the deterministic return (numerical gradients)."""
    from scipy.optimize import minimize

    best = None
    for start in ([np.zeros(P)] if x0 is None else [x0]) + [np.full(P, 0.5), np.full(P, -0.5)]:
        r = minimize(lambda th: -float(task(th[None])[0]), start, method="L-BFGS-B", options={"maxiter": 2000})
        if best is None or r.fun < best.fun:
            best = r
    return -float(best.fun), best.x


# ------------------------------------------------------------------ parameter-space runners


def _cma_job(task, seed, budget, sigma0, P, popsize=None):
    import cma

    opts = {"seed": seed + 1, "verbose": -9}
    if popsize:
        opts["popsize"] = popsize
    es = cma.CMAEvolutionStrategy(np.zeros(P), sigma0, opts)
    rows = [(0, float(task(np.zeros((1, P)))[0]))]
    n = 0
    while n < budget:
        X = np.array(es.ask())
        es.tell(list(X), list(-task(X)))
        n += len(X)
        rows.append((n, float(task(es.mean[None])[0])))
    return rows


def _algo_job(make, task, seed, budget, P):
    algo = make(seed)
    rows = [(0, float(task(algo.theta[None])[0]))]
    n = 0
    while n < budget:
        th = algo.ask()
        algo.tell(task(th))
        n += len(th)
        rows.append((n, float(task(algo.theta[None])[0])))
    return rows


def param_methods(sigma0, P, *, nonneg=False):
    """Factories seed -> algorithm, all starting at theta = 0 with std dev sigma0."""
    z = np.zeros(P)
    return {
        "power": lambda s: RewardWeightedEM(z, sigma0, n_samples=1, n_best=10, weighting="raw" if nonneg else "exp",
                                            adapt_sigma=True, seed=s),
        "reward-weighted-em": lambda s: RewardWeightedEM(z, sigma0, n_samples=10, weighting="exp", adapt_sigma=True,
                                                         seed=s),
        "pibb": lambda s: PIBB(z, sigma0**2, n_samples=10, eliteness=10, covar_update="adapt", learning_rate=0.5,
                               min_level=1e-3 * sigma0**2, seed=s),
        # 25 samples: eNAC regresses on 2P + 1 = 21 features (mean, log sigma, constant);
        # alpha = 5 (KL step) was chosen on via-point seeds 0-3 among 1..6; the same
        # settings for REINFORCE keep the comparison one of estimators
        "enac-param": lambda s: EpisodicPolicyGradient(z, sigma0, estimator="enac", n_samples=25,
                                                       learning_rate=5.0, step="fisher", adapt_sigma=True, seed=s),
        "reinforce-param": lambda s: EpisodicPolicyGradient(z, sigma0, estimator="reinforce", baseline="optimal",
                                                            n_samples=25, learning_rate=5.0, step="fisher",
                                                            adapt_sigma=True, seed=s),
        "finite-difference": lambda s: FiniteDifference(z, 0.1 * sigma0, n_perturbations=P, learning_rate=0.2 * sigma0,
                                                        seed=s),
    }


def _param_study_job(taskname, method, seed, budget):
    task, sigma0, P, nonneg = _TASKS[taskname]()
    if method == "cma-es":
        rows = _cma_job(task, seed, budget, sigma0, P)
    else:
        rows = _algo_job(param_methods(sigma0, P, nonneg=nonneg)[method], task, seed, budget, P)
    return [(method, seed, n, R) for n, R in rows]


_TASKS = {
    "viapoint": lambda: (ViaPointTask(), 1.0, 10, False),
    "power1d": lambda: (Power1DTask(), 1.0, 10, True),
    "dmp1d": lambda: (DMP1DTask(), 0.5, 10, False),
}


# ------------------------------------------------------------------ action-space runner (dmp1d)

DMP1D_EPISODES = 25
DMP1D_METHODS = {
    "enac": dict(estimator="enac"),
    "gpomdp": dict(estimator="gpomdp", baseline="optimal"),
    "projection": dict(estimator="projection"),
}


def _dmp1d_action_job(method, seed, budget, sigma=0.5, lr=2.0):
    task = DMP1DTask()
    pol = LinearGaussianPolicy(10, sigma_map="exp")
    algo = ActionPolicyGradient(pol, np.r_[np.zeros(10), np.log(sigma)], n_episodes=DMP1D_EPISODES,
                                learning_rate=lr, step="fisher", **DMP1D_METHODS[method])
    ep = SystemEpisodes(task.sim, pol, seed=3000 + seed)
    rows = [(method, seed, 0, float(task(algo.theta[None, :-1])[0]))]
    n = 0
    while n < budget:
        algo.tell(ep.evaluate(algo.ask()))
        n += DMP1D_EPISODES
        rows.append((method, seed, n, float(task(algo.theta[None, :-1])[0])))
    return rows


# ------------------------------------------------------------------ studies


def _run_param(name, methods, seeds, out, workers, budget, r_best, note, extra_jobs=(), logy=False):
    jobs = [(name, m, s, budget) for m in methods for s in range(seeds)]
    res = run_jobs(_dispatch, [("param",) + j for j in jobs] + list(extra_jobs), workers)
    rows = [r for rr in res for r in rr]
    return summarise(name, rows, r_best, out, command_line(name, seeds, out), note=note, logy=logy)


def _dispatch(kind, *args):
    return _param_study_job(*args) if kind == "param" else _dmp1d_action_job(*args)


def run_viapoint(seeds=10, out="runs/studies", workers=2, quick=False):
    task = ViaPointTask()
    c_star, _ = viapoint_optimum(task)
    budget = 60 if quick else 400
    methods = ["pibb", "cma-es", "power", "reward-weighted-em", "enac-param", "reinforce-param", "finite-difference"]
    text = _run_param("viapoint", methods, seeds, out, workers, budget, -c_star,
                      note=f"exact optimum cost {c_star:.6g}; start cost {task.costs(np.zeros((1, 10)))[0]:.6g}; "
                           "sigma0 = 1 for every method; PI^BB = dmpbbo's settings", logy=True)
    return text + "\n" + _viapoint_target(out, c_star)


def _viapoint_target(out, c_star, tol=0.05):
    """Rollouts until the mean's cost reaches (a) PI^BB's median cost after its published
    budget of 400 rollouts (dmpbbo's result on this task) and (b) (1 + tol) x the exact optimum."""
    import csv
    from pathlib import Path

    rows = list(csv.DictReader(open(Path(out) / "viapoint.csv")))
    per = {}
    for r in rows:
        per.setdefault(r["method"], {}).setdefault(r["seed"], []).append((int(r["episode"]), -float(r["return"])))
    budget = max(e for v in per["pibb"].values() for e, _ in v)
    ref = float(np.median([v[-1][1] for v in per["pibb"].values()]))
    lines = [f"# via-point target: rollouts until cost <= PI^BB's median cost after {budget} rollouts ({ref:.5g}), "
             f"and until cost <= {1 + tol:g} x the exact optimum {c_star:.5g}; median [min, max] over seeds"]

    def first(v, level):
        h = [e for e, c in v if c <= level]
        return h[0] if h else np.nan

    for m, seeds in per.items():
        a = np.array([first(v, ref) for v in seeds.values()], float)
        b = np.array([first(v, (1 + tol) * c_star) for v in seeds.values()], float)
        fin = np.median([v[-1][1] for v in seeds.values()]) / c_star

        def fmt(x):
            ok = np.isfinite(x)
            if not ok.any():
                return f"reached 0/{len(x)}"
            return f"reached {ok.sum()}/{len(x)} median {np.median(x[ok]):.0f} [{np.min(x[ok]):.0f}, {np.max(x[ok]):.0f}]"

        lines.append(f"{m:<20} PI^BB-400 level: {fmt(a):<36} optimum: {fmt(b):<32} final cost / optimum {fin:.2f}")
    return "\n".join(lines)


def run_power1d(seeds=10, out="runs/studies", workers=2, quick=False):
    task = Power1DTask()
    r_star, _ = numerical_optimum(task)
    budget = 60 if quick else 500
    methods = ["power", "cma-es", "pibb", "reward-weighted-em", "enac-param", "reinforce-param", "finite-difference"]
    return _run_param("power1d", methods, seeds, out, workers, budget, r_star,
                      note=f"R* by L-BFGS-B on the deterministic return; sigma0 = 1")


def run_dmp1d(seeds=10, out="runs/studies", workers=2, quick=False):
    task = DMP1DTask()
    r_star, _ = numerical_optimum(task)
    budget = 100 if quick else 2000
    extra = [("action", m, s, budget) for m in DMP1D_METHODS for s in range(seeds)]
    return _run_param("dmp1d", ["power", "reward-weighted-em", "cma-es", "finite-difference"], seeds, out,
                      workers, budget, r_star,
                      note="eNAC/GPOMDP/projection explore the forcing value per step (sigma 0.5, 25 episodes/update, "
                           "step='fisher' 2); PoWER/CMA-ES explore weights (sigma0 0.5); R* by L-BFGS-B",
                      extra_jobs=extra, logy=True)
