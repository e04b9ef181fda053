"""The best constant action: CMA-ES (Hansen's ``cma`` package) over the residual env's action table, the baseline
that every learned policy is paired against (``quad-train --algo cma``).

A learned residual policy starts from zero action (or a warm start) and can end anywhere a constant could; if it
beats zero action, part of the gain may be a constant that a search finds without any learning. This module finds
that constant with the same env-step budget as the PPO run it is compared with, on the validation seeds
(:data:`training.evaluate.VALIDATION_SEED` + i), never on the held-out ones a result is reported on.

The search:
- maximises the mean episode **return** of the run's own reward (what PPO maximises; ``objective="return"``, the
  default), or the **success** rate with the velocity error as a tie-break (``objective="success"``: score = success
  rate − 0.1 · mean velocity error / (m/s));
- plays each candidate on ``episodes_per_candidate`` episodes; every candidate of a generation plays the same seeds
  (common random numbers: the ranking compares actions, not draws), and each generation new ones
  (seeds ``VALIDATION_SEED + g·k + j``: a candidate cannot fit a few episodes);
- samples in [-1, 1]ⁿ (``cma``'s ``BoundTransform``), from the initial mean ``x0`` (zero action: the analytic gait; or a
  warm start) with step size ``sigma0``;
- stops before a generation that could exceed the budget (every episode of it at the time limit), so that the policy
  steps used never exceed it; the result is the distribution's final mean (``xfavorite``: under noisy scores a better
  estimate of the best action than the best single sample, which is recorded too).

The knobs held by the run (``held_knobs``) stay at their values and are not searched. Every episode is a pure
function of (action, seed): the result does not depend on ``jobs``, the backend or the order of completion.
"""

from __future__ import annotations

import logging
import math
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import gymnasium as gym
import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from tqdm import tqdm

import quad_env  # noqa: F401  (registers the envs)
from quad_env.envs.residual_actions import free_knobs
from quad_env.envs.tasks import task_by_name
from quad_env.eval.envelope.backends import BACKENDS, ray_init
from quad_env.outputs import write_json_atomic
from quad_env.processes import die_with_parent, parent_args
from training.evaluate import VALIDATION_SEED, episode_result

CMA_DEFAULTS: dict[str, Any] = {"popsize": 8, "sigma0": 0.3, "episodes_per_candidate": 4, "objective": "return"}
"""The search's settings (``quad-train --algo cma --hyperparams popsize=12``): candidates a generation, CMA-ES's
initial step size in action units, episodes a candidate, and what is maximised (``return`` or ``success``)."""

OBJECTIVES = ("return", "success")
SUCCESS_ERROR_WEIGHT = 0.1
"""``objective="success"``: the score is the success rate − this × the mean velocity error [per m/s]."""


def check_settings(settings: dict[str, Any]) -> dict[str, Any]:
    """The search's settings (:data:`CMA_DEFAULTS` with ``settings`` replacing entries); ``ValueError`` naming an
    unknown entry or a bad value."""
    unknown = sorted(set(settings) - set(CMA_DEFAULTS))
    if unknown:
        raise ValueError(f"constant search: unknown settings {unknown}; expected {sorted(CMA_DEFAULTS)}")
    s = {**CMA_DEFAULTS, **settings}
    for key in ("popsize", "episodes_per_candidate"):
        if not (isinstance(s[key], int) and not isinstance(s[key], bool) and s[key] >= (2 if key == "popsize" else 1)):
            raise ValueError(f"constant search: {key} must be an integer >= {2 if key == 'popsize' else 1}, got {s[key]!r}")
    if not (isinstance(s["sigma0"], (int, float)) and 0 < s["sigma0"] <= 2):
        raise ValueError(f"constant search: sigma0 must be a number in (0, 2] (action units), got {s['sigma0']!r}")
    if s["objective"] not in OBJECTIVES:
        raise ValueError(f"constant search: objective must be one of {list(OBJECTIVES)}, got {s['objective']!r}")
    return s


def score(episodes: list[dict[str, Any]], objective: str) -> float:
    """A candidate's score (higher is better) from its episodes (:func:`training.evaluate.episode_result`)."""
    if objective == "return":
        return float(np.mean([e["return"] for e in episodes]))
    success = float(np.mean([e["success"] for e in episodes]))
    return success - SUCCESS_ERROR_WEIGHT * float(np.mean([e["velocity_error_mps"] for e in episodes]))


_ENVS: dict[tuple, gym.Env] = {}
"""This process's envs by (env id, keywords, task): a worker keeps its env for the whole search."""


