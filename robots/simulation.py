"""The DART simulation of a robot, built from the same URDF as its Pinocchio model.

Fixed base, gravity ``(0, 0, −9.81)`` m/s², every joint torque-controlled (DART's FORCE
actuators). By default the world is the exact rigid-body model: joint damping, Coulomb
friction and spring stiffness that a URDF may declare are set to zero, so DART's forward
dynamics equal Pinocchio's ABA to round-off. ``joint_damping=True`` keeps the URDF's
damping and friction: an honest, stated model error between plant and controller.
"""
from __future__ import annotations

import math

import numpy as np
import dartpy as dart

from .errors import RobotError
from .urdf_source import UrdfSource

GRAVITY = np.array([0.0, 0.0, -9.81])  # [m/s^2]


class Simulation:
    """A DART world holding one fixed-base robot.

    Parameters
    ----------
    source : UrdfSource
        The reduced URDF (the same text the Pinocchio model was built from).
    joint_names : list of str
        The model's joint order; DART's DOFs are permuted to it.
    tau_max : ndarray, shape (nv,)
        Torque limits [N m]; ``step`` clamps to them and reports which joints clamped.
    dt : float
        Time step [s].
    joint_damping : bool
        Keep the URDF's joint damping and friction (default: exact model, none).
    """

    def __init__(self, source: UrdfSource, joint_names: list[str], tau_max: np.ndarray, dt: float = 1e-3,
                 joint_damping: bool = False):
        if not (np.isfinite(dt) and dt > 0):
            raise RobotError(f"simulation time step dt must be positive, got {dt!r}")
        loader = dart.utils.DartLoader()
        for package, directory in source.package_dirs.items():
            loader.addPackageDirectory(package, directory)
        options = dart.utils.DartLoader.Options()
        options.mDefaultRootJointType = dart.utils.DartLoader.RootJointType.FIXED
        loader.setOptions(options)
        skel = loader.parseSkeletonString(source.xml, dart.common.Uri(source.path))
        if skel is None:
            raise RobotError(f"{source.path}: DART could not build a skeleton from this URDF")
        self.skeleton = skel
        dofs = {skel.getDof(i).getName(): i for i in range(skel.getNumDofs())}
        missing = [n for n in joint_names if n not in dofs]
        if missing or len(dofs) != len(joint_names):
            raise RobotError(f"{source.path}: DART DOFs {sorted(dofs)} do not match the model joints {joint_names}")
        self._perm = np.array([dofs[n] for n in joint_names])  # model index -> DART dof index
        self._identity = bool(np.all(self._perm == np.arange(len(joint_names))))
        for name in joint_names:
            dof = skel.getDof(dofs[name])
            if not joint_damping:
                dof.setDampingCoefficient(0.0)
                dof.setCoulombFriction(0.0)
            dof.setSpringStiffness(0.0)
        for i in range(skel.getNumJoints()):
            joint = skel.getJoint(i)
            joint.setActuatorType(dart.dynamics.ActuatorType.FORCE)
            # limits are the controller's business; the plant is the unconstrained model
            joint.setLimitEnforcement(False)
        self.world = dart.simulation.World()
        self.world.setGravity(GRAVITY)
        self.world.setTimeStep(dt)
        self.world.addSkeleton(skel)
        self.dt = float(dt)
        self.nv = len(joint_names)
        self.tau_max = np.asarray(tau_max, dtype=float).copy()
        self.clamp_count = 0  # ticks in which at least one torque was clamped
        self._u = np.zeros(self.nv)

    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return self.world.getTime()

    def _to_dart(self, x: np.ndarray) -> np.ndarray:
        if self._identity:
            return x
        y = np.empty_like(x)
        y[self._perm] = x
        return y

    def _from_dart(self, y: np.ndarray) -> np.ndarray:
        return y if self._identity else y[self._perm]

    def set_state(self, q, qd=None) -> None:
        """Set joint positions ``q`` (nv,) and velocities ``qd`` (nv,) (default zero)."""
        q = np.asarray(q, dtype=float)
        qd = np.zeros(self.nv) if qd is None else np.asarray(qd, dtype=float)
        if q.shape != (self.nv,) or qd.shape != (self.nv,):
            raise RobotError(f"set_state: q {q.shape} and qd {qd.shape} must both be ({self.nv},)")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise RobotError("set_state: q or qd contains NaN or inf")
        self.skeleton.setPositions(self._to_dart(q))
        self.skeleton.setVelocities(self._to_dart(qd))

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Current ``(q, qd)``, each a new array of shape (nv,)."""
        return (np.array(self._from_dart(self.skeleton.getPositions())),
                np.array(self._from_dart(self.skeleton.getVelocities())))

    def step(self, u) -> np.ndarray:
        """Apply torques ``u`` (nv,) [N m] for one step of ``dt``; returns the clamp mask (nv,).

        Torques beyond ``±tau_max`` are clamped; the returned boolean mask says which
        joints were, and ``clamp_count`` counts the steps with any clamp. NaN torques are
        refused (RobotError) rather than fed to the integrator.
        """
        u = np.asarray(u, dtype=float)
        if u.shape != (self.nv,):
            raise RobotError(f"step: u has shape {u.shape}, expected ({self.nv},)")
        if not math.isfinite(u @ u):  # NaN/inf propagate into the dot product (cheaper than isfinite().all())
            raise RobotError(f"step: torque command contains NaN or inf: {u}")
        np.clip(u, -self.tau_max, self.tau_max, out=self._u)
        clamped = self._u != u
        if clamped.any():
            self.clamp_count += 1
        self.skeleton.setForces(self._to_dart(self._u))
        self.world.step()
        return clamped

    # dynamics as DART sees them, in the model's joint order (for cross-checks)
    def mass_matrix(self) -> np.ndarray:
        """DART's joint-space inertia at the current state, (nv, nv)."""
        M = np.array(self.skeleton.getMassMatrix())
        return M if self._identity else M[np.ix_(self._perm, self._perm)]

    def nonlinear_effects(self) -> np.ndarray:
        """DART's ``C q̇ + G`` at the current state, (nv,)."""
        return np.array(self._from_dart(self.skeleton.getCoriolisAndGravityForces()))
