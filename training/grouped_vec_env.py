"""A stable-baselines3 vector env whose worker processes each hold several envs (``quad-train --envs-per-worker``).

Why. SB3 steps its vector env in lockstep: the main process computes every env's action, sends them, and waits for
every env's step. With one env per process, each round of ``n`` policy steps pays the policy's forward pass,
``VecNormalize``, the rollout buffer and one pipe round trip per process, while the workers wait (``run.json``
``time_split_s``: on 2 cores and 2 envs that was a quarter of the training's wall time). With ``k`` envs per process a
round serves ``k`` times the steps for about the same main-process work and the same number of messages; each
worker steps its envs one after the other, so two processes with two envs each keep both cores busy and halve the
per-step share of everything between the rounds.

What stays. Env ``i`` is env ``i % k`` of worker ``i // k``; it is built, seeded (``seed + i``), stepped and reset
exactly as in SB3's ``SubprocVecEnv`` of the same ``n`` envs (the same auto-reset, ``terminal_observation``,
``TimeLimit.truncated`` and ``reset_infos``), so the observations, rewards and episodes are the same, and so is
training on them (tests). Workers wait for their next command on a :class:`quad_env.envs.vector.SpinningConnection`
(``spin_s``), as :class:`training.vec_env.SpinningSubprocVecEnv`'s do.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper, VecEnv, VecEnvIndices

from quad_env.envs.vector import SpinningConnection, check_spin_s, default_spin_s
from training.vec_env import start_workers


def check_envs_per_worker(n_envs: int, envs_per_worker: int) -> int:
    """``envs_per_worker`` as an int; ``ValueError`` naming both values unless it is an integer ≥ 1 that divides
    ``n_envs`` (every worker holds the same number of envs, so the lockstep rounds stay balanced)."""
    if isinstance(envs_per_worker, bool) or not isinstance(envs_per_worker, (int, np.integer)) or envs_per_worker < 1:
        raise ValueError(f"envs_per_worker must be an integer >= 1, got {envs_per_worker!r}")
    if n_envs % envs_per_worker:
        raise ValueError(f"envs_per_worker {envs_per_worker} must divide n_envs {n_envs} (each worker process holds "
                         "the same number of envs)")
    return int(envs_per_worker)


def worker_processes(n_envs: int, envs_per_worker: int) -> int:
    """How many processes step ``n_envs`` envs, ``envs_per_worker`` to a process (0: one env, stepped in the main
    process by a ``DummyVecEnv``)."""
    check_envs_per_worker(n_envs, envs_per_worker)
    return 0 if n_envs == 1 else n_envs // envs_per_worker


def _group_worker(spin_s: float, remote, parent_remote, env_fns: CloudpickleWrapper) -> None:  # noqa: C901
    """SB3's worker loop (``subproc_vec_env._worker``) over a group of envs: each command carries the group's local
    env indices or one item per env, each answer one item per env."""
    from stable_baselines3.common.env_util import is_wrapped
    from stable_baselines3.common.vec_env.patch_gym import _patch_env

    parent_remote.close()
    remote = SpinningConnection(remote, spin_s)
    envs = [_patch_env(fn()) for fn in env_fns.var]
    reset_infos: list[dict[str, Any]] = [{} for _ in envs]
    while True:
        try:
            cmd, data = remote.recv()
        except (EOFError, KeyboardInterrupt):
            break
        if cmd == "step":
            out = []
            for i, (env, action) in enumerate(zip(envs, data, strict=True)):
                observation, reward, terminated, truncated, info = env.step(action)
                done = terminated or truncated
                info["TimeLimit.truncated"] = truncated and not terminated
                if done:  # as SB3: keep the final observation, then reset
                    info["terminal_observation"] = observation
                    observation, reset_infos[i] = env.reset()
                out.append((observation, reward, done, info, reset_infos[i]))
            remote.send(out)
        elif cmd == "reset":
            out = []
            for i, (env, (seed, options)) in enumerate(zip(envs, data, strict=True)):
                observation, reset_infos[i] = env.reset(seed=seed, **({"options": options} if options else {}))
                out.append((observation, reset_infos[i]))
            remote.send(out)
        elif cmd == "close":
            for env in envs:
                env.close()
            remote.close()
            break
        elif cmd == "get_spaces":
            remote.send((envs[0].observation_space, envs[0].action_space))
        elif cmd == "render":
            remote.send([envs[i].render() for i in data])
        elif cmd == "env_method":
            name, args, kwargs, local = data
            remote.send([envs[i].get_wrapper_attr(name)(*args, **kwargs) for i in local])
        elif cmd == "get_attr":
            name, local = data
            remote.send([envs[i].get_wrapper_attr(name) for i in local])
        elif cmd == "has_attr":
            found = []
            for env in envs:
                try:
                    env.get_wrapper_attr(data)
                    found.append(True)
                except AttributeError:
                    found.append(False)
            remote.send(found)
        elif cmd == "set_attr":
            name, value, local = data
            for i in local:
                setattr(envs[i], name, value)
            remote.send([None] * len(local))
        elif cmd == "is_wrapped":
            wrapper, local = data
            remote.send([is_wrapped(envs[i], wrapper) for i in local])
        else:
            raise NotImplementedError(f"`{cmd}` is not implemented in the worker")


class GroupedSubprocVecEnv(VecEnv):
    """``n`` envs in ``n / envs_per_worker`` worker processes (module docstring), workers polling their pipe for up
    to ``spin_s`` [s] before they block (None: :func:`quad_env.envs.vector.default_spin_s` of the number of processes; 0:
    block at once, as SB3's). Same start method rule as SB3 (:func:`training.vec_env.start_workers`)."""

    def __init__(self, env_fns: list[Callable[[], gym.Env]], envs_per_worker: int = 2, start_method: str | None = None,
                 spin_s: float | None = None) -> None:
        from stable_baselines3.common.vec_env.subproc_vec_env import _stack_obs

        self._stack_obs = _stack_obs
        k = self.envs_per_worker = check_envs_per_worker(len(env_fns), envs_per_worker)
        groups = [CloudpickleWrapper(env_fns[i:i + k]) for i in range(0, len(env_fns), k)]
        self.spin_s = default_spin_s(len(groups)) if spin_s is None else check_spin_s(spin_s)
        self.waiting = False
        self.closed = False
        self.remotes, self.processes = start_workers(functools.partial(_group_worker, self.spin_s), groups,
                                                     start_method)
        self.remotes[0].send(("get_spaces", None))
        observation_space, action_space = self.remotes[0].recv()
        super().__init__(len(env_fns), observation_space, action_space)

    def _by_worker(self, indices: VecEnvIndices) -> list[tuple[int, list[int]]]:
        """The workers holding ``indices`` (in order of first appearance) with the local indices asked of each."""
        asked: dict[int, list[int]] = {}
        for i in self._get_indices(indices):
            asked.setdefault(i // self.envs_per_worker, []).append(i % self.envs_per_worker)
        return list(asked.items())

    def _ask(self, indices: VecEnvIndices, message: Callable[[list[int]], tuple[str, Any]]) -> list[Any]:
        """Send ``message(local indices)`` to each worker holding ``indices``; the answers in the order asked."""
        by_worker = self._by_worker(indices)
        for w, local in by_worker:
            self.remotes[w].send(message(local))
        answers = {w: self.remotes[w].recv() for w, _ in by_worker}
        k = self.envs_per_worker
        position = {(w, i): n for w, local in by_worker for n, i in enumerate(local)}
        return [answers[i // k][position[(i // k, i % k)]] for i in self._get_indices(indices)]

    def step_async(self, actions: np.ndarray) -> None:
        k = self.envs_per_worker
        for w, remote in enumerate(self.remotes):
            remote.send(("step", actions[w * k:(w + 1) * k]))
        self.waiting = True

    def step_wait(self):
        results = [item for remote in self.remotes for item in remote.recv()]
        self.waiting = False
        obs, rews, dones, infos, self.reset_infos = zip(*results, strict=True)
        return self._stack_obs(obs, self.observation_space), np.stack(rews), np.stack(dones), infos

    def reset(self):
        k = self.envs_per_worker
        for w, remote in enumerate(self.remotes):
            remote.send(("reset", [(self._seeds[i], self._options[i]) for i in range(w * k, (w + 1) * k)]))
        results = [item for remote in self.remotes for item in remote.recv()]
        obs, self.reset_infos = zip(*results, strict=True)
        self._reset_seeds()  # seeds and options are used once, as in SB3
        self._reset_options()
        return self._stack_obs(obs, self.observation_space)

    def close(self) -> None:
        if self.closed:
            return
        if self.waiting:
            for remote in self.remotes:
                remote.recv()
        for remote in self.remotes:
            remote.send(("close", None))
        for process in self.processes:
            process.join()
        for remote in self.remotes:
            remote.close()
        self.closed = True

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            warnings.warn(f"The render mode is {self.render_mode}, but this method assumes it is `rgb_array` to obtain "
                          "images.", stacklevel=2)  # as SB3's SubprocVecEnv
            return [None] * self.num_envs
        return self._ask(None, lambda local: ("render", local))

    def has_attr(self, attr_name: str) -> bool:
        for remote in self.remotes:
            remote.send(("has_attr", attr_name))
        return all(found for remote in self.remotes for found in remote.recv())

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._ask(indices, lambda local: ("get_attr", (attr_name, local)))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._ask(indices, lambda local: ("set_attr", (attr_name, value, local)))

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return self._ask(indices, lambda local: ("env_method", (method_name, method_args, method_kwargs, local)))

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return self._ask(indices, lambda local: ("is_wrapped", (wrapper_class, local)))


__all__ = ["GroupedSubprocVecEnv", "check_envs_per_worker", "worker_processes"]