def play(env_id: str, env_kwargs: dict[str, Any], task: str, action: list[float], seed: int) -> dict[str, Any]:
    """One episode (seed ``seed``) of ``env_id`` on ``task`` at the constant policy action ``action`` (the free knobs,
    in table order): :func:`training.evaluate.episode_result`'s figures and ``policy_steps``."""
    logging.getLogger("quad_env").setLevel(logging.ERROR)  # the QP fallbacks are counted in the episode's figures
    logging.getLogger("controllers").setLevel(logging.ERROR)
    key = (env_id, repr(sorted(env_kwargs.items())), task)
    if key not in _ENVS:
        _ENVS[key] = gym.make(env_id, task=task, **env_kwargs)
    fixed = np.asarray(action, dtype=np.float32)
    return episode_result(_ENVS[key], lambda obs: fixed, seed, task_by_name(task).velocity)


class _Pool:
    """Where the episodes run: this process (``jobs`` 1), a pool of ``jobs`` processes, or Ray tasks."""

    def __init__(self, backend: str, jobs: int, ray_address: str | None) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}; expected one of {list(BACKENDS)}")
        if ray_address is not None and backend != "ray":
            raise ValueError("--ray-address needs --backend ray")
        self._ray = ray_init(jobs, ray_address) if backend == "ray" else None
        self._task = self._ray.remote(num_cpus=1)(play) if self._ray is not None else None
        self._pool = (ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"),
                                          initializer=die_with_parent, initargs=parent_args())
                      if self._ray is None and jobs > 1 else None)

    def map(self, units: list[tuple]) -> list[dict[str, Any]]:
        if self._ray is not None:
            return self._ray.get([self._task.remote(*u) for u in units])
        if self._pool is not None:
            return [f.result() for f in [self._pool.submit(play, *u) for u in units]]
        return [play(*u) for u in units]

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
        if self._ray is not None:
            self._ray.shutdown()


def max_episode_steps(env_id: str) -> int:
    """The most policy steps one episode can take: the env's time limit (``gym.make``'s ``max_episode_steps``)."""
    spec = gym.spec(env_id)
    if spec.max_episode_steps is None:
        raise ValueError(f"{env_id} has no time limit; a constant search needs one to keep within its budget")
    return int(spec.max_episode_steps)


