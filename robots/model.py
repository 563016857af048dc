"""The robot model: rigid-body dynamics and kinematics from Pinocchio.

All quantities are in the world frame (the fixed base is the world). Conventions:

* ``M(q) q̈ + C(q, q̇) q̇ + G(q) = u`` — written in the proposal as ``M q̈ = u + F`` with
  ``F = −(C q̇ + G)`` (4.1); ``nonlinear_effects`` returns ``h = C q̇ + G``.
* Frame Jacobians are ``(6, nv)`` with the linear rows first, expressed in world-aligned
  axes at the frame origin (Pinocchio's ``LOCAL_WORLD_ALIGNED``), so ``ẋ = J q̇`` is the
  world velocity of the frame origin and its angular velocity.
* ``jdot_qd`` is the acceleration drift ``J̇ q̇`` in the same convention: the classical
  (not spatial) acceleration of the frame origin when ``q̈ = 0``.

Two ways to call it, like Pinocchio itself: plain functions of ``(q, q̇)``
(``mass_matrix``, ``frame_jacobian``, ...), and a tick fast path, ``compute(q, qd)``
once, then cheap reads of the cached terms (``M``, ``h``, ``jacobian(frame)``, ...).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from .errors import RobotError

_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class RobotModel:
    """Dynamics and kinematics of a fixed-base robot.

    Parameters
    ----------
    model : pinocchio.Model
        A model with ``nq == nv`` (revolute/prismatic joints only).
    name : str
        Robot name used in messages.
    """

    def __init__(self, model: pin.Model, name: str):
        if model.nq != model.nv:
            raise RobotError(f"robot '{name}': nq={model.nq} != nv={model.nv}; only revolute/prismatic joints are supported")
        if model.nv == 0:
            raise RobotError(f"robot '{name}': the URDF has no movable joints")
        self.name = name
        self.pin_model = model
        self.data = model.createData()
        self.nq = model.nq
        self.nv = model.nv
        self.joint_names = [model.names[i] for i in range(1, model.njoints)]
        self.frame_names = [f.name for f in model.frames if f.name != "universe"]
        self._frame_ids = {f.name: i for i, f in enumerate(model.frames)}
        self.q_lower = np.array(model.lowerPositionLimit, dtype=float)  # [rad] or [m]
        self.q_upper = np.array(model.upperPositionLimit, dtype=float)
        self.qd_max = np.array(model.velocityLimit, dtype=float)  # [rad/s]
        self.tau_max = np.array(model.effortLimit, dtype=float)  # [N m] or [N]
        # [rad/s²] deceleration each joint can count on to stop before a position limit
        # (the catalogue's; None = the runtime's default)
        self.qdd_brake: np.ndarray | None = None
        self.q_rest = self._default_rest()
        self._zero = np.zeros(self.nv)
        self._lower = np.tril_indices(self.nv, -1)
        # cached terms of the last compute(q, qd)
        self.M = np.zeros((self.nv, self.nv))
        self.h = np.zeros(self.nv)
        self.g = np.zeros(self.nv)

    # --- frames ------------------------------------------------------------------
    def frame_id(self, frame: str) -> int:
        """Index of ``frame`` in the Pinocchio model; RobotError naming the frames that exist."""
        try:
            return self._frame_ids[frame]
        except (KeyError, TypeError):
            raise RobotError(f"unknown frame {frame!r} of robot '{self.name}'; frames: {', '.join(self.frame_names)}") from None

    def _default_rest(self) -> np.ndarray:
        lo, hi = self.q_lower, self.q_upper
        finite = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
        rest = np.zeros(self.nv)
        rest[finite] = np.clip(0.0, lo[finite], hi[finite])
        # a zero that sits on a limit (e.g. the Panda's elbow) is moved inside the range
        on_edge = finite & ((rest - lo < 0.05 * (hi - lo)) | (hi - rest < 0.05 * (hi - lo)))
        rest[on_edge] = 0.5 * (lo[on_edge] + hi[on_edge])
        return rest

    def _check_state(self, q, qd=None):
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise RobotError(f"q has shape {q.shape}, expected ({self.nq},) for robot '{self.name}'")
        if not np.all(np.isfinite(q)):
            raise RobotError(f"q contains NaN or inf: {q}")
        if qd is None:
            return q, None
        qd = np.asarray(qd, dtype=float)
        if qd.shape != (self.nv,):
            raise RobotError(f"qd has shape {qd.shape}, expected ({self.nv},) for robot '{self.name}'")
        if not np.all(np.isfinite(qd)):
            raise RobotError(f"qd contains NaN or inf: {qd}")
        return q, qd

    # --- plain functions -----------------------------------------------------------
    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia matrix ``M(q)``, shape ``(nv, nv)``, symmetric."""
        q, _ = self._check_state(q)
        M = pin.crba(self.pin_model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T

    def nonlinear_effects(self, q, qd) -> np.ndarray:
        """``h = C(q, q̇) q̇ + G(q)``, shape ``(nv,)`` [N m]."""
        q, qd = self._check_state(q, qd)
        return pin.nonLinearEffects(self.pin_model, self.data, q, qd).copy()

    def gravity(self, q) -> np.ndarray:
        """Generalized gravity ``G(q)``, shape ``(nv,)`` [N m]."""
        q, _ = self._check_state(q)
        return pin.computeGeneralizedGravity(self.pin_model, self.data, q).copy()

    def forward_dynamics(self, q, qd, u) -> np.ndarray:
        """``q̈ = M⁻¹ (u − C q̇ − G)`` by the articulated-body algorithm, shape ``(nv,)``."""
        q, qd = self._check_state(q, qd)
        return pin.aba(self.pin_model, self.data, q, qd, np.asarray(u, dtype=float)).copy()

    def frame_position(self, q, frame: str) -> np.ndarray:
        """World position of ``frame``'s origin, shape ``(3,)`` [m]."""
        fid = self.frame_id(frame)
        q, _ = self._check_state(q)
        pin.framesForwardKinematics(self.pin_model, self.data, q)
        return self.data.oMf[fid].translation.copy()

    def frame_rotation(self, q, frame: str) -> np.ndarray:
        """World orientation of ``frame``, rotation matrix ``(3, 3)``."""
        fid = self.frame_id(frame)
        q, _ = self._check_state(q)
        pin.framesForwardKinematics(self.pin_model, self.data, q)
        return self.data.oMf[fid].rotation.copy()

    def frame_jacobian(self, q, frame: str) -> np.ndarray:
        """Frame Jacobian, shape ``(6, nv)``: rows ``[linear; angular]``, world-aligned at the frame origin."""
        fid = self.frame_id(frame)
        q, _ = self._check_state(q)
        return pin.computeFrameJacobian(self.pin_model, self.data, q, fid, _WORLD_ALIGNED).copy()

    def frame_jdot_qd(self, q, qd, frame: str) -> np.ndarray:
        """Acceleration drift ``J̇ q̇`` of ``frame``, shape ``(6,)`` [m/s², rad/s²] (classical, world-aligned)."""
        fid = self.frame_id(frame)
        q, qd = self._check_state(q, qd)
        pin.forwardKinematics(self.pin_model, self.data, q, qd, self._zero)
        return pin.getFrameClassicalAcceleration(self.pin_model, self.data, fid, _WORLD_ALIGNED).vector.copy()

    # --- tick fast path -------------------------------------------------------------
    def compute(self, q, qd) -> None:
        """Compute everything a tick reads, once: ``M``, ``h``, ``g`` and all frame kinematics.

        Afterwards ``self.M`` (nv, nv), ``self.h`` (nv,), ``self.g`` (nv,) and the methods
        ``jacobian``, ``jdot_qd``, ``position``, ``rotation`` read the cached result.
        The state is not copied or checked beyond shape: the runtime checks it once per tick.
        """
        model, data = self.pin_model, self.data
        pin.computeAllTerms(model, data, q, qd)  # M (upper), nle, joint Jacobians, kinematics
        self.M[:] = data.M
        self.M[self._lower] = self.M.T[self._lower]  # crba fills the upper triangle only
        self.h[:] = data.nle
        self.g[:] = pin.computeGeneralizedGravity(model, data, q)
        # second-order kinematics with q̈ = 0 gives the drift J̇ q̇ of every frame
        pin.forwardKinematics(model, data, q, qd, self._zero)
        pin.updateFramePlacements(model, data)

    def jacobian(self, frame: str) -> np.ndarray:
        """Cached frame Jacobian ``(6, nv)`` of the last ``compute``."""
        return pin.getFrameJacobian(self.pin_model, self.data, self.frame_id(frame), _WORLD_ALIGNED)

    def jdot_qd(self, frame: str) -> np.ndarray:
        """Cached drift ``J̇ q̇`` ``(6,)`` of the last ``compute``."""
        return pin.getFrameClassicalAcceleration(self.pin_model, self.data, self.frame_id(frame), _WORLD_ALIGNED).vector

    def position(self, frame: str) -> np.ndarray:
        """Cached world position ``(3,)`` of the last ``compute``."""
        return self.data.oMf[self.frame_id(frame)].translation

    def rotation(self, frame: str) -> np.ndarray:
        """Cached world rotation ``(3, 3)`` of the last ``compute``."""
        return self.data.oMf[self.frame_id(frame)].rotation

    # --- model variants ---------------------------------------------------------------
    def with_inertia_scaled(self, factor: float) -> "RobotModel":
        """A copy whose link masses and rotational inertias are multiplied by ``factor``.

        Centres of mass are unchanged. Used to give a controller a deliberately wrong model
        (Table 4.1 study; model learning, proposal 4.5.2 item 4).
        """
        if not (np.isfinite(factor) and factor > 0):
            raise RobotError(f"inertia scale factor must be a positive finite number, got {factor!r}")
        model = pin.Model(self.pin_model)
        for i in range(1, model.njoints):
            inertia = model.inertias[i]
            model.inertias[i] = pin.Inertia(inertia.mass * factor, inertia.lever.copy(), inertia.inertia * factor)
        scaled = RobotModel(model, f"{self.name} (inertia x{factor:g})")
        scaled.q_rest = self.q_rest.copy()
        return scaled

    def __repr__(self) -> str:
        return f"RobotModel({self.name!r}, nv={self.nv}, joints={self.joint_names})"
