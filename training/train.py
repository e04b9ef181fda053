"""``quad-train``: train a policy with stable-baselines3: a residual over the analytic controller
(``--env residual``: ``AnymalResidual-v0``, ``--gait walk|trot``) or from scratch (``--env joint_pd``:
``AnymalJointPD-v0``). ``--seeds 0,1,2`` trains one run per seed (``DIR/seed_<s>/``) as processes or Ray tasks
(:mod:`training.seeds`).

Vectorised envs (``SubprocVecEnv`` for several, one env or ``--envs-per-worker`` envs to a process; ``DummyVecEnv`` for
one), ``VecNormalize`` saved with
the model, ``CheckpointCallback`` (a resumed run loses at most one checkpoint interval),
``EvalCallback`` on held-out seeds, TensorBoard logs. Hyperparameters: ``training/configs/<task>.json``.
"""

from __future__ import annotations

import functools
import json
import pickle
import re
import sys
import time
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import quad_env  # noqa: F401  (registers the envs)
from controllers.gaits.registry import DEFAULT_GAIT, gait_entry
from quad_env.envs.residual_actions import check_held_knobs, residual_gaits, table_of
from quad_env.envs.rewards import check_walk_reward
from quad_env.envs.tasks import task_by_name
from quad_env.envs.vector import check_spin_s, default_spin_s
from quad_env.envs.velocity_rewards import DEFAULT_REWARD, check_reward
from quad_env.outputs import write_json_atomic
from training.curve import learning_curve, monitor_sessions
from training.grouped_vec_env import GroupedSubprocVecEnv, worker_processes
from training.hyperparams import apply_hyperparams
from training.named_action import named_action_vector, set_initial_log_std, set_initial_mean
from training.timing import RolloutTimes, StepTimer, StepTimes, describe, own_vec_env_share, time_split
from training.vec_env import SpinningSubprocVecEnv

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
EVAL_SEED_OFFSET = 10_000
"""Evaluation episodes use seeds ``seed + 10_000 + i``: never seen in training."""


def load_config(task: str, env: str = "residual") -> dict[str, Any]:
    """Hyperparameters of ``task`` (``training/configs/<task>.json``); its ``env_overrides[env]`` entries replace the
    algorithms' keys of that name (the from-scratch policy explores with a wider initial noise)."""
    task_by_name(task)  # ValueError naming the tasks, before a path is built from the name
    path = CONFIG_DIR / f"{task}.json"
    if not path.exists():
        raise ValueError(f"no hyperparameter file {path}; tasks with one: {sorted(p.stem for p in CONFIG_DIR.glob('*.json'))}")
    cfg = json.loads(path.read_text())
    for algo, changes in cfg.pop("env_overrides", {}).get(env, {}).items():
        cfg[algo] = {**cfg[algo], **changes}
    return cfg


ENVS = {"residual": "quad_env/AnymalResidual-v0", "joint_pd": "quad_env/AnymalJointPD-v0"}
ENV_STEPS_MEASURED = 300
"""Zero-action steps of one env timed before training (``run.json`` ``env_steps_per_s``), and rounds of the run's vector
env (``vec_env_steps_per_s``)."""


def env_id_of(env: str) -> str:
    """The Gymnasium id of a training env name (:data:`ENVS`); ``ValueError`` naming an unknown one."""
    if env not in ENVS:
        raise ValueError(f"unknown env {env!r}; expected one of {sorted(ENVS)}")
    return ENVS[env]