def search_constant(env_id: str, env_kwargs: dict[str, Any], task: str, gait: str, table: str | None,
                    held: dict[str, float] | None, budget_steps: int, seed: int, out: Path,
                    settings: dict[str, Any] | None = None, x0: dict[str, float] | None = None, jobs: int = 1,
                    backend: str = "local", ray_address: str | None = None, progress: bool = True) -> dict[str, Any]:
    """Search the constant action (see the module docstring); write ``out/run.json`` and ``out/constant_search.png``;
    return run.json's content. ``budget_steps``: policy steps the search may use (a PPO run's ``timesteps``);
    ``seed``: CMA-ES's sampling seed (the episodes' seeds are the validation set's, the same for every seed);
    ``x0``: the initial mean {knob: action} (the others zero; None: zero action)."""
    import cma

    if not (isinstance(budget_steps, int) and not isinstance(budget_steps, bool) and budget_steps > 0):
        raise ValueError(f"constant search: the budget must be an integer > 0 policy steps, got {budget_steps!r}")
    if not (isinstance(jobs, int) and not isinstance(jobs, bool) and jobs >= 1):
        raise ValueError(f"--jobs must be an integer >= 1, got {jobs!r}")
    s = check_settings(settings or {})
    names = free_knobs(gait, held, table)
    unknown = sorted(set(x0 or {}) - set(names))
    if unknown:
        raise ValueError(f"constant search: initial action names {unknown}, which are not free knobs {list(names)}")
    mean0 = np.array([(x0 or {}).get(n, 0.0) for n in names], dtype=float)
    if np.any(np.abs(mean0) > 1):
        raise ValueError(f"constant search: initial action {x0} lies outside [-1, 1]")
    k, lam = s["episodes_per_candidate"], s["popsize"]
    worst = lam * k * max_episode_steps(env_id)
    if worst > budget_steps:
        raise ValueError(f"constant search: a budget of {budget_steps} policy steps is below one generation's "
                         f"{worst} ({lam} candidates x {k} episodes x {worst // (lam * k)} steps at the time limit); "
                         "raise --timesteps or lower popsize / episodes_per_candidate")
    # cma's seed 0 means "from the clock": seed + 1 keeps every seed reproducible.
    es = cma.CMAEvolutionStrategy(mean0, float(s["sigma0"]), {"bounds": [-1.0, 1.0], "popsize": lam,
                                                              "seed": seed + 1, "verbose": -9})
    generations: list[dict[str, Any]] = []
    used, t0 = 0, time.perf_counter()
    best = {"score": -math.inf}
    pool = _Pool(backend, jobs, ray_address)
    bar = tqdm(total=budget_steps, desc="constant search (policy steps)", disable=not progress, unit="step")
    try:
        while used + worst <= budget_steps:
            g = len(generations)
            seeds = [VALIDATION_SEED + g * k + j for j in range(k)]
            X = [np.clip(np.asarray(x, dtype=float), -1.0, 1.0) for x in es.ask()]
            eps = pool.map([(env_id, env_kwargs, task, [float(v) for v in x], sd) for x in X for sd in seeds])
            per = [eps[i * k:(i + 1) * k] for i in range(lam)]
            scores = [score(e, s["objective"]) for e in per]
            es.tell(X, [-v for v in scores])  # cma minimises
            steps = int(sum(e["policy_steps"] for e in eps))
            used += steps
            bar.update(steps)
            i = int(np.argmax(scores))
            if scores[i] > best["score"]:
                best = {"score": scores[i], "generation": g, "action": _named(names, X[i]),
                        "success_rate": float(np.mean([e["success"] for e in per[i]])),
                        "mean_velocity_error_mps": float(np.mean([e["velocity_error_mps"] for e in per[i]]))}
            generations.append({
                "generation": g, "seeds": seeds, "policy_steps": steps, "sigma": float(es.sigma),
                "score_best": scores[i], "score_median": float(np.median(scores)),
                "success_rate_mean": float(np.mean([e["success"] for e in eps])),
                "fall_rate_mean": float(np.mean([e["fell"] for e in eps])),
                "mean": _named(names, np.clip(es.result.xfavorite, -1.0, 1.0))})
            bar.set_postfix(score=f"{scores[i]:.3g}", sigma=f"{es.sigma:.3f}")
    finally:
        bar.close()
        pool.close()
    wall = time.perf_counter() - t0
    final = _named(names, np.clip(es.result.xfavorite, -1.0, 1.0))
    run = {"algo": "cma", "task": task, "env": "residual", "env_id": env_id, "env_kwargs": env_kwargs, "seed": seed,
           "budget_steps": budget_steps, "timesteps": used, "config": {"cma": s},
           "knobs": list(names), "initial_action": _named(names, mean0),
           # The constant: the search's final mean, with the held knobs at their values (the whole table's action).
           "best_action": {**(held or {}), **final}, "best_sample": best,
           "validation_first_seed": VALIDATION_SEED, "episodes": len(generations) * lam * k,
           "generations": generations, "wall_s": wall, "policy_steps_per_s": used / wall if wall > 0 else None,
           "jobs": jobs, "backend": backend}
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "run.json", run, indent=2)
    plot(run, out / "constant_search.png")
    return run


def _named(names: tuple[str, ...], x) -> dict[str, float]:
    return {n: float(v) for n, v in zip(names, x, strict=True)}


def plot(run: dict[str, Any], path: Path) -> None:
    """Scores and step size per generation, and the final mean action per knob."""
    matplotlib.use("Agg")
    gens = run["generations"]
    g = [x["generation"] for x in gens]
    fig, ax = plt.subplots(1, 3, figsize=(15, 3.6))
    ax[0].plot(g, [x["score_best"] for x in gens], label="best candidate")
    ax[0].plot(g, [x["score_median"] for x in gens], label="median candidate")
    ax[0].set(xlabel="generation", ylabel=f"score ({run['config']['cma']['objective']})", title="validation score")
    ax[0].legend(fontsize=8)
    ax[1].plot(g, [x["sigma"] for x in gens])
    ax[1].set(xlabel="generation", ylabel="σ [action units]", title="CMA-ES step size")
    knobs = run["knobs"]
    ax[2].bar(knobs, [run["best_action"][k] for k in knobs], color="tab:orange")
    ax[2].set(ylim=(-1.05, 1.05), title="final mean action")
    ax[2].tick_params(axis="x", rotation=60)
    fig.suptitle(f"Constant-action search, task '{run['task']}', {run['timesteps']} of {run['budget_steps']} policy "
                 f"steps, seed {run['seed']} (validation seeds from {run['validation_first_seed']})", y=1.03)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
