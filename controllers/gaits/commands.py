"""Velocity commands (vx, vy, yaw rate in the heading frame) and a gait's measured command envelope."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass


@dataclass(frozen=True)
class CommandEnvelope:
    """The commands a gait was measured to hold: |vx|/vx_max + |vy|/vy_max + |yaw rate|/yaw_max ≤ 1, with vx_max
    the forward or the backward limit (a diamond whose corners are the single-axis limits).

    Attributes:
        vx_forward_mps, vx_backward_mps, vy_mps, yaw_rate_radps: the corners [m/s, rad/s], all > 0.
        measured: how the corners were measured (quoted in the error).
    """

    vx_forward_mps: float
    vx_backward_mps: float
    vy_mps: float
    yaw_rate_radps: float
    measured: str

    def share(self, vx_mps: float, vy_mps: float, yaw_rate_radps: float) -> float:
        """How far a command lies towards the envelope's edge (1 on the edge)."""
        vx_max = self.vx_forward_mps if vx_mps >= 0 else self.vx_backward_mps
        return abs(vx_mps) / vx_max + abs(vy_mps) / self.vy_mps + abs(yaw_rate_radps) / self.yaw_rate_radps

    def corners(self) -> list[tuple[float, float, float]]:
        """The six single-axis limits (vx forward and backward, ±vy, ±yaw rate)."""
        return [(self.vx_forward_mps, 0.0, 0.0), (-self.vx_backward_mps, 0.0, 0.0), (0.0, self.vy_mps, 0.0),
                (0.0, -self.vy_mps, 0.0), (0.0, 0.0, self.yaw_rate_radps), (0.0, 0.0, -self.yaw_rate_radps)]

    def edge_midpoints(self) -> list[tuple[float, float, float]]:
        """The midpoints of the twelve edges joining corners of different axes."""

        return [tuple(0.5 * (x + y) for x, y in zip(a, b, strict=True))
                for a, b in itertools.combinations(self.corners(), 2)
                if not any(x != 0 and y != 0 for x, y in zip(a, b, strict=True))]

    def describe(self) -> str:
        return (f"|vx|/vx_max + |vy|/{self.vy_mps} m/s + |yaw rate|/{self.yaw_rate_radps} rad/s <= 1 with vx_max "
                f"{self.vx_forward_mps} m/s forward, {self.vx_backward_mps} m/s backward")

    def check(self, gait: str, vx_mps: float, vy_mps: float, yaw_rate_radps: float) -> None:
        """``ValueError`` naming the command and the envelope when the command is not finite or lies outside."""
        for name, value in (("vx_mps", vx_mps), ("vy_mps", vy_mps), ("yaw_rate_radps", yaw_rate_radps)):
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value}")
        if self.share(vx_mps, vy_mps, yaw_rate_radps) > 1.0 + 1e-9:
            raise ValueError(f"command ({vx_mps} m/s, {vy_mps} m/s, {yaw_rate_radps} rad/s) is outside the {gait}'s "
                             f"measured envelope ({self.measured}): {self.describe()}")
