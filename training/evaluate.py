"""Evaluate trained policies (one run, or several seeds of one method) against the analytic controller on the same
held-out seeds; pooled and per-seed figures with 95 % confidence intervals."""

from __future__ import annotations

import json
import math
import multiprocessing
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import gymnasium as gym
import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from tqdm import tqdm

import quad_env  # noqa: F401  (registers the envs)
from controllers.gaits.registry import DEFAULT_GAIT
from quad_env.envs.joint_pd_env import BASELINE_GAIT
from quad_env.envs.tasks import task_by_name
from quad_env.envs.velocity_rewards import DEFAULT_REWARD, STRIDE_S, SUCCESS_VELOCITY_ERROR_MPS, stride_velocity_error
from quad_env.eval.policy_io import load_policy, require_policy_files
from quad_env.outputs import check_output_folder, write_json_atomic
from quad_env.processes import die_with_parent, parent_args
from training.named_action import named_action_vector, parse_named_action
from training.paired import paired_comparison
from training.stats import mean_ci95

HELD_OUT_SEED = 20_000
"""Evaluation seeds are ``20_000 + i``: disjoint from training (``seed + rank``) and EvalCallback seeds."""

VALIDATION_SEED = 30_000
"""A second set, ``30_000 + i`` (``quad-eval --first-seed 30000``): for choosing a warm start or a constant action
without looking at the held-out episodes a result is reported on."""

FLOOR_MU_BINS = (0.35, 0.5)
"""Edges [-] of the floor friction bins of ``falls_by_floor_mu``: the trot told μ 0.5 holds down to μ ≈ 0.35
(docs/results/envelope.json), and above 0.5 the floor grips more than the QP assumes."""

BASELINE = {"env_id": "quad_env/AnymalResidual-v0", "zero_action": True}
"""The baseline is the residual env of the run's gait at zero action (the analytic controller); a from-scratch
joint-PD run is compared with the analytic trot (``gait="trot"``)."""


