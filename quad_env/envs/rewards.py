"""Reward terms of the residual env: small pure functions, weighted in one place (``WEIGHTS``)."""

from __future__ import annotations

import numpy as np

WEIGHTS: dict[str, float] = {
    "alive": 1.0,  # per policy step while not fallen
    "velocity_tracking": 2.0,  # exp(−(vx − v_cmd)² / 0.01)
    "torso_error": -20.0,  # ‖e_pos‖ [m] of the impedance, clipped at 0.1 m
    "qp_cost": -0.01,  # mean QP trade-off cost over the step [N·m], clipped at 100
    "slip": -5.0,  # max tangential speed of stance feet [m/s], clipped at 1 m/s
    "action_rate": -0.01,  # ‖a − a_prev‖²
    "fall": -50.0,  # once, on the step that ends the episode with a fall
}
"""Per-step penalties are clipped so that a step's reward is bounded below (≥ −8.4 before the fall
term): unbounded ones made a slow slide cost more than a fall, so ending the episode early paid."""

TORSO_ERROR_CLIP_M = 0.1
SLIP_CLIP_MPS = 1.0
QP_COST_CLIP_NM = 100.0


def alive() -> float:
    """1 per step survived."""
    return 1.0


def velocity_tracking(vx_mps: float, command_mps: float) -> float:
    """exp(−(vx − v_cmd)² / 0.01): 1 at the commanded speed, ~0.37 at 0.1 m/s off."""
    return float(np.exp(-((vx_mps - command_mps) ** 2) / 0.01))


def torso_error(position_error_m: np.ndarray) -> float:
    """‖e_pos‖ [m] of the torso impedance, at most 0.1 m."""
    return min(float(np.linalg.norm(position_error_m)), TORSO_ERROR_CLIP_M)


def qp_cost(mean_cost: float) -> float:
    """The QP's trade-off cost [N·m] (how much tracking was given up for feasibility), at most 100."""
    return min(float(mean_cost), QP_COST_CLIP_NM)


def slip(max_stance_speed_mps: float) -> float:
    """Largest tangential speed of a stance foot [m/s], at most 1 m/s."""
    return min(float(max_stance_speed_mps), SLIP_CLIP_MPS)


def fall(fell: bool) -> float:
    """1 on the step where the robot falls, else 0."""
    return 1.0 if fell else 0.0


def action_rate(action: np.ndarray, previous: np.ndarray) -> float:
    """‖a − a_prev‖²."""
    d = action - previous
    return float(d @ d)


def weighted(terms: dict[str, float]) -> dict[str, float]:
    """Each term times its weight (keys ``reward_<term>``)."""
    return {f"reward_{k}": WEIGHTS[k] * v for k, v in terms.items()}


WALK_REWARDS = ("default", "positive")
"""The residual walk's rewards (``walk_reward=``): ``default``, the weighted sum (the shipped walk runs); ``positive``,
the sum of every term but the fall clipped at zero, plus the fall (legged_gym's ``only_positive_rewards``): under
PPO's initial noise the default's clipped penalties still make some steps negative (measured 4 of 150 at std 1,
down to −3.65), so a fall can end a stretch of negative steps; with the clip a longer episode never returns less."""


def check_walk_reward(name: str) -> str:
    """``name`` if it names a walk reward, else ``ValueError`` listing them."""
    if name not in WALK_REWARDS:
        raise ValueError(f"unknown walk reward {name!r}; expected one of {list(WALK_REWARDS)}")
    return name


def positive_total(weighted_terms: dict[str, float]) -> float:
    """The sum of every weighted term but ``reward_fall`` clipped at zero, plus ``reward_fall`` (legged_gym's
    ``only_positive_rewards``, whose termination reward is added after the clip): the walk's and the velocity rewards'
    positive forms."""
    rest = sum(v for k, v in weighted_terms.items() if k != "reward_fall")
    return float(max(rest, 0.0) + weighted_terms.get("reward_fall", 0.0))


def total(weighted_terms: dict[str, float], reward: str = "default") -> float:
    """A step's reward from its weighted terms (:func:`weighted`) under the walk reward ``reward``."""
    if reward == "default":
        return float(sum(weighted_terms.values()))
    return positive_total(weighted_terms)
