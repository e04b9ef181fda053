"""The read-only robot state a controller consumes, in Pinocchio conventions."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.dynamics.checks import all_finite


def _readonly(x: np.ndarray, size: int | None, name: str) -> np.ndarray:
    arr = np.array(x, dtype=np.float64, copy=True).reshape(-1)
    if size is not None and arr.shape != (size,):
        raise ValueError(f"{name} must have {size} entries, got shape {np.shape(x)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf: {arr}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class RobotState:
    """Configuration and velocity of the floating-base robot (Pinocchio conventions).

    Attributes:
        q: nq = 7 + n entries: base position in world [m], base quaternion (x, y, z, w), n joint angles
            [rad] in the robot spec's joint order (:data:`controllers.robots.legs.JOINT_NAMES` for ANYmal: 19).
        v: nv = 6 + n entries: base linear velocity in the base frame [m/s], base angular velocity in the
            base frame [rad/s], n joint velocities [rad/s] (18 for ANYmal).
        t: simulated time [s].
    """

    q: np.ndarray
    v: np.ndarray
    t: float = 0.0

    def __post_init__(self) -> None:
        v = _readonly(self.v, None, "v")
        if v.shape[0] < 6:
            raise ValueError(f"v must have 6 + n entries (base twist, n joint rates), got shape {np.shape(self.v)}")
        object.__setattr__(self, "q", _readonly(self.q, v.shape[0] + 1, "q"))
        object.__setattr__(self, "v", v)
        if not np.isfinite(self.t):
            raise ValueError(f"t must be finite, got {self.t}")

    @classmethod
    def trusted(cls, q: np.ndarray, v: np.ndarray, t: float, finite: bool | None = None) -> RobotState:
        """A state from fresh float64 arrays of the right size (the env's conversion): no copy and no
        shape check, but still refuses NaN/inf. The arrays are made read-only. ``finite``: whether every entry of
        q and v is finite, when the caller's conversion checked it already (None: checked here)."""
        if finite is None:
            finite = all_finite(q, v)
        if not (finite and math.isfinite(t)):
            return cls(q=q, v=v, t=t)  # the constructor names the offending field
        q.setflags(write=False)
        v.setflags(write=False)
        obj = object.__new__(cls)
        obj.__dict__.update(q=q, v=v, t=float(t))  # a frozen dataclass keeps its fields in __dict__
        return obj

    @property
    def base_quaternion_xyzw(self) -> np.ndarray:
        """Base orientation as a unit quaternion (x, y, z, w)."""
        return self.q[3:7]

    @property
    def joint_positions(self) -> np.ndarray:
        """Joint angles [rad]."""
        return self.q[7:]

    @property
    def joint_velocities(self) -> np.ndarray:
        """Joint velocities [rad/s]."""
        return self.v[6:]
