"""Velocity commands (vx, vy, yaw rate in the heading frame) and a gait's measured command envelope."""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass


@dataclass(frozen=True)
class HeldGrid:
    """The commands a gait held on a measured grid (the command grid of ``quad-eval --experiment envelope``,
    :mod:`quad_env.eval.envelope.command_grid`): every combination of the axes' values ran on each seed, and the points
    in ``failed`` did not hold on every one.

    A command lies in the held set when every corner of the grid cell around it held: on each axis the two grid
    values that bracket it (one, where it is a grid value). Outside the grid's range nothing is held.

    Attributes:
        vx_mps, vy_mps, yaw_rate_radps: the grid's values on each axis, increasing [m/s, m/s, rad/s].
        failed: the grid points that did not hold, (vx, vy, yaw rate).
        measured: how and where it was measured (quoted in the error).
    """

    vx_mps: tuple[float, ...]
    vy_mps: tuple[float, ...]
    yaw_rate_radps: tuple[float, ...]
    failed: frozenset[tuple[float, float, float]]
    measured: str

    def __post_init__(self) -> None:
        for name in ("vx_mps", "vy_mps", "yaw_rate_radps"):
            values = getattr(self, name)
            if len(values) < 2 or any(b <= a for a, b in itertools.pairwise(values)):
                raise ValueError(f"{name} must be at least two increasing values, got {values!r}")
        object.__setattr__(self, "failed", frozenset(tuple(float(x) for x in c) for c in self.failed))
        outside = [c for c in self.failed if any(v not in axis for v, axis in zip(c, self._axes(), strict=True))]
        if outside:
            raise ValueError(f"failed points {sorted(outside)} are not grid points")

    def _axes(self) -> tuple[tuple[float, ...], ...]:
        return self.vx_mps, self.vy_mps, self.yaw_rate_radps

    def contains(self, vx_mps: float, vy_mps: float, yaw_rate_radps: float) -> bool:
        """Whether the command lies in a cell of the grid whose every corner held."""
        brackets = []
        for value, axis in zip((vx_mps, vy_mps, yaw_rate_radps), self._axes(), strict=True):
            if not axis[0] <= value <= axis[-1]:
                return False
            k = bisect.bisect_left(axis, value)
            brackets.append((axis[k],) if axis[k] == value else (axis[k - 1], axis[k]))
        return not any(c in self.failed for c in itertools.product(*brackets))

    def describe(self) -> str:
        n = len(self.vx_mps) * len(self.vy_mps) * len(self.yaw_rate_radps)
        return (f"or a cell of the {len(self.vx_mps)} x {len(self.vy_mps)} x {len(self.yaw_rate_radps)} command grid "
                f"(vx {self.vx_mps[0]}..{self.vx_mps[-1]} m/s, vy {self.vy_mps[0]}..{self.vy_mps[-1]} m/s, yaw "
                f"{self.yaw_rate_radps[0]}..{self.yaw_rate_radps[-1]} rad/s) whose corners all held "
                f"({n - len(self.failed)} of {n} points held; {self.measured})")


@dataclass(frozen=True)
class CommandEnvelope:
    """The commands a gait was measured to hold: |vx|/vx_max + |vy|/vy_max + |yaw rate|/yaw_max ≤ 1, with vx_max
    the forward or the backward limit (a diamond whose corners are the single-axis limits), and, where ``grid`` is
    given, every command in a cell of the measured command grid whose corners all held (:class:`HeldGrid`).

    Attributes:
        vx_forward_mps, vx_backward_mps, vy_mps, yaw_rate_radps: the corners [m/s, rad/s], all > 0.
        measured: how the corners were measured (quoted in the error).
        grid: the held command grid (None: the diamond alone).
    """

    vx_forward_mps: float
    vx_backward_mps: float
    vy_mps: float
    yaw_rate_radps: float
    measured: str
    grid: HeldGrid | None = None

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

    def contains(self, vx_mps: float, vy_mps: float, yaw_rate_radps: float) -> bool:
        """Whether the (finite) command is accepted: inside the diamond or in a held cell of the grid."""
        if self.share(vx_mps, vy_mps, yaw_rate_radps) <= 1.0 + 1e-9:
            return True
        return self.grid is not None and self.grid.contains(vx_mps, vy_mps, yaw_rate_radps)

    def to_json(self) -> dict:
        """The envelope as JSON values (the grid's failed points sorted)."""
        out = {k: getattr(self, k) for k in ("vx_forward_mps", "vx_backward_mps", "vy_mps", "yaw_rate_radps",
                                             "measured")}
        g = self.grid
        out["grid"] = None if g is None else {"vx_mps": list(g.vx_mps), "vy_mps": list(g.vy_mps),
                                              "yaw_rate_radps": list(g.yaw_rate_radps),
                                              "failed": [list(c) for c in sorted(g.failed)], "measured": g.measured}
        return out

    def describe(self) -> str:
        diamond = (f"|vx|/vx_max + |vy|/{self.vy_mps} m/s + |yaw rate|/{self.yaw_rate_radps} rad/s <= 1 with vx_max "
                   f"{self.vx_forward_mps} m/s forward, {self.vx_backward_mps} m/s backward")
        return diamond if self.grid is None else f"{diamond}, {self.grid.describe()}"

    def check(self, gait: str, vx_mps: float, vy_mps: float, yaw_rate_radps: float) -> None:
        """``ValueError`` naming the command and the envelope when the command is not finite or lies outside."""
        for name, value in (("vx_mps", vx_mps), ("vy_mps", vy_mps), ("yaw_rate_radps", yaw_rate_radps)):
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value}")
        if not self.contains(vx_mps, vy_mps, yaw_rate_radps):
            raise ValueError(f"command ({vx_mps} m/s, {vy_mps} m/s, {yaw_rate_radps} rad/s) is outside the {gait}'s "
                             f"measured envelope ({self.measured}): {self.describe()}")
