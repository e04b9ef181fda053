"""``quad-train``: the command line of :func:`training.train.train` (one run, several seeds, the vector-env bench).

``quad-train --help`` explains every option.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from quad_env.envs.vector import check_spin_s
from quad_env.outputs import write_json_atomic
from training.constant_search import CMA_DEFAULTS, check_settings, search_constant
from training.evaluate import evaluate
from training.grouped_vec_env import check_envs_per_worker
from training.hyperparams import apply_hyperparams, parse_hyperparams
from training.named_action import LOG_STD_BOUNDS, named_action_vector, parse_named_action
from training.recipe import Recipe, as_defaults, load_recipe, recipe_names
from training.seeds import parse_seeds, run_seeds, seed_dir
from training.train import check_new_run_options, env_id_of, env_kwargs, load_config, train
from training.vec_bench import parse_layouts, run_bench


def build_parser() -> argparse.ArgumentParser:
    """The command line's parser (its options and help)."""
    p = argparse.ArgumentParser(
        prog="quad-train",
        description="Train a policy with stable-baselines3: a residual over the impedance + QP controller "
        "(--env residual: AnymalResidual-v0 over the static walk or, --gait trot, the trot) or from scratch "
        "(--env joint_pd: AnymalJointPD-v0, joint-position offsets under PD). Saves DIR/model.zip, DIR/vecnormalize.pkl, "
        "DIR/run.json (policy_steps_per_s, env_steps_per_s, metrics), checkpoints, evaluations, TensorBoard logs and "
        "DIR/learning_curve.png. run.json's time_split_s says where the training time went (the envs' own steps, "
        "waiting in lockstep for the slowest env, transport, the main process, the PPO update). With --seeds, one run "
        "per seed in DIR/seed_<s>/, as processes (--backend local) or Ray tasks (--backend ray; --ray-address joins a "
        "running cluster).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--recipe", default=None, metavar="NAME",
                   help=f"run a shipped recipe (training/recipes/NAME.json: env, task, knobs, PPO settings, steps, "
                        f"seeds), then its evaluations on held-out seeds (OUT/<folder>/policy_eval.json); an option "
                        f"given beside it replaces the recipe's (e.g. --timesteps 4096 for a smoke run). Recipes: "
                        f"{', '.join(recipe_names())}")
    p.add_argument("--train-only", action="store_true", help="with --recipe: train, skip the recipe's evaluations")
    p.add_argument("--eval-episodes", type=int, default=None, metavar="N",
                   help="with --recipe: N episodes in each of the recipe's evaluations instead of its own (smoke runs)")
    p.add_argument("--task", default="mixed", help="task of quad_env.envs.tasks (flat, payload, friction, push, hard, slope, "
                   "terrain, mixed; velocity, velocity_hard, velocity_extreme, terrain_velocity with --gait trot or --env "
                   "joint_pd)")
    p.add_argument("--env", default="residual", help="residual (AnymalResidual-v0) or joint_pd (AnymalJointPD-v0)")
    p.add_argument("--gait", default="walk", help="the residual's gait: walk or trot")
    p.add_argument("--velocity-reward", default="legged_gym", metavar="NAME",
                   help="reward of the velocity tasks (quad_env.envs.velocity_rewards): legged_gym (the default, the shipped "
                        "comparison), precise (plus a fine tracking kernel and a friction-cone penalty), or "
                        "legged_gym_positive / precise_positive (a step's total but the fall clipped at zero: "
                        "falling never pays)")
    p.add_argument("--walk-reward", default="default", choices=("default", "positive"),
                   help="reward of the residual walk's tasks (quad_env.envs.rewards): default (the shipped walk runs) or "
                        "positive (a step's total but the fall clipped at zero: falling never pays)")
    p.add_argument("--action-table", default=None, metavar="NAME",
                   help="what the residual's action means (quad_env/envs/residual_actions.py): the gait's own table (the "
                        "default; the shipped runs) or, for the trot, trot_wide (period 0.44-0.76 s, the load ramps "
                        "following a shorter period) or trot_wide_accel (trot_wide and a twelfth knob, command_accel: "
                        "the rate limits at which the reference follows a new command, 1 m/s^2 x 4^a) or "
                        "trot_references (18 knobs a constant cannot set per step: each leg's foothold offset +-0.08 m "
                        "in x and y, swing apex 0.1 +- 0.04 m and swing duration +-0.03 s, and the torso's height "
                        "+-0.05 m and pitch +-0.2 rad). Recorded in run.json env_kwargs")
    p.add_argument("--hold-knobs", default=None, metavar="NAME=V,...",
                   help="hold these knobs of the residual's action table at a fixed action value in [-1, 1] (e.g. "
                        "torso_dx=0,torso_dy=0 keeps the torso reference the analytic one); the policy acts on the "
                        "others only. Recorded in run.json env_kwargs held_knobs")
    p.add_argument("--friction-estimate", action="store_true",
                   help="residual env: once a loaded foot slides, tell the QP at most 0.9 x the floor's friction "
                        "coefficient measured from the feet's contact forces (controllers/wbc/friction_estimate.py); off "
                        "by default. Recorded in run.json env_kwargs friction_estimate")
    p.add_argument("--init-action", default=None, metavar="NAME=V,...",
                   help="warm start (PPO, residual env): the policy's initial mean action, knobs of the action table "
                        "(quad_env/envs/residual_actions.py) in [-1, 1], e.g. period=-1,swing_apex=-1,torso_stiffness=1; "
                        "the others start at zero. Recorded in run.json init_action")
    p.add_argument("--init-log-std", default=None, metavar="NAME=V,...",
                   help="PPO's initial log standard deviation of the named knobs (residual env; the others keep the "
                        "config's log_std_init), in [-5, 1], e.g. torso_dx=-3,torso_dy=-3 for a nearly still torso "
                        "offset. Recorded in run.json init_log_std")
    p.add_argument("--hyperparams", nargs="+", default=None, metavar="KEY=VALUE",
                   help="replace entries of the task's hyperparameter file (training/configs/<task>.json) for a new "
                        "run, dotted for nested ones, values as JSON, e.g. policy_kwargs.log_std_init=-2 "
                        "learning_rate=1e-4; recorded in run.json hyperparams and config")
    p.add_argument("--algo", default="ppo", choices=("ppo", "sac", "cma"),
                   help="ppo or sac (stable-baselines3), or cma: no policy, the best constant action of the residual's "
                        "action table (the held knobs held), found by CMA-ES on the validation seeds 30000+i with "
                        "--timesteps as the budget of policy steps (that of the PPO run it is compared with); "
                        "--hyperparams popsize=, sigma0=, episodes_per_candidate=, objective=return|success set the "
                        "search (training/constant_search.py), --init-action its initial mean, --jobs/--backend where "
                        "its episodes run. Writes DIR/run.json (best_action) and DIR/constant_search.png; "
                        "quad-policy-eval --constant-action DIR plays it")
    p.add_argument("--timesteps", type=int, default=100_000, help="total policy steps (50 Hz) per run (--algo cma: the "
                   "search's budget)")
    p.add_argument("--n-envs", type=int, default=2, help="parallel envs per run (SubprocVecEnv with spin-waiting workers when > 1)")
    p.add_argument("--envs-per-worker", type=int, default=1, metavar="K",
                   help="envs per worker process (must divide --n-envs): e.g. --n-envs 4 --envs-per-worker 2 steps 4 "
                        "envs in 2 processes, so that each lockstep round (one policy pass, one message per process) "
                        "serves more steps; the envs, and so the training, are the same (training/grouped_vec_env.py). "
                        "Recorded in run.json envs_per_worker")
    p.add_argument("--worker-spin-s", type=float, default=None, metavar="S",
                   help="how long each env worker polls for its next command before it sleeps [s]; on VMs whose idle "
                        "vCPUs sleep this keeps the workers fast (quad_env/envs/vector.py). Default: 0.05 while every env "
                        "of the runs at once has a CPU, else 0 (never spin)")
    p.add_argument("--out", type=Path, default=Path("results/train"), help="run folder (with --seeds: their parent)")
    p.add_argument("--resume", type=Path, default=None, help="continue the run in this folder from its last checkpoint "
                   "or its final model (a finished or shipped run) up to --timesteps; with --seeds, the folder holding "
                   "seed_<s>/")
    p.add_argument("--seed", type=int, default=0, help="seed of a single run")
    p.add_argument("--seeds", default=None, help="comma-separated seeds: one run per seed, DIR/seed_<s>/")
    p.add_argument("--backend", default="local", help="where --seeds runs go: local (processes) or ray (tasks)")
    p.add_argument("--ray-address", default=None, help="HOST:PORT of a running Ray cluster (default: start one here)")
    p.add_argument("--jobs", type=int, default=None, help="runs at a time (default: one per seed, at most the cores)")
    p.add_argument("--n-steps", type=int, default=None, help="override PPO's rollout length per env (smoke runs)")
    p.add_argument("--checkpoint-every", type=int, default=None, help="override the config's checkpoint interval [steps]")
    p.add_argument("--eval-every", type=int, default=None, help="override the config's evaluation interval [steps]")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--bench-vec-envs", default=None, metavar="PxK,...",
                   help="train nothing: time the run's env (--env, --gait, --task and the env keywords) as vector envs "
                        "of P worker processes holding K envs each (e.g. 2x1,2x2,2x4; 1x1 is one env in this process) "
                        "against one env alone, in alternating chunks, at zero action and at PPO's initial noise; "
                        "prints the ratios and writes OUT/vec_bench.json (training/vec_bench.py)")
    p.add_argument("--bench-seconds", type=float, default=2.0, metavar="S", help="--bench-vec-envs: seconds a chunk")
    p.add_argument("--bench-repeats", type=int, default=3, metavar="N", help="--bench-vec-envs: alternating rounds")
    return p


