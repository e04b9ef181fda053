"""Standing: all four feet in stance, the torso moved to its standing pose and held."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from controllers.dynamics.model import RobotModel
from controllers.gaits.geometry import (
    foot_contact_points,
    footprint_origin,
    ground_plane_of,
    height_along_normal,
    rot_z,
    standing_height,
    terrain_rotation,
)
from controllers.gaits.trajectories import quintic
from controllers.reference import Reference
from controllers.state import RobotState
from controllers.terrain import Terrain


@dataclass(frozen=True)
class StandConfig:
    """Standing.

    Attributes:
        height_m: base-origin height above flat ground [m], None for the robot's standing height
            (RobotSpec.standing_height_m: 0.48 m for ANYmal B); on a slope of angle θ the base is held at
            height_m·cos θ along the normal, which keeps the legs' length when they stand along gravity.
        transition_s: duration of the minimum-jerk move from the initial pose to the standing pose [s].
        f_min_N, f_max_N: normal-force bounds of every foot [N].
    """

    height_m: float | None = None
    transition_s: float = 0.5
    f_min_N: float = 10.0
    f_max_N: float = 1000.0



class StandGait:
    """All four feet in stance; the torso moves from its initial pose to ``height_m`` and holds."""

    def __init__(self, robot: RobotModel, config: StandConfig | None = None, normal=(0.0, 0.0, 1.0),
                 ground_point=None, terrain: Terrain | None = None) -> None:
        """``terrain``: the ground (a :class:`controllers.terrain.Terrain`; the gait plans on its tangent plane,
        see :func:`ground_plane_of`). Without it, ``normal``: the ground's unit normal (world) and
        ``ground_point``: a point of the ground plane (world) [m], or None for the plane through the initial
        footprint (see :func:`footprint_origin`)."""
        self.robot = robot
        self.config = config or StandConfig()
        self.normal, self.ground_point = ground_plane_of(terrain, normal, ground_point)
        self._normals = np.tile(self.normal, (4, 1))
        self._start: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def reset(self, state: RobotState) -> None:
        """Anchor the standing pose at the initial footprint."""
        feet = foot_contact_points(self.robot, state.q, self.normal)
        Rt = terrain_rotation(self.normal)
        R0 = pin.Quaternion(np.array(state.q[3:7])).toRotationMatrix()
        yaw = math.atan2((Rt.T @ R0)[1, 0], (Rt.T @ R0)[0, 0])
        target_rot = Rt @ rot_z(yaw)
        centre = footprint_origin(feet, self.normal, self.ground_point)
        # On a slope, move the torso uphill so that the CoM's projection along gravity (not along the
        # normal) lands on the foot centroid.
        g_t = Rt.T @ np.array([0.0, 0.0, -1.0])
        height = height_along_normal(standing_height(self.config, self.robot), self.normal)
        shift_t = height * g_t / -g_t[2]
        shift_t[2] = 0.0
        target = centre + height * self.normal - Rt @ shift_t
        self._start = (np.array(state.q[:3]), target, target_rot)
        self._t0 = state.t

    def reference(self, t: float, state: RobotState | None = None) -> Reference:
        """The reference at time ``t`` [s] (``state`` is unused: standing needs no feedback)."""
        if self._start is None:
            raise RuntimeError("call reset(state) before reference(t)")
        p0, p1, R = self._start
        s, ds, dds = quintic((t - self._t0) / self.config.transition_s)
        T = self.config.transition_s
        c = self.config
        return Reference.trusted(
            stance=(True, True, True, True),
            torso_pos=p0 + s * (p1 - p0),
            torso_vel=ds / T * (p1 - p0),
            torso_acc=dds / T**2 * (p1 - p0),
            torso_rot=R,
            normals=self._normals,
            f_min_N=np.full(4, c.f_min_N),
            f_max_N=np.full(4, c.f_max_N),
        )
