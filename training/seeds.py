"""One training run per seed, as processes of this machine (``local``) or as Ray tasks (``ray``).

Each run is :func:`training.train.train` with its own seed and folder ``out/seed_<s>/``, owning its envs; it uses one
torch thread, so its numbers do not depend on the backend, the worker count or what runs beside it. Ray is the
distributed engine: ``ray.init()`` starts a local cluster on this machine, ``ray_address`` joins an existing one
(``ray start --head`` on the head, ``ray start --address HEAD:6379`` on the workers, then
``quad-train ... --backend ray --ray-address HEAD:6379``); every run is a task of one CPU.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from quad_env.envs.vector import default_spin_s
from quad_env.eval.envelope.backends import BACKENDS, ray_init
from quad_env.processes import die_with_parent, parent_args
from training.grouped_vec_env import worker_processes
from training.train import train


def parse_seeds(text: str) -> list[int]:
    """``"0,1,2"`` → [0, 1, 2]; ``ValueError`` naming a seed that is not an integer ≥ 0, or a repeated one."""
    seeds = []
    for part in text.split(","):
        part = part.strip()
        if not part.isdigit():
            raise ValueError(f"--seeds must be comma-separated integers >= 0, got {part!r} in {text!r}")
        seeds.append(int(part))
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds repeats a seed: {text!r}")
    return seeds


def seed_dir(out: Path, seed: int) -> Path:
    return out / f"seed_{seed}"


def _train_one(seed: int, out: str, kwargs: dict[str, Any], progress: bool = False) -> str:
    logging.getLogger("quad_env").setLevel(logging.ERROR)  # parallel runs: the fallback counts are in info and Monitor

    if kwargs.get("resume") is not None:  # --resume PARENT with --seeds: each seed continues PARENT/seed_<s>
        kwargs = {**kwargs, "resume": seed_dir(Path(kwargs["resume"]), seed)}
    return str(train(seed=seed, out=seed_dir(Path(out), seed), progress=progress, **kwargs))


def run_seeds(seeds: list[int], out: Path, backend: str = "local", jobs: int | None = None,
              ray_address: str | None = None, progress: bool = True, **kwargs: Any) -> list[Path]:
    """Train every seed; returns the run folders in seed order. ``kwargs`` are :func:`training.train.train`'s. Runs one
    at a time in this process show SB3's progress bar (steps/s); parallel runs do not."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; expected one of {list(BACKENDS)}")
    if ray_address is not None and backend != "ray":
        raise ValueError("--ray-address needs --backend ray")
    jobs = jobs or min(len(seeds), os.cpu_count() or 1)
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ValueError(f"--jobs must be an integer >= 1, got {jobs!r}")
    if kwargs.get("worker_spin_s") is None:  # runs at once share the CPUs: spin only where every env has one

        kwargs = {**kwargs, "worker_spin_s": 0.0 if ray_address is not None else
                  default_spin_s(min(jobs, len(seeds)) * max(worker_processes(int(kwargs.get("n_envs", 2)),
                                                                               int(kwargs.get("envs_per_worker", 1))), 1))}
    if backend == "ray":
        ray = ray_init(jobs, ray_address)
        try:
            task = ray.remote(num_cpus=1)(_train_one)
            done = ray.get([task.remote(s, str(out), kwargs) for s in seeds])
        finally:
            ray.shutdown()
    elif jobs == 1:
        done = [_train_one(s, str(out), kwargs, progress) for s in seeds]
    else:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"),
                                 initializer=die_with_parent, initargs=parent_args()) as pool:
            done = list(pool.map(_train_one, seeds, [str(out)] * len(seeds), [kwargs] * len(seeds)))
    return [Path(d) for d in done]