def env_kwargs(env: str, gait: str, velocity_reward: str = "legged_gym", action_table: str | None = None,
               held_knobs: dict[str, float] | None = None, friction_estimate: bool = False,
               walk_reward: str = "default") -> dict[str, Any]:
    """``gym.make`` keywords of a training env (``ValueError`` for an unknown env, gait, velocity or walk reward,
    action table or held knob); the default rewards and table, no held knobs and no friction estimate are left out, so
    that the runs made before the choice existed keep their keywords."""
    env_id_of(env)
    if gait not in residual_gaits():
        raise ValueError(f"unknown gait {gait!r}; expected one of {residual_gaits()}")
    if env == "joint_pd" and gait != DEFAULT_GAIT:
        raise ValueError("--gait applies to --env residual only (the joint-PD policy has no gait under it)")
    check_reward(velocity_reward)
    if velocity_reward != DEFAULT_REWARD and env == "residual" and not gait_entry(gait).tracks_velocity_commands:
        raise ValueError(f"--velocity-reward applies to the velocity tasks: --gait {' or '.join(residual_gaits(True))}, "
                         "or --env joint_pd")
    kwargs: dict[str, Any] = {"gait": gait} if env == "residual" and gait != DEFAULT_GAIT else {}
    if velocity_reward != DEFAULT_REWARD:
        kwargs["velocity_reward"] = velocity_reward
    if action_table is not None:
        if env != "residual":
            raise ValueError("--action-table applies to --env residual (the joint-PD policy has no action table)")
        if table_of(gait, action_table).name != gait_entry(gait).action_table:
            kwargs["action_table"] = action_table
    if held_knobs:
        if env != "residual":
            raise ValueError("--hold-knobs applies to --env residual (the joint-PD policy has no knobs)")
        kwargs["held_knobs"] = check_held_knobs(held_knobs, gait, action_table)
    if check_walk_reward(walk_reward) != "default":
        if env != "residual" or gait_entry(gait).tracks_velocity_commands:
            raise ValueError("--walk-reward applies to --env residual with the walk (--gait walk); the trot and the "
                             "joint PD have --velocity-reward")
        kwargs["walk_reward"] = walk_reward
    if friction_estimate:
        if env != "residual":
            raise ValueError("--friction-estimate applies to --env residual (it caps the μ the controller's QP is told)")
        kwargs["friction_estimate"] = True
    return kwargs


def make_env_fn(task: str, env: str = "residual", kwargs: dict[str, Any] | None = None):
    """A function that makes one env ``env`` on ``task`` with the ``gym.make`` keywords ``kwargs`` (from
    :func:`env_kwargs`; None: the env's defaults)."""
    return functools.partial(make_env, env_id_of(env), task, dict(kwargs or {}))


def make_env(env_id: str, task: str, kwargs: dict[str, Any]) -> gym.Env:
    """``gym.make(env_id, task=task, **kwargs)``; a module-level function, so that a worker process that unpickles it
    imports this module and with it ``quad_env`` (which registers the envs)."""
    return gym.make(env_id, task=task, **kwargs)


def env_steps_per_s(task: str, env: str, kwargs: dict[str, Any] | None = None, steps: int = ENV_STEPS_MEASURED,
                    seed: int = 0) -> float:
    """Zero-action policy steps per second of one env of the run (``gym.make`` keywords ``kwargs``, resets included),
    wall clock."""


    e = make_env_fn(task, env, kwargs)()
    zero = np.zeros(e.action_space.shape, dtype=np.float32)
    e.reset(seed=seed)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = e.step(zero)
        if terminated or truncated:
            e.reset()
    rate = steps / (time.perf_counter() - t0)
    e.close()
    return rate


def vec_env_class(n_envs: int, envs_per_worker: int = 1, spin_s: float | None = None) -> tuple[type, dict | None]:
    """The vector env of a run of ``n_envs`` envs and its keywords: a ``DummyVecEnv`` for one env (stepped in the main
    process); else worker processes that poll for ``spin_s`` [s] before they block (None: their default), one env each
    (:class:`training.vec_env.SpinningSubprocVecEnv`) or ``envs_per_worker`` each
    (:class:`training.grouped_vec_env.GroupedSubprocVecEnv`). The envs step the same either way."""
    from stable_baselines3.common.vec_env import DummyVecEnv


    if worker_processes(n_envs, envs_per_worker) == 0:
        return DummyVecEnv, None
    if envs_per_worker == 1:
        return SpinningSubprocVecEnv, {"spin_s": spin_s}
    return GroupedSubprocVecEnv, {"envs_per_worker": envs_per_worker, "spin_s": spin_s}