def episode_result(env, policy, seed: int, velocity_task: bool) -> dict[str, Any]:
    """One episode of ``env`` (seed ``seed``) under ``policy`` (observation → action): its return, progress, fall,
    velocity error, success (velocity tasks: no fall and a mean velocity error below
    :data:`~quad_env.envs.velocity_rewards.SUCCESS_VELOCITY_ERROR_MPS`; else no fall and 80 % of the commanded
    distance), slip, QP failures, saturation and friction-cone ticks, and the policy steps it took."""
    obs, info = env.reset(seed=seed)
    command = info.get("command_mps", 0.0)
    floor_mu = getattr(info.get("scenario"), "floor_mu", None)  # the world's friction, which the controller is not told
    data = env.unwrapped.data  # MuJoCo's data, as Gymnasium's MuJoCo envs expose it
    x0, t0 = float(data.qpos[0]), float(data.time)
    ret, slip, failures, fell, sat, cone = 0.0, 0.0, 0, False, 0, 0
    errors: list[np.ndarray] = []  # v_xy − v_cmd of the steps the episode's mean error counts
    steps = 0
    while True:
        action = policy(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        steps += 1
        if info.get("velocity_error_counted"):
            errors.append(info["velocity_error_vector_mps"])
        ret += reward
        slip += info["slip_distance_m"]
        failures += info["qp_failures"]
        sat += info["torque_saturation_ticks"]
        cone += info["friction_cone_violation_ticks"]
        if terminated or truncated:
            fell = bool(terminated)
            break
    progress = float(data.qpos[0]) - x0
    error = float(info["mean_velocity_error_mps"])
    if velocity_task:
        success = (not fell) and error < SUCCESS_VELOCITY_ERROR_MPS
    else:  # commanded distance: the command over the simulated time since the gait started walking
        walked_s = max(0.0, float(data.time) - t0 - env.unwrapped.walk_start_s)
        success = (not fell) and progress >= 0.8 * command * walked_s
    policy_dt = env.unwrapped.ticks_per_step * env.unwrapped.torque_env.scenario.control_dt_s
    return {"return": ret, "progress_m": progress, "fell": fell, "slip_distance_m": slip, "qp_failures": failures,
            "velocity_error_mps": error, "torque_saturation_ticks": sat, "friction_cone_violation_ticks": cone,
            "success": success, "simulated_s": float(data.time) - t0, "floor_mu": floor_mu, "policy_steps": steps,
            "stride_velocity_error_mps": stride_velocity_error(np.array(errors), max(1, round(STRIDE_S / policy_dt)))}


def wilson_ci95(successes: int, n: int) -> list[float]:
    """Wilson score interval of a success rate (95 %)."""
    if n == 0:
        return [0.0, 1.0]
    z = 1.96
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [max(0.0, centre - half), min(1.0, centre + half)]


def falls_by_floor_mu(eps: list[dict[str, Any]], edges: tuple[float, ...] = FLOOR_MU_BINS) -> list[dict[str, Any]]:
    """Episodes, falls and mean velocity error [m/s] per bin of the floor's friction coefficient (bins split at
    ``edges``; the first from 0, the last open); empty bins are listed with ``episodes`` 0 and no error."""
    bounds = [0.0, *edges, math.inf]
    out = []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        inside = [e for e in eps if lo <= e["floor_mu"] < hi]
        out.append({"floor_mu_min": lo, "floor_mu_max": None if math.isinf(hi) else hi, "episodes": len(inside),
                    "falls": int(sum(e["fell"] for e in inside)),
                    "mean_velocity_error_mps": float(np.mean([e["velocity_error_mps"] for e in inside]))
                    if inside else None})
    return out


def floor_mu_bin_label(b: dict[str, Any]) -> str:
    """A ``falls_by_floor_mu`` bin as text: "μ < 0.35", "0.35 ≤ μ < 0.50", "μ ≥ 0.50"."""
    if b["floor_mu_max"] is None:
        return f"μ ≥ {b['floor_mu_min']:.2f}"
    if b["floor_mu_min"] == 0:
        return f"μ < {b['floor_mu_max']:.2f}"
    return f"{b['floor_mu_min']:.2f} ≤ μ < {b['floor_mu_max']:.2f}"


def summary(eps: list[dict[str, Any]]) -> dict[str, Any]:
    """The figures of a set of episodes, with 95 % intervals."""
    wins = int(sum(e["success"] for e in eps))
    err = [e["velocity_error_mps"] for e in eps]
    stride = [e["stride_velocity_error_mps"] for e in eps]
    ret = [e["return"] for e in eps]
    simulated_s = float(sum(e["simulated_s"] for e in eps))
    # A fallen episode's mean error is large (the fall itself is in it), so the pooled mean mixes tracking and falls:
    # the mean over the episodes that did not fall, and the fallen episodes' share of the summed error, separate them.
    upright = [e["velocity_error_mps"] for e in eps if not e["fell"]]
    fallen_err = sum(e["velocity_error_mps"] for e in eps if e["fell"])
    total_err = sum(err)
    by_mu = falls_by_floor_mu(eps) if all(e.get("floor_mu") is not None for e in eps) else None
    return {
        "falls_by_floor_mu": by_mu,
        "success_rate": wins / len(eps),
        "success_rate_ci95": wilson_ci95(wins, len(eps)),
        "mean_velocity_error_mps": float(np.mean(err)),
        "mean_velocity_error_mps_ci95": mean_ci95(err),
        "mean_velocity_error_no_fall_mps": float(np.mean(upright)) if upright else None,
        "mean_velocity_error_no_fall_mps_ci95": mean_ci95(upright) if upright else None,
        "velocity_error_share_of_falls": float(fallen_err / total_err) if total_err > 0 else 0.0,
        "mean_stride_velocity_error_mps": float(np.mean(stride)),
        "mean_stride_velocity_error_mps_ci95": mean_ci95(stride),
        "mean_return": float(np.mean(ret)),
        "mean_return_ci95": mean_ci95(ret),
        "mean_progress_m": float(np.mean([e["progress_m"] for e in eps])),
        "falls": int(sum(e["fell"] for e in eps)),
        "fall_rate": float(np.mean([e["fell"] for e in eps])),
        "mean_slip_distance_m": float(np.mean([e["slip_distance_m"] for e in eps])),
        "qp_failures": int(sum(e["qp_failures"] for e in eps)),
        "torque_saturation_ticks": int(sum(e["torque_saturation_ticks"] for e in eps)),
        "friction_cone_violation_ticks": int(sum(e["friction_cone_violation_ticks"] for e in eps)),
        "torque_saturation_ticks_per_episode": float(np.mean([e["torque_saturation_ticks"] for e in eps])),
        "friction_cone_violation_ticks_per_episode": float(np.mean([e["friction_cone_violation_ticks"] for e in eps])),
        "friction_cone_violation_ticks_per_s": (sum(e["friction_cone_violation_ticks"] for e in eps) / simulated_s
                                                if simulated_s > 0 else 0.0),
        "simulated_s": simulated_s,
        "episodes": len(eps),
    }


def load_run(policy_dir: Path) -> dict[str, Any]:
    """A run folder's model, VecNormalize statistics and env; ``ValueError`` naming a missing file."""

    policy_dir = Path(policy_dir)
    require_policy_files(policy_dir)
    run = json.loads((policy_dir / "run.json").read_text()) if (policy_dir / "run.json").exists() else {}
    run.setdefault("algo", "ppo")
    run.setdefault("env_id", "quad_env/AnymalResidual-v0")
    run.setdefault("env_kwargs", {})
    return run


def policy_function(policy_dir: Path, run: dict[str, Any], task: str):
    """The run's deterministic policy: an observation of its env → the mean action, through its VecNormalize
    (:func:`quad_env.eval.policy_io.load_policy`; ``task`` is not needed to load it)."""

    return load_policy(Path(policy_dir), run["algo"])


def rollouts(env_id: str, env_kwargs: dict[str, Any], policy_dir: str | None, algo: str | None,
             constant: list[float] | None, task: str, seeds: list[int], velocity_task: bool,
             progress_desc: str | None = None) -> list[dict[str, Any]]:
    """The held-out episodes ``seeds`` of one run (``policy_dir``, its deterministic policy) or, with ``policy_dir``
    None, of the baseline at the action ``constant`` (None: zero, the analytic controller), one after another in one
    env of ``env_id`` on ``task``."""


    env = gym.make(env_id, task=task, **env_kwargs)
    if policy_dir is None:
        fixed = np.zeros(env.action_space.shape, dtype=np.float32) if constant is None else \
            np.asarray(constant, dtype=np.float32)
        policy = lambda obs: fixed  # noqa: E731
    else:
        policy = policy_function(Path(policy_dir), {"algo": algo}, task)
    try:
        return [episode_result(env, policy, s, velocity_task)
                for s in tqdm(seeds, desc=progress_desc, disable=progress_desc is None, leave=False)]
    finally:
        env.close()


def _parallel_rollouts(units, task, seeds, velocity_task, jobs: int, progress: bool) -> list[list[dict]]:
    """:func:`rollouts` of every unit in a pool of ``jobs`` processes (each dies with this one); results in unit order."""



    with ProcessPoolExecutor(max_workers=min(jobs, len(units)), mp_context=multiprocessing.get_context("spawn"),
                             initializer=die_with_parent, initargs=parent_args()) as pool:
        futures = {pool.submit(rollouts, *u, task, seeds, velocity_task): i for i, u in enumerate(units)}
        done: list[list[dict] | None] = [None] * len(units)
        for f in tqdm(as_completed(futures), total=len(units), desc=f"runs ({jobs} processes)", disable=not progress,
                      leave=False):
            done[futures[f]] = f.result()
    return done  # type: ignore[return-value]


KEYWORD_DEFAULTS = {"gait": DEFAULT_GAIT, "velocity_reward": DEFAULT_REWARD, "walk_reward": "default",
                    "action_table": None, "held_knobs": None, "friction_estimate": False}
"""The residual env's keywords a ``run.json`` leaves out at these defaults (:func:`training.train.env_kwargs`)."""
SEARCH_KEYWORDS = ("gait", "action_table", "held_knobs", "friction_estimate")
"""The env keywords a constant search shares with the runs it is played beside (its action means the same there)."""
SHARED_KEYWORDS = (("velocity_reward", "velocity rewards"), ("walk_reward", "walk rewards"),
                   ("action_table", "action tables"), ("held_knobs", "held knobs"),
                   ("friction_estimate", "friction estimates"))
"""The env keywords the runs of one evaluation share (key, what the error calls them)."""


def _keyword(env_kwargs: dict[str, Any], key: str) -> Any:
    """A run's env keyword ``key``, its default where the run left it out."""
    return env_kwargs.get(key, KEYWORD_DEFAULTS[key])


def load_search(folder: Path) -> dict[str, Any]:
    """The ``run.json`` of a ``quad-train --algo cma`` run in ``folder``; ``ValueError`` when it is none."""
    path = Path(folder) / "run.json"
    run = json.loads(path.read_text()) if path.is_file() else {}
    if run.get("algo") != "cma" or "best_action" not in run:
        raise ValueError(f"--constant-action {folder}: not a constant search (quad-train --algo cma writes run.json "
                         "with algo 'cma' and best_action)")
    return run


def play_kwargs(gait: str, velocity_reward: str, walk_reward: str, table: str | None,
                friction_estimate: bool) -> tuple[dict[str, Any], dict[str, Any]]:
    """The baseline's env keywords (the gait, the rewards and the table, defaults left out: zero action is the analytic
    controller in every table) and the constant action's (the same, with the friction estimate where the runs or the
    search had it: the constant is their prior)."""
    base = {key: value for key, value in (("gait", gait), ("velocity_reward", velocity_reward),
                                          ("walk_reward", walk_reward), ("action_table", table))
            if value != KEYWORD_DEFAULTS[key]}
    return base, ({**base, "friction_estimate": True} if friction_estimate else base)


def check_counts(episodes: int, jobs: int, first_seed: int) -> None:
    """``ValueError`` naming ``--episodes`` or ``--jobs`` below 1, or ``--first-seed`` below 0 (or not integers)."""
    if not (isinstance(episodes, int) and not isinstance(episodes, bool) and episodes >= 1):
        raise ValueError(f"--episodes must be an integer >= 1, got {episodes!r}")
    if not (isinstance(jobs, int) and not isinstance(jobs, bool) and jobs >= 1):
        raise ValueError(f"--jobs must be an integer >= 1, got {jobs!r}")
    if not (isinstance(first_seed, int) and not isinstance(first_seed, bool) and first_seed >= 0):
        raise ValueError(f"--first-seed must be an integer >= 0, got {first_seed!r}")


def constant_of_search(folder: Path, run_kwargs: dict[str, Any], gait: str) -> dict[str, float]:
    """The best constant action of a ``quad-train --algo cma`` run in ``folder`` (its ``run.json`` ``best_action``);
    ``ValueError`` when the folder holds no such run, or its gait, action table, held knobs or friction estimate are
    not the runs' (``run_kwargs``, the policies' env keywords; ``gait``: theirs)."""
    run = load_search(folder)
    theirs = {**run_kwargs, "gait": gait}
    for key in SEARCH_KEYWORDS:
        a, b = _keyword(run["env_kwargs"], key), _keyword(theirs, key)
        if json.dumps(a, sort_keys=True) != json.dumps(b, sort_keys=True):
            raise ValueError(f"--constant-action {folder}: the search ran with {key}={a!r}, the runs with {b!r}")
    return dict(run["best_action"])


def evaluate(policy_dirs: Path | list[Path], task: str, episodes: int, out: Path, progress: bool = True,
             jobs: int = 1, constant_action: str | dict[str, float] | None = None,
             first_seed: int = HELD_OUT_SEED) -> dict[str, Any]:
    """Write ``out/policy_eval.json`` and ``out/policy_eval.png``: each run (seed) and all of them pooled against the
    zero-action baseline, on the same held-out seeds. ``jobs`` processes run the runs and the baseline (each one's
    episodes in seed order in one env), with the same figures for any number. ``constant_action`` ({knob: value} or
    ``"knob=value,..."``, :mod:`training.named_action`, knobs of the runs' gait) adds the baseline's env at that
    constant action, no learning: block ``constant_action``, paired against the baseline
    (``paired_constant_vs_baseline``) and the runs paired against it (``paired_runs_vs_constant``). The episodes'
    seeds are ``first_seed + i``: the held-out set by default, :data:`VALIDATION_SEED` for choosing an action."""

    dirs = [Path(policy_dirs)] if isinstance(policy_dirs, (str, Path)) else [Path(d) for d in policy_dirs]
    if not dirs:
        raise ValueError("--policy needs at least one run folder")
    check_counts(episodes, jobs, first_seed)
    velocity_task = task_by_name(task).velocity
    check_output_folder(out)
    runs = [load_run(d) for d in dirs]
    for d, r in zip(dirs, runs, strict=True):  # a truncated or mismatched file fails here, before any rollout
        load_policy(d, r["algo"])
    gaits = {(BASELINE_GAIT if r["env_id"].endswith("AnymalJointPD-v0") else r["env_kwargs"].get("gait", DEFAULT_GAIT))
             for r in runs}
    if len(gaits) > 1:
        raise ValueError(f"--policy runs of different gaits cannot share one baseline: {sorted(gaits)}")
    gait = gaits.pop()
    # The runs share their reward (success and error would compare, the returns would not), their action table, their
    # held knobs and their friction estimate (the constant action would mean one thing for some runs and another for
    # the rest).
    for key, what in SHARED_KEYWORDS:
        values = {json.dumps(_keyword(r["env_kwargs"], key), sort_keys=True): _keyword(r["env_kwargs"], key)
                  for r in runs}  # held knobs compare as sets, whatever order a run.json lists them in
        if len(values) > 1:
            raise ValueError(f"--policy runs of different {what} cannot share one baseline: "
                             f"{sorted(str(v) for v in values.values())}")
    shared = {key: _keyword(runs[0]["env_kwargs"], key) for key, _ in SHARED_KEYWORDS}
    table = shared["action_table"]
    held = shared["held_knobs"] or {}
    friction_estimate = bool(shared["friction_estimate"])
    seeds = [first_seed + i for i in range(episodes)]
    result: dict[str, Any] = {"task": task, "episode_seeds": seeds, "episodes_per_run": episodes,
                              "baseline_controller": f"AnymalResidual-v0(gait={gait!r}) at zero action (the analytic "
                                                     f"controller)", "runs": []}
    # The baseline's env: the runs' gait, their rewards (its return under the runs' reward) and their table; the
    # constant is played in the same env with the runs' friction estimate.
    base_kwargs, constant_kwargs = play_kwargs(gait, shared["velocity_reward"], shared["walk_reward"], table,
                                               friction_estimate)
    # One unit of rollouts per run and one for the baseline, each in its own env and in seed order, so that the
    # figures are the same however many processes run the units.
    units = [(run["env_id"], run["env_kwargs"], str(d), run["algo"], None) for d, run in zip(dirs, runs, strict=True)]
    if constant_action is not None:

        if isinstance(constant_action, (str, Path)) and Path(constant_action).is_dir():
            constant_action = constant_of_search(Path(constant_action), runs[0]["env_kwargs"], gait)
        elif isinstance(constant_action, str):
            constant_action = parse_named_action(constant_action, gait, "--constant-action", table=table)
        # Played in the whole table (the baseline's env), with the runs' held knobs at their values.
        clash = sorted(k for k in constant_action if k in held and constant_action[k] != held[k])
        if clash:
            raise ValueError(f"--constant-action sets {clash}, which the runs hold at "
                             f"{ {k: held[k] for k in clash} }")
        units.append((BASELINE["env_id"], constant_kwargs, None, None,
                      [float(x) for x in named_action_vector({**held, **constant_action}, gait, table=table)]))
    units.append((BASELINE["env_id"], base_kwargs, None, None, None))
    names = [d.name for d in dirs] + (["constant action"] if constant_action is not None else []) + ["baseline"]
    if jobs == 1:
        done = [rollouts(*u, task, seeds, velocity_task, progress_desc=name if progress else None)
                for u, name in zip(units, names, strict=True)]
    else:
        done = _parallel_rollouts(units, task, seeds, velocity_task, jobs, progress)
    constant_eps = done.pop(-2) if constant_action is not None else None
    pooled: list[dict[str, Any]] = []
    for d, run, eps in zip(dirs, runs, done[:-1], strict=True):
        pooled += eps
        result["runs"].append({"dir": str(d), "seed": run.get("seed"), "env_id": run["env_id"],
                               "env_kwargs": run["env_kwargs"], "timesteps": run.get("timesteps"), **summary(eps)})
    base = done[-1]
    result["policy"] = summary(pooled)
    result["baseline"] = summary(base)
    p1, n1 = result["policy"]["success_rate"], len(pooled)
    p0, n0 = result["baseline"]["success_rate"], len(base)
    half = 1.96 * math.sqrt(p1 * (1 - p1) / n1 + p0 * (1 - p0) / n0)
    result["success_rate_difference"] = p1 - p0
    result["success_rate_difference_ci95"] = [p1 - p0 - half, p1 - p0 + half]
    e0 = result["baseline"]["mean_velocity_error_mps"]
    result["velocity_error_reduction"] = 1.0 - result["policy"]["mean_velocity_error_mps"] / e0 if e0 > 0 else None
    # The same seeds for every run and the baseline: differences per seed (training/paired.py), and the episodes.
    result["paired"] = paired_comparison(done[:-1], base)
    blocks = [*result["runs"], result["baseline"]]
    if constant_eps is not None:
        result["constant_action"] = {"action": {**held, **constant_action}, **summary(constant_eps),
                                     **({"friction_estimate": True} if friction_estimate else {})}
        result["paired_constant_vs_baseline"] = paired_comparison([constant_eps], base)
        result["paired_runs_vs_constant"] = paired_comparison(done[:-1], constant_eps)
        blocks.append(result["constant_action"])
        done = [*done, constant_eps]
    for block, eps in zip(blocks, done, strict=True):
        block["per_episode"] = per_episode(eps)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "policy_eval.json", result, indent=2, sort_keys=True)
    _plot(result, out)
    return result


