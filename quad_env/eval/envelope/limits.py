"""The limits of one envelope row: which quantity, over which range, in which world (a :class:`Bisection` each).

| limit (JSON path) | swept | safe → hard end | world |
|---|---|---|---|
| push_impulse_Ns.<direction> | impulse of a 0.2 s horizontal push at 3 s | 0 → 40 N·s | floor μ 1 |
| push_impulse_random_phase_Ns.<direction> | the same, starting at a seeded time within one cycle | 0 → 40 N·s | |
| min_floor_mu.told_true / told_0_5 | floor μ; the controller told it, or told 0.5 | 1 → 0.05 | |
| max_payload_kg.compensated / uncompensated | unknown payload from 1 s (ramp 1 s); (29) on at 3 s or never | 0 → 40 kg | |
| max_slope_deg.up / down | incline, rising or falling ahead | 0 → 40° | floor μ 0.8, told 0.7 |
| max_command.vx_mps / vy_mps / yaw_rate_radps | the gait's command on one axis | the gait's measured envelope → 3–5× it | |

The HQP has no compensation (29) (its gains are accelerations, no force estimate): its ``compensated`` payload limit is
``None``; the stand has no command. A command holds only if the mean velocity reaches half of it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from controllers.gaits.registry import gait_entry
from controllers.wbc.registry import controller_entry
from quad_env.eval.envelope.bisect import Bisection
from quad_env.eval.envelope.rollout import (
    DIRECTIONS_DEG,
    DURATION_S,
    RESIDUAL_ROW,
    ROWS,
    SLOPE_CONTROLLER_MU_MARGIN,
    SLOPE_FLOOR_MU,
    RolloutSpec,
    holds,
    row_kind,
)

FAMILIES = ("push", "push_random", "mu", "payload", "slope", "command", "command_grid")
"""The limit families a sweep may be restricted to (``--limits``); ``command_grid`` is no bisection but every point
of the gait's command grid (:mod:`quad_env.eval.envelope.command_grid`), on the analytic rows of a gait with one."""
PUSH_RANGE_NS = (0.0, 40.0)
MU_RANGE = (1.0, 0.05)
PAYLOAD_RANGE_KG = (0.0, 40.0)
SLOPE_RANGE_DEG = (0.0, 40.0)
COMMAND_RANGES = {
    "walk": {"vx_mps": (0.1, 0.5), "vy_mps": (0.05, 0.3), "yaw_rate_radps": (0.15, 1.0)},
    "trot": {"vx_mps": (1.0, 3.0), "vy_mps": (0.4, 1.5), "yaw_rate_radps": (1.0, 4.0)},
}
"""Safe end: the gait's measured envelope (WALK_ENVELOPE, TROT_ENVELOPE); hard end: several times it."""
AXES = ("vx_mps", "vy_mps", "yaw_rate_radps")


@dataclass(frozen=True)
class SweepSettings:
    """What a sweep covers and how finely.

    Attributes:
        rows: keys of :data:`ROWS` or ``policy:DIR`` (a residual policy's run folder).
        seeds: the reset seeds of every point; need: how many must hold (4 of 5).
        steps: bisection midpoints per limit (the range / 2^steps is the resolution).
        families: limit families (:data:`FAMILIES`); directions: push directions (keys of DIRECTIONS_DEG).
        duration_s: how long each rollout must stand [s].
    """

    rows: tuple[str, ...] = tuple(ROWS)
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    need: int = 4
    steps: int = 4
    families: tuple[str, ...] = FAMILIES
    directions: tuple[str, ...] = tuple(DIRECTIONS_DEG)
    duration_s: float = DURATION_S

    def __post_init__(self) -> None:
        if not self.rows:
            raise ValueError(f"no envelope row given; choose from {list(ROWS)} or policy:DIR")
        for row in self.rows:
            row_kind(row)  # ValueError naming an unknown row
        for name, allowed, given in (("limit family", FAMILIES, self.families),
                                     ("push direction", DIRECTIONS_DEG, self.directions)):
            bad = [g for g in given if g not in allowed]
            if bad or not given:
                raise ValueError(f"unknown {name} {bad or given!r}; choose from {list(allowed)}")
        if not (len(self.seeds) >= 1 and len(set(self.seeds)) == len(self.seeds)
                and all(isinstance(s, int) and s >= 0 for s in self.seeds)):
            raise ValueError(f"seeds must be distinct integers >= 0, got {self.seeds!r}")
        if not 1 <= self.need <= len(self.seeds):
            raise ValueError(f"need must be in [1, {len(self.seeds)}] (the number of seeds), got {self.need}")
        if not (isinstance(self.steps, int) and 0 <= self.steps <= 10):
            raise ValueError(f"steps must be an integer in [0, 10], got {self.steps!r}")
        if not (math.isfinite(self.duration_s) and 1.0 <= self.duration_s <= 60.0):
            raise ValueError(f"duration_s must be in [1, 60] s, got {self.duration_s!r}")


