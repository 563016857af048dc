"""Discrete (point-attractor) dynamic movement primitive. Equations: FORMULATION.md."""

from __future__ import annotations

import math

import numpy as np

from .basis import gaussian_basis, gaussian_features
from .derivatives import derivatives, is_uniform
from .errors import PrimitiveError
from .imitation import trajectory_design
from .rollout import Rollout
from .transformation import PHASE_EPS, TransformationSystem, VectorParameter
from .validation import MIN_SAMPLES, count, demonstration, duration, finite_array, positive

DEFAULT_ALPHA_S = math.log(100.0)  # s(tau) = 0.01: the forcing term is 1 % of its start at t = tau
SCALED_MIN_FRACTION = 0.5  # auto goal scaling: |g - y0| must be >= this part of the range


class DiscreteDMP(TransformationSystem):
    """Multi-dimensional discrete DMP with one shared exponential phase.

    ::

        tau ds/dt     = -alpha_s s / (1 + coupling),   s(0) = 1,   p = -ln(s) / alpha_s
        tau^2 y''     = K (u - y) - D tau y',          K = alpha_z beta_z,  D = alpha_z
        u(s)          = g + s (y0 - g) + s a * w(p),   w(p) = sum_j psi_j(p) theta_j / sum_j psi_j(p)
        a             = (g - y0) / scale_reference  (goal-scaled dims),   1 (fixed-amplitude dims)

    (FORMULATION.md derives this and relates it to proposal eqs. 2.7-2.9.)

    Parameters
    ----------
    n_dims : int
    n_basis : int
        Gaussians per dimension, centred uniformly in normalised time ``p = t / tau``.
    tau : float
        Nominal duration [s]: without coupling the phase reaches 1 at ``t = tau``.
    y0, g : (n,) start and goal; default zeros.
    theta : (n_params,) weights, default zeros (layout: :attr:`theta`).
    scale_reference : (n,) or None
        Per dimension, the displacement ``g - y0`` at which the forcing term has unit scale
        (the demonstration's, after :meth:`fit`); ``NaN`` (or None for all) = fixed amplitude:
        the forcing term does not scale with ``g - y0``.
    alpha_z, beta_z : gains of the transformation system (default 25, alpha_z / 4: critically
        damped).
    alpha_s : phase decay; default ``ln 100`` so that ``s(tau) = 0.01``.
    channels : kinds of the dimensions (:mod:`.channels`).
    """

    def __init__(self, n_dims: int, n_basis: int = 50, *, tau: float = 1.0, y0=None, g=None,
                 theta=None, scale_reference=None, alpha_z: float = 25.0,
                 beta_z: float | None = None, alpha_s: float = DEFAULT_ALPHA_S,
                 channels=None) -> None:
        super().__init__(n_dims, n_basis, alpha_z, beta_z, channels)
        self._alpha_s = positive(alpha_s, "alpha_s")
        self._tau = duration(tau, "tau")
        self._y0 = np.zeros(self._n) if y0 is None else self._vector(y0, "y0")
        self._g = np.zeros(self._n) if g is None else self._vector(g, "g")
        if scale_reference is None:
            self._ref = np.full(self._n, np.nan)
        else:
            ref = np.array(scale_reference, dtype=float).reshape(-1)
            if ref.shape != (self._n,) or np.isinf(ref).any() or (ref == 0).any():
                raise PrimitiveError(f"scale_reference: expected shape ({self._n},) of nonzero finite values or NaN, got {scale_reference!r}")
            self._ref = ref
        self._centers, self._h = gaussian_basis(self._nb)
        # psi_j = exp(-h (p - c_j)^2) = exp(v @ E) with v = [p, 1, p^2]
        self._E = np.stack([2 * self._h * self._centers, -self._h * self._centers**2,
                            np.full(self._nb, -self._h)])
        self._v[1] = 1.0
        if theta is not None:
            self.theta = theta  # validates and derives
        else:
            self._derive()
        self._reset_state(self._y0, np.zeros(self._n))

    # --- parameters ----------------------------------------------------------------------
    @property
    def tau(self) -> float:
        """Nominal duration [s] (settable any time)."""
        return self._tau

    @tau.setter
    def tau(self, value) -> None:
        self._tau = duration(value, "tau")
        self._dirty = True
        self._params_set()

    y0 = VectorParameter("Start (n,), a copy; settable (reset() also sets it).")
    g = VectorParameter("Goal (n,), a copy; settable any time, also during an execution.")

    @property
    def alpha_s(self) -> float:
        return self._alpha_s

    @property
    def scale_reference(self) -> np.ndarray:
        """(n,) reference displacement per dimension; NaN = fixed amplitude."""
        return self._ref.copy()

    @property
    def goal_scaled(self) -> np.ndarray:
        """(n,) bool: which dimensions scale their forcing term with ``g - y0``."""
        return np.isfinite(self._ref)

    def _amplitude(self, g: np.ndarray) -> np.ndarray:
        """``a`` per dimension (..., n) for goals ``g`` (..., n)."""
        if g.ndim == 1:  # one goal (every start, reset and set): floats, the same IEEE operations
            try:
                return np.array([(gi - y0i) / r if math.isfinite(r) else 1.0
                                 for gi, y0i, r in zip(g.tolist(), self._y0.tolist(), self._ref.tolist())])
            except ZeroDivisionError:  # a zero reference displacement: numpy's inf/nan, as below
                pass
        scaled = np.isfinite(self._ref)
        ref = np.where(scaled, self._ref, 1.0)
        return np.where(scaled, (g - self._y0) / ref, 1.0)

    def _derive(self) -> None:
        # body rows: theta_j * a + (y0 - g), so psi @ body / sum(psi) = a * w(p) + (y0 - g)
        self._wfull[:, : self._n] = self._theta.T * self._amplitude(self._g) + (self._y0 - self._g)
        self._X[3] = self._g

    def _anchor(self) -> np.ndarray:
        return self._g

    def _spring_tau(self) -> float:
        return self._tau

    def _phase_tau(self) -> float:
        return self._tau

    def _fill_v(self, p: float) -> float:
        pc = p if p < 1.0 else 1.0
        v = self._v
        v[0] = pc
        v[2] = pc * pc
        return math.exp(-self._alpha_s * p)

    # --- execution -----------------------------------------------------------------------
    @property
    def phase(self) -> float:
        """Phase in [0, 1]: ``t / tau`` without coupling, 1 from the nominal end on."""
        return 1.0 if self._p >= 1.0 - PHASE_EPS else self._p

    @property
    def s(self) -> float:
        """Exponential phase variable ``s = exp(-alpha_s p)`` in (0, 1]."""
        return math.exp(-self._alpha_s * self._p)

    @property
    def done(self) -> bool:
        """Phase has reached 1 (the movement need not have settled yet)."""
        return self._p >= 1.0 - PHASE_EPS

    def reset(self, y0=None, yd0=None) -> None:
        """Restart at phase 0 from ``y0`` (n,) (default: current :attr:`y0`; a given one
        becomes :attr:`y0`) with velocity ``yd0`` (n,) [/s] (default 0)."""
        if y0 is not None:
            self.y0 = y0
        yd = np.zeros(self._n) if yd0 is None else self._vector(yd0, "yd0")
        self._reset_state(self._y0, yd)

    def _features(self, n_samples: int, dt: float):
        """Phase ``p`` (T,), ``s`` (T,) and sparse forcing features ``s psi / sum psi`` (T, N)
        of the grid ``t = k dt``; cached for the last grid."""
        key = (n_samples, dt, self._tau)
        if self._feat_key != key:
            p = np.arange(n_samples) * (dt / self._tau)
            s = np.exp(-self._alpha_s * p)
            feat = s[:, None] * gaussian_features(p, self._centers, self._h)
            self._feat = (p, s, self._sparse_features(feat))
            self._feat_key = key
        return self._feat

    def rollout(self, dt: float = 1e-3, duration: float | None = None) -> Rollout:
        """Integrate from :attr:`y0` at rest, phase 0, without coupling.

        ``duration`` [s] defaults to :attr:`tau`; samples ``t = k dt`` for ``k = 0 ..
        floor(duration / dt)``. Identical (to rounding) to :meth:`reset` then :meth:`step`
        ``(dt)`` repeatedly. Does not touch the stepping state. Returns (T, n) arrays.
        """
        r = self.rollout_batch(dt=dt, duration=duration)
        c = np.ascontiguousarray
        return Rollout(r.t, c(r.y[0]), c(r.yd[0]), c(r.ydd[0]), r.phase)

    def rollout_batch(self, thetas=None, goals=None, dt: float = 1e-3, duration: float | None = None,
                      forcing_noise=None) -> Rollout:
        """Many rollouts in one numpy computation.

        ``thetas`` (B, n_params) replace :attr:`theta`, ``goals`` (B, n) replace :attr:`g`
        (either may be None = current); everything else as :meth:`rollout`. Returns
        ``Rollout`` with ``y, yd, ydd`` of shape (B, T, n).

        ``forcing_noise`` (B, T, n): added to the forcing value ``w(p_k)`` at every sample k
        (exploration on the forcing term, proposal Fig. 3.8; the forcing value is
        ``forcing_basis(dt, duration) @ theta_d``). Zeros give the plain rollout.
        """
        dt = positive(dt, "dt")
        duration = self._tau if duration is None else positive(duration, "duration")
        th = self._batch_thetas(thetas)
        gs = self._batch_vectors(goals, "goals")
        T = self._n_samples(dt, duration)
        eps = None
        if forcing_noise is not None:
            eps = finite_array(forcing_noise, "forcing_noise")
            if eps.ndim != 3 or eps.shape[1:] != (T, self._n):
                raise PrimitiveError(f"forcing_noise: expected shape (B, {T}, {self._n}), got {eps.shape}")
        B = self._batch_size(th, gs, eps)
        p, s, feat = self._features(T, dt)
        g = self._g[None, :] if gs is None else gs  # (B or 1, n)
        a = self._amplitude(g)
        if th is None:
            w = self._theta.T[None]  # (1, N, n)
        else:
            w = th.reshape(B, self._n, self._nb).transpose(0, 2, 1)
        wa = np.broadcast_to(w * a[:, None, :], (B, self._nb, self._n))
        U = (feat @ self._weights2d(wa)).reshape(T, B, self._n)  # s a w(p)
        U += g
        U += s[:, None, None] * (self._y0 - g)
        if eps is not None:
            U += (s[:, None, None] * a[None]) * eps.transpose(1, 0, 2)
        y, yd, ydd = self._integrate(U, self._y0, np.zeros(self._n), dt)
        return Rollout(np.arange(T) * dt, y, yd, ydd, np.minimum(p, 1.0))

    def forcing_basis(self, dt: float = 1e-3, duration: float | None = None) -> np.ndarray:
        """Normalised basis activations (T, n_basis) on the grid of :meth:`rollout`: the
        forcing value of dimension d at sample k is ``forcing_basis[k] @ theta_d``."""
        dt = positive(dt, "dt")
        duration = self._tau if duration is None else positive(duration, "duration")
        p = np.arange(self._n_samples(dt, duration)) * (dt / self._tau)
        return gaussian_features(p, self._centers, self._h)

    # --- imitation -----------------------------------------------------------------------
    @classmethod
    def fit(cls, t, y, n_basis: int = 50, yd=None, ydd=None, *, channels=None,
            goal_scaling="auto", method: str = "auto", window: int | None = None,
            regularization: float = 1e-10,
            alpha_z: float = 25.0, beta_z: float | None = None,
            alpha_s: float = DEFAULT_ALPHA_S) -> "DiscreteDMP":
        """Imitate one demonstration or several of the same movement (proposal eq. 2.10).

        Parameters
        ----------
        t : (T,) [s] strictly increasing sample times; or a list of such, one per demo.
        y : (T, n) positions (or (T,) for one dimension); or a list matching ``t``.
        yd, ydd : optional velocities [/s] and accelerations [/s^2] like ``y``; when missing
            they are derived from ``y`` (:func:`.derivatives.derivatives`, window ``window``).
        goal_scaling : "auto", bool, or (n,) bools. Which dimensions scale their forcing term
            with ``g - y0`` (see FORMULATION.md). "auto": a dimension is goal-scaled when, in
            every demo, its net displacement is at least half its range (a reach); otherwise
            (a loop, a stroke that returns) its amplitude is fixed.
        method : "auto", "trajectory" or "derivatives".
            "derivatives" is proposal eq. 2.10: the attractor point that reproduces the demo,
            ``u = y + (tau^2 y'' + D tau y')/K``, is regressed on the basis. "trajectory"
            regresses the *positions* on the integrated response of the DMP (at the demo's
            own step, from rest) to each basis function: no derivatives of noisy data, and
            it minimises the reproduction error itself; it needs uniform sampling. "auto":
            "trajectory" when every demo is uniformly sampled and no yd/ydd were given.
        regularization : ridge factor, relative to the mean diagonal of the normal equations.

        Several demonstrations are averaged in phase: each is mapped onto ``p = (t - t0)/T_i``
        and all samples enter one regression; ``tau``, ``y0``, ``g`` are their means.
        The DMP gets ``tau`` = demo duration (with ``f = 0`` it then reaches 98 % of
        ``g - y0`` at ``t = T``, satisfying the 95 % rule of 2.10).
        """
        demos = _demos(t, y, yd, ydd, n_basis)
        n = demos[0][1].shape[1]
        for i, (ti, yi, _, _) in enumerate(demos):
            if yi.shape[1] != n:
                raise PrimitiveError(f"demonstration {i} y: has {yi.shape[1]} dimensions, demonstration 0 has {n}")
        dmp = cls(n, n_basis, alpha_z=alpha_z, beta_z=beta_z, alpha_s=alpha_s, channels=channels)
        starts = np.array([d[1][0] for d in demos])
        goals = np.array([d[1][-1] for d in demos])
        disp = goals - starts
        ranges = np.array([np.ptp(d[1], axis=0) for d in demos])
        scaled = _goal_scaled(goal_scaling, disp, ranges, n)
        y0m, gm, dm = starts.mean(0), goals.mean(0), disp.mean(0)
        scaled &= np.abs(dm) > 0
        if method not in ("auto", "trajectory", "derivatives"):
            raise PrimitiveError(f"method: expected 'auto', 'trajectory' or 'derivatives', got {method!r}")
        if method == "auto":
            method = "trajectory" if all(d[2] is None and d[3] is None and is_uniform(d[0]) for d in demos) else "derivatives"
        if method == "trajectory":
            for i, d in enumerate(demos):
                if not is_uniform(d[0]):
                    raise PrimitiveError(f"demonstration {i} t: method 'trajectory' needs uniform sampling; use method='derivatives'")
        K, D = dmp._K, dmp._D
        N = dmp._nb
        A = np.zeros((N, N))  # normal equations, summed over the demonstrations
        rhs = np.zeros((N, n))
        for (ti, yi, ydi, yddi), d_i, y0_i, g_i in zip(demos, disp, starts, goals):
            tau_i = float(ti[-1] - ti[0])
            a_i = np.where(scaled, d_i / np.where(scaled, dm, 1.0), 1.0)
            if method == "trajectory":
                # y = response(g + s (y0 - g)) from rest + sum_j a theta_j response(s psi_j / sum psi)
                des = trajectory_design(ti.size, N, dmp._alpha_s, K, D)
                target = (yi - np.outer(des.start, y0_i) - np.outer(des.goal, g_i)) / a_i
                A += des.gram
                rhs += des.responses @ target
                continue
            p = (ti - ti[0]) / tau_i
            s = np.exp(-dmp._alpha_s * p)
            phi = s[:, None] * gaussian_features(p, dmp._centers, dmp._h)  # (T, N): s psi / sum psi
            if ydi is None or yddi is None:
                ydi_, yddi_ = derivatives(ti, yi, window)
                ydi = ydi_ if ydi is None else ydi
                yddi = yddi_ if yddi is None else yddi
            u = yi + (tau_i**2 * yddi + D * tau_i * ydi) / K  # attractor point that produces the demo (2.10)
            r = u - g_i - s[:, None] * (y0_i - g_i)  # = s * a * w(p)
            A += phi.T @ phi
            rhs += phi.T @ (r / a_i)
        A[np.diag_indices_from(A)] += regularization * np.trace(A) / A.shape[0]
        W = np.linalg.solve(A, rhs)  # (N, n)
        dmp._tau = float(np.mean([d[0][-1] - d[0][0] for d in demos]))
        dmp._y0, dmp._g = y0m, gm
        dmp._ref = np.where(scaled, dm, np.nan)
        dmp._theta = np.ascontiguousarray(W.T)
        dmp._derive()
        dmp._reset_state(dmp._y0, np.zeros(n))
        return dmp


