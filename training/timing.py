"""Where a training run's wall clock goes (``run.json`` ``time_split_s``).

stable-baselines3 steps its vector env in lockstep: the main process computes the actions, sends them to the env
processes, and waits until every env has stepped. A session's time in ``model.learn`` then splits into five parts,
measured, that add up to it:

- ``env_compute_s``: the mean over the worker processes of the wall time each spent in its envs' steps and resets
  (the envs' work: controller ticks, physics, rewards; with one env per worker, the mean over the envs);
- ``lockstep_idle_s``: each round lasts as long as its slowest worker, so the others wait:
  Σ over rounds of the slowest worker's steps, less ``env_compute_s``;
- ``transport_s``: the rest of the main process's wait for the vector env: pipes, pickling, the processes'
  wake-ups, SB3's ``Monitor`` (for one env in a ``DummyVecEnv``: only the wrappers);
- ``main_process_s``: the rest of the rollouts: the policy's forward pass, ``VecNormalize``, the rollout buffer
  and the callbacks (checkpoints, and the held-out evaluations of ``EvalCallback``), while the envs wait;
- ``update_s``: the rest of ``model.learn``: the gradient epochs and logging.

:class:`StepTimer` (inside each env process) writes a step's seconds into its ``info``, :class:`StepTimes` (around
the vector env, in the main process) adds them up per env and per round, and :class:`RolloutTimes` (a callback)
times the rollouts.
"""

from __future__ import annotations

from time import perf_counter
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnvWrapper

STEP_TIME_KEY = "env_step_s"
"""``info`` key of a step's wall seconds in its env process, the reset that ended its episode included."""


class StepTimer(gym.Wrapper):
    """Writes each step's wall seconds into ``info[STEP_TIME_KEY]``. A vector env resets an env right after the
    step that ended its episode and before it hands that step's ``info`` on; the reset's seconds are added to that
    ``info`` (the same dict), so that a round's time is the env's whole work in it."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._final_info: dict[str, Any] | None = None

    def step(self, action: Any):
        t0 = perf_counter()
        obs, reward, terminated, truncated, info = self.env.step(action)
        info[STEP_TIME_KEY] = perf_counter() - t0
        self._final_info = info if (terminated or truncated) else None
        return obs, reward, terminated, truncated, info

    def reset(self, **kwargs: Any):
        t0 = perf_counter()
        out = self.env.reset(**kwargs)
        if self._final_info is not None:
            self._final_info[STEP_TIME_KEY] += perf_counter() - t0
            self._final_info = None
        return out


class StepTimes(VecEnvWrapper):
    """Sums, in the main process, the wait for each vector-env step (``wait_s``), each env's own seconds
    (``env_s``, from :class:`StepTimer`), each worker process's (``worker_s``: the envs it holds, one after the other;
    ``venv.envs_per_worker``, 1 where the vector env has no such attribute) and each round's slowest worker
    (``round_max_s``). Resets outside a step (the first one) are not counted."""

    def __init__(self, venv) -> None:
        super().__init__(venv)
        self.envs_per_worker = int(getattr(venv, "envs_per_worker", 1))
        self.rounds = 0
        self.wait_s = 0.0
        self.round_max_s = 0.0
        self.env_s = np.zeros(self.num_envs)
        self._t0 = 0.0

    @property
    def worker_s(self) -> np.ndarray:
        """Each worker process's seconds: the sum of its envs' ``env_s``."""
        return self.env_s.reshape(-1, self.envs_per_worker).sum(axis=1)

    def reset(self):
        return self.venv.reset()

    def step_async(self, actions: np.ndarray) -> None:
        self._t0 = perf_counter()
        self.venv.step_async(actions)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self.wait_s += perf_counter() - self._t0
        t = np.array([info.get(STEP_TIME_KEY, 0.0) for info in infos])
        self.env_s += t
        self.round_max_s += float(t.reshape(-1, self.envs_per_worker).sum(axis=1).max())
        self.rounds += 1
        return obs, rewards, dones, infos


class RolloutTimes(BaseCallback):
    """The seconds SB3 spent collecting rollouts (from each ``on_rollout_start`` to its ``on_rollout_end``)."""

    def __init__(self) -> None:
        super().__init__()
        self.rollout_s = 0.0
        self._t0 = 0.0

    def _on_rollout_start(self) -> None:
        self._t0 = perf_counter()

    def _on_rollout_end(self) -> None:
        self.rollout_s += perf_counter() - self._t0

    def _on_step(self) -> bool:
        return True


PARTS = ("env_compute_s", "lockstep_idle_s", "transport_s", "main_process_s", "update_s")


def time_split(learn_s: float, rollout_s: float, steps: StepTimes) -> dict[str, Any]:
    """The five parts of ``learn_s`` (module docstring), with each env's own seconds, the envs per worker and the
    rounds counted."""
    env_compute = float(steps.worker_s.mean())
    split = {"learn_s": learn_s,
             "env_compute_s": env_compute,
             "lockstep_idle_s": steps.round_max_s - env_compute,
             "transport_s": steps.wait_s - steps.round_max_s,
             "main_process_s": rollout_s - steps.wait_s,
             "update_s": learn_s - rollout_s}
    return {**split, "env_compute_per_env_s": [float(x) for x in steps.env_s],
            "envs_per_worker": steps.envs_per_worker, "rounds": steps.rounds}


def own_vec_env_share(split: dict[str, Any]) -> float | None:
    """The vector env's own share of ``learn_s`` [-]: env compute + lockstep idle + transport, the main process's wait
    for it. That is training's rate over the rate of the same vector env stepping the same actions with nothing
    between its rounds (``run.json`` ``policy_over_own_vec_env``); None without measured time."""
    total = split["learn_s"]
    if total <= 0:
        return None
    return (split["env_compute_s"] + split["lockstep_idle_s"] + split["transport_s"]) / total


def describe(split: dict[str, Any]) -> str:
    """One line: each part's share of ``learn_s``."""
    total = split["learn_s"]
    if total <= 0:
        return "no training time measured"
    return ", ".join(f"{name[:-2].replace('_', ' ')} {100 * split[name] / total:.0f} %" for name in PARTS)
