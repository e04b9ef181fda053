"""A constant search on its own: its best constant action against zero action (the analytic controller) on the same
held-out seeds, no trained policy (``quad-policy-eval --constant-action DIR`` without ``--policy``).

What a learning comparison needs before any policy exists: how much of the task a fixed setting of the action table
already buys (issue #40, item 4). The figures and the pairing are :func:`training.evaluate.evaluate`'s, so the JSON's
``constant_action``, ``baseline`` and ``paired_constant_vs_baseline`` blocks read the same as in a policy evaluation.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.pyplot as plt

from quad_env.envs.tasks import task_by_name
from quad_env.outputs import check_output_folder, write_json_atomic
from training.evaluate import (
    BASELINE,
    HELD_OUT_SEED,
    _keyword,
    _parallel_rollouts,
    bars_with_ci95,
    check_counts,
    load_search,
    per_episode,
    play_kwargs,
    rollouts,
    summary,
)
from training.named_action import named_action_vector
from training.paired import paired_comparison


def evaluate_constant(search: Path, task: str | None, episodes: int, out: Path, progress: bool = True, jobs: int = 1,
                      first_seed: int = HELD_OUT_SEED) -> dict[str, Any]:
    """Write ``out/policy_eval.json`` and ``out/policy_eval.png``: the best constant of the search in ``search``
    against zero action in the search's env (its gait, table, reward and held knobs; its friction estimate for the
    constant only, as :func:`training.evaluate.evaluate` plays it) on the episodes ``first_seed + i``. ``task``
    None: the search's own task."""
    check_counts(episodes, jobs, first_seed)
    run = load_search(Path(search))
    task = task or run["task"]
    velocity_task = task_by_name(task).velocity
    check_output_folder(out)
    kwargs = run.get("env_kwargs", {})
    gait = _keyword(kwargs, "gait")
    table = _keyword(kwargs, "action_table")
    held = _keyword(kwargs, "held_knobs") or {}
    base_kwargs, constant_kwargs = play_kwargs(gait, _keyword(kwargs, "velocity_reward"), _keyword(kwargs, "walk_reward"),
                                               table, bool(_keyword(kwargs, "friction_estimate")))
    action = {**held, **run["best_action"]}
    vector = [float(x) for x in named_action_vector(action, gait, table=table)]
    seeds = [first_seed + i for i in range(episodes)]
    units = [(BASELINE["env_id"], constant_kwargs, None, None, vector), (BASELINE["env_id"], base_kwargs, None, None, None)]
    if jobs == 1:
        constant_eps, base = (rollouts(*u, task, seeds, velocity_task, progress_desc=name if progress else None)
                              for u, name in zip(units, ("constant action", "baseline"), strict=True))
    else:
        constant_eps, base = _parallel_rollouts(units, task, seeds, velocity_task, jobs, progress)
    result: dict[str, Any] = {
        "task": task, "episode_seeds": seeds, "episodes_per_run": episodes, "search": str(search),
        "search_task": run["task"], "search_budget_steps": run.get("budget_steps"), "search_seed": run.get("seed"),
        "baseline_controller": f"AnymalResidual-v0(gait={gait!r}) at zero action (the analytic controller)",
        "constant_action": {"action": action, **summary(constant_eps),
                            **({"friction_estimate": True} if "friction_estimate" in constant_kwargs else {})},
        "baseline": summary(base),
        "paired_constant_vs_baseline": paired_comparison([constant_eps], base),
    }
    for block, eps in ((result["constant_action"], constant_eps), (result["baseline"], base)):
        block["per_episode"] = per_episode(eps)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "policy_eval.json", result, indent=2, sort_keys=True)
    _plot(result, out)
    return result


def _plot(result: dict[str, Any], out: Path) -> None:
    """Success, velocity error and fall rate of the constant and the baseline, with their 95 % intervals."""
    matplotlib.use("Agg")
    rows = [result["constant_action"], result["baseline"]]
    labels, colors = ["best constant", "zero action"], ["tab:orange", "tab:gray"]
    fig, ax = plt.subplots(1, 3, figsize=(11, 3.4))
    for axis, key, label in zip(ax, ("success_rate", "mean_velocity_error_mps", "fall_rate"),
                                ("success rate", "velocity error [m/s]", "fall rate"), strict=True):
        bars_with_ci95(axis, labels, rows, key, colors)
        axis.set_title(label)
    fig.suptitle(f"The best constant of {Path(result['search']).name} vs zero action, task '{result['task']}', "
                 f"{result['episodes_per_run']} episodes from seed {result['episode_seeds'][0]}", y=1.03)
    fig.savefig(out / "policy_eval.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
