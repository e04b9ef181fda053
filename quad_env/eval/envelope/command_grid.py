"""The commands a gait holds, measured on a grid: every (vx, vy, yaw rate) of :data:`GRIDS` on :data:`GRID_SEEDS`,
10 s each, from a standing reset on flat ground (floor μ 1, the controller told 0.5).

A grid point holds on a seed when the rollout does not fall (the env's thresholds, the controller lost after
:data:`quad_env.odometry.LOST_AFTER_QP_FAILURES` consecutive QP fallbacks, or a controller error), its planar
velocity error ‖v̄_xy − v_cmd‖ is below :data:`MAX_VELOCITY_ERROR_MPS` and its yaw-rate error |ω̄ − ω_cmd| below
:data:`MAX_YAW_RATE_ERROR_RADPS`. v̄ and ω̄ are the means from 1.5 s (a second into the gait) of the velocity in the
heading frame of each instant (:meth:`quad_env.odometry.Odometer.mean_heading_velocity`; the chord of a turning path
is not what a turning command asks). A point holds when it holds on every seed.

:func:`accepted_box` is the largest box of grid values around zero whose every grid point held; the gait's accepted
set (:class:`controllers.gaits.commands.CommandEnvelope`) is read from it.
"""

from __future__ import annotations

import itertools
import json
import math
import sys
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from controllers.gaits.registry import gait_entry  # noqa: E402
from quad_env.eval.envelope.rollout import DURATION_S, POLICY_PREFIX, RolloutSpec, row_kind  # noqa: E402
from quad_env.eval.experiments.common import savefig  # noqa: E402
from quad_env.odometry import ODOMETRY_FROM_S  # noqa: E402

GRIDS = {
    "trot": {"vx_mps": (-1.0, -0.8, -0.4, 0.0, 0.4, 0.8, 1.0), "vy_mps": (-0.4, -0.3, 0.0, 0.3, 0.4),
             "yaw_rate_radps": (-1.0, -0.8, 0.0, 0.8, 1.0)},
}
"""Each gait's grid [m/s, m/s, rad/s]: the trot's reaches its old single-axis corners (±1 m/s, ±0.4 m/s, ±1 rad/s)
and holds the values 0.8, 0.3, 0.8 that the accepted set should reach."""
AXES = ("vx_mps", "vy_mps", "yaw_rate_radps")
GRID_SEEDS = (0, 1, 2, 3, 4)
MAX_VELOCITY_ERROR_MPS = 0.15
MAX_YAW_RATE_ERROR_RADPS = 0.15


def grid_commands(gait: str) -> list[tuple[float, float, float]]:
    """Every command of ``gait``'s grid, vx slowest; ``ValueError`` for a gait without one."""
    if gait not in GRIDS:
        raise ValueError(f"no command grid for gait {gait!r}; expected one of {sorted(GRIDS)}")
    g = GRIDS[gait]
    return [tuple(float(v) for v in c) for c in itertools.product(*(g[a] for a in AXES))]


def grid_specs(row: str, seeds=GRID_SEEDS, duration_s: float = DURATION_S) -> list[RolloutSpec]:
    """The rollouts of ``row``'s grid (one per command and seed)."""
    gait = row_kind(row)[1]
    return [RolloutSpec(row, seed=seed, command=c, duration_s=duration_s, grid=True)
            for c in grid_commands(gait) for seed in seeds]


def judge(command: tuple[float, float, float], result: dict[str, Any]) -> dict[str, Any]:
    """One rollout's entry: the command, whether it fell or lost control, its QP failures, its mean velocity in the
    heading frame, its errors and whether it held (module docstring)."""
    v = result["heading_velocity"]
    error = math.hypot(v[0] - command[0], v[1] - command[1])
    yaw_error = abs(v[2] - command[2])
    held = (not result["fell"] and error < MAX_VELOCITY_ERROR_MPS and yaw_error < MAX_YAW_RATE_ERROR_RADPS)
    return {"fell": bool(result["fell"]), "lost_control": bool(result["lost_control"]),
            "fall_time_s": result["fall_time_s"], "qp_failures": int(result["qp_failures"]),
            "mean_velocity": [float(x) for x in v], "velocity_error_mps": float(error),
            "yaw_rate_error_radps": float(yaw_error), "held": bool(held)}


