"""Vector-env workers that wait for their next command awake: they poll their pipe for a while before they block.

Why. On this 2-core VM an idle vCPU sleeps, and a process that slept runs slowly for a while after it wakes: a
residual-trot step takes 3.1 ms when steps follow each other, 6.9 ms when the process sleeps 3 ms between them and
3.7 ms when it spins those 3 ms instead (measured). A pipe round trip takes 0.26 ms between awake processes and
1.4 ms when the other side slept 3 ms. A lockstep vector env puts its workers to sleep on every step (each waits for
the slower one and for the main process), so on this machine ``gym.make_vec(..., vectorization_mode="async")`` of two
residual-trot envs made ~200 policy steps/s in all, less than one env alone (~300). Two independent processes make
~570. With workers that poll their pipe for up to :data:`DEFAULT_SPIN_S` before blocking, the same vector env makes
~460 (measured side by side). In quiet hours the gain is smaller: 1.39-1.59x one env against 0.91-1.06x with
Gymnasium's own workers (three alternating runs; docs/results.md).

What it costs. A waiting worker keeps its core busy for up to ``spin_s``; the main process never spins (it would take
a core from a worker that is stepping: 206 steps/s measured with a spinning main). Where envs outnumber the cores a
spinning worker would take a core from one that is stepping, so :func:`default_spin_s` turns spinning off there.
The messages are the same either way, so the results are too (tests).

Use: :func:`make_vec` (Gymnasium's ``AsyncVectorEnv`` with :func:`spinning_async_worker`);
``training.vec_env.SpinningSubprocVecEnv`` for stable-baselines3.
"""

from __future__ import annotations

import functools
import os
import time
from multiprocessing.connection import Connection
from typing import Any

import gymnasium as gym
from gymnasium.vector.async_vector_env import _async_worker

DEFAULT_SPIN_S = 0.05
"""How long a waiting worker polls its pipe before it blocks [s]: longer than a PPO step's work in the main process
(~2 ms) and than a 2-env round's imbalance (median 2 ms), short against a PPO update (seconds), after which the
workers block as before. 5 ms gave 380 policy steps/s on two residual-trot envs, 50 ms 460 (measured)."""


def check_spin_s(spin_s: float, name: str = "spin_s") -> float:
    """``spin_s`` as a float [s]; ``ValueError`` naming ``name`` and the value when it is negative or NaN."""
    if not spin_s >= 0:
        raise ValueError(f"{name} must be >= 0 [s], got {spin_s!r}")
    return float(spin_s)


def default_spin_s(n_envs: int, cpus: int | None = None) -> float:
    """:data:`DEFAULT_SPIN_S` while there is a core per env (``n_envs`` ≤ the CPUs this process may use), else 0 (no
    spinning: a spinning worker would take a core from a stepping one)."""
    if cpus is None:
        cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return DEFAULT_SPIN_S if n_envs <= cpus else 0.0


class SpinningConnection:
    """A worker's end of its pipe whose ``recv`` polls for up to ``spin_s`` seconds before it blocks, yielding its
    core between polls (``os.sched_yield``: a runnable process on that core, the main process's policy pass say, runs
    first); everything else is the wrapped :class:`multiprocessing.connection.Connection`'s."""

    def __init__(self, connection: Connection, spin_s: float) -> None:
        self._connection = connection
        self._spin_s = check_spin_s(spin_s)

    def recv(self) -> Any:
        c = self._connection
        if self._spin_s > 0 and not c.poll():
            clock = time.perf_counter
            end = clock() + self._spin_s
            while not c.poll() and clock() < end:
                os.sched_yield()
        return c.recv()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._connection, name)


def _spinning_async_worker(spin_s: float, index: int, env_fn, pipe: Connection, parent_pipe: Connection,
                           *rest: Any) -> None:
    """Gymnasium's own ``AsyncVectorEnv`` worker on a :class:`SpinningConnection` of its pipe."""

    _async_worker(index, env_fn, SpinningConnection(pipe, spin_s), parent_pipe, *rest)


def spinning_async_worker(spin_s: float = DEFAULT_SPIN_S):
    """A ``worker`` for ``gymnasium.vector.AsyncVectorEnv`` (``vector_kwargs={"worker": ...}`` of ``gym.make_vec``)
    that polls its pipe for up to ``spin_s`` [s] before it blocks (picklable, for any start method)."""
    return functools.partial(_spinning_async_worker, check_spin_s(spin_s))


def make_vec(env_id: str, num_envs: int, spin_s: float | None = None, **kwargs: Any):
    """``gym.make_vec(env_id, num_envs, vectorization_mode="async", **kwargs)`` with spin-waiting workers
    (``spin_s`` [s]; None: :func:`default_spin_s`; 0: Gymnasium's own worker)."""

    spin = default_spin_s(num_envs) if spin_s is None else spin_s
    vector_kwargs = dict(kwargs.pop("vector_kwargs", None) or {})
    if spin > 0:
        vector_kwargs.setdefault("worker", spinning_async_worker(spin))
    return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="async", vector_kwargs=vector_kwargs, **kwargs)


__all__ = ["DEFAULT_SPIN_S", "SpinningConnection", "check_spin_s", "default_spin_s", "make_vec", "spinning_async_worker"]