def vec_env_steps_per_s(task: str, env: str, kwargs: dict[str, Any] | None, n_envs: int,
                        steps: int = ENV_STEPS_MEASURED, seed: int = 0, worker_spin_s: float | None = None,
                        envs_per_worker: int = 1) -> float:
    """Zero-action policy steps per second (all envs counted) of ``n_envs`` > 1 envs in the run's own kind of vector
    env (:func:`vec_env_class`: ``envs_per_worker`` to a worker process, workers spinning for ``worker_spin_s``;
    None: their default), built apart from the training's so that its episodes are untouched; ``steps`` rounds (every
    env steps ``steps`` times: on this VM a shorter yardstick swung 380-730 steps/s between runs of one setting),
    wall clock, resets included, after one warm-up step. (A one-env run's vector env is :func:`env_steps_per_s`'s
    env.)"""

    from stable_baselines3.common.env_util import make_vec_env

    cls, cls_kwargs = vec_env_class(n_envs, envs_per_worker, worker_spin_s)
    venv = make_vec_env(make_env_fn(task, env, kwargs), n_envs=n_envs, seed=seed,
                        vec_env_cls=cls, vec_env_kwargs=cls_kwargs)
    try:
        venv.reset()
        zero = np.zeros((n_envs, *venv.action_space.shape), dtype=np.float32)
        venv.step(zero)
        rounds = max(1, steps)
        t0 = time.perf_counter()
        for _ in range(rounds):
            venv.step(zero)  # finished envs reset themselves
        return rounds * n_envs / (time.perf_counter() - t0)
    finally:
        venv.close()


def checkpoint_steps(path: Path) -> int:
    """The step count in a checkpoint's file name (``model_<steps>_steps.zip``)."""
    return int(re.search(r"_(\d+)_steps", path.name).group(1))


def _complete(model: Path, norm: Path) -> bool:
    """Both files of a checkpoint exist and read back whole (a run killed while saving leaves the model
    without its VecNormalize pickle, or either one cut short)."""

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


def latest_checkpoint(run_dir: Path) -> tuple[Path, Path, int] | None:
    """(model zip, VecNormalize pickle, policy steps) of the newest complete checkpoint of ``run_dir``: the finished
    run's own ``model.zip`` + ``vecnormalize.pkl`` (its ``run.json`` gives the steps) or the newest one in
    ``run_dir/checkpoints``, whichever is further. A shipped run (no checkpoints folder) continues from its final model.

    An incomplete newer one (the run was killed while saving it) is skipped with a warning.
    """
    found: list[tuple[int, bool, Path, Path]] = []  # (steps, is a checkpoint: wins a tie, model, VecNormalize)
    final, final_norm, run_json = run_dir / "model.zip", run_dir / "vecnormalize.pkl", run_dir / "run.json"
    if run_json.is_file() and _complete(final, final_norm):
        found.append((int(json.loads(run_json.read_text())["timesteps"]), False, final, final_norm))
    ckpts = sorted((run_dir / "checkpoints").glob("model_*_steps.zip"), key=checkpoint_steps)
    for model in reversed(ckpts):
        norm = run_dir / "checkpoints" / f"model_vecnormalize_{checkpoint_steps(model)}_steps.pkl"
        if _complete(model, norm):
            found.append((checkpoint_steps(model), True, model, norm))
            break
        print(f"quad-train: skipping the incomplete checkpoint {model.name} (its VecNormalize statistics are "
              "missing or a file is cut short)", file=sys.stderr)
    if not found:
        return None
    steps, _, model, norm = max(found)
    return model, norm, steps


