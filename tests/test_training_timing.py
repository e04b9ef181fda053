"""The accounting of a training run's time (training/timing.py): each env's steps and resets, the lockstep wait."""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from training.timing import STEP_TIME_KEY, StepTimer, StepTimes, describe, time_split  # noqa: E402


class _Sleepy(gym.Env):
    """Steps take ``step_s``, resets ``reset_s``; an episode lasts ``length`` steps."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, step_s: float, reset_s: float, length: int) -> None:
        self.step_s, self.reset_s, self.length, self.k = step_s, reset_s, length, 0

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        time.sleep(self.reset_s)
        self.k = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        time.sleep(self.step_s)
        self.k += 1
        return np.zeros(2, np.float32), 0.0, self.k >= self.length, False, {}


def test_an_envs_step_time_includes_the_reset_that_ends_its_episode():
    env = StepTimer(_Sleepy(0.002, 0.03, length=2))
    env.reset()  # a reset outside a vector env's step is not counted
    _, _, _, _, first = env.step(np.zeros(1))
    _, _, terminated, _, last = env.step(np.zeros(1))
    assert terminated and first[STEP_TIME_KEY] < 0.03
    env.reset()  # what a vector env does before it hands the final step's info on
    assert last[STEP_TIME_KEY] >= 0.032
    _, _, _, _, after = env.step(np.zeros(1))
    assert after[STEP_TIME_KEY] < 0.03


def test_lockstep_rounds_wait_for_the_slowest_env_and_the_parts_add_up():
    venv = StepTimes(DummyVecEnv([lambda: StepTimer(_Sleepy(0.001, 0.0, 100)),
                                  lambda: StepTimer(_Sleepy(0.006, 0.0, 100))]))
    venv.reset()
    for _ in range(10):
        venv.step(np.zeros((2, 1), np.float32))
    fast, slow = venv.env_s
    assert venv.rounds == 10 and fast >= 0.01 and slow >= 0.06
    # A DummyVecEnv steps its envs one after the other: the wait is both envs' steps, at least.
    assert venv.wait_s >= fast + slow and venv.round_max_s == pytest.approx(slow, rel=1e-12)
    split = time_split(learn_s=venv.wait_s + 0.5, rollout_s=venv.wait_s + 0.2, steps=venv)
    assert split["lockstep_idle_s"] == pytest.approx(slow - (fast + slow) / 2)
    assert split["transport_s"] >= fast  # here: the other env's turn
    parts = sum(split[k] for k in ("env_compute_s", "lockstep_idle_s", "transport_s", "main_process_s", "update_s"))
    assert parts == pytest.approx(split["learn_s"])
    assert split["main_process_s"] == pytest.approx(0.2) and split["update_s"] == pytest.approx(0.3)
    assert "lockstep idle" in describe(split)