def grid_points(specs: list[RolloutSpec], results: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """Every grid point with its seeds' entries (:func:`judge`) and whether it held on all of them."""
    points: dict[tuple, dict[str, Any]] = {}
    for spec in specs:
        command = spec.command or gait_entry(row_kind(spec.row)[1]).nominal_command  # a spec names its gait's
        # nominal command None
        key = tuple(float(x) for x in command)
        p = points.setdefault(key, {"command": list(key), "seeds": {}})
        p["seeds"][str(spec.seed)] = judge(key, results[spec.key])
    for p in points.values():
        runs = list(p["seeds"].values())
        p["held"] = all(r["held"] for r in runs)
        p["falls"] = sum(r["fell"] for r in runs)
        p["max_velocity_error_mps"] = max(r["velocity_error_mps"] for r in runs)
        p["max_yaw_rate_error_radps"] = max(r["yaw_rate_error_radps"] for r in runs)
    return list(points.values())


def accepted_box(gait: str, points: list[dict[str, Any]]) -> dict[str, list[float]] | None:
    """The largest box [lo, hi] per axis, on grid values, containing zero, whose every grid point held; largest by the
    product of its extents over the grid's (ties: the first in the grid's order). None when even (0, 0, 0) failed."""
    held = {tuple(p["command"]): p["held"] for p in points}
    g = GRIDS[gait]
    spans = {a: max(g[a]) - min(g[a]) for a in AXES}
    best, best_size = None, -1.0
    options = [[(lo, hi) for lo in g[a] for hi in g[a] if lo <= 0.0 <= hi] for a in AXES]
    for box in itertools.product(*options):
        size = math.prod(((hi - lo) / spans[a]) or 1e-9 for a, (lo, hi) in zip(AXES, box, strict=True))
        if size <= best_size:
            continue
        inside = itertools.product(*([v for v in g[a] if lo <= v <= hi] for a, (lo, hi) in zip(AXES, box,
                                                                                                 strict=True)))
        if all(held.get(tuple(float(x) for x in c), False) for c in inside):
            best, best_size = box, size
    return None if best is None else {a: [float(lo), float(hi)] for a, (lo, hi) in zip(AXES, best, strict=True)}


def grid_rows(rows) -> list[str]:
    """The rows of ``rows`` that get a grid: analytic rows (no policy) of a gait with one."""
    return [row for row in rows if not row.startswith(POLICY_PREFIX) and row_kind(row)[1] in GRIDS]


def grid_result(specs: list[RolloutSpec], results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """A row's ``command_grid`` in ``envelope.json``: every point (:func:`grid_points`), how many held, and the
    largest box of held points (:func:`accepted_box`)."""
    gait = row_kind(specs[0].row)[1]
    points = grid_points(specs, results)
    return {"gait": gait, "points": points, "held": sum(p["held"] for p in points), "total": len(points),
            "accepted_box": accepted_box(gait, points)}


def grid_settings() -> dict[str, Any]:
    """The grid's definition, for the sweep's settings."""
    return {"grids": {g: {a: list(v) for a, v in axes.items()} for g, axes in GRIDS.items()},
            "seeds": list(GRID_SEEDS), "max_velocity_error_mps": MAX_VELOCITY_ERROR_MPS,
            "max_yaw_rate_error_radps": MAX_YAW_RATE_ERROR_RADPS, "measured_from_s": ODOMETRY_FROM_S,
            "velocity": "mean velocity in the heading frame of each instant (Odometer.mean_heading_velocity)"}


def plot(rows: list[dict[str, Any]], out, name: str) -> None:
    """One row of panels per envelope row, one panel per yaw rate: the (vx, vy) grid, each cell green where the point
    held on every seed, orange where no seed fell but the tracking missed, red where a seed fell; its worst velocity
    error written in it [m/s]; the accepted box outlined."""
    if not rows:
        return
    gait0 = rows[0]["command_grid"]["gait"]
    n_w = len(GRIDS[gait0]["yaw_rate_radps"])
    fig, axes = plt.subplots(len(rows), n_w, figsize=(2.6 * n_w, 2.6 * len(rows)), squeeze=False)
    for i, r in enumerate(rows):
        grid = r["command_grid"]
        g = GRIDS[grid["gait"]]
        by = {tuple(p["command"]): p for p in grid["points"]}
        box = grid["accepted_box"]
        for j, w in enumerate(g["yaw_rate_radps"]):
            ax = axes[i, j]
            for xi, vx in enumerate(g["vx_mps"]):
                for yi, vy in enumerate(g["vy_mps"]):
                    p = by[(vx, vy, w)]
                    colour = "#4caf50" if p["held"] else "#e53935" if p["falls"] else "#ffa726"
                    ax.add_patch(Rectangle((xi - 0.5, yi - 0.5), 1, 1, color=colour))
                    ax.text(xi, yi, f"{p['max_velocity_error_mps']:.2f}", ha="center", va="center", fontsize=5)
            if box is not None and box["yaw_rate_radps"][0] <= w <= box["yaw_rate_radps"][1]:
                x0, x1 = (g["vx_mps"].index(v) for v in box["vx_mps"])
                y0, y1 = (g["vy_mps"].index(v) for v in box["vy_mps"])
                ax.add_patch(Rectangle((x0 - 0.5, y0 - 0.5), x1 - x0 + 1, y1 - y0 + 1, fill=False, lw=2))
            ax.set_xlim(-0.5, len(g["vx_mps"]) - 0.5)
            ax.set_ylim(-0.5, len(g["vy_mps"]) - 0.5)
            ax.set_xticks(range(len(g["vx_mps"])), [f"{v:g}" for v in g["vx_mps"]], fontsize=6)
            ax.set_yticks(range(len(g["vy_mps"])), [f"{v:g}" for v in g["vy_mps"]], fontsize=6)
            ax.set_title(f"{r['row']}: yaw {w:g} rad/s", fontsize=7)
            ax.set_xlabel("vx [m/s]", fontsize=6)
            ax.set_ylabel("vy [m/s]", fontsize=6)
    fig.suptitle(f"Command grid ({len(GRID_SEEDS)} seeds, {DURATION_S:g} s; green held on every seed, orange tracking "
                 f"missed (> {MAX_VELOCITY_ERROR_MPS} m/s or {MAX_YAW_RATE_ERROR_RADPS} rad/s), red fell; worst "
                 "velocity error written; the accepted box outlined)", fontsize=8)
    fig.tight_layout()
    savefig(fig, out, name)


def failed_literal(envelope_json, row: str = "pc_trot") -> str:
    """The ``failed=`` set of a :class:`controllers.gaits.commands.HeldGrid` for ``row``'s grid in an
    ``envelope.json`` (what ``controllers/gaits/trot_command_grid.py`` holds), as Python source."""
    rows = {r["row"]: r for r in json.loads(Path(envelope_json).read_text())["rows"]}
    if row not in rows or not rows[row].get("command_grid"):
        raise ValueError(f"{envelope_json} has no command grid for row {row!r}; rows with one: "
                         f"{sorted(k for k, r in rows.items() if r.get('command_grid'))}")
    failed = sorted(tuple(p["command"]) for p in rows[row]["command_grid"]["points"] if not p["held"])
    lines, line = [], "    "
    for c in failed:
        item = f"({c[0]:g}, {c[1]:g}, {c[2]:g}), "
        if len(line) + len(item) > 118:
            lines.append(line.rstrip())
            line = "    "
        line += item
    lines.append(line.rstrip())
    return "failed=frozenset({\n" + "\n".join(lines) + "\n}),"


if __name__ == "__main__":  # python -m quad_env.eval.envelope.command_grid ENVELOPE_JSON [ROW]
    print(failed_literal(*sys.argv[1:3]))
