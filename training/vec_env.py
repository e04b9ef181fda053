"""stable-baselines3's ``SubprocVecEnv`` with spin-waiting workers (see :mod:`quad_env.envs.vector` for why and the
measurements): each worker runs SB3's own worker loop on a :class:`quad_env.envs.vector.SpinningConnection` of its pipe."""

from __future__ import annotations

import functools
import multiprocessing as mp
from collections.abc import Callable

import gymnasium as gym
from stable_baselines3.common.vec_env import SubprocVecEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper, VecEnv

from quad_env.envs.vector import SpinningConnection, check_spin_s, default_spin_s


def _spinning_worker(spin_s: float, remote, parent_remote, env_fn_wrapper) -> None:
    """SB3's worker loop, reading its commands through a :class:`SpinningConnection`."""
    from stable_baselines3.common.vec_env.subproc_vec_env import _worker

    _worker(SpinningConnection(remote, spin_s), parent_remote, env_fn_wrapper)


def start_workers(target: Callable, payloads: list, start_method: str | None = None) -> tuple[list, list]:
    """One daemon process per payload, running ``target(its pipe end, the parent's end, payload)`` (SB3's worker
    signature; the child closes the parent's end), by SB3's start method rule (forkserver where available, else
    spawn). Returns the parent's pipe ends and the processes, in payload order."""
    if start_method is None:
        start_method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    ctx = mp.get_context(start_method)
    remotes, processes = [], []
    for payload in payloads:
        remote, work_remote = ctx.Pipe()
        process = ctx.Process(target=target, args=(work_remote, remote, payload), daemon=True)
        process.start()  # daemon: a crashed main process leaves no workers behind
        work_remote.close()
        remotes.append(remote)
        processes.append(process)
    return remotes, processes


class SpinningSubprocVecEnv(SubprocVecEnv):
    """``SubprocVecEnv`` whose workers poll their pipe for up to ``spin_s`` [s] before they block (None:
    :func:`quad_env.envs.vector.default_spin_s` of the number of envs; 0: SB3's behaviour). Same start method rule as
    SB3 (forkserver where available, else spawn); everything but the workers' wait is SB3's."""

    def __init__(self, env_fns: list[Callable[[], gym.Env]], start_method: str | None = None,
                 spin_s: float | None = None) -> None:
        self.spin_s = default_spin_s(len(env_fns)) if spin_s is None else check_spin_s(spin_s)
        self.waiting = False
        self.closed = False
        self.remotes, self.processes = start_workers(functools.partial(_spinning_worker, self.spin_s),
                                                     [CloudpickleWrapper(fn) for fn in env_fns], start_method)
        self.remotes[0].send(("get_spaces", None))
        observation_space, action_space = self.remotes[0].recv()
        VecEnv.__init__(self, len(env_fns), observation_space, action_space)
