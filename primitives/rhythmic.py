"""Rhythmic (limit-cycle) dynamic movement primitive. Equations: FORMULATION.md."""

from __future__ import annotations

import math

import numpy as np

from .basis import von_mises_basis, von_mises_features
from .derivatives import derivatives
from .discrete import _demos
from .errors import PrimitiveError
from .period import estimate_period
from .rollout import Rollout
from .transformation import PHASE_EPS, TransformationSystem, VectorParameter
from .validation import duration, positive


class RhythmicDMP(TransformationSystem):
    """Multi-dimensional rhythmic DMP with one shared phase (Ijspeert et al. 2002/2003).

    ::

        dp/dt          = 1 / (period (1 + coupling))       p: cycles, phase = p mod 1
        tau^2 y''      = K (u - y) - D tau y',             tau = period / (2 pi)
        u(p)           = g + amplitude * w(p),             w(p) = sum_j psi_j theta_j / sum_j psi_j
        psi_j(p)       = exp(h (cos(2 pi (p - c_j)) - 1))  (von Mises, c_j = j / n_basis)

    ``g`` is the anchor (centre of the oscillation), ``amplitude`` (scalar or (n,)) scales it,
    ``period`` [s] sets the frequency; all settable any time. Changing ``period`` changes the
    spring's time constant with it, so the limit cycle keeps its shape.

    Parameters
    ----------
    n_dims, n_basis : int
    period : float [s]
    amplitude : float or (n,)
    g : (n,) anchor, default zeros
    y0, yd0 : (n,) state that :meth:`reset` starts from by default (default g and 0;
        :meth:`fit` sets the demonstration's first sample).
    theta : (n_params,) weights (layout: :attr:`theta`), units of the dimensions.
    n_cycles : int or None; when given, :attr:`done` after that many cycles.
    """

    def __init__(self, n_dims: int, n_basis: int = 50, *, period: float = 1.0, amplitude=1.0,
                 g=None, y0=None, yd0=None, theta=None, n_cycles: int | None = None,
                 alpha_z: float = 25.0, beta_z: float | None = None, channels=None) -> None:
        super().__init__(n_dims, n_basis, alpha_z, beta_z, channels)
        self._period = duration(period, "period")
        self._amp = self._vector(amplitude, "amplitude")
        self._g = np.zeros(self._n) if g is None else self._vector(g, "g")
        self._y0 = self._g.copy() if y0 is None else self._vector(y0, "y0")
        self._yd0 = np.zeros(self._n) if yd0 is None else self._vector(yd0, "yd0")
        if n_cycles is not None and (isinstance(n_cycles, bool) or not isinstance(n_cycles, (int, np.integer)) or n_cycles < 1):
            raise PrimitiveError(f"n_cycles: expected None or an integer >= 1, got {n_cycles!r}")
        self._n_cycles = None if n_cycles is None else int(n_cycles)
        self._centers, self._h = von_mises_basis(self._nb)
        ang = 2 * np.pi * self._centers
        # psi_j = exp(h cos(2 pi p - 2 pi c_j) - h) = exp(v @ E), v = [cos 2 pi p, sin 2 pi p, 1]
        self._E = np.stack([self._h * np.cos(ang), self._h * np.sin(ang), np.full(self._nb, -self._h)])
        self._v[2] = 1.0
        if theta is not None:
            self.theta = theta
        else:
            self._derive()
        self._reset_state(self._y0, self._yd0)

    # --- parameters ----------------------------------------------------------------------
    @property
    def period(self) -> float:
        """Period [s] of one cycle (settable any time)."""
        return self._period

    @period.setter
    def period(self, value) -> None:
        self._period = duration(value, "period")
        self._dirty = True
        self._params_set()

    @property
    def tau(self) -> float:
        """Spring time constant ``period / (2 pi)`` [s]; setting it sets the period."""
        return self._period / (2 * np.pi)

    @tau.setter
    def tau(self, value) -> None:
        self.period = 2 * np.pi * positive(value, "tau")

    amplitude = VectorParameter("(n,) scale of the oscillation about the anchor ``g``, a copy.", attr="_amp")
    g = VectorParameter("Anchor (n,) (centre of the oscillation), a copy.")
    # start state of reset(): nothing derived depends on it
    y0 = VectorParameter("Start (n,) that reset() starts from by default, a copy.", derived=False)
    yd0 = VectorParameter("Start velocity (n,) [/s] that reset() starts from by default, a copy.", derived=False)

    @property
    def n_cycles(self) -> int | None:
        return self._n_cycles

    @n_cycles.setter
    def n_cycles(self, value) -> None:
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1):
            raise PrimitiveError(f"n_cycles: expected None or an integer >= 1, got {value!r}")
        self._n_cycles = None if value is None else int(value)

    def _derive(self) -> None:
        self._wfull[:, : self._n] = self._theta.T * self._amp
        self._X[3] = self._g

    def _anchor(self) -> np.ndarray:
        return self._g

    def _spring_tau(self) -> float:
        return self._period / (2 * np.pi)

    def _phase_tau(self) -> float:
        return self._period

    def _fill_v(self, p: float) -> float:
        a = 2 * math.pi * p
        self._v[0] = math.cos(a)
        self._v[1] = math.sin(a)
        return 1.0

    # --- execution -----------------------------------------------------------------------
    @property
    def phase(self) -> float:
        """Phase within the current cycle, in [0, 1)."""
        f = self._p - math.floor(self._p + PHASE_EPS)
        return f if f > 0.0 else 0.0

    @property
    def cycles(self) -> int:
        """Number of completed cycles."""
        return int(math.floor(self._p + PHASE_EPS))

    @property
    def done(self) -> bool:
        """True once ``n_cycles`` cycles are complete; never when ``n_cycles`` is None."""
        return self._n_cycles is not None and self._p >= self._n_cycles - PHASE_EPS

    def reset(self, y0=None, yd0=None) -> None:
        """Restart at phase 0 from ``y0`` (default :attr:`y0`) with velocity ``yd0``
        (default :attr:`yd0`); given values become the new defaults."""
        if y0 is not None:
            self.y0 = y0
        if yd0 is not None:
            self.yd0 = yd0
        self._reset_state(self._y0, self._yd0)

    def rollout(self, dt: float = 1e-3, duration: float | None = None) -> Rollout:
        """Integrate from :attr:`y0`, :attr:`yd0` at phase 0 without coupling; (T, n) arrays.

        ``duration`` [s] defaults to ``n_cycles`` periods (one period when ``n_cycles`` is
        None). Identical to reset() + step(dt) repeatedly; does not touch the stepping state.
        """
        r = self.rollout_batch(dt=dt, duration=duration)
        c = np.ascontiguousarray
        return Rollout(r.t, c(r.y[0]), c(r.yd[0]), c(r.ydd[0]), r.phase)

    def rollout_batch(self, thetas=None, goals=None, dt: float = 1e-3, duration: float | None = None) -> Rollout:
        """Rollouts for ``thetas`` (B, n_params) and/or anchors ``goals`` (B, n) at once;
        ``y, yd, ydd`` of shape (B, T, n)."""
        dt = positive(dt, "dt")
        if duration is None:
            duration = self._period * (self._n_cycles or 1)
        duration = positive(duration, "duration")
        th = self._batch_thetas(thetas)
        gs = self._batch_vectors(goals, "goals")
        B = self._batch_size(th, gs)
        T = self._n_samples(dt, duration)
        key = (T, dt, self._period)
        if self._feat_key != key:
            p = np.arange(T) * (dt / self._period)
            self._feat = (p, self._sparse_features(von_mises_features(p, self._centers, self._h)))
            self._feat_key = key
        p, feat = self._feat
        g = self._g[None, :] if gs is None else gs
        w = self._theta.T[None] if th is None else th.reshape(B, self._n, self._nb).transpose(0, 2, 1)
        wa = np.broadcast_to(w * self._amp, (B, self._nb, self._n))
        U = (feat @ self._weights2d(wa)).reshape(T, B, self._n)
        U += g
        y, yd, ydd = self._integrate(U, self._y0, self._yd0, dt)
        return Rollout(np.arange(T) * dt, y, yd, ydd, p)

    # --- imitation -----------------------------------------------------------------------
    @classmethod
    def fit(cls, t, y, period: float | None = None, n_basis: int = 50, yd=None, ydd=None, *,
            channels=None, window: int | None = None, regularization: float = 1e-10,
            alpha_z: float = 25.0, beta_z: float | None = None) -> "RhythmicDMP":
        """Imitate a periodic demonstration ``y`` (T, n) at ``t`` (T,) [s].

        ``period`` [s]: when None it is estimated (:func:`.period.estimate_period`; the demo
        needs at least two cycles). The anchor ``g`` is the mean over the whole cycles,
        ``amplitude`` 1, ``y0``/``yd0`` the demonstration's first state; all cycles enter one
        regression (averaged in phase). ``yd``/``ydd`` as in :meth:`DiscreteDMP.fit`.
        """
        ((t, y, yd, ydd),) = _demos(t, y, yd, ydd, n_basis)
        if period is None:
            period = estimate_period(t, y)
        period = positive(period, "period")
        if t[-1] - t[0] < period * (1 - 1e-9):
            raise PrimitiveError(f"demonstration: too short, lasts {t[-1] - t[0]:.6g} s, less than one period ({period:.6g} s)")
        dmp = cls(y.shape[1], n_basis, period=period, alpha_z=alpha_z, beta_z=beta_z, channels=channels)
        if yd is None or ydd is None:
            yd_, ydd_ = derivatives(t, y, window)
            yd = yd_ if yd is None else yd
            ydd = ydd_ if ydd is None else ydd
        tau = period / (2 * np.pi)
        u = y + (tau**2 * ydd + dmp._D * tau * yd) / dmp._K
        p = (t - t[0]) / period
        whole = p < max(1.0, math.floor(p[-1] + 1e-9))
        g = y[whole].mean(axis=0)
        F = von_mises_features(p, dmp._centers, dmp._h)
        A = F.T @ F
        A[np.diag_indices_from(A)] += regularization * np.trace(A) / A.shape[0]
        W = np.linalg.solve(A, F.T @ (u - g))
        dmp._g = g
        dmp._y0, dmp._yd0 = y[0].copy(), yd[0].copy()
        dmp._theta = np.ascontiguousarray(W.T)
        dmp._derive()
        dmp._reset_state(dmp._y0, dmp._yd0)
        return dmp
