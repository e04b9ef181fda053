"""A velocity reward where falling never pays (issue #40, item 1): under PPO's initial action noise (Gaussian,
std 1, clipped to [-1, 1]) no step before a fall has a negative reward in either learning env, so a longer episode
never returns less than a shorter one that ends in a fall. The default reward, kept for the shipped runs, fails it:
that is how the joint PD from scratch learned to fall."""

from __future__ import annotations

import numpy as np
import pytest

from quad_env.envs.joint_pd_env import AnymalJointPDEnv
from quad_env.envs.residual_env import AnymalResidualEnv
from quad_env.envs.rewards import WEIGHTS
from quad_env.envs.rewards import total as walk_total
from quad_env.envs.velocity_rewards import POSITIVE_REWARDS, VELOCITY_WEIGHTS, total

STEPS = 150


def _noisy_rewards(make, reward: str, seed: int = 0) -> tuple[list[float], list[bool]]:
    """Each step's reward and whether it ended the episode in a fall, under std-1 noise, resetting after an end."""
    env = make(reward)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    rewards, falls = [], []
    for _ in range(STEPS):
        action = np.clip(rng.normal(0.0, 1.0, env.action_space.shape), -1.0, 1.0)
        _, r, terminated, truncated, _ = env.step(action)
        rewards.append(r)
        falls.append(bool(terminated))
        if terminated or truncated:
            env.reset(seed=int(rng.integers(1 << 30)))
    env.close()
    return rewards, falls


ENVS = {
    "joint_pd": lambda reward: AnymalJointPDEnv(task="velocity", velocity_reward=reward),
    "residual_trot": lambda reward: AnymalResidualEnv(task="velocity", gait="trot", velocity_reward=reward),
}


@pytest.mark.parametrize("env", sorted(ENVS))
@pytest.mark.parametrize("reward", sorted(POSITIVE_REWARDS))
def test_under_ppos_initial_noise_no_step_before_a_fall_has_a_negative_reward(env, reward):
    rewards, falls = _noisy_rewards(ENVS[env], reward)
    before_a_fall = [r for r, fell in zip(rewards, falls, strict=True) if not fell]
    assert min(before_a_fall) >= 0.0
    assert all(r >= VELOCITY_WEIGHTS["fall"] for r, fell in zip(rewards, falls, strict=True) if fell)  # −50 at worst


WALK = {"default": lambda reward: AnymalResidualEnv(task="flat", walk_reward=reward),
        "positive": lambda reward: AnymalResidualEnv(task="flat", walk_reward=reward)}


def test_the_residual_walks_positive_reward_has_no_negative_step_before_a_fall_under_that_noise():
    rewards, falls = _noisy_rewards(WALK["positive"], "positive")
    assert min(r for r, fell in zip(rewards, falls, strict=True) if not fell) >= 0.0
    assert all(r >= WEIGHTS["fall"] for r, fell in zip(rewards, falls, strict=True) if fell)


def test_the_residual_walks_default_reward_has_negative_steps_under_that_noise():
    """The shipped walk runs' reward, kept as it was (measured: 4 of 150 steps negative, down to −3.65)."""
    rewards, falls = _noisy_rewards(WALK["default"], "default")
    assert min(r for r, fell in zip(rewards, falls, strict=True) if not fell) < 0.0


def test_the_walks_positive_reward_is_the_default_where_a_step_is_positive_and_keeps_the_fall():
    good = {"reward_alive": 1.0, "reward_slip": -0.5, "reward_fall": 0.0}
    assert walk_total(good, "positive") == walk_total(good, "default") == 0.5
    assert walk_total({"reward_alive": 1.0, "reward_slip": -4.0, "reward_fall": 0.0}, "positive") == 0.0
    assert walk_total({"reward_alive": 0.0, "reward_slip": -4.0, "reward_fall": -50.0}, "positive") == -50.0
    with pytest.raises(ValueError, match=r"unknown walk reward 'clipped'; expected one of \['default', 'positive'\]"):
        AnymalResidualEnv(task="flat", walk_reward="clipped")
    with pytest.raises(ValueError, match="walk_reward='positive' applies to the walk's reward"):
        AnymalResidualEnv(task="velocity", gait="trot", walk_reward="positive")


def test_the_default_reward_pays_the_joint_pd_for_falling_under_that_noise():
    """The shipped runs' reward, kept as it was: the from-scratch policy meets negative steps before it falls."""
    rewards, falls = _noisy_rewards(ENVS["joint_pd"], "legged_gym")
    before_a_fall = [r for r, fell in zip(rewards, falls, strict=True) if not fell]
    assert np.mean(before_a_fall) < -1.0  # measured −3.1 a step: 16 steps standing cost more than the fall's −50


def test_the_clip_leaves_the_fall_penalty_and_a_positive_step_as_they_are():
    step = {"reward_alive": 1.0, "reward_slip": -4.0, "reward_fall": 0.0}
    assert total(step, "legged_gym") == -3.0 and total(step, "legged_gym_positive") == 0.0
    fall = {"reward_alive": 0.0, "reward_slip": -4.0, "reward_fall": -50.0}
    assert total(fall, "legged_gym_positive") == -50.0
    good = {"reward_alive": 1.0, "reward_tracking_lin_vel": 1.5, "reward_slip": -0.5, "reward_fall": 0.0}
    assert total(good, "legged_gym_positive") == total(good, "legged_gym") == 2.0
