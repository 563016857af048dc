"""The robot catalogue: names users can pass to ``load_robot``.

* ``panda`` — the Franka Emika Panda arm from example-robot-data (PyPI), 7 joints; the two
  finger joints are locked so ``nq = nv = 7``. End effector frames: ``panda_hand``,
  ``panda_hand_tcp``.
* ``fr3`` — the Franka Research 3 (``robots/urdf/fr3.urdf``: franka_description's model with the
  FCI's joint limits and the Franka Hand as a rigid load), 7 joints. End-effector frames:
  ``hand``, ``hand_tcp``. Its real plant is `robots.franka_plant.FrankaPlant` (over pylibfranka):
  ``motorik run SKILL --robot-ip ADDRESS``; ``command_limits`` are the FCI's.
* ``planar2``, ``planar3`` — small planar arms in the x-z plane shipped in ``robots/urdf``;
  end-effector frame ``tool``.
"""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass

from .command_limits import FR3_LIMITS, CommandLimits
from .errors import RobotError

_HERE = os.path.dirname(os.path.abspath(__file__))


def example_robot_data_dir() -> str:
    """The ``share/example-robot-data`` folder of the installed example-robot-data wheel."""
    candidates = [os.path.join(p, "cmeel.prefix", "share", "example-robot-data") for p in sys.path if p]
    candidates.append(os.path.join(sys.prefix, "share", "example-robot-data"))
    for c in candidates:
        if os.path.isdir(os.path.join(c, "robots")):
            return c
    raise RobotError("example-robot-data is not installed (pip install example-robot-data); needed for robot 'panda'")


@dataclass(frozen=True)
class CatalogueEntry:
    """How to build one catalogue robot."""

    urdf: callable  # () -> path
    lock_joints: tuple[str, ...] = ()
    package_dirs: callable = None  # () -> {package: dir}
    q_rest: tuple[float, ...] | None = None
    end_effector: str = ""
    description: str = ""
    # [rad/s²] per joint: the deceleration a joint can count on to stop before a position limit
    braking: tuple[float, ...] | None = None
    # what the robot's interface accepts on its command stream (a real arm's vendor limits)
    command_limits: CommandLimits | None = None
    # the plant that drives the real robot at an address (`Robot.plant`): "module:Class" relative to
    # motorik.robots, built as Class(model, address, command_limits, dt=..., **options)
    real_plant: str = ""


def _panda_urdf() -> str:
    return os.path.join(example_robot_data_dir(), "robots", "panda_description", "urdf", "panda.urdf")


CATALOGUE: dict[str, CatalogueEntry] = {
    "panda": CatalogueEntry(
        urdf=_panda_urdf,
        lock_joints=("panda_finger_joint1", "panda_finger_joint2"),
        package_dirs=lambda: {"example-robot-data": example_robot_data_dir()},
        q_rest=(0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398),
        end_effector="panda_hand",
        description="Franka Emika Panda, 7 joints, fingers locked",
        # libfranka's joint acceleration limits (Franka Control Interface documentation)
        braking=(15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0),
    ),
    "fr3": CatalogueEntry(
        urdf=lambda: os.path.join(_HERE, "urdf", "fr3.urdf"),
        # Franka's "ready" pose
        q_rest=(0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398),
        end_effector="hand_tcp",
        description="Franka Research 3, 7 joints, Franka Hand as a rigid load",
        braking=FR3_LIMITS.ddq_max,
        command_limits=FR3_LIMITS,
        real_plant=".franka_plant:FrankaPlant",
    ),
    "planar2": CatalogueEntry(urdf=lambda: os.path.join(_HERE, "urdf", "planar2.urdf"), q_rest=(0.3, 0.6),
                              end_effector="tool", description="2-link planar arm (x-z plane)"),
    "planar3": CatalogueEntry(urdf=lambda: os.path.join(_HERE, "urdf", "planar3.urdf"), q_rest=(0.3, 0.6, 0.4),
                              end_effector="tool", description="3-link planar arm (x-z plane)"),
}
