"""A trained policy of a ``quad-train`` run folder as a plain function: observation → deterministic action.

The folder's ``model.zip`` (stable-baselines3 PPO or SAC) and ``vecnormalize.pkl`` (the observation normalisation
the policy was trained with, unpickled without its vector env). **Both files are unpickled: load only folders you
trust** (a pickle can run any code). Needs the ``train`` extra (stable-baselines3, torch),
imported here lazily; the training package and the envelope's policy rows both load policies this way.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable
from pathlib import Path

import numpy as np


def require_policy_files(run_dir: Path) -> None:
    """``ValueError`` naming ``model.zip`` or ``vecnormalize.pkl`` when the run folder lacks it."""
    for name in ("model.zip", "vecnormalize.pkl"):
        if not (Path(run_dir) / name).is_file():
            raise ValueError(f"{Path(run_dir) / name} is missing: a quad-train run folder holds model.zip and "
                             "vecnormalize.pkl (the observation normalisation the policy was trained with)")


def load_policy(run_dir: Path, algo: str = "ppo") -> Callable[[np.ndarray], np.ndarray]:
    """The run's policy: the mean action (float32) for one observation of its env; ``ValueError`` naming a missing
    file or an unknown algorithm."""
    from stable_baselines3 import PPO, SAC

    run_dir = Path(run_dir)
    require_policy_files(run_dir)
    if algo not in ("ppo", "sac"):
        raise ValueError(f"algo must be 'ppo' or 'sac', got {algo!r}")
    try:
        model = (PPO if algo == "ppo" else SAC).load(str(run_dir / "model.zip"), device="cpu")
    except Exception as exc:  # a truncated or foreign zip: zipfile, pickle, torch and KeyError failures alike
        raise ValueError(f"{run_dir / 'model.zip'} is not a readable stable-baselines3 {algo.upper()} model "
                         f"({type(exc).__name__}: {exc})") from exc
    try:
        with (run_dir / "vecnormalize.pkl").open("rb") as f:
            norm = pickle.load(f)  # a VecNormalize without its env: its statistics and clipping
    except Exception as exc:  # EOFError, UnpicklingError, a module that does not exist here
        raise ValueError(f"{run_dir / 'vecnormalize.pkl'} is not a readable VecNormalize pickle "
                         f"({type(exc).__name__}: {exc})") from exc
    if not hasattr(norm, "normalize_obs"):
        raise ValueError(f"{run_dir / 'vecnormalize.pkl'} holds a {type(norm).__name__}, not a VecNormalize")
    norm.training = False
    shape = getattr(model.observation_space, "shape", None)
    stats = getattr(getattr(norm, "obs_rms", None), "mean", None)
    if shape is not None and stats is not None and np.shape(stats) != tuple(shape):
        raise ValueError(f"{run_dir / 'vecnormalize.pkl'} normalises observations of shape {np.shape(stats)}, but "
                         f"{run_dir / 'model.zip'}'s policy takes {tuple(shape)}: the two files are of different runs")

    def policy(obs: np.ndarray) -> np.ndarray:
        action, _ = model.predict(norm.normalize_obs(np.asarray(obs)[None]), deterministic=True)
        return action[0].astype(np.float32)

    return policy
