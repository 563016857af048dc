"""The plant seam: what the tick commands, modelled on ros2_control's ``SystemInterface``.

A *plant* is whatever the runtime's joint torques act on: the DART world in this process
(`Simulation`), or a real arm behind its vendor's client (`franka_plant.FrankaPlant`). The loop,
pacing, resim, the daemon and the learning episodes talk to it through this protocol only, so a
new plant is one module plus a catalogue entry.

One tick of a plant::

    q, qd = plant.read()      # the newest state (nv,), (nv,); ``plant.t`` its timestamp [s]
    ...                       # the controller computes u (nv,) [N m], gravity included
    clamped = plant.step(u)   # write the command (a simulation also advances by ``dt``)

The lifecycle is ros2_control's: ``configure`` (connect, read the first state), ``activate``
(commands are accepted from now on), ``deactivate`` (end commanding; the robot side stops on
its own). What a plant can do is in its `PlantCapabilities`:

* ``reset``: ``set_state(q, qd)`` and ``set_time(t)`` put it anywhere (a simulation; a real arm
  starts where it stands);
* ``world``: it holds objects and sensors, and offers `Simulation`'s world members (``objects``,
  ``sensors``, ``contacts``, ``object_position``, ``object_velocity``, ``object_pose``,
  ``object_states``, ``set_object_pose``, ``reset_scene``, ``quarantine``, ``non_finite_objects``):
  what a skill with a ``scene:`` and the world episodes read (`WorldRuntime` refuses a plant
  without one);
* ``owns_clock``: ``read`` blocks until the robot's next state arrives, so the plant paces the
  loop; a tick that ends after the robot's next cycle is a *missed cycle*
  (``missed_cycles``), counted as the loop's overrun;
* ``brakes``: ``engage_brakes`` / ``release_brakes`` lock the joints;
* ``command_interfaces``: what ``step`` accepts (``"effort"``: joint torques, the only one the
  tick writes today);
* ``shapes_command``: the plant changes the command before it reaches the robot (a torque-rate
  limit); ``applied`` is then the torque (nv,) [N m, the controller's convention, gravity
  included] that the robot actually got, and that is what the tick records.

A plant that fails (the robot reports an error, the connection is lost) raises `PlantFault`
from ``read`` or ``step``: the loop turns it into a ``fault`` event and ends the run.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .errors import RobotError

__all__ = ["Plant", "PlantCapabilities", "PlantFault", "DART_CAPABILITIES", "capabilities_of"]


class PlantFault(RobotError):
    """The plant cannot go on: the robot reported an error or the connection to it was lost.

    ``cycles`` is how many of the robot's cycles passed between the last good state and the
    moment the fault was seen (the loss-detection latency), when the plant knows it."""

    def __init__(self, message: str, *, cycles: int | None = None, **kwargs):
        super().__init__(message, **kwargs)
        self.cycles = cycles


@dataclass(frozen=True)
class PlantCapabilities:
    """What a plant can do (see the module docstring)."""

    reset: bool = True
    world: bool = False
    owns_clock: bool = False
    brakes: bool = False
    command_interfaces: tuple[str, ...] = ("effort",)
    shapes_command: bool = False
    # a real robot, not a simulation: a log of a run on it says so in its metadata
    real: bool = False


# DART in-process: resets, may hold a world, lets the pacer own the clock, has brakes
DART_CAPABILITIES = PlantCapabilities(reset=True, world=True, owns_clock=False, brakes=True)


@runtime_checkable
class Plant(Protocol):
    """The protocol (structural: a class need not inherit from it)."""

    dt: float  # [s] the plant's period (a simulation's step, a robot's control cycle)
    nv: int
    capabilities: PlantCapabilities

    @property
    def t(self) -> float:
        """Timestamp [s] of the state the last ``read`` returned."""

    def configure(self) -> None: ...

    def activate(self) -> None: ...

    def deactivate(self) -> list[str]:
        """Stop commanding (the robot holds by its own means); never raises: what went wrong while
        ending comes back as lines to report."""

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """The newest state ``(q, qd)``, each (nv,) [rad, rad/s] (blocks on an own-clock plant)."""

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The state of the last ``read`` (never blocks), each (nv,)."""

    def step(self, u) -> np.ndarray:
        """Write torques ``u`` (nv,) [N m]; returns the mask (nv,) of joints whose command the
        plant had to limit. (Optional, beside it: ``step_clamped(v, n_clamped)``, for a command
        the caller has already checked finite and clamped to the plant's ``tau_max``: the tick
        does both in one compiled call where the plant offers it, `Simulation.step_clamped`.)"""


def capabilities_of(plant) -> PlantCapabilities:
    """A plant's capabilities (a duck-typed simulation without the attribute is DART-like)."""
    return getattr(plant, "capabilities", DART_CAPABILITIES)
