"""motorik.robots: robot models (Pinocchio) and simulations (DART) from one URDF.

>>> from motorik.robots import load_robot
>>> robot = load_robot("panda")
>>> robot.model.nv
7
>>> sim = robot.simulation(dt=1e-3)

A world with objects and a wrist force/torque sensor:

>>> from motorik.robots import SceneObject, ForceTorqueSensorSpec
>>> scene = [SceneObject("ground", "plane"),
...          SceneObject("ball", "sphere", size=(0.04,), mass=0.15, position=(0.6, 0.0, 0.04))]
>>> sim = robot.simulation(1e-3, scene=scene, sensors=[ForceTorqueSensorSpec("wrist", "panda_hand")])
"""
from .catalogue import CATALOGUE
from .command_limits import FR3_LIMITS, CommandLimits, TorqueShaper, check_stream
from .contacts import ContactReader
from .errors import RobotError
from .model import RobotModel
from .plant import Plant, PlantCapabilities, PlantFault, capabilities_of
from .robot import Robot, load_robot
from .scene import SHAPES, SceneObject
from .sensors import ForceTorqueSensor, ForceTorqueSensorSpec
from .simulation import GRAVITY, Simulation

__all__ = ["CATALOGUE", "FR3_LIMITS", "GRAVITY", "SHAPES", "CommandLimits", "ContactReader", "ForceTorqueSensor",
           "ForceTorqueSensorSpec", "Plant", "PlantCapabilities", "PlantFault", "Robot", "RobotError", "RobotModel",
           "SceneObject", "Simulation", "TorqueShaper", "capabilities_of", "check_stream", "load_robot"]
