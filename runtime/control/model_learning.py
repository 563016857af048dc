"""Model learning for the Gauss controller (proposal 4.5.2, item 4): the inverse dynamics, online.

The rigid-body inverse dynamics are linear in the links' inertial parameters ``π`` (10 per
link: mass, first moments, rotational inertia at the joint): ``τ = Y(q, q̇, q̈) π`` with Y
Pinocchio's ``computeJointTorqueRegressor`` (Atkeson, An & Hollerbach 1986; Khalil &
Dombre 2002). Joint friction adds ``F_v q̇ + F_c σ(q̇)`` (viscous and Coulomb,
``σ = tanh(q̇ / v_s)`` a smoothed sign). So the whole model is one linear regression

    τ = Φ(q, q̇, q̈) θ,    Φ = [Y, diag(q̇), diag(σ(q̇))],    θ = [π, F_v, F_c]

learned from what the robot executes: the command ``u`` that ran and the acceleration it
produced (``q̈ = (q̇_next − q̇)/dt`` from consecutive states). `LearnedDynamics` accumulates
the normal equations sample by sample (a 7-DOF arm: 84 parameters, ~30 µs per sample) and
solves a ridge regression towards the prior model, ``(ΦᵀΦ + Λ) θ = Φᵀτ + Λ θ_prior``, with
``Λ = λ diag(ΦᵀΦ) + μ I`` (relative ridge ``λ``; the parameters the data do not excite stay at
the prior). The learned parameters go back into a Pinocchio model (each link projected to a
physically consistent inertia: positive mass, positive-definite rotational inertia, so that
``M`` stays positive definite), and `FrictionModel` adds the friction to ``h``: the Gauss
controller uses ``M`` and ``h`` of the learned model exactly as it used the prior's.

A sample with NaN or inf anywhere is refused (`ModelLearningError` naming the field, the joint
and the sample number; the model is unchanged).
"""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .errors import ControlError

__all__ = ["FrictionModel", "LearnedDynamics", "ModelLearningError"]


class ModelLearningError(ControlError):
    """A sample the learned model refuses (non-finite data), or a bad learning setup."""


class FrictionModel:
    """A rigid-body model plus joint friction: ``h = C q̇ + G + F_v q̇ + F_c tanh(q̇ / v_s)``.

    Everything else (``M``, ``g``, frame kinematics, names, limits) is the wrapped model's.
    Lives in the tick: ``compute(q, qd)`` once, then the cached reads, as `RobotModel`.

    Parameters
    ----------
    model : RobotModel
    viscous, coulomb : (nv,) ``F_v`` [N m s/rad] and ``F_c`` [N m].
    smoothing : float
        ``v_s`` [rad/s] of the smoothed sign.
    """

    def __init__(self, model, viscous=None, coulomb=None, smoothing: float = 1e-2):
        self.base = model
        nv = model.nv
        self.viscous = np.zeros(nv) if viscous is None else np.array(viscous, dtype=float)
        self.coulomb = np.zeros(nv) if coulomb is None else np.array(coulomb, dtype=float)
        self.smoothing = float(smoothing)
        self.h = np.zeros(nv)

    def __getattr__(self, name):  # M, g, jacobian, position, nv, q_rest, frame_names, ...
        return getattr(self.base, name)

    def friction(self, qd) -> np.ndarray:
        """``F_v q̇ + F_c tanh(q̇ / v_s)`` (nv,) [N m]."""
        return self.viscous * qd + self.coulomb * np.tanh(qd / self.smoothing)

    def compute(self, q, qd) -> None:
        self.base.compute(q, qd)
        np.add(self.base.h, self.friction(qd), out=self.h)