def earlier_sessions(run_dir: Path, start_step: int) -> tuple[list[dict[str, Any]], dict[str, list]]:
    """What a resumed run keeps of its earlier sessions: their timing (``run.json`` ``sessions``, or the finished
    run's own numbers) and the held-out evaluations before ``start_step`` (SB3's EvalCallback rewrites its log).
    A killed run never wrote ``run.json``: its timing comes from its Monitor logs and its evaluations from SB3's
    ``eval/evaluations.npz``."""
    run_json = run_dir / "run.json"
    if not run_json.is_file():


        kept: list[tuple[int, float]] = []
        npz = run_dir / "eval" / "evaluations.npz"
        if npz.is_file():
            with np.load(npz) as e:
                kept = [(int(s), float(np.mean(r))) for s, r in zip(e["timesteps"], e["results"], strict=True)
                        if s <= start_step]
        return monitor_sessions(run_dir, start_step), {"eval_step": [s for s, _ in kept],
                                                       "eval_mean_return": [r for _, r in kept]}
    run = json.loads(run_json.read_text())
    sessions = run.get("sessions") or [{
        "start_step": 0, "end_step": run["timesteps"], "wall_s": run["wall_s"],
        "learn_s": run["timesteps"] / run["policy_steps_per_s"] if run.get("policy_steps_per_s") else None}]
    sessions = [s for s in sessions if s["end_step"] <= start_step]
    steps, returns = run["metrics"].get("eval_step", []), run["metrics"].get("eval_mean_return", [])
    kept = [(s, r) for s, r in zip(steps, returns, strict=True) if s <= start_step]
    return sessions, {"eval_step": [s for s, _ in kept], "eval_mean_return": [r for _, r in kept]}


def check_new_run_options(init_action: dict[str, float] | None, hyperparams: dict[str, Any] | None, algo: str,
                          env: str, resume: Path | None, init_log_std: dict[str, float] | None = None) -> None:
    """``ValueError`` unless a warm start (PPO, or the constant search's initial mean) and a per-knob initial noise
    (PPO) go to a new run of the residual env and changed hyperparameters to a new run."""
    for flag, given, what, algos in (
            ("--init-action", init_action, "warm-starts PPO (or the cma search) on the residual env", ("ppo", "cma")),
            ("--init-log-std", init_log_std, "sets PPO's initial noise per knob of the residual env", ("ppo",))):
        if given and (algo not in algos or env != "residual"):
            raise ValueError(f"{flag} {what}, not {algo} on {env!r}")
        if given and resume is not None:
            raise ValueError(f"{flag} starts a new run; a resumed run continues from its checkpoint's policy")
    if hyperparams and resume is not None:
        raise ValueError("--hyperparams apply to a new run; a resumed run keeps its checkpoint's settings")


