"""Which vector env to train with on this machine: ``quad-train --bench-vec-envs 2x1,2x2,2x4``.

Each layout ``PxK`` is ``P`` worker processes holding ``K`` envs each (``--n-envs P*K --envs-per-worker K``; ``1x1``:
one env stepped in this process, SB3's ``DummyVecEnv``). Every layout and one env alone (the baseline, a ``gym.make``
env stepped in this process) step the run's own env (task, gait, keywords) in alternating chunks of ``seconds``, so
that this VM's swings (2× within minutes) hit all of them alike; each chunk's rate is divided by the one-env chunk
of the same round. The machine's own ceiling is timed in the same rounds: ``P`` independent processes (the most
worker processes of the layouts), each stepping its own env with no messages and no lockstep, started together; each
layout with that many processes is also divided by their summed rate (a vector env cannot beat it: what is left is
the lockstep's and the messages' cost). Two kinds of actions: zero (the analytic controller) and Gaussian with PPO's initial standard
deviation (``exp(log_std_init)`` of the task's config, clipped to the action box), which cost more (the QP meets its
bounds, gains and timing move every step).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from quad_env.outputs import write_json_atomic
from training.train import make_env_fn, vec_env_class
from training.vec_env import start_workers

CHUNK_ACTIONS = 64
"""Distinct action rows a chunk cycles through (drawn once per layout from the bench's seed)."""


def parse_layouts(text: str) -> list[tuple[int, int]]:
    """``"2x1,2x2"`` as [(2, 1), (2, 2)] (worker processes × envs per process); ``ValueError`` naming a bad entry."""
    layouts = []
    for item in text.split(","):
        parts = item.strip().lower().split("x")
        if len(parts) != 2 or not all(p.isdigit() and int(p) >= 1 for p in parts):
            raise ValueError(f"--bench-vec-envs entry {item.strip()!r}: expected PxK, P worker processes of K envs "
                             "each, e.g. 2x1,2x2,2x4")
        layouts.append((int(parts[0]), int(parts[1])))
    if len(set(layouts)) != len(layouts):
        raise ValueError(f"--bench-vec-envs {text!r} names a layout twice")
    return layouts


def _timed_chunk(step: Callable[[np.ndarray], Any], actions: list[np.ndarray], per_step: int, seconds: float) -> float:
    """Policy steps per second of ``step`` called over ``actions`` in turn for ``seconds`` (``per_step`` policy steps
    a call)."""
    k, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        step(actions[k % len(actions)])
        k += 1
    return k * per_step / (time.perf_counter() - t0)


def _independent_worker(conn, parent_conn, payload) -> None:
    """One independent stepper of the env ``payload`` = (its maker, its seed): on ``(seconds, actions, start)`` it
    waits for the wall clock ``start`` (so that all of them run at once), steps its env over ``actions`` for
    ``seconds`` and answers its steps per second; None ends it."""
    parent_conn.close()
    env_fn, seed = payload
    env = env_fn.var()
    env.reset(seed=seed)
    while True:
        msg = conn.recv()
        if msg is None:
            break
        seconds, actions, start = msg
        while time.time() < start:
            pass

        def step(action: np.ndarray) -> None:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()

        conn.send(_timed_chunk(step, actions, 1, seconds))
    env.close()
    conn.close()


class IndependentSteppers:
    """``n`` processes, each with its own env (seeds ``seed + i``), that step at the same time when asked."""

    def __init__(self, env_fn: Callable, n: int, seed: int = 0) -> None:
        from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper


        self.conns, self.processes = start_workers(_independent_worker,
                                                   [(CloudpickleWrapper(env_fn), seed + i) for i in range(n)])

    def rate(self, actions: list[np.ndarray], seconds: float, lead_s: float = 0.2) -> float:
        """Summed steps per second of all of them stepping ``actions`` for ``seconds``, started ``lead_s`` from now."""
        start = time.time() + lead_s
        for conn in self.conns:
            conn.send((seconds, actions, start))
        return float(sum(conn.recv() for conn in self.conns))

    def close(self) -> None:
        for conn in self.conns:
            conn.send(None)
        for process in self.processes:
            process.join()
        for conn in self.conns:
            conn.close()


def bench_vec_envs(task: str, env: str, kwargs: dict[str, Any], layouts: list[tuple[int, int]], action_std: float,
                   seconds: float = 2.0, repeats: int = 3, seed: int = 0) -> dict[str, Any]:
    """Rates and ratios over one env of every layout (module docstring); all envs stay built through the rounds."""
    from stable_baselines3.common.env_util import make_vec_env


    if not (seconds > 0 and isinstance(repeats, int) and repeats >= 1):
        raise ValueError(f"seconds must be > 0 and repeats an integer >= 1, got {seconds!r}, {repeats!r}")
    fn = make_env_fn(task, env, kwargs)
    one = fn()
    one.reset(seed=seed)

    def step_one(action: np.ndarray) -> None:
        _, _, terminated, truncated, _ = one.step(action)
        if terminated or truncated:
            one.reset()

    venvs = {}
    independent_n = max(workers for workers, _ in layouts)
    independent = IndependentSteppers(fn, independent_n, seed)
    try:
        for workers, k in layouts:
            cls, cls_kwargs = vec_env_class(workers * k, k)
            venvs[(workers, k)] = make_vec_env(fn, n_envs=workers * k, seed=seed, vec_env_cls=cls,
                                               vec_env_kwargs=cls_kwargs)
            venvs[(workers, k)].reset()
        rng = np.random.default_rng(seed)
        shape = one.action_space.shape
        kinds = {"zero_action": 0.0, "ppo_initial_noise": float(action_std)}
        draws = {(name, n): [np.clip(rng.normal(0.0, std, (n, *shape)), -1, 1).astype(np.float32)
                             for _ in range(CHUNK_ACTIONS)]
                 for name, std in kinds.items() for n in {1, *(w * k for w, k in layouts)}}
        rates: dict[str, dict[str, list[float]]] = {name: {} for name in kinds}
        for _ in range(repeats):
            for name in kinds:
                rates[name].setdefault("one_env", []).append(
                    _timed_chunk(step_one, [a[0] for a in draws[(name, 1)]], 1, seconds))
                rates[name].setdefault("independent", []).append(
                    independent.rate([a[0] for a in draws[(name, 1)]], seconds))
                for (workers, k), venv in venvs.items():
                    n = workers * k
                    rates[name].setdefault(f"{workers}x{k}", []).append(
                        _timed_chunk(venv.step, draws[(name, n)], n, seconds))
    finally:
        one.close()
        independent.close()
        for venv in venvs.values():
            venv.close()
    out: dict[str, Any] = {"task": task, "env": env, "env_kwargs": kwargs, "seconds_per_chunk": seconds,
                           "repeats": repeats, "ppo_initial_action_std": float(action_std), "layouts": {}}
    for name, by_layout in rates.items():
        base, ceiling = np.array(by_layout["one_env"]), np.array(by_layout["independent"])
        section = {"one_env_steps_per_s": float(np.median(base)),
                   "independent_processes": independent_n,
                   "independent_steps_per_s_median": float(np.median(ceiling)),
                   "independent_over_one_env_median": float(np.median(ceiling / base)),
                   "independent_over_one_env_range": [float(np.min(ceiling / base)), float(np.max(ceiling / base))]}
        for (workers, k) in layouts:
            r = np.array(by_layout[f"{workers}x{k}"])
            row = {"worker_processes": workers, "envs_per_worker": k, "n_envs": workers * k,
                   "steps_per_s": [float(x) for x in r], "steps_per_s_median": float(np.median(r)),
                   "over_one_env_median": float(np.median(r / base)),
                   "over_one_env_range": [float(np.min(r / base)), float(np.max(r / base))]}
            if workers == independent_n:
                row["over_independent_median"] = float(np.median(r / ceiling))
            section[f"{workers}x{k}"] = row
        out["layouts"][name] = section
    return out


def describe(result: dict[str, Any]) -> str:
    """The table ``quad-train --bench-vec-envs`` prints."""
    lines = [f"vector envs on task {result['task']} ({result['env']}), {result['repeats']} alternating rounds of "
             f"{result['seconds_per_chunk']:g} s chunks; ratios over one env alone in the same round"]
    for name, section in result["layouts"].items():
        label = "zero action" if name == "zero_action" else f"Gaussian actions, std {result['ppo_initial_action_std']:.2f}"
        lo, hi = section["independent_over_one_env_range"]
        lines.append(f"  {label}: one env {section['one_env_steps_per_s']:.0f} steps/s; "
                     f"{section['independent_processes']} independent processes {section['independent_steps_per_s_median']:.0f}"
                     f" ({section['independent_over_one_env_median']:.2f}x one env [{lo:.2f}, {hi:.2f}]: the ceiling)")
        for key, row in section.items():
            if not isinstance(row, dict):
                continue
            lo, hi = row["over_one_env_range"]
            ceiling = (f", {row['over_independent_median']:.2f}x the independent processes"
                       if "over_independent_median" in row else "")
            lines.append(f"    {key:>5} ({row['n_envs']} envs in {row['worker_processes']} process"
                         f"{'es' if row['worker_processes'] > 1 else ''}): {row['steps_per_s_median']:.0f} steps/s, "
                         f"{row['over_one_env_median']:.2f}x one env [{lo:.2f}, {hi:.2f}]{ceiling}")
    return "\n".join(lines)


def run_bench(out: Path, **kwargs: Any) -> Path:
    """:func:`bench_vec_envs` written to ``out/vec_bench.json`` and printed; returns the file."""
    result = bench_vec_envs(**kwargs)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "vec_bench.json"
    write_json_atomic(path, result, indent=2)
    print(describe(result))
    print(f"wrote {path}")
    return path


__all__ = ["bench_vec_envs", "describe", "parse_layouts", "run_bench"]
