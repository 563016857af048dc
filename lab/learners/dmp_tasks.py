"""Motor-primitive tasks: Fig. 3.8 (``dmp1d``), dmpbbo's via-point task (``viapoint``)
and Kober's PoWER sample problem (``power1d``), all on ``motorik.primitives.DiscreteDMP``
(fixed-amplitude forcing, so the weights are in position units). The studies that run
them are in :mod:`.dmp_studies`; here the tasks, their exact or numerical optima, and
their registration as parameter-space tasks (:mod:`.param_runner`).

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

Recorded return: the noise-free return of the current mean, against the number of
rollouts used so far (all three tasks are deterministic).
"""

from __future__ import annotations

import numpy as np

from motorik.primitives import DiscreteDMP

from .forcing_dmp import ForcingNoiseDMP
from .param_runner import TASKS, ParamTask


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


# ------------------------------------------------------------------ registration


def _deterministic(task, theta0, sigma0, *, nonneg=False, lr_center=1.0):
    return ParamTask(lambda th, rng: task(th), lambda th: task(np.atleast_2d(th)), theta0, sigma0,
                     nonneg=nonneg, lr_center=lr_center)


# sigma0: the exploration of the earlier studies (1.0; dmp1d 0.5); lr_center: the middle of
# the gradient methods' grids (eNAC's KL step of 4-5 was the usable range on these tasks)
TASKS["viapoint"] = lambda: _deterministic(ViaPointTask(), np.zeros(10), 1.0, lr_center=4.0)
TASKS["power1d"] = lambda: _deterministic(Power1DTask(), np.zeros(10), 1.0, nonneg=True, lr_center=2.0)
TASKS["dmp1d"] = lambda: _deterministic(DMP1DTask(), np.zeros(10), 0.5, lr_center=2.0)
