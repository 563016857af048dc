"""A simulated wrist force/torque sensor: the contact wrench on everything beyond a robot link.

The sensor at link ``L`` measures the wrench that the rest of the world exerts, through
contacts, on ``L``, the links below it in the kinematic tree and the tools attached to
them (`ContactReader.wrench_on`), expressed in world-aligned axes at ``L``'s origin (the
convention of the model's Jacobians, so ``τ = Jᵀ F`` maps it to joint torques). It is an
ideal, tared sensor: the weight and inertia of the tool are not in the reading, only what
the contacts transmit. Optional zero-mean Gaussian noise (standard deviations ``noise_force``
[N] and ``noise_torque`` [N m] per axis) is drawn from its own seeded generator once per
simulation step, so a run is reproducible and a re-seeded sensor (`reset`) repeats itself.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import RobotError


@dataclass(frozen=True)
class ForceTorqueSensorSpec:
    """A wrist force/torque sensor: its name, the robot link it sits on, its noise.

    Attributes
    ----------
    name : str
        The name guards read it by (``force('hand')``).
    link : str
        Robot link whose subtree (links below it and attached tools) it measures.
    noise_force, noise_torque : float
        Standard deviation per axis [N], [N m] (0: exact).
    seed : int
        Seed of the noise generator.
    """

    name: str
    link: str
    noise_force: float = 0.0
    noise_torque: float = 0.0
    seed: int = 0

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name or "/" in self.name:
            raise RobotError(f"sensor name must be a non-empty string without '/', got {self.name!r}")
        for what in ("noise_force", "noise_torque"):
            v = getattr(self, what)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise RobotError(f"sensor '{self.name}': {what} must be a number >= 0, got {v!r}")


NOISE_BLOCK = 256  # steps of a sensor's noise drawn in one call


class ForceTorqueSensor:
    """The live sensor in a simulation (`Simulation.sensors[name]`); updated after every step.

    Attributes
    ----------
    spec : ForceTorqueSensorSpec
    measured : frozenset of str
        Link and tool names whose contacts the sensor feels.
    wrench : (6,) array
        ``[F; τ]`` [N, N m] of the last step, noise included (read-only view).
    true_wrench : (6,) array
        The same without noise.
    """

    def __init__(self, spec: ForceTorqueSensorSpec, body, measured: frozenset[str]):
        self.spec = spec
        self.name = spec.name
        self.body = body  # dart BodyNode of spec.link
        self.measured = frozenset(measured)
        self._sigma = np.array([spec.noise_force] * 3 + [spec.noise_torque] * 3)
        self._noisy = bool(self._sigma.any())
        # the noise of NOISE_BLOCK steps, drawn and scaled by σ at once (the same draws, in the same
        # order, as one standard_normal(6) per step: a block fill takes them one after another);
        # rows handed out one per step (buffers: the update allocates nothing)
        self._block = np.zeros((NOISE_BLOCK, 6))
        self._rows = list(self._block)
        self._next = NOISE_BLOCK
        self.true_wrench = np.zeros(6)
        self._wrench = np.zeros(6)
        self.wrench = self._wrench.view()
        self.wrench.setflags(write=False)
        self.reset()

    def reset(self) -> None:
        """Re-seed the noise and zero the reading (the world was reset)."""
        self._rng = np.random.default_rng(self.spec.seed)
        self._next = NOISE_BLOCK  # the next step draws a fresh block from the new seed
        self.true_wrench[:] = 0.0
        self._wrench[:] = 0.0
        self._zero = True  # true_wrench is all zeros (no contact acted on the set at the last step)

    @property
    def force(self) -> np.ndarray:
        """Measured force (3,) [N], world axes."""
        return self.wrench[:3]

    @property
    def torque(self) -> np.ndarray:
        """Measured torque (3,) [N m] about the link origin, world axes."""
        return self.wrench[3:]

    def update(self, contacts) -> None:
        """Read the contacts of the step just taken (called by `Simulation.step`).

        The link's pose is read only when a contact acts on the measured set (the wrench of no
        contact is zero about any point), with ``getTransform()``: the world transform, as
        ``getWorldTransform()`` gives it, whose binding costs 2.5x as much."""
        true = self.true_wrench
        if contacts.count and contacts.involves(self.measured):
            contacts.wrench_on(self.measured, self.body.getTransform().translation(), true)
            self._zero = False
        elif not self._zero:  # stays zero while nothing acts on the set
            true.fill(0.0)
            self._zero = True
        if self._noisy:  # wrench = true + σ z, z ~ N(0, 1) per axis
            k = self._next
            if k == NOISE_BLOCK:
                block = self._block
                self._rng.standard_normal(out=block)
                np.multiply(block, self._sigma, out=block)
                k = 0
            np.add(true, self._rows[k], out=self._wrench)
            self._next = k + 1
        else:
            np.copyto(self._wrench, true)
