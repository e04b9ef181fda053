"""What every episode loop measures the same way: the torso's heading, its mean velocity in the heading frame with the
yaw unwrapped across ±π, and the QP-loss rule (so many consecutive QP fallbacks: the controller has lost the robot).

The episode runner (:mod:`quad_env.episode`: the envelope's rollouts, the driver, the residual env), the envelope's
policy rows and the walk experiment read these; the learning envs' per-step velocity
(:func:`quad_env.envs.velocity_rewards.heading_velocities`) and the trot experiment's per-period trace rotate into the
heading frame with :func:`heading_frame`.
"""

from __future__ import annotations

import math

import numpy as np

LOST_AFTER_QP_FAILURES = 40
"""A run whose QP fails at this many consecutive control ticks (0.1 s at 400 Hz) has lost the robot: it ends there as
a fall (``lost_control``). Every such run of the envelope sweep and on stairs ended in a fall, and an infeasible QP
costs proxsuite up to 0.26 s a tick to give up on (docs/results/envelope.json)."""


ODOMETRY_FROM_S = 1.5
"""The envelope's rollouts (analytic rows, policy rows and the command grid) measure their mean velocity from here
[s]: a second after the gaits start (at most from half the rollout)."""


def heading_of(q: np.ndarray) -> float:
    """The torso's yaw [rad] from the Pinocchio configuration (quaternion x, y, z, w at q[3:7])."""
    x, y, z, w = q[3:7]
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def heading_frame(c, s, x, y):
    """A world-frame planar vector (x, y) in the heading frame of yaw ψ, given c = cos ψ and s = sin ψ: scalars or
    arrays alike (the one rotation every heading-frame velocity uses)."""
    return c * x + s * y, -s * x + c * y


def mean_velocity(p0: np.ndarray, yaw0: float, t0: float, q: np.ndarray, yaw: float, t: float) -> list[float]:
    """Mean (vx, vy) [m/s] in the heading frame at t0 and yaw rate [rad/s] between (p0, yaw0, t0) and (q, yaw, t)."""
    if not t > t0:
        return [0.0, 0.0, 0.0]
    d, dt = np.array(q[:2]) - p0, t - t0
    vx, vy = heading_frame(math.cos(yaw0), math.sin(yaw0), d[0], d[1])
    return [vx / dt, vy / dt, (yaw - yaw0) / dt]


class Odometer:
    """The torso's mean velocity from sample ``start`` on, in the heading frame of that sample (:meth:`mean_velocity`,
    the chord), and in the heading frame of each instant (:meth:`mean_heading_velocity`, what a velocity command
    asks for while the robot turns).

    Feed it every sample in order (:meth:`update`); the yaw is unwrapped from one sample to the next, so turns of more
    than π count in full.
    """

    def __init__(self, start: int) -> None:
        self.start = start
        self.yaw = self._yaw_prev = 0.0
        self._first = True
        self._origin: tuple[np.ndarray, float, float] | None = None
        self._q: np.ndarray | None = None
        self._t = 0.0
        self._heading_prev = 0.0
        self._along = [0.0, 0.0]  # Σ R(ψ_{k−1})ᵀ (p_k − p_{k−1}) from the start sample [m]

    def update(self, k: int, t: float, q: np.ndarray) -> None:
        """Sample ``k`` at time ``t`` [s] with configuration ``q`` (Pinocchio)."""
        heading = heading_of(q)
        self.yaw += heading if self._first else math.remainder(heading - self._yaw_prev, 2.0 * math.pi)
        self._first = False
        self._yaw_prev = heading
        if k == self.start:
            self._origin = (np.array(q[:2]), self.yaw, t)
        elif self._origin is not None and self._q is not None:  # the step in the heading frame of the previous sample
            c, s = math.cos(self._heading_prev), math.sin(self._heading_prev)
            dx, dy = heading_frame(c, s, float(q[0] - self._q[0]), float(q[1] - self._q[1]))
            self._along[0] += dx
            self._along[1] += dy
        self._heading_prev = heading
        self._q, self._t = q, t

    def mean_velocity(self) -> list[float]:
        """(vx [m/s], vy [m/s], yaw rate [rad/s]) from the start sample to the last (zeros before the start)."""
        if self._origin is None or self._q is None:
            return [0.0, 0.0, 0.0]
        p0, yaw0, t0 = self._origin
        return [float(v) for v in mean_velocity(p0, yaw0, t0, self._q, self.yaw, self._t)]

    def mean_heading_velocity(self) -> list[float]:
        """(vx [m/s], vy [m/s], yaw rate [rad/s]) from the start sample to the last, the planar velocity in the heading
        frame of each instant: Σ R(ψ_{k−1})ᵀ (p_k − p_{k−1}) / (t − t_start); on a straight path it is
        :meth:`mean_velocity`, on a turn it is what a (vx, vy, yaw rate) command asks (the chord is not)."""
        if self._origin is None or self._q is None or not self._t > self._origin[2]:
            return [0.0, 0.0, 0.0]
        _, yaw0, t0 = self._origin
        dt = self._t - t0
        return [self._along[0] / dt, self._along[1] / dt, (self.yaw - yaw0) / dt]


class QPLossRule:
    """Counts consecutive QP fallbacks; ``lost`` once ``limit`` of them came in a row (``limit`` 0: never)."""

    def __init__(self, limit: int = LOST_AFTER_QP_FAILURES) -> None:
        self.limit = limit
        self.run = self.longest = 0

    def update(self, failed: bool) -> bool:
        """Count one tick's QP outcome; True when the controller has lost the robot (:attr:`lost`)."""
        self.run = self.run + 1 if failed else 0
        self.longest = max(self.longest, self.run)
        return self.lost

    @property
    def lost(self) -> bool:
        """The last :data:`limit` ticks' QPs all failed (never with ``limit`` 0)."""
        return bool(self.limit) and self.run >= self.limit