def per_episode(eps: list[dict[str, Any]]) -> dict[str, list]:
    """A block's ``per_episode`` lists (in seed order): success, fell, velocity errors, floor μ."""
    return {"success": [bool(e["success"]) for e in eps], "fell": [bool(e["fell"]) for e in eps],
            "velocity_error_mps": [e["velocity_error_mps"] for e in eps],
            "stride_velocity_error_mps": [e["stride_velocity_error_mps"] for e in eps],
            "floor_mu": [e["floor_mu"] for e in eps]}


def bars_with_ci95(axis, labels: list[str], rows: list[dict[str, Any]], key: str, colors: list[str]) -> None:
    """Bars of ``rows[i][key]`` with their ``key_ci95`` intervals where the blocks have them."""
    values = [r[key] for r in rows]
    axis.bar(labels, values, color=colors)
    if key + "_ci95" in rows[0]:
        # max(0, ·): a Wilson bound at a rate of 0 or 1 equals the rate only up to rounding
        lo = [max(0.0, v - r[key + "_ci95"][0]) for v, r in zip(values, rows, strict=True)]
        hi = [max(0.0, r[key + "_ci95"][1] - v) for v, r in zip(values, rows, strict=True)]
        axis.errorbar(labels, values, yerr=[lo, hi], fmt="none", ecolor="k", capsize=3)


