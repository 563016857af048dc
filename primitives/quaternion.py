"""Orientation primitives on SO(3): a DMP in the exponential coordinates about its goal.

The orientation ``R`` of a movement towards the goal ``G = exp(g)`` is written in the
*goal chart*

    y = g + ρ,    ρ = log(Gᵀ R)    (|ρ| <= π: the rotation from the goal to R, the short way),

and a discrete DMP (:class:`DiscreteDMP`, fixed amplitude) runs on ``y``: its goal is ``g``
itself, so it converges to ``ρ = 0``, i.e. ``R = G``. Back on the group,

    R = G exp(ρ),    ω_body = J_r(ρ) ρ̇,    ω̇_body = J_r(ρ) ρ̈ + J̇_r(ρ) ρ̇,    ω = R ω_body,

with ``J_r`` the right Jacobian of SO(3) (:mod:`.rotations`): the angular velocity and
acceleration are those of the orientation path itself, not a first-order approximation.

Why this chart. It is an equivalent of the unit-quaternion DMP of Ude, Nemec, Petrič &
Morimoto ("Orientation in Cartesian space dynamic movement primitives", ICRA 2014;
movement_primitives' ``CartesianDMP``), which drives ``2 log(g ⊗ q̄)`` to zero:

* the start enters as the *shortest* rotation to the goal (``|ρ0| <= π``, whatever rotation
  vector the goal is written with: ``g`` near ``+π`` or ``−π`` about an axis, or any of its
  ``2π`` multiples, give the same movement); without a forcing term the path is the geodesic
  (slerp) from start to goal, and its angle never exceeds ``|ρ0|`` (the spring is critically
  damped, starting at rest: ``ρ(t) = σ(t) ρ0`` with ``σ`` falling from 1 to 0);
* no jump at ``±π``: ``ρ`` is continuous along the movement (the chart is singular only at
  ``|ρ| = 2π``, which a movement towards its goal does not reach);
* it is left-invariant: rotating start and goal by the same world rotation rotates the
  whole movement (the forcing term lives in the goal's body frame);
* the linear DMP underneath is the one the rest of motorik runs, so imitation (regression
  on ``y``), learning (``theta`` in radians about the goal), the compiled tick core and the
  skill format carry over unchanged. A skill's orientation dimensions are this ``y``: their
  goal is the goal rotation vector the YAML gives.

A goal change during an execution re-expresses the state about the new goal (same
orientation, same angular velocity: no jump), and the start moves with it, so the rest of
the movement heads for the new goal the short way.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .discrete import DEFAULT_ALPHA_S, DiscreteDMP
from .errors import PrimitiveError
from .rotations import (matrix_from_quat, matrix_from_rotvec, quat_conjugate, quat_from_rotvec,
                        quat_multiply, quat_rotate, right_jacobian_apply, right_jacobian_dot_apply,
                        right_jacobian_inv_apply, rotvec_from_matrix, rotvec_from_quat, unit_quaternion)
from .validation import count, demonstration, finite_array, MIN_SAMPLES

__all__ = ["QuaternionDMP", "OrientationRollout", "goal_chart", "goal_chart_orientation", "goal_chart_change"]

_SERIES = 1e-2  # [rad] as in rotations: Taylor series of the Jacobian coefficients below this angle


# -- the goal chart, for one orientation (the tick's fast path) --------------------------------
def _coefficients(theta: float):
    """``a, b, a'/θ, b'/θ`` of the right Jacobian (see rotations._coefficients), scalar."""
    t2 = theta * theta
    if theta < _SERIES:
        return (0.5 - t2 / 24.0 + t2 * t2 / 720.0, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0,
                -1.0 / 12.0 + t2 / 180.0 - t2 * t2 / 6720.0, -1.0 / 60.0 + t2 / 1260.0 - t2 * t2 / 60480.0)
    s, c = math.sin(theta), math.cos(theta)
    t4 = t2 * t2
    return ((1.0 - c) / t2, (theta - s) / (t2 * theta), (theta * s - 2.0 * (1.0 - c)) / t4,
            ((1.0 - c) * theta - 3.0 * (theta - s)) / (t4 * theta))


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _body_motion(rho, rhod, rhodd):
    """``(exp(ρ) (3, 3), ω_body (3,), ω̇_body (3,))`` of ``ρ, ρ̇, ρ̈`` (each (3,)), in plain floats."""
    r = (float(rho[0]), float(rho[1]), float(rho[2]))
    v = (float(rhod[0]), float(rhod[1]), float(rhod[2]))
    w = (float(rhodd[0]), float(rhodd[1]), float(rhodd[2]))
    theta = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    a, b, da, db = _coefficients(theta)
    rv = _cross(r, v)
    rrv = _cross(r, rv)
    rw = _cross(r, w)
    rrw = _cross(r, rw)
    vrv = _cross(v, rv)
    dot = r[0] * v[0] + r[1] * v[1] + r[2] * v[2]
    ka, kb = da * dot, db * dot
    wb = np.array([v[i] - a * rv[i] + b * rrv[i] for i in range(3)])  # J_r ρ̇
    ab = np.array([w[i] - a * rw[i] + b * rrw[i] - ka * rv[i] + kb * rrv[i] + b * vrv[i] for i in range(3)])
    # Rodrigues with the same coefficients: exp([ρ]×) = I + (sin θ/θ) [ρ]× + a [ρ]×²
    sinc = 1.0 - theta * theta * b  # sin θ / θ = 1 − θ² b
    x, y, z = r
    E = np.array([[1.0 - a * (y * y + z * z), -sinc * z + a * x * y, sinc * y + a * x * z],
                  [sinc * z + a * x * y, 1.0 - a * (x * x + z * z), -sinc * x + a * y * z],
                  [-sinc * y + a * x * z, sinc * x + a * y * z, 1.0 - a * (x * x + y * y)]])
    return E, wb, ab


def _quat_times_exp(gq, rho) -> np.ndarray:
    """``g ⊗ exp(ρ)`` (4,) for a unit quaternion ``g`` (4,) and a rotation vector ``ρ`` (3,), in plain floats."""
    x, y, z = rho
    theta = math.sqrt(x * x + y * y + z * z)
    k = 0.5 - theta * theta / 48.0 if theta < _SERIES else math.sin(0.5 * theta) / theta
    rw, rx, ry, rz = math.cos(0.5 * theta), k * x, k * y, k * z
    pw, px, py, pz = gq
    return np.array((pw * rw - px * rx - py * ry - pz * rz, pw * rx + px * rw + py * rz - pz * ry,
                     pw * ry - px * rz + py * rw + pz * rx, pw * rz + px * ry - py * rx + pz * rw))


def goal_chart_orientation(g, y, yd, ydd, G=None):
    """Orientation, angular velocity and acceleration of goal-chart coordinates.

    Parameters
    ----------
    g : (3,) goal rotation vector [rad] (the chart's origin, ``G = exp(g)``).
    y, yd, ydd : (3,) chart coordinates [rad] and their first two derivatives [rad/s, rad/s²].
    G : (3, 3) optional ``exp(g)`` when the caller has it.

    Returns
    -------
    R : (3, 3) world orientation ``G exp(y − g)``.
    omega, omega_dot : (3,) world angular velocity [rad/s] and acceleration [rad/s²].
    """
    if G is None:
        G = matrix_from_rotvec(g)
    rho = y - g
    E, wb, ab = _body_motion(rho, yd, ydd)
    R = G @ E
    return R, R @ wb, R @ ab


def goal_chart(g, R, omega=None):
    """Goal-chart coordinates ``y = g + log(exp(g)ᵀ R)`` (3,) of the orientation ``R`` (3, 3)
    and, for a world angular velocity ``omega`` (3,), their rate ``ẏ = J_r(ρ)⁻¹ Rᵀ ω`` (3,)
    (zeros when ``omega`` is None). ``|y − g| <= π``: the short way to the goal."""
    g = np.asarray(g, dtype=float)
    G = matrix_from_rotvec(g)
    rho = rotvec_from_matrix(G.T @ np.asarray(R, dtype=float))
    y = g + rho
    if omega is None:
        return y, np.zeros(3)
    return y, right_jacobian_inv_apply(rho, np.asarray(R, dtype=float).T @ np.asarray(omega, dtype=float))


def goal_chart_change(g_old, g_new, y, yd):
    """``(y, ẏ)`` about the goal ``g_old`` re-expressed about ``g_new``: the same orientation
    and angular velocity, the new coordinates taking the short way to the new goal."""
    g_old = np.asarray(g_old, dtype=float)
    rho = np.asarray(y, dtype=float) - g_old
    E, wb, _ = _body_motion(rho, yd, np.zeros(3))
    R = matrix_from_rotvec(g_old) @ E
    y_new, _ = goal_chart(g_new, R)
    return y_new, right_jacobian_inv_apply(y_new - np.asarray(g_new, dtype=float), wb)


# -- the primitive ---------------------------------------------------------------------------
@dataclass(frozen=True)
class OrientationRollout:
    """Sampled orientation trajectory of a :class:`QuaternionDMP`.

    Attributes
    ----------
    t : (T,) [s].
    q : (T, 4) unit quaternions (w, x, y, z), sign-continuous along the path.
    omega, omega_dot : (T, 3) world angular velocity [rad/s] and acceleration [rad/s²].
    phase : (T,) in [0, 1].
    """

    t: np.ndarray
    q: np.ndarray
    omega: np.ndarray
    omega_dot: np.ndarray
    phase: np.ndarray


class QuaternionDMP:
    """A discrete orientation DMP: unit quaternions in, unit quaternions out (module docstring).

    ::

        y = g + log(exp(g)ᵀ R)            the goal chart, |y − g| <= π at the start
        tau ds/dt   = -alpha_s s / (1 + coupling)
        tau^2 y''   = K (u − y) − D tau y'
        u(s)        = g + s (y0 − g) + s w(p)      (fixed amplitude: w in radians about the goal)
        q = exp(g) ⊗ exp(y − g),  ω = R J_r(ρ) ẏ,  ω̇ = R (J_r(ρ) ÿ + J̇_r(ρ) ẏ)

    Parameters
    ----------
    n_basis : int
        Gaussians per rotation axis.
    tau : float
        Nominal duration [s].
    q0, g : (4,) unit quaternions (w, x, y, z) of start and goal; default identity. Close to
        unit norm they are normalised (`QuaternionWarning`), otherwise `PrimitiveError`.
    theta : (3 * n_basis,) weights [rad], layout of :attr:`DiscreteDMP.theta`.
    alpha_z, beta_z, alpha_s : as :class:`DiscreteDMP`.
    """

    def __init__(self, n_basis: int = 50, *, tau: float = 1.0, q0=None, g=None, theta=None, alpha_z: float = 25.0,
                 beta_z: float | None = None, alpha_s: float = DEFAULT_ALPHA_S) -> None:
        gq = np.array([1.0, 0.0, 0.0, 0.0]) if g is None else unit_quaternion(g, "g")
        q0q = gq if q0 is None else unit_quaternion(q0, "q0")
        grv = rotvec_from_quat(gq)
        y0 = grv + rotvec_from_quat(quat_multiply(quat_conjugate(gq), q0q))
        self._dmp = DiscreteDMP(3, count(n_basis, "n_basis"), tau=tau, y0=y0, g=grv, theta=theta, alpha_z=alpha_z,
                                beta_z=beta_z, alpha_s=alpha_s)
        self._set_goal_cache(grv)

    @classmethod
    def from_chart(cls, dmp: DiscreteDMP) -> "QuaternionDMP":
        """A QuaternionDMP over an existing 3-D goal-chart DMP (shared, not copied)."""
        if not isinstance(dmp, DiscreteDMP) or dmp.n_dims != 3:
            raise PrimitiveError(f"from_chart: expected a 3-dimensional DiscreteDMP, got {dmp!r}")
        new = object.__new__(cls)
        new._dmp = dmp
        new._set_goal_cache(dmp.g)
        return new

    def _set_goal_cache(self, grv: np.ndarray) -> None:
        self._grv = np.array(grv, dtype=float)
        self._G = matrix_from_rotvec(self._grv)
        self._gq = quat_from_rotvec(self._grv)

    # --- parameters ----------------------------------------------------------------------
    @property
    def chart_dmp(self) -> DiscreteDMP:
        """The 3-D DMP on the goal chart (its ``g`` is the goal rotation vector): what a skill's
        orientation primitive holds."""
        return self._dmp

    @property
    def n_basis(self) -> int:
        return self._dmp.n_basis

    @property
    def n_params(self) -> int:
        return self._dmp.n_params

    @property
    def theta(self) -> np.ndarray:
        """Flat weights (3 n_basis,) [rad] about the goal, a copy; settable."""
        return self._dmp.theta

    @theta.setter
    def theta(self, value) -> None:
        self._dmp.theta = value

    @property
    def tau(self) -> float:
        return self._dmp.tau

    @tau.setter
    def tau(self, value) -> None:
        self._dmp.tau = value

    @property
    def g(self) -> np.ndarray:
        """Goal (4,) unit quaternion (w >= 0); settable any time, also during an execution."""
        q = self._gq.copy()
        return -q if q[0] < 0 else q

    @g.setter
    def g(self, value) -> None:
        gq = unit_quaternion(value, "g")
        self._set_goal(rotvec_from_quat(gq))

    @property
    def g_rotvec(self) -> np.ndarray:
        """Goal as the chart's rotation vector (3,) [rad]."""
        return self._grv.copy()

    def _set_goal(self, grv: np.ndarray) -> None:
        d = self._dmp
        y, yd = d.state
        old = self._grv
        y_new, yd_new = goal_chart_change(old, grv, y, yd)
        y0_new, _ = goal_chart_change(old, grv, d.y0, np.zeros(3))
        d.g = grv
        d.y0 = y0_new
        d.set_state(y_new, yd_new)
        self._set_goal_cache(grv)

    @property
    def q0(self) -> np.ndarray:
        """Start (4,) unit quaternion of the current execution."""
        rho = self._dmp.y0 - self._grv
        return quat_multiply(self._gq, quat_from_rotvec(rho))

    # --- execution -----------------------------------------------------------------------
    @property
    def phase(self) -> float:
        return self._dmp.phase

    @property
    def done(self) -> bool:
        return self._dmp.done

    @property
    def s(self) -> float:
        return self._dmp.s

    def reset(self, q0=None, omega0=None) -> None:
        """Restart at phase 0 from ``q0`` (4,) (default: the current start) with world angular
        velocity ``omega0`` (3,) [rad/s] (default 0). ``q0`` enters as the short way to the goal."""
        if q0 is None:
            y0 = self._dmp.y0
        else:
            q = unit_quaternion(q0, "q0")
            y0 = self._grv + rotvec_from_quat(quat_multiply(quat_conjugate(self._gq), q))
        yd0 = None
        if omega0 is not None:
            w = finite_array(omega0, "omega0", (3,))
            rho = y0 - self._grv
            R = self._G @ matrix_from_rotvec(rho)
            yd0 = right_jacobian_inv_apply(rho, R.T @ w)
        self._dmp.reset(y0=y0, yd0=yd0)

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Current ``(q (4,), ω (3,))``: orientation and world angular velocity."""
        y, yd = self._dmp.state
        rho = y - self._grv
        q = quat_multiply(self._gq, quat_from_rotvec(rho))
        return q, quat_rotate(q, right_jacobian_apply(rho, yd))

    def step(self, dt: float, coupling: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance by ``dt`` [s]; returns ``(q (4,), ω (3,), ω̇ (3,))`` at the new time (world frame)."""
        y, yd, ydd = self._dmp.step(dt, coupling)
        grv = self._grv
        rho = (y[0] - grv[0], y[1] - grv[1], y[2] - grv[2])
        E, wb, ab = _body_motion(rho, yd, ydd)
        R = self._G @ E
        return _quat_times_exp(self._gq, rho), R @ wb, R @ ab

    def rollout(self, dt: float = 1e-3, duration: float | None = None) -> OrientationRollout:
        """Integrate from the start at rest, phase 0, without coupling (the stepping state is
        untouched); samples ``t = k dt`` up to ``duration`` (default :attr:`tau`)."""
        r = self._dmp.rollout(dt, duration)
        rho = r.y - self._grv
        q = quat_multiply(self._gq, quat_from_rotvec(rho))
        wb = right_jacobian_apply(rho, r.yd)
        ab = right_jacobian_apply(rho, r.ydd) + right_jacobian_dot_apply(rho, r.yd)
        return OrientationRollout(r.t, q, quat_rotate(q, wb), quat_rotate(q, ab), r.phase)

    def step_parameters(self, dt: float) -> dict:
        """The chart DMP's step arrays (:meth:`DiscreteDMP.step_parameters`)."""
        return self._dmp.step_parameters(dt)

    # --- imitation -----------------------------------------------------------------------
    @classmethod
    def fit(cls, t, q, n_basis: int = 50, *, method: str = "auto", regularization: float = 1e-10,
            alpha_z: float = 25.0, beta_z: float | None = None, alpha_s: float = DEFAULT_ALPHA_S) -> "QuaternionDMP":
        """Imitate an orientation demonstration (or several of the same movement).

        Parameters
        ----------
        t : (T,) [s] strictly increasing; or a list of such.
        q : (T, 4) unit quaternions (w, x, y, z); or a list matching ``t``. The sign of each
            sample may flip (``q`` and ``−q`` are the same orientation): the path is made
            sign-continuous first. Norms off by more than 1 % are a `PrimitiveError` naming
            the demonstration and sample.
        method, regularization : as :meth:`DiscreteDMP.fit` (the regression on the chart).

        The goal is the last sample (several demos: their sign-aligned mean); each demo is
        written in the chart of its own goal, so the regression learns the shape about the
        goal, and the chart is unwrapped along the demo (a demonstration may swing more than
        π away from its goal and still be represented).
        """
        multi = isinstance(t, (list, tuple)) and len(t) > 0 and np.ndim(t[0]) >= 1
        ts = list(t) if multi else [t]
        qs = list(q) if multi else [q]
        if multi and (not isinstance(q, (list, tuple)) or len(q) != len(ts)):
            raise PrimitiveError(f"q: expected a list of {len(ts)} demonstrations to match t")
        goals, charts, times = [], [], []
        for i, (ti, qi) in enumerate(zip(ts, qs)):
            label = f"demonstration {i}" if multi else "demonstration"
            qa = np.array(qi, dtype=float)
            if qa.ndim != 2 or qa.shape[1] != 4:
                raise PrimitiveError(f"{label} q: expected shape (T, 4) of quaternions (w, x, y, z), got {qa.shape}")
            qa = unit_quaternion(qa, f"{label} q")
            ti, _ = demonstration(ti, qa, label, max(MIN_SAMPLES, count(n_basis, "n_basis")))
            # sign-continuous from the goal backwards, so the goal sample is the chart origin
            dots = np.sum(qa[1:] * qa[:-1], axis=1)
            flips = np.concatenate((np.cumsum((dots < 0)[::-1])[::-1] % 2, [0]))
            qa = qa * np.where(flips == 1, -1.0, 1.0)[:, None]
            gq = qa[-1]
            rel = quat_multiply(quat_conjugate(gq), qa)
            charts.append(rotvec_from_quat(rel, shortest=False))
            goals.append(gq)
            times.append(ti)
        G = np.array(goals)
        G *= np.where(G @ G[0] < 0, -1.0, 1.0)[:, None]
        gq = G.mean(0)
        gq /= np.linalg.norm(gq)
        grv = rotvec_from_quat(gq)
        ys = [grv + c for c in charts]
        chart = DiscreteDMP.fit(times if multi else times[0], ys if multi else ys[0], n_basis, goal_scaling=False,
                                method=method, regularization=regularization, alpha_z=alpha_z, beta_z=beta_z,
                                alpha_s=alpha_s)
        return cls.from_chart(chart)

    def copy(self) -> "QuaternionDMP":
        return QuaternionDMP.from_chart(self._dmp.copy())

    def __repr__(self) -> str:
        return f"QuaternionDMP(n_basis={self.n_basis}, tau={self.tau:g}, g={np.round(self.g, 6).tolist()})"


def rotation_matrices(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of unit quaternions (..., 4) (convenience for plots and tests)."""
    return matrix_from_quat(q)
