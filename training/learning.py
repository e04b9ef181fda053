"""``quad-eval --experiment learning --runs DIR...``: the controller as a prior against RL from scratch.

Each run folder is a ``quad-train`` run (``run.json``, Monitor logs). Runs are grouped into methods by their env
(the residual trot, the joint-PD policy from scratch). For every run, the training episodes that ended in the last
``WINDOW_STEPS`` policy steps before each point of a grid give a success rate (no fall, mean velocity error below
``SUCCESS_VELOCITY_ERROR_MPS``, the evaluation's rule) and a mean velocity error; the wall-clock time at each point is
the run's own. Methods are shown as the mean over their seeds with the min-max spread, against policy steps and
against wall-clock time, beside the zero-action trot's success rate on the held-out seeds (the analytic controller,
run here). ``learning.json`` holds the curves and, per method, the policy steps and wall time at which the seed mean
first reaches the baseline's success rate (None: not within the budget). A run folder's ``policy_eval.json``, when
there, joins the table.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import matplotlib
import matplotlib.pyplot as plt
import numpy as np

import quad_env  # noqa: F401  (registers the envs)
from controllers.gaits.registry import DEFAULT_GAIT
from quad_env.envs.joint_pd_env import BASELINE_GAIT
from quad_env.envs.tasks import task_by_name
from quad_env.envs.velocity_rewards import DEFAULT_REWARD, SUCCESS_VELOCITY_ERROR_MPS
from quad_env.outputs import write_json_atomic
from training.curve import read_monitor
from training.evaluate import HELD_OUT_SEED, episode_result, summary

WINDOW_STEPS = 20_000
GRID_STEPS = 10_000
BASELINE_EPISODES = 20


def method_of(run: dict[str, Any]) -> str:
    """A run's method label (with its velocity reward when not the default legged_gym one, and a warm start)."""

    kwargs = run.get("env_kwargs", {})
    reward = kwargs.get("velocity_reward", DEFAULT_REWARD)
    suffix = ("" if reward == DEFAULT_REWARD else f", {reward} reward") + (", warm start" if run.get("init_action") else "")
    suffix += f", {kwargs['action_table']} table" if kwargs.get("action_table") else ""
    suffix += ", per-knob noise" if run.get("init_log_std") else ""
    suffix += f", {len(kwargs['held_knobs'])} knobs held" if kwargs.get("held_knobs") else ""
    suffix += ", friction estimate" if kwargs.get("friction_estimate") else ""
    suffix += "".join(f", {k}={v}" for k, v in sorted(run.get("hyperparams", {}).items()))
    if run.get("env_id", "").endswith("AnymalJointPD-v0"):
        return "joint PD, from scratch" + suffix
    return f"residual {kwargs.get('gait', DEFAULT_GAIT)}" + suffix


def run_curve(run_dir: Path, grid: np.ndarray) -> dict[str, Any]:
    """Success rate, mean velocity error and wall time of one run at the grid's policy steps."""

    ep = read_monitor(run_dir)
    step, wall, fell, err = ep["step"], ep["wall_s"], ep["fell"].astype(bool), ep["velocity_error"]
    success = ~fell & (err < SUCCESS_VELOCITY_ERROR_MPS)
    rate, error, time = [], [], []
    for g in grid:
        window = (step > g - WINDOW_STEPS) & (step <= g)
        rate.append(float(success[window].mean()) if window.any() else None)
        e = err[window]
        error.append(float(np.nanmean(e)) if np.isfinite(e).any() else None)
        time.append(float(np.interp(g, step, wall)) if step.size else None)
    return {"success_rate": rate, "velocity_error_mps": error, "wall_s": time, "episodes": int(step.size),
            "last_step": float(step[-1]) if step.size else 0.0}


def _band(curves: list[list[float | None]]) -> tuple[list, list, list]:
    a = np.array([[np.nan if v is None else v for v in c] for c in curves], dtype=float)
    with np.errstate(all="ignore"):
        ok = np.isfinite(a).all(axis=0)
        mean = np.where(ok, a.mean(axis=0), np.nan)
        return ([None if not np.isfinite(v) else float(v) for v in mean],
                [None if not o else float(v) for v, o in zip(a.min(axis=0), ok, strict=True)],
                [None if not o else float(v) for v, o in zip(a.max(axis=0), ok, strict=True)])


def baseline(task: str, episodes: int, gait: str = BASELINE_GAIT) -> dict[str, Any]:
    """The zero-action controller (``AnymalResidual-v0(gait=...)``) on the held-out seeds of the evaluation."""


    env = gym.make("quad_env/AnymalResidual-v0", task=task, **({"gait": gait} if gait != DEFAULT_GAIT else {}))
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    eps = [episode_result(env, lambda obs: zero, HELD_OUT_SEED + i, task_by_name(task).velocity) for i in range(episodes)]
    env.close()
    return summary(eps)


