"""``quad-train``: train a residual policy on ``AnymalResidual-v0`` with stable-baselines3.

Vectorised envs (``SubprocVecEnv`` for several, ``DummyVecEnv`` for one), ``VecNormalize`` saved with
the model, ``CheckpointCallback`` (a resumed run loses at most one checkpoint interval),
``EvalCallback`` on held-out seeds, TensorBoard logs. Hyperparameters: ``training/configs/<task>.json``.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Any

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
EVAL_SEED_OFFSET = 10_000
"""Evaluation episodes use seeds ``seed + 10_000 + i``: never seen in training."""


def load_config(task: str) -> dict[str, Any]:
    """Hyperparameters of ``task`` (``training/configs/<task>.json``)."""
    path = CONFIG_DIR / f"{task}.json"
    if not path.exists():
        raise ValueError(f"no hyperparameter file {path}; tasks with one: {sorted(p.stem for p in CONFIG_DIR.glob('*.json'))}")
    return json.loads(path.read_text())


def make_env_fn(task: str):
    def _make():
        import gymnasium as gym

        import quad_env  # noqa: F401

        return gym.make("quad_env/AnymalResidual-v0", task=task)

    return _make


def checkpoint_steps(path: Path) -> int:
    """The step count in a checkpoint's file name (``model_<steps>_steps.zip``)."""
    return int(re.search(r"_(\d+)_steps", path.name).group(1))


def _complete(model: Path, norm: Path) -> bool:
    """Both files of a checkpoint exist and read back whole (a run killed while saving leaves the model
    without its VecNormalize pickle, or either one cut short)."""
    import pickle
    import zipfile

    if not (norm.is_file() and zipfile.is_zipfile(model)):
        return False
    try:
        with zipfile.ZipFile(model) as z:
            if z.testzip() is not None:
                return False
        with norm.open("rb") as f:
            pickle.load(f)
    except Exception:  # noqa: BLE001 - any read error means an incomplete file
        return False
    return True


def latest_checkpoint(run_dir: Path) -> tuple[Path, Path] | None:
    """(model zip, VecNormalize pickle) of the newest complete checkpoint in ``run_dir/checkpoints``.

    An incomplete newer one (the run was killed while saving it) is skipped with a warning.
    """
    ckpts = sorted((run_dir / "checkpoints").glob("model_*_steps.zip"), key=checkpoint_steps)
    for model in reversed(ckpts):
        norm = run_dir / "checkpoints" / f"model_vecnormalize_{checkpoint_steps(model)}_steps.pkl"
        if _complete(model, norm):
            return model, norm
        print(f"quad-train: skipping the incomplete checkpoint {model.name} (its VecNormalize statistics are "
              "missing or a file is cut short)", file=sys.stderr)
    return None


