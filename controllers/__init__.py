"""Whole-body controllers for ANYmal: pure control over Pinocchio, numpy and proxsuite.

Nothing in this package knows about MuJoCo or Gymnasium.
"""

from controllers.dynamics.model import RobotModel, load_robot_model
from controllers.robots.legs import JOINT_NAMES, LEGS
from controllers.state import RobotState

__all__ = ["JOINT_NAMES", "LEGS", "RobotModel", "RobotState", "load_robot_model"]
