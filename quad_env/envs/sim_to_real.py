"""Sim-to-real knobs of the learning envs, all off by default.

* ``observation_noise``: a multiplier of per-block uniform noise scales (legged_gym's ``noise_scales``, noise level 1)
  added to the policy's observation;
* ``action_delay_ticks``: the policy's new action takes effect this many 400 Hz control ticks into its policy step (the
  previous action holds until then), at most one policy step;
* ``state_noise``: a multiplier of uniform noise on the state the residual env's *controller* reads (base velocities,
  joint positions and velocities), as an estimator's error would be; the simulation itself is not touched.

Every draw comes from the env's ``np_random``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.state import RobotState

OBSERVATION_NOISE_SCALES: dict[str, float] = {
    "gravity_b": 0.05,  # unit vector
    "base_lin_vel_b": 0.1,  # m/s
    "base_ang_vel_b": 0.2,  # rad/s
    "joint_pos": 0.01,  # rad
    "joint_vel": 1.5,  # rad/s
}
"""Half-widths of uniform observation noise per block at ``observation_noise = 1``; other blocks get none."""

STATE_NOISE_SCALES: dict[str, float] = {
    "base_lin_vel_b": 0.05,  # m/s
    "base_ang_vel_b": 0.1,  # rad/s
    "joint_pos": 0.005,  # rad
    "joint_vel": 0.5,  # rad/s
}
"""Half-widths of uniform noise on the controller's state per part at ``state_noise = 1``."""


@dataclass(frozen=True)
class SimToReal:
    """The knobs of the module docstring (dimensionless multipliers; ticks of 1/400 s)."""

    observation_noise: float = 0.0
    action_delay_ticks: int = 0
    state_noise: float = 0.0

    def check(self, ticks_per_step: int) -> None:
        for name in ("observation_noise", "state_noise"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        d = self.action_delay_ticks
        if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or not 0 <= d <= ticks_per_step:
            raise ValueError(f"action_delay_ticks must be an integer in [0, {ticks_per_step}] (one policy step), got {d!r}")


def observation_noise_vector(structure: dict[str, int], scale: float) -> np.ndarray:
    """Per-entry half-widths of the observation noise for an observation of ``structure`` (block → size)."""
    return np.concatenate([np.full(n, scale * OBSERVATION_NOISE_SCALES.get(name, 0.0)) for name, n in structure.items()])


def noisy_state(state: RobotState, rng: np.random.Generator, scale: float) -> RobotState:
    """``state`` with uniform noise of ``STATE_NOISE_SCALES`` × ``scale`` on the base velocities and the joints
    (the base pose is left as measured: the fall checks and the terrain lookups stay exact)."""
    n = state.q.size - 7
    q = np.array(state.q, dtype=float)
    v = np.array(state.v, dtype=float)
    s = STATE_NOISE_SCALES
    q[7:] += rng.uniform(-1, 1, n) * s["joint_pos"] * scale
    v[:3] += rng.uniform(-1, 1, 3) * s["base_lin_vel_b"] * scale
    v[3:6] += rng.uniform(-1, 1, 3) * s["base_ang_vel_b"] * scale
    v[6:] += rng.uniform(-1, 1, n) * s["joint_vel"] * scale
    return RobotState(q, v, state.t)