def _plot(result: dict[str, Any], out: Path) -> None:

    matplotlib.use("Agg")

    labels = [f"seed {r['seed']}" for r in result["runs"]] + ["pooled", "baseline"]
    rows = result["runs"] + [result["policy"], result["baseline"]]
    colors = ["tab:blue"] * len(result["runs"]) + ["navy", "tab:gray"]
    if "constant_action" in result:
        labels.append("constant action")
        rows.append(result["constant_action"])
        colors.append("tab:orange")
    by_mu = result["baseline"].get("falls_by_floor_mu")
    fig, ax = plt.subplots(1, 5 if by_mu else 4, figsize=(19 if by_mu else 15, 3.6))
    for axis, key, label in zip(ax[:4], ("success_rate", "mean_velocity_error_mps", "fall_rate",
                                      "friction_cone_violation_ticks_per_episode"),
                                ("success rate", "velocity error [m/s]", "fall rate", "friction-cone violation ticks / episode"),
                                strict=True):
        bars_with_ci95(axis, labels, rows, key, colors)
        axis.set_title(label)
        axis.tick_params(axis="x", rotation=45)
    if by_mu:  # the fall rate per floor friction bin: pooled runs, baseline (and the constant action)
        _plot_falls_by_floor_mu(ax[4], by_mu, [(name, result[key], c) for name, key, c in (
            ("pooled", "policy", "navy"), ("baseline", "baseline", "tab:gray"),
            ("constant action", "constant_action", "tab:orange")) if key in result])
    first = result["episode_seeds"][0]
    which = "held-out" if first == HELD_OUT_SEED else f"(seeds from {first})"
    fig.suptitle(f"Trained policies vs {result['baseline_controller']}, task '{result['task']}', "
                 f"{result['episodes_per_run']} {which} episodes per run", y=1.04)  # above the panels' titles
    fig.savefig(out / "policy_eval.png", dpi=110, bbox_inches="tight")
    plt.close(fig)


def _plot_falls_by_floor_mu(axis, bins: list[dict[str, Any]], blocks: list[tuple[str, dict[str, Any], str]]) -> None:
    """Grouped bars: the fall rate of each block (name, summary, colour) per floor friction bin, under each bin the
    episodes of one run (``bins``: the baseline's; every run plays the same seeds)."""
    names = [floor_mu_bin_label(b) for b in bins]
    width = 0.8 / len(blocks)
    for k, (name, block, color) in enumerate(blocks):
        rates = [b["falls"] / b["episodes"] if b["episodes"] else 0.0 for b in block["falls_by_floor_mu"]]
        axis.bar(np.arange(len(bins)) + (k - (len(blocks) - 1) / 2) * width, rates, width, color=color, label=name)
    axis.set_xticks(np.arange(len(bins)), [f"{n}\n({b['episodes']} ep. a run)" for n, b in zip(names, bins, strict=True)],
                    fontsize=8)
    axis.set_title("fall rate by floor friction")
    axis.legend(fontsize=7)