RECIPE_OPTIONS_EXCLUDED = {"help", "recipe", "train_only", "eval_episodes"}


def recipe_options(parser: argparse.ArgumentParser) -> set[str]:
    """The options a recipe's ``train`` block may set: every quad-train option but those about the recipe itself
    (``--recipe``, ``--train-only``, ``--eval-episodes``) and ``--help``."""
    return {a.dest for a in parser._actions} - RECIPE_OPTIONS_EXCLUDED


def _with_recipe(parser: argparse.ArgumentParser, argv: list[str] | None) -> tuple[argparse.Namespace, Recipe | None]:
    """The parsed command line; with ``--recipe NAME`` the recipe's train options become the defaults, so that an
    option given on the command line replaces the recipe's."""
    args = parser.parse_args(argv)
    if args.recipe is None:
        for flag, value in (("--train-only", args.train_only), ("--eval-episodes", args.eval_episodes)):
            if value not in (None, False):
                raise ValueError(f"{flag} applies to --recipe")
        return args, None
    if args.eval_episodes is not None and args.eval_episodes < 1:
        raise ValueError(f"--eval-episodes must be an integer >= 1, got {args.eval_episodes}")
    recipe = load_recipe(args.recipe, recipe_options(parser))
    parser.set_defaults(**as_defaults(recipe))
    return parser.parse_args(argv), recipe


