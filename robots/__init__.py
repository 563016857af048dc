"""motorik.robots: robot models (Pinocchio) and simulations (DART) from one URDF.

>>> from motorik.robots import load_robot
>>> robot = load_robot("panda")
>>> robot.model.nv
7
>>> sim = robot.simulation(dt=1e-3)
"""
from .catalogue import CATALOGUE
from .errors import RobotError
from .model import RobotModel
from .robot import Robot, load_robot
from .simulation import GRAVITY, Simulation

__all__ = ["CATALOGUE", "GRAVITY", "Robot", "RobotError", "RobotModel", "Simulation", "load_robot"]
