"""Machinery shared by the discrete and rhythmic DMP: state, stepping, batched integration.

A subclass defines the phase (how ``_p`` advances and what ``phase`` reports), the attractor
point ``u(p)`` (scalar ``p`` into a buffer for :meth:`step`, vectorised over times and a
batch for rollouts) and the spring time constant ``_spring_tau``. See :mod:`.spring` for the
integration scheme.
"""

from __future__ import annotations

import math

import numpy as np

from . import spring
from .channels import channel_indices, channel_kinds
from .errors import PrimitiveError
from .validation import count, finite_array, positive

PHASE_EPS = 1e-9  # phase accumulated over many float steps counts as reached within this


class VectorParameter:
    """A per-dimension vector parameter (n,) of a DMP, stored in ``_<name>``.

    Reading gives a copy (the caller cannot change the primitive behind its back); setting
    validates the shape (a scalar broadcasts to every dimension) and finiteness and, when
    ``derived``, recomputes what depends on it (:meth:`TransformationSystem._params_changed`)
    so that the next :meth:`~TransformationSystem.step` uses it.
    """

    def __init__(self, doc: str, *, derived: bool = True, attr: str | None = None) -> None:
        self.__doc__ = doc
        self._derived = derived
        self._attr = attr

    def __set_name__(self, owner, name: str) -> None:
        self._name = name
        if self._attr is None:
            self._attr = f"_{name}"

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        return getattr(obj, self._attr).copy()

    def __set__(self, obj, value) -> None:
        setattr(obj, self._attr, obj._vector(value, self._name))
        obj._params_set()
        if self._derived:
            obj._params_changed()


