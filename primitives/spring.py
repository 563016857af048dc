"""Exact fixed-step integration of the DMP transformation system.

Both DMPs share one linear, critically damped transformation system per dimension, driven by
an *attractor point* ``u(t)`` that carries the whole nonlinearity (phase, goal, forcing term)::

    tau^2 y'' = K (u - y) - D tau y',     K = alpha_z beta_z,  D = alpha_z

Between two ticks ``u`` is taken as linear in time (first-order hold between its values at
the step's end points), and the linear system is then integrated *exactly* with the matrix
exponential::

    [y, y']_{k+1} = Phi [y, y']_k + G0 u_k + G1 u_{k+1}

so the only discretisation error is the O(dt^2) interpolation of ``u``; the scheme is stable
for every dt. ``step_matrix`` packs this map together with the acceleration at the new state
into one (3, 4) matrix; ``filter_coefficients`` gives the same map as IIR filters for
:func:`scipy.signal.lfilter` so that a whole rollout (or a batch of them) runs in C with
identical results up to rounding.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.linalg import expm


JITTER_MAX = 0.05  # step sizes within 5 % of the reference reuse its exponential


def _augmented(dt_ref: float, tau: float, k: float, d: float) -> np.ndarray:
    """Generator ``M`` of the augmented state ``[y, y', u, r]``, ``r = dt_ref du/dt``.

    First-order hold: ``u`` is linear over the step, so ``r`` is constant; scaling the slope
    by the reference step keeps ``M dt`` O(1) and the hold column free of a 1/dt division.
    ``expm(M dt)`` is then a semigroup in ``dt``, which :func:`near_step_matrix` uses.
    """
    m = np.zeros((4, 4))
    m[0, 1] = 1.0
    m[1, 0] = -k / tau**2
    m[1, 1] = -d / tau
    m[1, 2] = k / tau**2
    m[2, 3] = 1.0 / dt_ref
    return m


def _split(e: np.ndarray, dt: float, dt_ref: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # x_{k+1} = Phi x_k + E02 u_k + E03 r,  r = dt_ref (u_{k+1} - u_k) / dt
    phi = e[:2, :2].copy()
    g1 = e[:2, 3] * (dt_ref / dt)
    g0 = e[:2, 2] - g1
    return phi, g0, g1


@lru_cache(maxsize=64)
def _discretise(dt: float, tau: float, k: float, d: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    phi, g0, g1 = _split(expm(_augmented(dt, tau, k, d) * dt), dt, dt)
    for arr in (phi, g0, g1):
        arr.setflags(write=False)
    return phi, g0, g1


def _assemble(phi, g0, g1, tau: float, k: float, d: float) -> np.ndarray:
    m = np.zeros((3, 4))
    m[:2, :2] = phi
    m[:2, 2] = g0
    m[:2, 3] = g1
    acc = np.array([-k / tau**2, -d / tau])
    m[2] = acc @ m[:2]
    m[2, 3] += k / tau**2
    return m


def step_matrix(dt: float, tau: float, k: float, d: float) -> np.ndarray:
    """(3, 4) map ``[y, y', u_k, u_{k+1}] -> [y_{k+1}, y'_{k+1}, y''_{k+1}]``.

    ``dt`` [s] step, ``tau`` [s] time constant of the spring (nominal duration for the
    discrete DMP, period / 2 pi for the rhythmic one). Row 2 is the ODE's acceleration at the
    new state and new attractor point. Cached for 64 (dt, tau) pairs.
    """
    dt, tau, k, d = float(dt), float(tau), float(k), float(d)
    return _assemble(*_discretise(dt, tau, k, d), tau, k, d)


def near_step_matrix(dt: float, dt_ref: float, tau: float, k: float, d: float) -> np.ndarray | None:
    """Same as :func:`step_matrix` for a ``dt`` within ``JITTER_MAX`` of a cached ``dt_ref``.

    ``expm(M dt) = expm(M dt_ref) expm(M (dt - dt_ref))``; the small factor is a degree-8
    Taylor polynomial, used only while the row-sum norm of ``M delta`` is <= 0.1 (error
    below 1e-16). A dozen small numpy calls instead of a full expm; for real-time loops that
    pass the measured tick length. Returns None when ``dt`` is too far from ``dt_ref``.
    """
    delta = dt - dt_ref
    if abs(delta) > JITTER_MAX * dt_ref:
        return None
    m = _augmented(dt_ref, tau, k, d) * delta
    if np.abs(m).sum(axis=1).max() > 0.1:  # Taylor error would exceed ~1e-16
        return None
    key = (dt_ref, tau, k, d)
    e_ref = _E_REF.get(key)
    if e_ref is None:
        e_ref = _E_REF[key] = expm(_augmented(dt_ref, tau, k, d) * dt_ref)
        if len(_E_REF) > 64:
            _E_REF.pop(next(iter(_E_REF)))
    eye = np.eye(4)
    small = eye + m / 8.0
    for j in range(7, 0, -1):
        small = eye + (m @ small) / j
    return _assemble(*_split(e_ref @ small, dt, dt_ref), tau, k, d)


_E_REF: dict = {}


def filter_coefficients(dt: float, tau: float, k: float, d: float):
    """IIR form of the same map for ``lfilter``.

    Returns ``(a, b_pos, b_vel, phi, g1)``: denominators (3,), numerators (3,) for position
    and velocity output, and the matrices needed to build initial conditions (``zi_for``).
    """
    phi, g0, g1 = _discretise(float(dt), float(tau), float(k), float(d))
    # shift the state so that the input enters only at the current sample:
    # w_k = x_k - G1 u_k  ->  w_{k+1} = Phi w_k + (Phi G1 + G0) u_k,  x_k = w_k + G1 u_k
    bd = phi @ g1 + g0
    tr = phi[0, 0] + phi[1, 1]
    det = phi[0, 0] * phi[1, 1] - phi[0, 1] * phi[1, 0]
    a = np.array([1.0, -tr, det])
    adj_term = phi - tr * np.eye(2)  # adj(zI - Phi) = z I + (Phi - tr Phi I)
    bs = []
    for c in (np.array([1.0, 0.0]), np.array([0.0, 1.0])):
        dd = c @ g1
        bs.append(np.array([dd, dd * a[1] + c @ bd, dd * a[2] + c @ adj_term @ bd]))
    return a, bs[0], bs[1], phi, g1


def zi_for(x0: np.ndarray, xd0: np.ndarray, u0: np.ndarray, a: np.ndarray, phi: np.ndarray,
           g1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``lfilter`` initial conditions (..., 2) for position and velocity outputs.

    ``x0``, ``xd0``, ``u0`` broadcastable arrays of start position, start velocity and the
    attractor point at the first sample.
    """
    w_y = x0 - g1[0] * u0
    w_v = xd0 - g1[1] * u0
    out = []
    for c in (np.array([1.0, 0.0]), np.array([0.0, 1.0])):
        cw = c[0] * w_y + c[1] * w_v
        cphi = c @ phi
        cphiw = cphi[0] * w_y + cphi[1] * w_v
        out.append(np.stack([cw, cphiw + a[1] * cw], axis=-1))
    return out[0], out[1]


def simulate(U: np.ndarray, y0, yd0, dt: float, tau: float, k: float, d: float,
             velocity: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Positions and velocities (..., T) driven by attractor points ``U`` (..., T).

    ``y0``, ``yd0`` broadcast to ``U.shape[:-1]``; sample 0 is the initial state. The same
    discrete system as :func:`step_matrix`, run by :func:`scipy.signal.lfilter`.
    """
    from scipy.signal import lfilter

    a, b_pos, b_vel, phi, g1 = filter_coefficients(dt, tau, k, d)
    y0b = np.broadcast_to(y0, U.shape[:-1])
    yd0b = np.broadcast_to(yd0, U.shape[:-1])
    zi_y, zi_v = zi_for(y0b, yd0b, U[..., 0], a, phi, g1)
    y, _ = lfilter(b_pos, a, U, axis=-1, zi=zi_y)
    if not velocity:
        return y, None
    yd, _ = lfilter(b_vel, a, U, axis=-1, zi=zi_v)
    return y, yd