def train(task: str, algo: str, timesteps: int, n_envs: int, out: Path, resume: Path | None = None,
          seed: int = 0, progress: bool = True, checkpoint_every: int | None = None, eval_every: int | None = None,
          env: str = "residual", gait: str = "walk", n_steps: int | None = None,
          worker_spin_s: float | None = None, velocity_reward: str = "legged_gym",
          init_action: dict[str, float] | None = None, hyperparams: dict[str, Any] | None = None,
          action_table: str | None = None, init_log_std: dict[str, float] | None = None,
          held_knobs: dict[str, float] | None = None, friction_estimate: bool = False,
          envs_per_worker: int = 1, walk_reward: str = "default") -> Path:
    """Train and save ``out/model.zip``, ``out/vecnormalize.pkl`` and ``out/run.json``; returns ``out``.

    With ``n_envs`` > 1 the envs step in worker processes (:func:`vec_env_class`) that poll for ``worker_spin_s`` [s]
    before they block (None: :func:`quad_env.envs.vector.default_spin_s` of the processes; 0: SB3's own wait); the results
    do not depend on it. ``init_action`` ({knob: value}, :mod:`training.named_action`) starts a new PPO run of
    the residual env at that mean action instead of zero. ``action_table`` names what the residual's action means
    (:mod:`quad_env.envs.residual_actions`; None: the gait's own table). ``init_log_std`` ({knob: log std}) sets the new
    PPO policy's initial exploration noise of those knobs (the others keep the config's ``log_std_init``).
    ``held_knobs`` ({knob: action value}) holds those knobs of the residual's table fixed, so that the policy acts on
    the others only (the env's ``held_knobs=``; recorded in run.json env_kwargs). ``friction_estimate`` caps the μ
    the residual's QP is told by the floor's μ measured from sliding feet (the env's ``friction_estimate=``,
    :mod:`controllers.wbc.friction_estimate`; recorded in run.json env_kwargs). ``envs_per_worker`` > 1 puts that many of
    the ``n_envs`` envs in each worker process (:mod:`training.grouped_vec_env`: fewer, larger lockstep rounds; the
    envs and so the training are the same).
    ``hyperparams`` ({dotted key: value}, :mod:`training.hyperparams`) replace entries of the task's hyperparameter
    file for a new run."""

    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize, sync_envs_normalization


    if algo not in ("ppo", "sac"):
        raise ValueError(f"algo must be 'ppo' or 'sac', got {algo!r}")
    if timesteps <= 0 or n_envs <= 0:
        raise ValueError(f"timesteps and n_envs must be > 0, got {timesteps}, {n_envs}")
    workers = worker_processes(n_envs, envs_per_worker)  # ValueError unless envs_per_worker divides n_envs
    check_new_run_options(init_action, hyperparams, algo, env, resume, init_log_std)
    given_spin_s = None if worker_spin_s is None else check_spin_s(worker_spin_s, "worker_spin_s")
    spin_s = (default_spin_s(workers) if given_spin_s is None else given_spin_s) if workers else 0.0
    kwargs = env_kwargs(env, gait, velocity_reward, action_table, held_knobs, friction_estimate, walk_reward)
    cfg = load_config(task, env)
    earlier_run = json.loads((resume / "run.json").read_text()) if resume is not None and (resume / "run.json").is_file() else {}
    if earlier_run and earlier_run.get("env_kwargs", {}) != kwargs:
        raise ValueError(f"--resume {resume}: the run trained with env keywords {earlier_run.get('env_kwargs', {})}, "
                         f"this session's are {kwargs} (give the run's --gait, --velocity-reward, --walk-reward, --action-table, "
                         "--hold-knobs and --friction-estimate)")
    if hyperparams or earlier_run.get("hyperparams"):  # a resumed run's config: the one its first session trained with

        cfg = apply_hyperparams(cfg, algo, hyperparams or earlier_run["hyperparams"])
    torch.set_num_threads(1)  # one core per run; the same numbers whatever runs beside it (backends, seeds)
    # SB3 builds a torch Normal for every rollout step; checking its arguments each time costs 60-110 µs a step (~15 %
    # of SB3's main-process share). The check only raises on bad arguments: a run's weights are the same to the bit.
    torch.distributions.Distribution.set_default_validate_args(False)
    env_rate = env_steps_per_s(task, env, kwargs)
    vec_rate = env_rate if n_envs == 1 else vec_env_steps_per_s(task, env, kwargs, n_envs, worker_spin_s=spin_s,
                                                                envs_per_worker=envs_per_worker)
    wall0 = time.perf_counter()
    if n_steps is not None:  # PPO's rollout length per env (smoke runs of a few hundred steps)
        if not (isinstance(n_steps, int) and n_steps >= 2):
            raise ValueError(f"n_steps must be an integer >= 2, got {n_steps!r}")
        cfg["ppo"] = {**cfg["ppo"], "n_steps": n_steps, "batch_size": min(cfg["ppo"]["batch_size"], n_steps * n_envs)}
    if checkpoint_every is not None:
        cfg["checkpoint_every_steps"] = int(checkpoint_every)
    if eval_every is not None:
        cfg["eval_every_steps"] = int(eval_every)
    out.mkdir(parents=True, exist_ok=True)
    vec_cls, vec_kwargs = vec_env_class(n_envs, envs_per_worker, spin_s)
    checkpoint = latest_checkpoint(resume) if resume is not None else None
    if resume is not None and checkpoint is None:
        raise ValueError(f"--resume {resume}: no complete checkpoint under {resume / 'checkpoints'}")
    start_step = 0 if checkpoint is None else checkpoint[2]
    sessions, prior_evals = earlier_sessions(resume, start_step) if checkpoint is not None else ([], {})
    # One Monitor folder per session (named by its start step), so a resumed run keeps the earlier log.

    # StepTimer (in each env process) and StepTimes (here) measure where the session's time goes (run.json time_split_s).
    step_times = StepTimes(make_vec_env(make_env_fn(task, env, kwargs), n_envs=n_envs,
                                        seed=seed, vec_env_cls=vec_cls,
                                        vec_env_kwargs=vec_kwargs,
                                        monitor_dir=str(out / "monitor" / str(start_step)),
                                        monitor_kwargs={"info_keywords": ("fell", "mean_velocity_error_mps")},
                                        wrapper_class=StepTimer))
    venv = step_times
    # The held-out env gets a StepTimes too (never read): SB3's sync_envs_normalization walks the two wrapper stacks
    # level by level and refuses a held-out stack shorter than the training one.
    eval_env = StepTimes(make_vec_env(make_env_fn(task, env, kwargs), n_envs=1, seed=seed + EVAL_SEED_OFFSET,
                                      vec_env_cls=DummyVecEnv))
    cls = PPO if algo == "ppo" else SAC
    if checkpoint is not None:
        model_path, norm_path, _ = checkpoint
        venv = VecNormalize.load(str(norm_path), venv)
        model = cls.load(str(model_path), env=venv, tensorboard_log=str(out / "tb"))
        done = model.num_timesteps
        print(f"resuming from {model_path.name} at {done} steps", file=sys.stderr)
    else:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0, gamma=cfg[algo]["gamma"])
        model = cls("MlpPolicy", venv, seed=seed, verbose=0, tensorboard_log=str(out / "tb"), **cfg[algo])
        if init_action:

            set_initial_mean(model, named_action_vector(init_action, gait, held_knobs, table=action_table))
        if init_log_std:

            set_initial_log_std(model, init_log_std, gait, held_knobs, action_table)
        done = 0
    eval_env = VecNormalize(eval_env, training=False, norm_reward=False)
    eval_freq = max(1, cfg["eval_every_steps"] // n_envs)
    if checkpoint is not None and done % (eval_freq * n_envs) == 0 and done not in prior_evals.get("eval_step", []):
        # The checkpoint is an evaluation point whose evaluation the kill cut short (EvalCallback runs after the
        # checkpoint's save): evaluate it now, so the resumed run's curve has it (and a run killed in its final
        # evaluation still ends evaluated).
        sync_envs_normalization(venv, eval_env)
        mean_return, _ = evaluate_policy(model, eval_env, n_eval_episodes=cfg["eval_episodes"], deterministic=True)
        prior_evals = {"eval_step": [*prior_evals.get("eval_step", []), int(done)],
                       "eval_mean_return": [*prior_evals.get("eval_mean_return", []), float(mean_return)]}
        print(f"quad-train: evaluated the checkpoint at {done} steps (its evaluation was cut short)", file=sys.stderr)
    if prior_evals.get("eval_step"):
        write_json_atomic(out / "eval" / f"earlier_{start_step}.json", prior_evals)
    every = max(1, cfg["checkpoint_every_steps"] // n_envs)
    rollout_times = RolloutTimes()
    callbacks = CallbackList([
        rollout_times,
        CheckpointCallback(save_freq=every, save_path=str(out / "checkpoints"), name_prefix="model",
                           save_vecnormalize=True),
        EvalCallback(eval_env, n_eval_episodes=cfg["eval_episodes"], eval_freq=eval_freq,
                     best_model_save_path=str(out / "best"), log_path=str(out / "eval"), deterministic=True),
    ])
    try:
        import rich  # noqa: F401  (SB3's progress bar needs rich and tqdm)

        bar = progress
    except ImportError:
        bar = False
    learn0 = time.perf_counter()
    model.learn(total_timesteps=max(0, timesteps - done), callback=callbacks, progress_bar=bar,
                reset_num_timesteps=checkpoint is None, tb_log_name=f"{algo}_{task}")
    learn_s = time.perf_counter() - learn0
    split = time_split(learn_s, rollout_times.rollout_s, step_times)
    where = f"{n_envs} env{'s' if n_envs > 1 else ''}" + (f" in {workers} processes" if envs_per_worker > 1 else "")
    print(f"quad-train: where the time went ({where}): {describe(split)}", file=sys.stderr)
    model.save(str(out / "model.zip"))
    venv.save(str(out / "vecnormalize.pkl"))
    venv.close()
    eval_env.close()

    curve = learning_curve(out)
    sessions = [*sessions, {"start_step": done, "end_step": int(model.num_timesteps),
                            "wall_s": time.perf_counter() - wall0, "learn_s": learn_s}]
    learn_total = sum(s["learn_s"] for s in sessions) if all(s["learn_s"] for s in sessions) else None
    run = {"task": task, "algo": algo, "env": env, "env_id": ENVS[env], "env_kwargs": kwargs,
           "timesteps": int(model.num_timesteps), "n_envs": n_envs, "envs_per_worker": envs_per_worker,
           "worker_processes": workers, "worker_spin_s": spin_s, "seed": seed,
           "config": cfg,
           # Whole run (every session): policy steps over the time spent in model.learn.
           "policy_steps_per_s": int(model.num_timesteps) / learn_total if learn_total else None,
           "env_steps_per_s": env_rate,
           # This session's own kind of vector env (n_envs, zero action), and this session's training rate over it.
           "vec_env_steps_per_s": vec_rate,
           "policy_over_vec_env": ((int(model.num_timesteps) - done) / learn_s / vec_rate
                                   if learn_s > 0 and int(model.num_timesteps) > done else None),
           # The same ratio against the vector env as it ran in this session, stepping the actions PPO played
           # (exploring ones cost more than zero): its share of model.learn (training/timing.py).
           "policy_over_own_vec_env": own_vec_env_share(split),
           # This session's model.learn time in five measured parts (training/timing.py).
           "time_split_s": split,
           "wall_s": sum(s["wall_s"] for s in sessions),
           "metrics": {**run_metrics(curve), "policy_parameter_sum": policy_parameter_sum(model)}}
    if hyperparams:
        run["hyperparams"] = dict(hyperparams)
    if init_action:
        run["init_action"] = dict(init_action)
    if init_log_std:
        run["init_log_std"] = dict(init_log_std)
    # A resumed run keeps the warm start, the initial noise and the changed hyperparameters it began with.
    run.update({k: earlier_run[k] for k in ("hyperparams", "init_action", "init_log_std") if k in earlier_run})
    if len(sessions) > 1:  # a resumed run: each session's steps and times
        run["sessions"] = sessions
    write_json_atomic(out / "run.json", run, indent=2)
    return out


def policy_parameter_sum(model) -> float:
    """Σ|θ| over the trained policy's parameters: one number that differs when two runs trained differently."""
    return float(sum(p.detach().abs().sum().item() for p in model.policy.parameters()))


def run_metrics(curve: dict[str, Any]) -> dict[str, Any]:
    """The learning outcome of a run, free of timing (what two backends must agree on): episode count, final
    rolling return and fall rate, and the held-out evaluations' mean returns."""
    last = lambda key: curve[key][-1] if curve.get(key) else None  # noqa: E731
    return {"episodes": curve["episodes"], "final_train_return_rolling": last("train_return_rolling"),
            "final_train_fall_rate_rolling": last("train_fall_rate_rolling"),
            "eval_step": curve.get("eval_step", []), "eval_mean_return": curve.get("eval_mean_return", [])}