class TransformationSystem:
    """Base of :class:`DiscreteDMP` and :class:`RhythmicDMP`; not used on its own."""

    def __init__(self, n_dims: int, n_basis: int, alpha_z: float, beta_z: float | None,
                 channels=None) -> None:
        self._n = count(n_dims, "n_dims")
        self._nb = count(n_basis, "n_basis")
        self._alpha_z = positive(alpha_z, "alpha_z")
        self._beta_z = self._alpha_z / 4.0 if beta_z is None else positive(beta_z, "beta_z")
        self._K = self._alpha_z * self._beta_z  # [1] stiffness of tau^2 y'' = K(u - y) - D tau y'
        self._D = self._alpha_z
        self._kinds = channel_kinds(self._n, channels)
        self._theta = np.zeros((self._n, self._nb))  # layout: theta.reshape(n_dims, n_basis)
        # step() works on X = [y, y', u_k, g, q] (5, n) where q = psi @ body is the
        # unnormalised forcing sum; the flat buffer puts sum(psi) right after q so that one
        # matmul yields both. One (4, 5) matmul then gives [y, y', u, y''] at the new time.
        self._xf = np.zeros(5 * self._n + 1)
        self._R = np.zeros((4, self._n))
        self._Mp = np.zeros((4, 5))
        self._bind_views()
        self._m_u1 = np.zeros(4)
        self._M_key = (None, None)
        self._M_ref = None  # (dt, tau) of the last exact discretisation
        self._v = np.zeros(3)  # phase features: exponent of psi = v @ E
        self._e = np.zeros(self._nb)
        self._wfull = np.zeros((self._nb, self._n + 1))
        self._wfull[:, self._n] = 1.0
        self._p = 0.0
        self._dirty = True
        self._param_version = 0  # counts parameter sets (see param_version)
        self._feat_key = None
        self._feat = None

    def _bind_views(self) -> None:
        """(Re)create the views into the step buffers (after construction and copy)."""
        self._X = self._xf[: 5 * self._n].reshape(5, self._n)
        self._q = self._xf[4 * self._n:]
        self._Mp_q = self._Mp[:, 4]

    # --- dimensions and parameters -------------------------------------------------------
    @property
    def n_dims(self) -> int:
        return self._n

    @property
    def n_basis(self) -> int:
        return self._nb

    @property
    def n_params(self) -> int:
        """Length of :attr:`theta`: ``n_dims * n_basis``."""
        return self._n * self._nb

    @property
    def alpha_z(self) -> float:
        return self._alpha_z

    @property
    def beta_z(self) -> float:
        return self._beta_z

    @property
    def channel_kinds(self) -> tuple[str, ...]:
        """Kind of each dimension (see :mod:`.channels`), length ``n_dims``."""
        return self._kinds

    @property
    def channels(self) -> dict[str, list[int]]:
        """Mapping kind -> dimension indices, e.g. ``{"position": [0, 1, 2], "force": [3, 4, 5]}``."""
        return channel_indices(self._kinds)

    @property
    def theta(self) -> np.ndarray:
        """Flat weight vector (n_params,), a copy.

        Layout: ``theta[d * n_basis + j]`` is weight ``j`` of dimension ``d`` (dimension-major,
        i.e. ``theta.reshape(n_dims, n_basis)``). Units: those of the dimension (the weights
        are offsets of the attractor point, see FORMULATION.md).
        """
        return self._theta.reshape(-1).copy()

    @theta.setter
    def theta(self, value) -> None:
        v = finite_array(value, "theta")
        if v.size != self.n_params:
            raise PrimitiveError(f"theta: expected {self.n_params} values (n_dims {self._n} x n_basis {self._nb}), got shape {v.shape}")
        self._theta = v.reshape(self._n, self._nb).copy()
        self._params_changed()

    def _vector(self, value, name: str) -> np.ndarray:
        v = finite_array(value, name)
        if v.ndim == 0:
            v = np.full(self._n, float(v))
        if v.shape != (self._n,):
            raise PrimitiveError(f"{name}: expected shape ({self._n},), got {v.shape}")
        return v

    def _params_changed(self) -> None:
        """Called by every setter: recompute derived arrays, recompute u_k at the next step."""
        self._derive()
        self._dirty = True
        self._params_set()

    # who is told of parameter sets (`watch_params`): [(weak reference to a set, key)]; None: nobody
    _watchers = None

    def _params_set(self) -> None:
        """A parameter was set: ``param_version`` grows and every live watcher gets its key."""
        self._param_version += 1
        watchers = self._watchers
        if watchers:
            live = []
            for ref, key in watchers:
                into = ref()
                if into is not None:
                    into.add(key)
                    live.append((ref, key))
            if len(live) != len(watchers):
                self._watchers = live

    def __getstate__(self) -> dict:
        """Pickling and deep copies carry no watchers (weak references to another object's sets:
        not picklable, and the copy's parameter sets are its own)."""
        state = self.__dict__.copy()
        state.pop("_watchers", None)
        return state

    def watch_params(self, into, key) -> None:
        """From now on, every parameter set (g, y0, tau, period, theta, ...: whatever grows
        ``param_version``) adds ``key`` to ``into`` (a set-like object with ``add``, held by
        a weak reference: a watcher that is gone is forgotten). A copy of the parameters
        elsewhere (the compiled tick core) then looks only at the keys it was given, instead
        of polling every DMP's ``param_version`` each tick. `copy`, deep copies and pickles carry no watchers."""
        import weakref

        live = [(r, k) for r, k in (self._watchers or ()) if r() is not None]
        live.append((weakref.ref(into), key))
        self._watchers = live

    @property
    def param_version(self) -> int:
        """A counter that grows whenever a parameter (g, y0, tau, period, theta, ...) is set:
        a copy of the parameters elsewhere (the compiled tick core) is stale when it changed."""
        return self._param_version

    # --- state ---------------------------------------------------------------------------
    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Current ``(y, yd)``, each (n,), copies."""
        return self._X[0].copy(), self._X[1].copy()

    def set_state(self, y, yd) -> None:
        """Move the current state to ``(y, yd)`` (each (n,)) without touching the phase.

        For a change of coordinates during an execution (an orientation primitive whose goal
        moves re-expresses its state about the new goal, :mod:`.quaternion`); the attractor
        point is recomputed at the current phase by the next :meth:`step`.
        """
        self._X[0] = self._vector(y, "y")
        self._X[1] = self._vector(yd, "yd")
        self._dirty = True

    def _reset_state(self, y0: np.ndarray, yd0: np.ndarray) -> None:
        self._X[0] = y0
        self._X[1] = yd0
        self._p = 0.0
        self._dirty = True

    def _check_coupling(self, coupling) -> float:
        if coupling is None:
            return 0.0
        c = float(coupling)
        if not c >= 0.0 or c == math.inf:  # also rejects NaN
            raise PrimitiveError(f"coupling: expected a finite number >= 0, got {coupling!r}")
        return c

    def step(self, dt: float, coupling: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance the primitive by ``dt`` [s]; returns ``(y, yd, ydd)`` at the new time, each (n,).

        Called once per control tick; costs a few microseconds and allocates only the three
        returned arrays. ``coupling >= 0`` slows the phase during this step:
        ``tau dp/dt = 1 / (1 + coupling)`` (0 = nominal speed; large = phase held while the
        transformation system keeps converging to the attractor point of the held phase).
        Goal, start, tau, theta may be changed between any two calls.

        Pass the nominal tick length: each new ``dt`` costs one discretisation (a matrix
        exponential, cached for 64 values; within 5 % of the last exact one a cheaper Taylor
        update), so a measured, jittering ``dt`` makes a step several times slower.
        """
        if not dt > 0.0:
            raise PrimitiveError(f"dt: expected a positive step [s], got {dt!r}")
        c = 0.0 if coupling is None else self._check_coupling(coupling)
        tau = self._spring_tau()
        if self._M_key[0] != dt or self._M_key[1] != tau:
            self._set_step_matrix(float(dt), tau)
        X = self._X
        if self._dirty:
            self._attractor_into(self._p, X[2])
            X[3] = self._anchor()
            self._dirty = False
        self._p += dt / (self._phase_tau() * (1.0 + c))
        gate = self._fill_v(self._p)
        np.matmul(self._v, self._E, out=self._e)
        np.exp(self._e, out=self._e)
        q = np.matmul(self._e, self._wfull, out=self._q)
        np.multiply(self._m_u1, gate / q[-1], out=self._Mp_q)
        R = np.matmul(self._Mp, X, out=self._R)
        np.copyto(X[:3], R[:3])
        return R[0].copy(), R[1].copy(), R[3].copy()

    def _set_step_matrix(self, dt: float, tau: float) -> None:
        # a jittering tick length reuses the last exact exponential (cheap Taylor update)
        m = None
        if self._M_ref is not None and self._M_ref[1] == tau:
            m = spring.near_step_matrix(dt, self._M_ref[0], tau, self._K, self._D)
        if m is None:
            m = spring.step_matrix(dt, tau, self._K, self._D)  # rows y, y', y''; cols y, y', u_k, u_k+1
            self._M_ref = (dt, tau)
        Mp = self._Mp
        Mp[:] = 0.0
        for row_out, row_m in ((0, 0), (1, 1), (3, 2)):
            Mp[row_out, :3] = m[row_m, :3]
            self._m_u1[row_out] = m[row_m, 3]
        self._m_u1[2] = 1.0  # row 2 of the output is u_{k+1} itself
        Mp[:, 3] = self._m_u1  # u_{k+1} = g + gate * q / sum(psi)
        self._M_key = (dt, tau)

    def _attractor_into(self, p: float, out: np.ndarray) -> None:
        """Attractor point u(p) (n,) into ``out``, same arithmetic as step()."""
        gate = self._fill_v(p)
        np.matmul(self._v, self._E, out=self._e)
        np.exp(self._e, out=self._e)
        q = self._e @ self._wfull
        np.multiply(q[:-1], gate / q[-1], out=out)
        out += self._anchor()

    # --- batched integration -------------------------------------------------------------
    @staticmethod
    def _n_samples(dt: float, duration: float) -> int:
        return int(math.floor(duration / dt + 1e-9)) + 1

    def _integrate(self, U: np.ndarray, y0: np.ndarray, yd0: np.ndarray, dt: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities, accelerations (B, T, n) driven by attractor points U (T, B, n).

        ``y0``, ``yd0`` broadcast to (B, n). Same discrete system as :meth:`step`, run as IIR
        filters along time (``lfilter`` wants time last: one transpose in, views out).
        """
        tau = self._spring_tau()
        Ut = np.ascontiguousarray(U.transpose(1, 2, 0))  # (B, n, T)
        y, yd = spring.simulate(Ut, y0, yd0, dt, tau, self._K, self._D)
        ydd = Ut
        ydd -= y
        ydd *= self._K / tau**2
        ydd -= (self._D / tau) * yd
        return (y.transpose(0, 2, 1), yd.transpose(0, 2, 1), ydd.transpose(0, 2, 1))

    @staticmethod
    def _sparse_features(feat: np.ndarray):
        """CSR copy of (T, N) normalised basis activations without the entries below 1e-16
        of their row's largest (Gaussian tails: each sample sees ~7 of the N bumps)."""
        from scipy.sparse import csr_array

        f = feat.copy()
        f[f < 1e-16 * f.max(axis=1, keepdims=True)] = 0.0
        return csr_array(f)

    @staticmethod
    def _weights2d(wa: np.ndarray) -> np.ndarray:
        """(B, N, n) effective weights as (N, B * n) for one sparse product."""
        B, N, n = wa.shape
        return np.ascontiguousarray(wa.transpose(1, 0, 2)).reshape(N, B * n)

    def _batch_thetas(self, thetas, name: str = "thetas") -> np.ndarray | None:
        if thetas is None:
            return None
        th = finite_array(thetas, name)
        if th.ndim != 2 or th.shape[1] != self.n_params:
            raise PrimitiveError(f"{name}: expected shape (B, {self.n_params}), got {th.shape}")
        return th

    def _batch_vectors(self, values, name: str) -> np.ndarray | None:
        if values is None:
            return None
        v = finite_array(values, name)
        if v.ndim != 2 or v.shape[1] != self._n:
            raise PrimitiveError(f"{name}: expected shape (B, {self._n}), got {v.shape}")
        return v

    @staticmethod
    def _batch_size(*arrays) -> int:
        sizes = {a.shape[0] for a in arrays if a is not None}
        if len(sizes) > 1:
            raise PrimitiveError(f"rollout_batch: batch sizes disagree: {sorted(sizes)}")
        return sizes.pop() if sizes else 1

    def step_parameters(self, dt: float) -> dict:
        """The arrays that define :meth:`step` at the current parameters, for a compiled stepper.

        One step is ``p += dt / (phase_tau (1 + coupling))``; ``v, gate`` from ``p`` (discrete:
        ``v = [min(p,1), 1, min(p,1)^2]``, ``gate = exp(-alpha_s p)``; rhythmic: ``v = [cos 2 pi p,
        sin 2 pi p, 1]``, ``gate = 1``); ``e = exp(v @ E)``; ``q = e @ W`` (the forcing sums, then
        ``sum psi``); ``X = [y; y'; u_k; anchor; q[:n]]`` (5, n); ``Mp[:, 4] = m_u1 gate / q[n]``;
        ``[y, y', u_{k+1}, y''] = Mp @ X``. When a parameter changes, ``u_k`` is recomputed at
        the current phase: ``u = gate q[:n] / q[n] + anchor``.

        Returns a dict of copies: ``rhythmic`` (bool), ``E`` (3, n_basis), ``W`` (n_basis,
        n + 1), ``anchor`` (n,), ``Mp`` (4, 5), ``m_u1`` (4,), ``phase_tau`` [s], ``alpha_s``,
        ``n_cycles`` (0 = never done). Computes the step matrix for ``dt`` if needed.
        """
        if not dt > 0.0:
            raise PrimitiveError(f"dt: expected a positive step [s], got {dt!r}")
        tau = self._spring_tau()
        if self._M_key[0] != dt or self._M_key[1] != tau:
            self._set_step_matrix(float(dt), tau)
        rhythmic = type(self).__name__ == "RhythmicDMP"
        n_cycles = getattr(self, "n_cycles", None)
        return {"rhythmic": rhythmic, "E": self._E.copy(), "W": self._wfull.copy(), "anchor": self._anchor().copy(),
                "Mp": self._Mp.copy(), "m_u1": self._m_u1.copy(), "phase_tau": float(self._phase_tau()),
                "alpha_s": float(getattr(self, "_alpha_s", 0.0)), "n_cycles": float(n_cycles or 0)}

    def copy(self):
        """An independent copy (parameters and current state)."""
        new = object.__new__(type(self))
        for k, v in self.__dict__.items():
            new.__dict__[k] = v.copy() if isinstance(v, np.ndarray) else v
        new.__dict__.pop("_watchers", None)  # the copy's parameter sets are its own
        new._bind_views()
        return new