class LearnedDynamics:
    """Online ridge regression of the inverse dynamics on rigid-body regressors and friction.

    Parameters
    ----------
    prior : RobotModel
        The model to start from (its inertial parameters are the prior ``π``; friction 0).
        Not modified: the learned model is a copy, `model`.
    relative_ridge : float
        ``λ``: ridge relative to each parameter's own information ``diag(ΦᵀΦ)``.
    prior_weight : float
        ``μ``: ridge [N² m² per parameter unit²] that holds parameters without data at the prior.
    smoothing : float
        ``v_s`` [rad/s] of the Coulomb term's smoothed sign.

    Attributes
    ----------
    model : FrictionModel
        The learned model (a copy of the prior with friction); `update` changes it in place,
        so a controller holding it uses every update from its next tick on.
    samples : int
        Samples accepted so far.
    """

    def __init__(self, prior, *, relative_ridge: float = 1e-6, prior_weight: float = 1e-6, smoothing: float = 1e-2):
        self.prior = prior
        pm = pin.Model(prior.pin_model)
        self._pin = pm
        self._data = pm.createData()
        self.nv = prior.nv
        self.n_links = pm.njoints - 1
        self.n_rigid = 10 * self.n_links
        self.n_params = self.n_rigid + 2 * self.nv
        self.theta_prior = np.concatenate([np.concatenate([pm.inertias[i].toDynamicParameters()
                                                           for i in range(1, pm.njoints)]), np.zeros(2 * self.nv)])
        self.theta = self.theta_prior.copy()
        self.relative_ridge = float(relative_ridge)
        self.prior_weight = float(prior_weight)
        self.smoothing = float(smoothing)
        self._A = np.zeros((self.n_params, self.n_params))
        self._b = np.zeros(self.n_params)
        self._Phi = np.zeros((self.nv, self.n_params))
        self.samples = 0
        self.refused = 0
        from motorik.robots import RobotModel

        rb = RobotModel(pm, f"{prior.name} (learned)")
        rb.q_rest = prior.q_rest.copy()
        self.model = FrictionModel(rb, smoothing=self.smoothing)

    def features(self, q, qd, qdd) -> np.ndarray:
        """``Φ(q, q̇, q̈)`` (nv, n_params): the joint-torque regressor, then ``diag(q̇)``, ``diag(σ(q̇))``."""
        Phi = self._Phi
        Phi[:, : self.n_rigid] = pin.computeJointTorqueRegressor(self._pin, self._data, q, qd, qdd)
        k = self.n_rigid
        Phi[:, k:] = 0.0
        idx = np.arange(self.nv)
        Phi[idx, k + idx] = qd
        Phi[idx, k + self.nv + idx] = np.tanh(qd / self.smoothing)
        return Phi

    def add(self, q, qd, qdd, u) -> None:
        """One sample: the command ``u`` (nv,) [N m] that produced ``q̈`` (nv,) at ``(q, q̇)``.

        Raises ModelLearningError (the sample is refused, the model unchanged) for NaN/inf or
        wrong shapes, naming the field and joint."""
        n = self.nv
        arrays = {}
        for name, v in (("q", q), ("qd", qd), ("qdd", qdd), ("u", u)):
            a = np.asarray(v, dtype=float)
            if a.shape != (n,):
                self.refused += 1
                raise ModelLearningError(f"model learning: sample {self.samples + self.refused} refused: {name} has shape "
                                         f"{a.shape}, expected ({n},); the model is unchanged")
            if not math.isfinite(float(a @ a)):
                bad = int(np.flatnonzero(~np.isfinite(a))[0])
                self.refused += 1
                raise ModelLearningError(f"model learning: sample {self.samples + self.refused} refused: {name}[{bad}] "
                                         f"is {a[bad]}; the model is unchanged")
            arrays[name] = a
        Phi = self.features(arrays["q"], arrays["qd"], arrays["qdd"])
        self._A += Phi.T @ Phi
        self._b += Phi.T @ arrays["u"]
        self.samples += 1

    def add_transition(self, q, qd, u, qd_next, dt: float) -> None:
        """A sample from two consecutive states: ``q̈ = (q̇_next − q̇) / dt`` [rad/s²]."""
        self.add(q, qd, (np.asarray(qd_next, dtype=float) - np.asarray(qd, dtype=float)) / dt, u)

    def update(self) -> np.ndarray:
        """Solve the ridge regression on all samples so far and write it into `model`; returns θ."""
        if self.samples == 0:
            return self.theta
        A = self._A
        d = np.diag(A)
        lam = self.relative_ridge * d + self.prior_weight
        H = A + np.diag(lam)
        self.theta = np.linalg.solve(H, self._b + lam * self.theta_prior)
        self._write(self.theta)
        return self.theta

    def _write(self, theta: np.ndarray) -> None:
        pm = self._pin
        for i in range(1, pm.njoints):
            pm.inertias[i] = _consistent(theta[10 * (i - 1): 10 * i])
        k = self.n_rigid
        self.model.viscous[:] = theta[k: k + self.nv]
        self.model.coulomb[:] = theta[k + self.nv:]

    def residual_rms(self, q, qd, qdd, u) -> float:
        """RMS [N m] of ``u − Φ θ`` over a batch (T, nv) of samples: how well the model predicts them."""
        r = [np.asarray(ui) - self.features(qi, qdi, qddi) @ self.theta for qi, qdi, qddi, ui in zip(q, qd, qdd, u)]
        return float(np.sqrt(np.mean(np.square(r))))


def _consistent(params: np.ndarray, floor: float = 1e-6) -> "pin.Inertia":
    """The link inertia of 10 dynamic parameters, projected to a physical one: mass >= 1e-3 kg and a
    rotational inertia about the centre of mass with eigenvalues >= ``floor`` [kg m²]."""
    I = pin.Inertia.FromDynamicParameters(np.asarray(params, dtype=float))
    mass = max(float(I.mass), 1e-3)
    lam, R = np.linalg.eigh(0.5 * (I.inertia + I.inertia.T))
    if mass == I.mass and lam.min() >= floor:
        return I
    return pin.Inertia(mass, I.lever.copy(), R @ np.diag(np.maximum(lam, floor)) @ R.T)