def row_limits(row: str, s: SweepSettings) -> dict[tuple[str, str], Bisection]:
    """The bisections of ``row``, by JSON path (key, sub-key)."""
    kind, gait = row_kind(row)
    base = RolloutSpec(row=row, duration_s=s.duration_s)

    def make(path, safe, hard, **fixed):
        def spec_at(value: float, seed: int, _fixed=fixed) -> RolloutSpec:
            fields = {k: (v(value) if callable(v) else v) for k, v in _fixed.items()}
            return dataclasses.replace(base, seed=seed, **fields)

        return Bisection(f"{row}.{'.'.join(path)}", safe, hard, s.steps, s.seeds, s.need, spec_at, holds)

    limits: dict[tuple[str, str], Bisection] = {}
    for family, key, random_phase in (("push", "push_impulse_Ns", False),
                                      ("push_random", "push_impulse_random_phase_Ns", True)):
        if family in s.families:
            for d in s.directions:
                limits[(key, d)] = make((key, d), *PUSH_RANGE_NS, push_Ns=lambda v: v, push_dir=d,
                                        random_phase=random_phase)
    if "mu" in s.families:
        limits[("min_floor_mu", "told_true")] = make(("min_floor_mu", "told_true"), *MU_RANGE,
                                                     floor_mu=lambda v: v, controller_mu=lambda v: v)
        limits[("min_floor_mu", "told_0_5")] = make(("min_floor_mu", "told_0_5"), *MU_RANGE,
                                                    floor_mu=lambda v: v, controller_mu=0.5)
    if "payload" in s.families:
        for key, compensated in (("compensated", True), ("uncompensated", False)):
            if compensated and kind != RESIDUAL_ROW and not controller_entry(kind).proposed:  # compensation (29) is
                # the proposed controller's, which the residual acts on
                continue
            limits[("max_payload_kg", key)] = make(("max_payload_kg", key), *PAYLOAD_RANGE_KG,
                                                   payload_kg=lambda v: v, compensated=compensated)
    if "slope" in s.families:
        mu = dict(floor_mu=SLOPE_FLOOR_MU, controller_mu=SLOPE_FLOOR_MU - SLOPE_CONTROLLER_MU_MARGIN)
        limits[("max_slope_deg", "up")] = make(("max_slope_deg", "up"), *SLOPE_RANGE_DEG, slope_deg=lambda v: v, **mu)
        limits[("max_slope_deg", "down")] = make(("max_slope_deg", "down"), *SLOPE_RANGE_DEG,
                                                 slope_deg=lambda v: -v, **mu)
    if "command" in s.families and gait in COMMAND_RANGES:
        for axis, (lo, hi) in COMMAND_RANGES[gait].items():
            if kind == RESIDUAL_ROW and gait_entry(gait).command_axes == 1 and axis != "vx_mps":
                continue  # the residual walk's policy sees a forward command only
            i = AXES.index(axis)
            limits[("max_command", axis)] = make(
                ("max_command", axis), lo, hi, command=lambda v, i=i: tuple(v if j == i else 0.0 for j in range(3)))
    return limits
