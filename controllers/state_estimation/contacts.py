"""Which feet are on the ground, from what a robot knows: the gait's schedule and the joint torques.

A foot counts as in contact when the gait schedules it in stance and the normal force its joint torques imply
(:meth:`controllers.state_estimation.leg_kinematics.LegKinematics.foot_forces`, rotated to the world by the estimated
attitude) exceeds ``on_N``; it stays in contact until that force drops below ``off_N`` or the schedule lifts it
(hysteresis: a loaded foot's force crosses one threshold once). Neither the simulator's contact list nor its forces
are read. A swing foot that strikes the ground early is not used: the filter then ignores a foot it could have used,
the safe side of the error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ContactDetectorConfig:
    """Thresholds on the normal force the joint torques imply [N] (``on_N`` > ``off_N`` ≥ 0)."""

    on_N: float = 40.0
    off_N: float = 20.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.on_N) and math.isfinite(self.off_N) and self.on_N > self.off_N >= 0):
            raise ValueError(f"ContactDetectorConfig needs finite on_N > off_N >= 0 [N], got on_N={self.on_N!r}, "
                             f"off_N={self.off_N!r}")


class ContactDetector:
    """The rule of the module docstring, with its state (the hysteresis)."""

    def __init__(self, config: ContactDetectorConfig | None = None, n_legs: int = 4) -> None:
        self.config = config or ContactDetectorConfig()
        self.contact = np.ones(n_legs, dtype=bool)

    def reset(self, contact: np.ndarray | None = None) -> None:
        """Start with every foot down (a robot that starts standing) or ``contact``."""
        self.contact = np.ones_like(self.contact) if contact is None else np.asarray(contact, dtype=bool).copy()

    def update(self, scheduled_stance, normal_forces_N: np.ndarray) -> np.ndarray:
        """The contact flags (copy) given the schedule's stance flags and each foot's implied normal force [N]."""
        c = self.config
        stance = np.asarray(scheduled_stance, dtype=bool)
        f = np.asarray(normal_forces_N, dtype=float)
        self.contact = stance & np.where(self.contact, f > c.off_N, f > c.on_N)
        return self.contact.copy()
