"""Non-uniform model errors for the Table 4.1 study: what the controller's model gets wrong.

A uniform inertia scale ``s`` leaves every metric's projector unchanged (``M̂ = s M``), so it
cannot tell the metrics apart. A `ModelPerturbation` draw instead perturbs each link of the
controller's model on its own and gives the plant what no rigid-body model of the arm has:

* controller: each link's mass times ``U(1 − mass, 1 + mass)``, its rotational inertia's
  principal moments each times ``U(1 − inertia, 1 + inertia)``, its centre of mass moved by
  ``U(−com, com)`` per axis [m] (the kinematics stay exact);
* plant (DART): viscous friction ``U(*viscous)`` [N m s/rad] and Coulomb friction
  ``U(*coulomb)`` [N m] at every joint (neither modelled by the controller), and a payload of
  ``U(*payload)`` [kg] held in the hand, ``payload_offset`` [m] out along the hand's z axis.

`true_model` is the plant as a model (payload included, friction as `FrictionModel`): the
"exact model" a learned model can at best become (runtime/control/model_learning.py).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from motorik.robots import RobotModel

from motorik.runtime.control.model_learning import FrictionModel

__all__ = ["ModelPerturbation", "ModelErrorDraw", "HAND"]

HAND = "panda_hand"


@dataclass(frozen=True)
class ModelPerturbation:
    """Spreads of a non-uniform model error (module docstring); `draw` makes one random instance."""

    mass: float = 0.2  # relative spread of each link's mass
    inertia: float = 0.3  # relative spread of each principal moment
    com: float = 0.01  # [m] spread of each centre-of-mass coordinate
    viscous: tuple = (0.05, 0.3)  # [N m s/rad]
    coulomb: tuple = (0.1, 0.5)  # [N m]
    payload: tuple = (0.3, 1.0)  # [kg]
    payload_offset: float = 0.05  # [m] along the hand's z axis

    def draw(self, model: RobotModel, seed: int) -> "ModelErrorDraw":
        """One random draw for ``model`` (its links are ``model.pin_model.inertias[1:]``)."""
        rng = np.random.default_rng(seed)
        n = model.pin_model.njoints - 1
        return ModelErrorDraw(
            seed=int(seed), spec=self,
            mass=rng.uniform(1 - self.mass, 1 + self.mass, n),
            inertia=rng.uniform(1 - self.inertia, 1 + self.inertia, (n, 3)),
            com=rng.uniform(-self.com, self.com, (n, 3)),
            viscous=rng.uniform(*self.viscous, model.nv),
            coulomb=rng.uniform(*self.coulomb, model.nv),
            payload=float(rng.uniform(*self.payload)))


@dataclass(frozen=True)
class ModelErrorDraw:
    """One model error: per-link factors and offsets (n_links,...) and the plant's extras."""

    seed: int
    spec: ModelPerturbation
    mass: np.ndarray  # (n_links,) mass factors
    inertia: np.ndarray  # (n_links, 3) principal-moment factors
    com: np.ndarray  # (n_links, 3) [m] centre-of-mass offsets
    viscous: np.ndarray  # (nv,) [N m s/rad]
    coulomb: np.ndarray  # (nv,) [N m]
    payload: float  # [kg]

    @property
    def label(self) -> str:
        return f"draw {self.seed}"

    def controller(self, model: RobotModel) -> RobotModel:
        """The controller's (wrong) model: ``model`` with every link perturbed."""
        pm = pin.Model(model.pin_model)
        for i in range(1, pm.njoints):
            I = pm.inertias[i]
            lam, R = np.linalg.eigh(I.inertia)
            moments = R @ np.diag(lam * self.inertia[i - 1]) @ R.T
            pm.inertias[i] = pin.Inertia(I.mass * self.mass[i - 1], I.lever + self.com[i - 1], moments)
        out = RobotModel(pm, f"{model.name} ({self.label})")
        out.q_rest = model.q_rest.copy()
        return out

    def _payload_in_joint(self, model: RobotModel):
        """(joint id, the payload as a pin.Inertia in that joint's frame) of the point mass in the hand."""
        pm = model.pin_model
        frame = pm.frames[pm.getFrameId(HAND)]
        joint = frame.parentJoint if hasattr(frame, "parentJoint") else frame.parent
        point = pin.Inertia(self.payload, np.array([0.0, 0.0, self.spec.payload_offset]), np.zeros((3, 3)))
        return joint, frame.placement.act(point)

    def true_model(self, model: RobotModel) -> FrictionModel:
        """The plant as a model: ``model`` with the payload, plus the joint friction."""
        pm = pin.Model(model.pin_model)
        joint, inertia = self._payload_in_joint(model)
        pm.inertias[joint] = pm.inertias[joint] + inertia
        rb = RobotModel(pm, f"{model.name} (plant of {self.label})")
        rb.q_rest = model.q_rest.copy()
        return FrictionModel(rb, self.viscous, self.coulomb)

    def plant(self, robot, dt: float = 1e-3):
        """A DART world of ``robot`` with this draw's friction and payload."""
        sim = robot.simulation(dt=dt)
        sk = sim.skeleton
        for j, name in enumerate(robot.model.joint_names):
            dof = sk.getDof(name)
            dof.setDampingCoefficient(float(self.viscous[j]))
            dof.setCoulombFriction(float(self.coulomb[j]))
        hand = sk.getBodyNode(HAND)
        I = hand.getInertia()
        m_h, c_h, J_h = I.getMass(), np.array(I.getLocalCOM()), np.array(I.getMoment())
        m_p, c_p = self.payload, np.array([0.0, 0.0, self.spec.payload_offset])
        m = m_h + m_p
        c = (m_h * c_h + m_p * c_p) / m

        def shifted(mass, r):  # parallel axis: a mass at r from the new centre
            return mass * (r @ r * np.eye(3) - np.outer(r, r))

        J = J_h + shifted(m_h, c_h - c) + shifted(m_p, c_p - c)
        import dartpy as dart

        hand.setInertia(dart.dynamics.Inertia(m, c, J))
        return sim
