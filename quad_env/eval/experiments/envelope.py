"""The robustness envelope (``quad-eval --experiment envelope``, ``make envelope``; not part of ``all``).

For each row (controller and gait) every limit of :mod:`quad_env.eval.envelope.limits` is found by bisection over 5
seeds, a point holding when 4 of them stand 10 s (:mod:`quad_env.eval.envelope.bisect`). All bisections advance together:
each round runs every rollout their current points need, on the chosen backend, so the workers stay busy. Finished
rollouts go to ``envelope_cache.jsonl`` as they arrive; ``--resume`` starts from it. ``envelope.json`` holds per row
every limit (a number, or ``"below range"`` when even the safe end fails; ``at_range_end`` lists those that held at
the range's hard end), the number of distinct rollouts and their summed compute time, and the sweep's settings;
``envelope_push.png`` the push limits per direction (polar), ``envelope_limits.png`` the scalar ones. The
``command_grid`` family adds each analytic row's ``command_grid`` (:mod:`quad_env.eval.envelope.command_grid`: every
grid point on 3 seeds and the largest box of held points, ``accepted_box``) and ``envelope_command_grid.png``.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tqdm.auto import tqdm  # noqa: E402

from quad_env.eval.envelope.backends import Runner  # noqa: E402
from quad_env.eval.envelope.bisect import BELOW_RANGE  # noqa: E402
from quad_env.eval.envelope.cache import RolloutCache  # noqa: E402
from quad_env.eval.envelope.command_grid import grid_result, grid_rows, grid_settings, grid_specs  # noqa: E402
from quad_env.eval.envelope.command_grid import plot as plot_grid  # noqa: E402
from quad_env.eval.envelope.limits import (  # noqa: E402
    AXES,
    COMMAND_RANGES,
    MU_RANGE,
    PAYLOAD_RANGE_KG,
    PUSH_RANGE_NS,
    SLOPE_RANGE_DEG,
    SweepSettings,
    row_limits,
)
from quad_env.eval.envelope.policy_row import check_policy_row  # noqa: E402
from quad_env.eval.envelope.rollout import (  # noqa: E402
    COMPENSATION_ON_S,
    DIRECTIONS_DEG,
    PAYLOAD_RAMP_S,
    PAYLOAD_START_S,
    POLICY_PREFIX,
    PUSH_DURATION_S,
    PUSH_START_S,
    SLOPE_FLOOR_MU,
    TRACKING_SHARE,
    row_kind,
)
from quad_env.eval.experiments.common import savefig, write_json  # noqa: E402
from quad_env.outputs import check_output_folder  # noqa: E402

CACHE = "envelope_cache.jsonl"
KEYS = {"push_impulse_Ns": "directions", "push_impulse_random_phase_Ns": "directions",
        "min_floor_mu": ("told_true", "told_0_5"), "max_payload_kg": ("compensated", "uncompensated"),
        "max_slope_deg": ("up", "down"), "max_command": AXES}
"""Every row's limit keys and their sub-keys (None where a row has no such limit or the sweep skipped it)."""


def run(sweep: SweepSettings, out: Path, backend: str = "local", workers: int | None = None,
        ray_address: str | None = None, resume: bool = False, progress: bool = True) -> dict[str, Any]:
    """Sweep ``sweep``; write ``envelope.json``, the plots and the cache into ``out``."""
    out = check_output_folder(out)
    workers = workers or os.cpu_count() or 1
    for row in sweep.rows:  # a broken policy folder stops the sweep here, named (it would otherwise raise in a worker)
        if row.startswith(POLICY_PREFIX):
            check_policy_row(row[len(POLICY_PREFIX):])
    limits = {row: row_limits(row, sweep) for row in sweep.rows}
    grids = {row: grid_specs(row, duration_s=sweep.duration_s)
             for row in (grid_rows(sweep.rows) if "command_grid" in sweep.families else ())}
    cache = RolloutCache(out / CACHE, resume)
    try:
        bound = sum(len(b.seeds) * (b.steps + 2) for lim in limits.values() for b in lim.values())
        bound += sum(len(specs) for specs in grids.values())
        bar = tqdm(total=bound, desc="envelope rollouts (bound)", unit="rollout", disable=not progress)
        t0 = time.perf_counter()
        used: dict[str, set[str]] = {row: set() for row in sweep.rows}
        with Runner(backend, workers, cache, ray_address, bar) as runner:
            grid_results = runner.run([s for specs in grids.values() for s in specs])
            for row, specs in grids.items():
                used[row].update(s.key for s in specs)
            while True:
                active = [(row, b) for row, lim in limits.items() for b in lim.values() if not b.done]
                if not active:
                    break
                wanted = [(row, b, b.wanted()) for row, b in active]
                results = runner.run([s for _, _, specs in wanted for s in specs])
                for row, b, specs in wanted:
                    used[row].update(s.key for s in specs)
                    b.tell(results)
        bar.close()
        rows = [_row_result(row, limits[row], used[row], cache) for row in sweep.rows]
        for r in rows:
            r["command_grid"] = grid_result(grids[r["row"]], grid_results) if r["row"] in grids else None
        result = {
            "rows": rows,
            "settings": _settings(sweep),
            "rollouts": sum(r["rollouts"] for r in rows),
            "run": {"backend": backend, "workers": workers, "rollouts_run": runner.run_count,
                    "rollouts_from_cache": cache.loaded, "wall_s": time.perf_counter() - t0},
        }
        write_json(out, "envelope", result)
        _plot_push(rows, out)
        _plot_limits(rows, out)
        if grids:
            plot_grid([r for r in rows if r["command_grid"] is not None], out, "envelope_command_grid")
        return result
    finally:
        cache.close()