def run(run_dirs: list[Path], out: Path, baseline_episodes: int = BASELINE_EPISODES) -> dict[str, Any]:
    """Write ``out/learning.json`` and ``out/learning.png``; returns the JSON content."""
    if not run_dirs:
        raise ValueError("--experiment learning needs --runs DIR [DIR ...] (quad-train run folders)")
    runs = []
    for d in map(Path, run_dirs):
        if not (d / "run.json").is_file():
            raise ValueError(f"{d / 'run.json'} is missing: --runs takes quad-train run folders")
        runs.append((d, json.loads((d / "run.json").read_text())))
    tasks = {r["task"] for _, r in runs}
    if len(tasks) > 1:
        raise ValueError(f"--runs mixes tasks {sorted(tasks)}; compare runs of one task")
    task = tasks.pop()
    budget = max(r["timesteps"] for _, r in runs)
    grid = np.arange(GRID_STEPS, budget + 1, GRID_STEPS, dtype=float)
    base = baseline(task, baseline_episodes)
    methods: dict[str, Any] = {}
    for d, r in runs:
        m = methods.setdefault(method_of(r), {"runs": [], "curves": []})
        m["runs"].append({"dir": str(d), "seed": r.get("seed"), "timesteps": r["timesteps"],
                          "policy_steps_per_s": r.get("policy_steps_per_s"), "env_steps_per_s": r.get("env_steps_per_s"),
                          "wall_s": r.get("wall_s"),
                          "policy_eval": _eval_row(d / "policy_eval.json")})
        m["curves"].append(run_curve(d, grid))
    target = base["success_rate"]
    for m in methods.values():
        curves = m.pop("curves")
        for key in ("success_rate", "velocity_error_mps", "wall_s"):
            m[f"{key}_mean"], m[f"{key}_min"], m[f"{key}_max"] = _band([c[key] for c in curves])
        reach = [i for i, v in enumerate(m["success_rate_mean"]) if v is not None and v >= target]
        m["steps_to_baseline_success"] = float(grid[reach[0]]) if reach else None
        m["wall_s_to_baseline_success"] = m["wall_s_mean"][reach[0]] if reach else None
        m["per_seed"] = curves
    result = {"task": task, "grid_steps": grid.tolist(), "window_steps": WINDOW_STEPS, "budget_steps": budget,
              "baseline": {"controller": "AnymalResidual-v0(gait='trot') at zero action", **base},
              "methods": methods}
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "learning.json", result, indent=2)
    _plot(result, out)
    return result


def _eval_row(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    e = json.loads(path.read_text())
    keys = ("success_rate", "mean_velocity_error_mps", "falls", "episodes", "friction_cone_violation_ticks_per_episode",
            "torque_saturation_ticks_per_episode")
    return {"policy": {k: e["policy"][k] for k in keys}, "baseline": {k: e["baseline"][k] for k in keys}}


def _plot(result: dict[str, Any], out: Path) -> None:

    matplotlib.use("Agg")

    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    grid = np.array(result["grid_steps"])
    for (label, m), color in zip(result["methods"].items(), ("tab:blue", "tab:orange", "tab:green", "tab:red"),
                                 strict=False):
        wall = np.array([np.nan if v is None else v for v in m["wall_s_mean"]]) / 60.0
        for row, key, ylabel in ((0, "success_rate", "success rate (training episodes)"),
                                 (1, "velocity_error_mps", "mean velocity error [m/s]")):
            mean = np.array([np.nan if v is None else v for v in m[f"{key}_mean"]])
            lo = np.array([np.nan if v is None else v for v in m[f"{key}_min"]])
            hi = np.array([np.nan if v is None else v for v in m[f"{key}_max"]])
            n = len(m["runs"])
            for col, x, xlabel in ((0, grid / 1e3, "policy steps [k]"), (1, wall, "wall-clock time [min]")):
                ax[row, col].plot(x, mean, color=color, label=f"{label} (mean of {n} seeds, min-max band)")
                ax[row, col].fill_between(x, lo, hi, color=color, alpha=0.2)
                ax[row, col].set(xlabel=xlabel, ylabel=ylabel)
    b = result["baseline"]
    for col in (0, 1):
        ax[0, col].axhline(b["success_rate"], color="k", ls="--", label="zero-action trot (held-out seeds)")
        ax[1, col].axhline(b["mean_velocity_error_mps"], color="k", ls="--")
        ax[0, col].set_ylim(-0.02, 1.02)
    ax[0, 0].legend(fontsize=7)
    fig.suptitle(f"Learning on '{result['task']}': the controller as a prior vs from scratch")
    fig.tight_layout()
    fig.savefig(out / "learning.png", dpi=110)
    plt.close(fig)
