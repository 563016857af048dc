"""``load_robot``: a catalogue name or URDF path -> model + simulation from one URDF."""
from __future__ import annotations

import importlib
import os

import numpy as np
import pinocchio as pin

from .catalogue import CATALOGUE, CatalogueEntry
from .errors import RobotError
from .model import RobotModel
from .payload import check_payload
from .simulation import Simulation
from .urdf_source import UrdfSource, read_urdf


class Robot:
    """A robot: its Pinocchio ``model`` and a factory for DART ``simulation`` worlds.

    Attributes
    ----------
    name : str
    urdf_path : str
    model : RobotModel
    end_effector : str
        The catalogue's end-effector frame (the last link for an arbitrary URDF).
    """

    def __init__(self, name: str, source: UrdfSource, q_rest=None, end_effector: str = "", braking=None,
                 command_limits=None, real_plant: str = ""):
        self.name = name
        self.urdf_path = source.path
        self.source = source
        try:
            pin_model = pin.buildModelFromXML(source.xml)
        except (RuntimeError, ValueError) as exc:
            raise RobotError(f"{source.path}: Pinocchio cannot build a model from this URDF: {exc}") from None
        self.model = RobotModel(pin_model, name)
        if q_rest is not None:
            self.model.q_rest = np.array(q_rest, dtype=float)
        if braking is not None:
            self.model.qdd_brake = np.array(braking, dtype=float)
        self.end_effector = end_effector or self.model.frame_names[-1]
        self.command_limits = command_limits  # CommandLimits of a real robot's interface, or None
        self.real_plant = real_plant  # the catalogue's real plant, "module:Class" in motorik.robots, or ""

    def plant(self, dt: float = 1e-3, address: str | None = None, **options):
        """The plant the runtime drives (``robots/plant.py``): the DART `simulation` by default, or
        with an ``address`` the real robot there, through the catalogue's real plant (the FR3:
        `franka_plant.FrankaPlant`, not yet configured: the runtime does that). ``options`` go to
        the simulation (``Robot.simulation``'s keywords) or to the real plant (e.g. ``loss_cycles``).

        Raises RobotError when this robot has no real plant."""
        if address is None:
            return self.simulation(dt, **options)
        if not self.real_plant:
            raise RobotError(f"robot '{self.name}' has no real-robot plant (only the simulation); robots with one: "
                             f"{', '.join(sorted(n for n, e in CATALOGUE.items() if e.real_plant))}", field="--robot-ip")
        # "module:Class", relative to motorik.robots: a new plant is its module and a catalogue
        # entry, nothing here; it is imported only when a real robot is asked for
        module, _, cls = self.real_plant.partition(":")
        plant_class = getattr(importlib.import_module(module, __package__), cls)
        return plant_class(self.model, address, self.command_limits, dt=dt, **options)

    def simulation(self, dt: float = 1e-3, *, joint_damping: bool = False, scene=(), sensors=(),
                   robot_collision: bool = True, self_collision: bool = False) -> Simulation:
        """A new DART world with this robot at ``q_rest``, at rest, and the ``scene``'s objects
        and ``sensors``; with a scene the robot's links collide with its objects (see ``Simulation``)."""
        sim = Simulation(self.source, self.model.joint_names, self.model.tau_max, dt, joint_damping=joint_damping,
                         scene=scene, sensors=sensors, robot_collision=robot_collision, self_collision=self_collision)
        sim.set_state(self.model.q_rest, np.zeros(self.model.nv))
        return sim

    def tool_model(self, scene) -> RobotModel:
        """The robot's model with the objects of ``scene`` attached to its links (tools) added:
        their inertia joins the link's, and each becomes a frame of its name, so the controller
        knows the bat it swings exactly as DART simulates it. The model itself if none is attached.

        Raises RobotError naming the tool when the arm cannot hold it at its rest posture
        (gravity torque beyond 90 % of a joint's torque limit: `payload.check_payload`)."""
        tools = [o for o in scene if getattr(o, "attach", "")]
        check_payload(self.model, tools)
        return self.model.with_tools(tools)

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, urdf={self.urdf_path!r}, nv={self.model.nv})"


def load_robot(name_or_urdf: str) -> Robot:
    """Load a catalogue robot (``panda``, ``fr3``, ``planar2``, ``planar3``) or any fixed-base URDF file.

    Raises
    ------
    RobotError
        Unknown name (the message lists the catalogue), unreadable or malformed URDF
        (the message names the file and, for XML errors, line and column).
    """
    if not isinstance(name_or_urdf, (str, os.PathLike)):
        raise RobotError(f"robot must be a catalogue name or a URDF path, got {type(name_or_urdf).__name__}")
    key = os.fspath(name_or_urdf)
    entry: CatalogueEntry | None = CATALOGUE.get(key)
    if entry is not None:
        source = read_urdf(entry.urdf(), lock_joints=entry.lock_joints,
                           package_dirs=entry.package_dirs() if entry.package_dirs else None)
        return Robot(key, source, q_rest=entry.q_rest, end_effector=entry.end_effector, braking=entry.braking,
                     command_limits=entry.command_limits, real_plant=entry.real_plant)
    if key.lower().endswith(".urdf") or os.path.sep in key:
        source = read_urdf(key)
        return Robot(os.path.splitext(os.path.basename(key))[0], source)
    raise RobotError(f"unknown robot {key!r}; the catalogue has: {', '.join(sorted(CATALOGUE))} (or give a path to a .urdf file)")