def _is_multi(t) -> bool:
    return isinstance(t, (list, tuple)) and len(t) > 0 and np.ndim(t[0]) >= 1


def _demos(t, y, yd, ydd, n_basis):
    n_basis = count(n_basis, "n_basis")
    min_samples = max(MIN_SAMPLES, n_basis)
    if _is_multi(t):
        if not isinstance(y, (list, tuple)) or len(y) != len(t):
            raise PrimitiveError(f"y: expected a list of {len(t)} demonstrations to match t, got {type(y).__name__}" + (f" of length {len(y)}" if isinstance(y, (list, tuple)) else ""))
        yds = [None] * len(t) if yd is None else list(yd)
        ydds = [None] * len(t) if ydd is None else list(ydd)
        if len(yds) != len(t) or len(ydds) != len(t):
            raise PrimitiveError(f"yd/ydd: expected lists of {len(t)} demonstrations to match t")
        labels = [f"demonstration {i}" for i in range(len(t))]
        items = list(zip(t, y, yds, ydds, labels))
    else:
        items = [(t, y, yd, ydd, "demonstration")]
    out = []
    for ti, yi, ydi, yddi, label in items:
        ti, yi = demonstration(ti, yi, label, min_samples)
        derived = []
        for name, v in (("yd", ydi), ("ydd", yddi)):
            if v is not None:
                v = finite_array(v, f"{label} {name}")
                if v.ndim == 1:
                    v = v[:, None]
                if v.shape != yi.shape:
                    raise PrimitiveError(f"{label} {name}: expected shape {yi.shape} like y, got {v.shape}")
            derived.append(v)
        out.append((ti, yi, derived[0], derived[1]))
    return out


def _goal_scaled(goal_scaling, disp: np.ndarray, ranges: np.ndarray, n: int) -> np.ndarray:
    if isinstance(goal_scaling, str):
        if goal_scaling != "auto":
            raise PrimitiveError(f"goal_scaling: expected 'auto', a bool or {n} bools, got {goal_scaling!r}")
        moving = ranges > 1e-9 * np.maximum(1.0, ranges.max())
        reach = np.abs(disp) >= SCALED_MIN_FRACTION * ranges
        same_sign = (np.sign(disp) == np.sign(disp[0])).all(0)
        return (moving & reach).all(0) & same_sign
    arr = np.array(goal_scaling)
    if arr.dtype != bool or arr.shape not in ((), (n,)):
        raise PrimitiveError(f"goal_scaling: expected 'auto', a bool or {n} bools, got {goal_scaling!r}")
    return np.broadcast_to(arr, (n,)).copy()