def _row_result(row: str, limits: dict, used: set[str], cache: RolloutCache) -> dict[str, Any]:
    kind, gait = row_kind(row)
    r: dict[str, Any] = {"row": row, "controller": kind, "gait": gait}
    if row.startswith(POLICY_PREFIX):  # the policy's folder and the digest of its files
        r["policy"] = row[len(POLICY_PREFIX):]
        r["policy_digest"] = next(iter(limits.values())).spec_at(0.0, 0).policy_digest if limits else None
    for key, subs in KEYS.items():
        subs = tuple(DIRECTIONS_DEG) if subs == "directions" else subs
        found = {sub: limits[(key, sub)] for sub in subs if (key, sub) in limits}
        r[key] = {sub: (b.result if b.result == BELOW_RANGE else float(b.result)) for sub, b in found.items()} or None
        if r[key] is not None:
            for sub in subs:
                r[key].setdefault(sub, None)
    r["at_range_end"] = sorted(f"{k}.{s}" for (k, s), b in limits.items() if b.at_range_end)
    r["points"] = {f"{k}.{s}": b.points for (k, s), b in limits.items()}
    r["rollouts"] = len(used)
    r["falls"] = sum(bool(cache.results[k]["fell"]) for k in used)
    r["wall_s"] = float(sum(cache.results[k]["wall_s"] for k in used))
    return r


def _settings(s: SweepSettings) -> dict[str, Any]:
    return {
        "rows": list(s.rows), "seeds": list(s.seeds), "need": s.need, "bisection_steps": s.steps,
        "families": list(s.families), "directions": list(s.directions), "rollout_duration_s": s.duration_s,
        "push": {"range_Ns": list(PUSH_RANGE_NS), "duration_s": PUSH_DURATION_S, "start_s": PUSH_START_S,
                 "random_phase": "start within one gait cycle after start_s, seeded per reset seed"},
        "mu_range": list(MU_RANGE),
        "payload": {"range_kg": list(PAYLOAD_RANGE_KG), "start_s": PAYLOAD_START_S, "ramp_s": PAYLOAD_RAMP_S,
                    "compensation_on_s": COMPENSATION_ON_S},
        "slope": {"range_deg": list(SLOPE_RANGE_DEG), "floor_mu": SLOPE_FLOOR_MU},
        "command_ranges": COMMAND_RANGES, "command_tracking_share": TRACKING_SHARE,
        "command_grid": grid_settings(),
    }


def _number(v) -> float:
    return v if isinstance(v, (int, float)) and v is not None else math.nan


def _plot_push(rows: list[dict], out: Path) -> None:
    """Push impulse survived per direction, one line per row (solid: fixed phase, dashed: random phase)."""
    fig = plt.figure(figsize=(6.5, 6.5))
    ax = fig.add_subplot(projection="polar")
    names = list(DIRECTIONS_DEG)
    angles = np.radians([DIRECTIONS_DEG[d] for d in names] + [DIRECTIONS_DEG[names[0]]])
    for k, r in enumerate(rows):
        colour = f"C{k}"
        for key, style in (("push_impulse_Ns", "-"), ("push_impulse_random_phase_Ns", "--")):
            if r[key] is None:
                continue
            v = [_number(r[key].get(d)) for d in names]
            ax.plot(angles, v + v[:1], style, color=colour, marker="o", ms=3,
                    label=f"{r['row']}{' (random phase)' if style == '--' else ''}")
    ax.set_theta_zero_location("N")  # forward up
    ax.set_title("Largest push impulse survived [N·s]\n(0.2 s pushes, 4 of 5 seeds stand; forward up, left to the left)",
                 fontsize=9)
    ax.legend(loc="upper right", bbox_to_anchor=(1.35, 1.12), fontsize=7)
    savefig(fig, out, "envelope_push")


def _plot_limits(rows: list[dict], out: Path) -> None:
    """The scalar limits, one group of bars per row."""
    items = [("min_floor_mu", "told_true", "min floor μ (told)"), ("min_floor_mu", "told_0_5", "min floor μ (told 0.5)"),
             ("max_payload_kg", "compensated", "payload kg (29)"), ("max_payload_kg", "uncompensated", "payload kg"),
             ("max_slope_deg", "up", "slope up °"), ("max_slope_deg", "down", "slope down °"),
             ("max_command", "vx_mps", "vx m/s"), ("max_command", "vy_mps", "vy m/s"),
             ("max_command", "yaw_rate_radps", "yaw rad/s")]
    fig, axes = plt.subplots(1, len(items), figsize=(2.0 * len(items), 3.6))
    for ax, (key, sub, label) in zip(axes, items, strict=True):
        values = [_number((r[key] or {}).get(sub)) for r in rows]
        ax.bar(range(len(rows)), values, color=[f"C{k}" for k in range(len(rows))])
        ax.set_title(label, fontsize=8)
        ax.set_xticks(range(len(rows)), [r["row"] for r in rows], rotation=60, fontsize=7)
    fig.suptitle("Robustness envelope: the scalar limits (4 of 5 seeds stand 10 s)", fontsize=9)
    fig.tight_layout()
    savefig(fig, out, "envelope_limits")