def _evaluate_recipe(recipe: Recipe, args: argparse.Namespace, dirs: list[Path],
                     searches: dict[int, Path] | None = None) -> None:
    """The recipe's evaluations (:func:`training.evaluate.evaluate`), each into ``OUT/<folder>/``, with the recipe's
    episodes, first seed and constant action: of the runs just trained (``dirs``) or, for a constant search
    (``searches``: its folder per search seed), of the ``versus`` recipe's runs beside each search's best constant
    (``OUT/<folder>/seed_<s>/`` when there are several)."""
    for e in recipe.evaluations:
        episodes = args.eval_episodes or e.episodes
        if searches is None:
            units = [(args.out / e.folder, dirs, e.constant_action)]
        else:
            runs = versus_runs(e.versus, args.out)
            units = [(args.out / e.folder / (f"seed_{s}" if len(searches) > 1 else ""), runs, folder)
                     for s, folder in searches.items()]
        for out, policies, constant in units:
            result = evaluate(policies, args.task, episodes, out, progress=not args.no_progress, jobs=args.jobs or 1,
                              constant_action=constant, first_seed=e.first_seed)
            line = (f"{out}/policy_eval.json: {episodes} episodes from seed {e.first_seed}; success "
                    f"{result['policy']['success_rate']:.2f} (runs pooled), zero action "
                    f"{result['baseline']['success_rate']:.2f}")
            if searches is not None:
                line += f", best constant {result['constant_action']['success_rate']:.2f}"
            print(line)