def train(task: str, algo: str, timesteps: int, n_envs: int, out: Path, resume: Path | None = None,
          seed: int = 0, progress: bool = True, checkpoint_every: int | None = None, eval_every: int | None = None) -> Path:
    """Train and save ``out/model.zip`` and ``out/vecnormalize.pkl``; returns ``out``."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    if algo not in ("ppo", "sac"):
        raise ValueError(f"algo must be 'ppo' or 'sac', got {algo!r}")
    if timesteps <= 0 or n_envs <= 0:
        raise ValueError(f"timesteps and n_envs must be > 0, got {timesteps}, {n_envs}")
    cfg = load_config(task)
    if checkpoint_every is not None:
        cfg["checkpoint_every_steps"] = int(checkpoint_every)
    if eval_every is not None:
        cfg["eval_every_steps"] = int(eval_every)
    out.mkdir(parents=True, exist_ok=True)
    vec_cls = SubprocVecEnv if n_envs > 1 else DummyVecEnv
    checkpoint = latest_checkpoint(resume) if resume is not None else None
    if resume is not None and checkpoint is None:
        raise ValueError(f"--resume {resume}: no complete checkpoint under {resume / 'checkpoints'}")
    start_step = 0 if checkpoint is None else checkpoint_steps(checkpoint[0])
    # One Monitor folder per session (named by its start step), so a resumed run keeps the earlier log.
    venv = make_vec_env(make_env_fn(task), n_envs=n_envs, seed=seed, vec_env_cls=vec_cls,
                        monitor_dir=str(out / "monitor" / str(start_step)), monitor_kwargs={"info_keywords": ("fell",)})
    eval_env = make_vec_env(make_env_fn(task), n_envs=1, seed=seed + EVAL_SEED_OFFSET, vec_env_cls=DummyVecEnv)
    cls = PPO if algo == "ppo" else SAC
    if checkpoint is not None:
        model_path, norm_path = checkpoint
        venv = VecNormalize.load(str(norm_path), venv)
        model = cls.load(str(model_path), env=venv, tensorboard_log=str(out / "tb"))
        done = model.num_timesteps
        print(f"resuming from {model_path.name} at {done} steps", file=sys.stderr)
    else:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0, gamma=cfg[algo]["gamma"])
        model = cls("MlpPolicy", venv, seed=seed, verbose=0, tensorboard_log=str(out / "tb"), **cfg[algo])
        done = 0
    eval_env = VecNormalize(eval_env, training=False, norm_reward=False)
    every = max(1, cfg["checkpoint_every_steps"] // n_envs)
    callbacks = CallbackList([
        CheckpointCallback(save_freq=every, save_path=str(out / "checkpoints"), name_prefix="model",
                           save_vecnormalize=True),
        EvalCallback(eval_env, n_eval_episodes=cfg["eval_episodes"], eval_freq=max(1, cfg["eval_every_steps"] // n_envs),
                     best_model_save_path=str(out / "best"), log_path=str(out / "eval"), deterministic=True),
    ])
    try:
        import rich  # noqa: F401  (SB3's progress bar needs rich and tqdm)

        bar = progress
    except ImportError:
        bar = False
    model.learn(total_timesteps=max(0, timesteps - done), callback=callbacks, progress_bar=bar,
                reset_num_timesteps=checkpoint is None, tb_log_name=f"{algo}_{task}")
    model.save(str(out / "model.zip"))
    venv.save(str(out / "vecnormalize.pkl"))
    (out / "run.json").write_text(json.dumps({"task": task, "algo": algo, "timesteps": int(model.num_timesteps),
                                              "n_envs": n_envs, "seed": seed, "config": cfg}, indent=2))
    venv.close()
    eval_env.close()
    from training.curve import learning_curve

    learning_curve(out)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="quad-train",
        description="Train a residual policy over the impedance + QP controller (AnymalResidual-v0) with "
        "stable-baselines3. Saves DIR/model.zip, DIR/vecnormalize.pkl, checkpoints, evaluations, TensorBoard logs and "
        "DIR/learning_curve.png (episode return and fall rate over training).",
    )
    p.add_argument("--task", default="mixed", help="task of quad_env.tasks (flat, payload, friction, push, hard, slope, mixed)")
    p.add_argument("--algo", default="ppo", choices=("ppo", "sac"))
    p.add_argument("--timesteps", type=int, default=100_000, help="total policy steps (50 Hz)")
    p.add_argument("--n-envs", type=int, default=2, help="parallel envs (SubprocVecEnv when > 1)")
    p.add_argument("--out", type=Path, default=Path("results/train"), help="run folder")
    p.add_argument("--resume", type=Path, default=None, help="continue the run in this folder from its last checkpoint")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--checkpoint-every", type=int, default=None, help="override the config's checkpoint interval [steps]")
    p.add_argument("--eval-every", type=int, default=None, help="override the config's evaluation interval [steps]")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    try:
        train(args.task, args.algo, args.timesteps, args.n_envs, args.out, args.resume, args.seed,
              not args.no_progress, args.checkpoint_every, args.eval_every)
    except ValueError as exc:
        print(f"quad-train: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}/model.zip and vecnormalize.pkl")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
