"""Observation blocks shared by the envs: names, sizes and units in one table."""

from __future__ import annotations

import numpy as np

from controllers.state import RobotState
from quad_env.sim.conventions import quat_xyzw_to_wxyz, rotation_from_wxyz

TORQUE_OBSERVATION_BLOCKS: tuple[tuple[str, int, str], ...] = (
    ("base_height", 1, "m, base origin above the ground plane along its normal"),
    ("gravity_b", 3, "unit vector, direction of gravity in the base frame"),
    ("base_lin_vel_b", 3, "m/s, base linear velocity in the base frame"),
    ("base_ang_vel_b", 3, "rad/s, base angular velocity in the base frame"),
    ("joint_pos", 12, "rad, joint angles (LF, LH, RF, RH × HAA, HFE, KFE)"),
    ("joint_vel", 12, "rad/s, joint velocities, same order"),
    ("foot_contact", 4, "1 if the foot touches the ground, else 0 (LF, LH, RF, RH)"),
    ("last_action", 12, "previous normalised action in [-1, 1]"),
)


def observation_structure(blocks: tuple[tuple[str, int, str], ...]) -> dict[str, int]:
    """Block name → size, in observation order."""
    return {name: size for name, size, _ in blocks}


def gravity_in_base(state: RobotState) -> np.ndarray:
    """Unit gravity direction expressed in the base frame."""
    R = rotation_from_wxyz(quat_xyzw_to_wxyz(state.base_quaternion_xyzw))
    return -R[2]  # Rᵀ (0, 0, −1)


def base_rotation(state: RobotState) -> np.ndarray:
    """The base's rotation (world ← base), 3×3."""
    return rotation_from_wxyz(quat_xyzw_to_wxyz(state.base_quaternion_xyzw))