def run_options(args: argparse.Namespace) -> dict[str, Any]:
    """The run's options parsed and checked (``ValueError`` naming a bad env, gait, reward, table, knob or
    hyperparameter): ``held_knobs``, ``env_kwargs`` (``gym.make``'s, as ``run.json`` records them), ``init_action``,
    ``init_log_std``, ``hyperparams`` (None where not given) and ``config``, the PPO/SAC settings the run trains with
    (the task's file with the hyperparameters applied)."""
    held_knobs = None
    if args.hold_knobs is not None:
        held_knobs = parse_named_action(args.hold_knobs, args.gait, "--hold-knobs", table=args.action_table)
    kwargs = env_kwargs(args.env, args.gait, args.velocity_reward, args.action_table, held_knobs,
                        args.friction_estimate, args.walk_reward)  # a bad env, gait, reward, table or knob fails here
    init_action = None
    if args.init_action is not None:
        init_action = parse_named_action(args.init_action, args.gait, table=args.action_table)
        named_action_vector(init_action, args.gait, held_knobs, table=args.action_table)  # a held knob fails here
    init_log_std = None
    if args.init_log_std is not None:
        init_log_std = parse_named_action(args.init_log_std, args.gait, "--init-log-std", LOG_STD_BOUNDS,
                                          args.action_table)
        named_action_vector(init_log_std, args.gait, held_knobs, "--init-log-std", args.action_table)
    hyperparams = None
    config = load_config(args.task, args.env)
    if args.algo == "cma":  # the search's settings: its defaults, then --hyperparams
        config = {"cma": dict(CMA_DEFAULTS)}
    if args.hyperparams is not None:
        hyperparams = parse_hyperparams(args.hyperparams)
        config = apply_hyperparams(config, args.algo, hyperparams)  # a bad key fails here
    if args.algo == "cma":
        config = {"cma": check_settings(config["cma"])}
    return {"held_knobs": held_knobs, "env_kwargs": kwargs, "init_action": init_action, "init_log_std": init_log_std,
            "hyperparams": hyperparams, "config": config}


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args, recipe = _with_recipe(parser, argv)
        o = run_options(args)
        held_knobs, kwargs, init_action, init_log_std, hyperparams = (
            o["held_knobs"], o["env_kwargs"], o["init_action"], o["init_log_std"], o["hyperparams"])
        check_new_run_options(init_action, hyperparams, args.algo, args.env, args.resume, init_log_std)
        if args.backend not in ("local", "ray"):
            raise ValueError(f"unknown backend {args.backend!r}; expected 'local' or 'ray'")

        if args.n_envs < 1:
            raise ValueError(f"--n-envs must be >= 1, got {args.n_envs}")
        check_envs_per_worker(args.n_envs, args.envs_per_worker)
        if args.worker_spin_s is not None:
            check_spin_s(args.worker_spin_s, "--worker-spin-s")
        if args.algo == "cma":
            _search_constants(args, o, recipe)
            return 0
        if args.bench_vec_envs is not None:
            layouts = parse_layouts(args.bench_vec_envs)
            log_std = load_config(args.task, args.env)[args.algo].get("policy_kwargs", {}).get("log_std_init", 0.0)
            run_bench(args.out, task=args.task, env=args.env, kwargs=kwargs, layouts=layouts,
                      action_std=float(np.exp(log_std)), seconds=args.bench_seconds,
                      repeats=args.bench_repeats)
            return 0
        if args.seeds is not None:
            seeds = parse_seeds(args.seeds)
            if args.resume is not None:
                missing = [str(seed_dir(args.resume, s)) for s in seeds if not seed_dir(args.resume, s).is_dir()]
                if missing:
                    raise ValueError(f"--resume {args.resume} with --seeds continues each seed's folder; missing: "
                                     f"{', '.join(missing)}")
            dirs = run_seeds(seeds, args.out, args.backend, args.jobs, args.ray_address,
                             progress=not args.no_progress, task=args.task, algo=args.algo, timesteps=args.timesteps, n_envs=args.n_envs,
                             checkpoint_every=args.checkpoint_every, eval_every=args.eval_every, env=args.env,
                             gait=args.gait, n_steps=args.n_steps, resume=args.resume,
                             worker_spin_s=args.worker_spin_s, velocity_reward=args.velocity_reward,
                             init_action=init_action, hyperparams=hyperparams, action_table=args.action_table,
                             init_log_std=init_log_std, held_knobs=held_knobs,
                             friction_estimate=args.friction_estimate, envs_per_worker=args.envs_per_worker,
                             walk_reward=args.walk_reward)
            for d in dirs:
                run = json.loads((d / "run.json").read_text())
                print(f"{d}: {run['timesteps']} steps, {run['policy_steps_per_s']:.0f} policy steps/s "
                      f"(env alone {run['env_steps_per_s']:.0f}/s)")
            if recipe is not None:
                _record_recipe(recipe, args)
                if not args.train_only:
                    _evaluate_recipe(recipe, args, dirs)
            return 0
        if args.ray_address is not None or args.backend != "local":
            raise ValueError("--backend and --ray-address apply to --seeds")
        if recipe is not None:
            raise ValueError(f"recipe {recipe.name!r} has no seeds: give --seeds")
        train(args.task, args.algo, args.timesteps, args.n_envs, args.out, args.resume, args.seed,
              not args.no_progress, args.checkpoint_every, args.eval_every, args.env, args.gait, args.n_steps,
              args.worker_spin_s, args.velocity_reward, init_action, hyperparams, args.action_table, init_log_std,
              held_knobs, args.friction_estimate, envs_per_worker=args.envs_per_worker, walk_reward=args.walk_reward)
    except ValueError as exc:
        print(f"quad-train: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}/model.zip and vecnormalize.pkl")
    return 0


