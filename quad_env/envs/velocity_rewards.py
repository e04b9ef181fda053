"""Reward of the velocity tasks, the same for the residual trot and the from-scratch joint-PD env.

legged_gym's conventions (Rudin et al. 2022): exponential tracking kernels of the commanded planar velocity and yaw
rate, small penalties on vertical and roll/pitch motion, plus the safety terms both envs share (the slip of feet
in contact, the action rate, the fall). Every term is measured on the simulation, not on a controller's internals,
so the two methods are judged by one function. Weights in ``VELOCITY_WEIGHTS``; each step's terms are logged
as ``reward_<term>`` and the reward is their sum.

Two rewards, chosen by name (``velocity_reward=`` of both envs, ``quad-train --velocity-reward``):

- ``legged_gym`` (the default, the shipped comparison of the residual trot and the joint PD from scratch):
  ``VELOCITY_WEIGHTS``. Its tracking kernel (σ = 0.25 m²/s²) is built for policies that start metres per second off;
  at the analytic trot's error (≈ 0.1 m/s, most of it the stride-frequency sway) it is flat: cutting the error from
  0.09 to 0.069 m/s raises it by 0.03 a step (≈ 1 % of the step's reward), less than the exploration noise costs.
- ``legged_gym_positive`` and ``precise_positive``: those two with legged_gym's ``only_positive_rewards``: a step's
  total of every term but the fall is clipped at zero, and the fall's −50 is added after the clip. No step before a
  fall can then be negative, so ending an episode early never pays. Without the clip a policy under PPO's initial
  noise (std 1) meets −2 … −3 a step from the slip, vertical and action-rate penalties (the joint PD from scratch
  learned to fall within 12 steps; docs/results.md); with it the only way below zero is the fall itself.
- ``precise``: the same terms plus a fine tracking kernel exp(−‖v_xy − v_cmd‖² / 0.02), which pays 0.24 a step for
  the same cut, and a penalty on the share of the step's control ticks in which a measured contact force lies
  outside the floor's friction cone (the safety figure the evaluation counts).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from quad_env.envs.rewards import positive_total
from quad_env.odometry import heading_frame

VELOCITY_WEIGHTS: dict[str, float] = {
    "alive": 1.0,  # per policy step while not fallen
    "tracking_lin_vel": 2.0,  # exp(−‖v_xy − v_cmd‖² / 0.25), heading frame
    "tracking_ang_vel": 1.0,  # exp(−(ω_z − ω_cmd)² / 0.25)
    "lin_vel_z": -1.0,  # v_z² [m²/s²], clipped at 1
    "ang_vel_xy": -0.05,  # ‖ω_xy‖² [rad²/s²], clipped at 10
    "slip": -5.0,  # largest tangential speed of a foot in contact [m/s], clipped at 1
    "action_rate": -0.01,  # ‖a − a_prev‖²
    "fall": -50.0,  # once, on the step that ends the episode with a fall
}
PRECISE_WEIGHTS: dict[str, float] = {
    **VELOCITY_WEIGHTS,
    "tracking_lin_vel_fine": 2.0,  # exp(−‖v_xy − v_cmd‖² / 0.02), heading frame
    "friction_cone": -2.0,  # share of the step's control ticks with a contact force outside the friction cone [-]
}
REWARDS: dict[str, dict[str, float]] = {"legged_gym": VELOCITY_WEIGHTS, "precise": PRECISE_WEIGHTS,
                                        "legged_gym_positive": VELOCITY_WEIGHTS, "precise_positive": PRECISE_WEIGHTS}
"""The velocity rewards by name (module docstring)."""
POSITIVE_REWARDS = frozenset({"legged_gym_positive", "precise_positive"})
"""The rewards whose step total, the fall term aside, is clipped at zero (:func:`total`): falling never pays."""
DEFAULT_REWARD = "legged_gym"
TRACKING_SIGMA = 0.25
"""σ of the tracking kernels [m²/s², rad²/s²] (legged_gym's ``tracking_sigma``)."""
FINE_TRACKING_SIGMA = 0.02
"""σ of the ``precise`` reward's fine planar tracking kernel [m²/s²]: its slope is steepest at ‖e‖ = √(σ/2) = 0.1 m/s,
the analytic trot's error."""
SUCCESS_VELOCITY_ERROR_MPS = 0.2
"""A velocity-task episode succeeds when the robot does not fall and its mean planar velocity error (from
``ERROR_FROM_S``) stays below this [m/s]: a fifth of the trot's fastest command."""
ERROR_FROM_S = 1.0
"""The velocity error is averaged from this time after a reset [s] (the trot stands for 0.5 s, then accelerates)."""


STRIDE_S = 0.6
"""The analytic trot's period [s] (``controllers.gaits.trot.TrotConfig.period_s``): the window of the stride-mean velocity
error, :func:`stride_velocity_error`."""


def stride_velocity_error(errors: np.ndarray, window: int) -> float:
    """Mean over every full ``window`` of consecutive policy steps of ‖the window's mean planar velocity error‖ [m/s],
    from the steps' errors v_xy − v_cmd (N×2, heading frame): the error of the stride-mean velocity, without the
    within-stride sway that the instantaneous error (the mean of ‖e‖) also counts. Fewer than ``window`` steps: the
    norm of their mean; none: 0."""
    e = np.asarray(errors, dtype=float).reshape(-1, 2)
    if e.shape[0] == 0:
        return 0.0
    if e.shape[0] < window:
        return float(np.linalg.norm(e.mean(axis=0)))
    c = np.vstack([np.zeros(2), np.cumsum(e, axis=0)])
    means = (c[window:] - c[:-window]) / window
    return float(np.linalg.norm(means, axis=1).mean())


def heading_velocities(R: np.ndarray, v_lin_w: np.ndarray, w_b: np.ndarray) -> tuple[np.ndarray, float, float, np.ndarray]:
    """The base's planar velocity in the heading frame [m/s] (2), its vertical velocity [m/s], its yaw rate about the
    world z [rad/s] and its roll/pitch rates in the base frame [rad/s] (2), from the base rotation ``R`` (world ← base),
    the world linear velocity and the base-frame angular velocity."""
    yaw = math.atan2(R[1, 0], R[0, 0])
    v_h = np.array(heading_frame(math.cos(yaw), math.sin(yaw), v_lin_w[0], v_lin_w[1]))
    return v_h, float(v_lin_w[2]), float(R[2] @ w_b), np.asarray(w_b[:2], dtype=float)


class VelocityErrorMeter:
    """A velocity task's tracking error at each policy step and the episode's running mean of it, counted from
    :data:`ERROR_FROM_S` after the reset (both learning envs' ``info``; the success rule reads the mean)."""

    def __init__(self, t_reset_s: float) -> None:
        self.t_reset_s = t_reset_s
        self.total = 0.0
        self.count = 0

    def step(self, v_h: np.ndarray, command: np.ndarray, t_s: float) -> dict[str, Any]:
        """The step's ``info`` entries from the heading-frame planar velocity ``v_h`` [m/s] (2), the command
        (vx, vy, yaw rate) and the simulation time ``t_s`` [s]: ``velocity_error_mps`` (‖v_xy − v_cmd‖), its vector
        ``velocity_error_vector_mps``, ``mean_velocity_error_mps`` (the step's own error until one is counted) and
        ``velocity_error_counted``."""
        error_vector = v_h - command[:2]  # [m/s], heading frame
        error = float(np.linalg.norm(error_vector))
        counted = t_s - self.t_reset_s >= ERROR_FROM_S
        if counted:
            self.total += error
            self.count += 1
        return {"velocity_error_mps": error, "velocity_error_vector_mps": error_vector,
                "mean_velocity_error_mps": self.total / self.count if self.count else error,
                "velocity_error_counted": counted}


def check_reward(name: str) -> str:
    """``name`` if it names a velocity reward, else ``ValueError`` listing them."""
    if name not in REWARDS:
        raise ValueError(f"unknown velocity reward {name!r}; expected one of {sorted(REWARDS)}")
    return name


def terms(v_h: np.ndarray, v_z: float, yaw_rate: float, w_xy: np.ndarray, command: np.ndarray, slip_max_mps: float,
          action: np.ndarray, previous: np.ndarray, fell: bool, reward: str = DEFAULT_REWARD,
          cone_share: float = 0.0) -> dict[str, float]:
    """The unweighted terms of one policy step of the velocity reward ``reward`` (``command`` = (vx, vy, yaw rate);
    ``cone_share``: the share of the step's control ticks with a contact force outside the friction cone, read by
    ``precise`` only)."""
    e = v_h - command[:2]
    d = action - previous
    out = {
        "alive": 0.0 if fell else 1.0,
        "tracking_lin_vel": math.exp(-float(e @ e) / TRACKING_SIGMA),
        "tracking_ang_vel": math.exp(-(yaw_rate - float(command[2])) ** 2 / TRACKING_SIGMA),
        "lin_vel_z": min(v_z * v_z, 1.0),
        "ang_vel_xy": min(float(w_xy @ w_xy), 10.0),
        "slip": min(float(slip_max_mps), 1.0),
        "action_rate": float(d @ d),
        "fall": 1.0 if fell else 0.0,
    }
    if REWARDS[reward] is PRECISE_WEIGHTS:
        out["tracking_lin_vel_fine"] = math.exp(-float(e @ e) / FINE_TRACKING_SIGMA)
        out["friction_cone"] = float(cone_share)
    return out


def total(weighted_terms: dict[str, float], reward: str = DEFAULT_REWARD) -> float:
    """A step's reward from its weighted terms (:func:`weighted`): their sum; for :data:`POSITIVE_REWARDS`, the sum of
    every term but the fall clipped at zero, plus the fall term (legged_gym's ``only_positive_rewards``, whose
    termination reward is added after the clip)."""
    if reward not in POSITIVE_REWARDS:
        return float(sum(weighted_terms.values()))
    return positive_total(weighted_terms)


def weighted(step_terms: dict[str, float], reward: str = DEFAULT_REWARD) -> dict[str, float]:
    """Each term times its weight in the velocity reward ``reward`` (keys ``reward_<term>``)."""
    weights = REWARDS[reward]
    return {f"reward_{k}": weights[k] * v for k, v in step_terms.items()}
