"""Evaluate a residual policy against the analytic controller (zero action) on the same held-out seeds."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

HELD_OUT_SEED = 20_000
"""Evaluation seeds are ``20_000 + i``: disjoint from training (``seed + rank``) and EvalCallback seeds."""


def _episode(env, policy, seed: int) -> dict[str, Any]:
    obs, info = env.reset(seed=seed)
    command = info["command_mps"]
    data = env.unwrapped.data  # MuJoCo's data, as Gymnasium's MuJoCo envs expose it
    x0, t0 = float(data.qpos[0]), float(data.time)
    ret, slip, failures, fell = 0.0, 0.0, 0, False
    while True:
        action = policy(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        ret += reward
        slip += info["slip_distance_m"]
        failures += info["qp_failures"]
        if terminated or truncated:
            fell = bool(terminated)
            break
    progress = float(data.qpos[0]) - x0
    # Commanded distance: the command over the simulated time since the gait started walking.
    walked_s = max(0.0, float(data.time) - t0 - env.unwrapped.walk_start_s)
    return {"return": ret, "progress_m": progress, "fell": fell, "slip_distance_m": slip, "qp_failures": failures,
            "success": (not fell) and progress >= 0.8 * command * walked_s}


def _summary(eps: list[dict[str, Any]]) -> dict[str, Any]:
    return {
        "success_rate": float(np.mean([e["success"] for e in eps])),
        "mean_return": float(np.mean([e["return"] for e in eps])),
        "mean_progress_m": float(np.mean([e["progress_m"] for e in eps])),
        "falls": int(sum(e["fell"] for e in eps)),
        "mean_slip_distance_m": float(np.mean([e["slip_distance_m"] for e in eps])),
        "qp_failures": int(sum(e["qp_failures"] for e in eps)),
        "episodes": len(eps),
    }


def evaluate(policy_dir: Path, task: str, episodes: int, out: Path, progress: bool = True) -> dict[str, Any]:
    """Write ``out/policy_eval.json`` and ``out/policy_eval.png`` (policy vs baseline, same seeds)."""
    import gymnasium as gym
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
    from tqdm import tqdm

    import quad_env  # noqa: F401

    run = json.loads((policy_dir / "run.json").read_text()) if (policy_dir / "run.json").exists() else {"algo": "ppo"}
    cls = PPO if run.get("algo", "ppo") == "ppo" else SAC
    model = cls.load(str(policy_dir / "model.zip"), device="cpu")
    norm = VecNormalize.load(str(policy_dir / "vecnormalize.pkl"),
                             DummyVecEnv([lambda: gym.make("quad_env/AnymalResidual-v0", task=task)]))
    norm.training = False
    env = gym.make("quad_env/AnymalResidual-v0", task=task)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)

    def policy(obs):
        action, _ = model.predict(norm.normalize_obs(obs[None]), deterministic=True)
        return action[0].astype(np.float32)

    seeds = [HELD_OUT_SEED + i for i in range(episodes)]
    result: dict[str, Any] = {"task": task, "seeds": seeds}
    for name, pol in (("policy", policy), ("baseline", lambda obs: zero)):
        eps = [_episode(env, pol, s) for s in tqdm(seeds, desc=name, disable=not progress, leave=False)]
        result[name] = _summary(eps)
    n = episodes
    p1, p0 = result["policy"]["success_rate"], result["baseline"]["success_rate"]
    half = 1.96 * math.sqrt(p1 * (1 - p1) / n + p0 * (1 - p0) / n)
    result["success_rate_difference"] = p1 - p0
    result["success_rate_difference_ci95"] = [p1 - p0 - half, p1 - p0 + half]
    out.mkdir(parents=True, exist_ok=True)
    (out / "policy_eval.json").write_text(json.dumps(result, indent=2, sort_keys=True))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(11, 3.5))
    for axis, key, label in zip(ax, ("success_rate", "mean_progress_m", "mean_slip_distance_m"),
                                ("success rate", "progress [m]", "slip distance [m]"), strict=True):
        axis.bar(["policy", "baseline"], [result["policy"][key], result["baseline"][key]], color=["tab:blue", "tab:gray"])
        axis.set_title(label)
    fig.suptitle(f"Residual policy vs analytic controller, task '{task}', {n} held-out episodes")
    fig.savefig(out / "policy_eval.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return result