def _search_constants(args: argparse.Namespace, o: dict[str, Any], recipe: Recipe | None) -> None:
    """``--algo cma``: one constant search per seed (``DIR/seed_<s>/`` with ``--seeds``, else ``DIR``), one after
    another, each running its episodes on ``--jobs`` processes or Ray tasks (:mod:`training.constant_search`)."""
    if args.env != "residual":
        raise ValueError(f"--algo cma searches a constant action of the residual's table; --env {args.env} has none")
    for flag, given in (("--resume", args.resume), ("--bench-vec-envs", args.bench_vec_envs)):
        if given is not None:
            raise ValueError(f"{flag} does not apply to --algo cma (a search, not a policy)")
    seeds = parse_seeds(args.seeds) if args.seeds is not None else [args.seed]
    if recipe is not None and args.seeds is None:
        raise ValueError(f"recipe {recipe.name!r} has no seeds: give --seeds")
    jobs = args.jobs or 1
    outs = []
    for s in seeds:
        out = seed_dir(args.out, s) if args.seeds is not None else args.out
        outs.append(out)
        run = search_constant(env_id_of(args.env), o["env_kwargs"], args.task, args.gait, args.action_table,
                              o["held_knobs"], args.timesteps, s, out, o["config"]["cma"], o["init_action"], jobs,
                              args.backend, args.ray_address, progress=not args.no_progress)
        action = ",".join(f"{k}={v:.3f}" for k, v in run["best_action"].items())
        print(f"{out}: {run['timesteps']} of {run['budget_steps']} policy steps, {len(run['generations'])} "
              f"generations, {run['policy_steps_per_s']:.0f} policy steps/s; best constant {action}")
    if recipe is not None:
        _record_recipe(recipe, args)
        if not args.train_only:
            _evaluate_recipe(recipe, args, [], dict(zip(seeds, outs, strict=True)))


def versus_runs(name: str, out: Path) -> list[Path]:
    """The trained runs of recipe ``name`` that a constant search in ``out`` is played beside: the seed folders of
    ``out/../name/`` (``make learning`` puts every recipe in one parent), else those of the recipe's shipped folder;
    ``ValueError`` when neither has a trained run."""
    recipe = load_recipe(name)
    for parent in (out.parent / name, recipe.shipped_path):
        if parent is not None:
            dirs = [seed_dir(parent, int(s)) for s in recipe.train.get("seeds", [])]
            if dirs and all((d / "model.zip").is_file() for d in dirs):
                return [_relative(d) for d in dirs]
    raise ValueError(f"no trained runs of recipe {name!r} in {out.parent / name} or its shipped folder "
                     f"({recipe.shipped}); train them first (make learning RECIPE={name})")


def _relative(path: Path) -> Path:
    """``path`` relative to the working directory where it lies below it (so that a shipped evaluation names its
    runs as ``docs/results/...``), else as it is."""
    try:
        return path.resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        return path


def _record_recipe(recipe: Recipe, args: argparse.Namespace) -> None:
    """``OUT/recipe.json``: the recipe's name and every quad-train option the runs were made with (the recipe's and
    those given beside it)."""
    used = {k: (str(v) if isinstance(v, Path) else v) for k, v in sorted(vars(args).items())}
    write_json_atomic(args.out / "recipe.json", {"recipe": recipe.name, "options": used}, indent=2)


if __name__ == "__main__":
    raise SystemExit(main())
