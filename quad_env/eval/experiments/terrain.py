"""Terrain: stairs, random blocks and rough ground, walked and trotted (ANYmal B, the proposed controller).

Both gaits plan on the terrain itself (``StaticWalkGait.terrain_aware``, ``TrotGait.terrain_aware``: footholds on
the surface away from edges, swings that clear the ground, the torso following the footholds' level and pitch, each
foot's normal); the controller is told the terrain, not the friction. Every run starts at rest at the origin;
``progress_ratio`` is the distance walked along x over the commanded distance (command × the run's duration after
the gait's start, a fall included).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from controllers.gaits.geometry import TERRAIN_EDGE_MARGIN_M
from controllers.terrain import describe  # noqa: E402
from quad_env.eval.driver import run_controller  # noqa: E402
from quad_env.eval.experiments.common import (  # noqa: E402
    Settings,
    make_controller,
    make_env,
    make_gait,
    robot,
    savefig,
    scenario_for,
    touchdowns,
    video_path,
    write_json,
)
from quad_env.eval.experiments.trot import frame_strip
from quad_env.eval.experiments.walk import run_jobs  # noqa: E402
from quad_env.metrics import settled_stance_slip_speeds  # noqa: E402

WALK_S = 30.0
TROT_S = 20.0
STAIRS = {"kind": "stairs", "tread_m": 0.3, "n_steps": 6}
COURSE = {"kind": "composite", "parts": [  # up 3 × 10 cm, a 0.6 m platform, down 3 × 10 cm, then ±3 cm rough ground
    {"terrain": {"kind": "stairs", "rise_m": 0.1, "tread_m": 0.3, "n_steps": 3, "direction": "up", "start_x_m": 1.0},
     "region_m": [[0.7, 1.9], [-1.5, 1.5]]},
    {"terrain": {"kind": "plane", "point": [0.0, 0.0, 0.3]}, "region_m": [[1.9, 2.5], [-1.5, 1.5]]},
    {"terrain": {"kind": "stairs", "rise_m": 0.1, "tread_m": 0.3, "n_steps": 3, "direction": "down", "start_x_m": 2.5},
     "region_m": [[2.5, 3.4], [-1.5, 1.5]]},
    {"terrain": {"kind": "heightfield", "amplitude_m": 0.03, "offset_m": 0.03, "region_m": [[4.0, 9.0], [-2.0, 2.0]]}},
]}
"""A composite course: each region one terrain, the floor between."""
STEEP_STAIRS_HEIGHT_M = 0.40
STEEP_STAIRS_VX_MPS = 0.07
STEEP_STAIRS_S = 46.0
"""The static walk up risers above 10 cm: the torso 0.40 m above its footholds' level (the robot stands at 0.48 m) at
0.07 m/s, for 46 s (the hind feet pass the sixth riser at 2.8 m). At 0.48 m and 0.1 m/s 15 cm risers fell at 11.9 s;
at 0.42 m and 0.1 m/s at 20.3 s; at 0.42 m and 0.08 m/s at 25.7 s (seed 0, measured: docs/notes.md)."""
STEEP_DESCENT_HEIGHT_M = 0.44
"""The static walk down risers above 10 cm: the torso 0.44 m above its footholds' level, at the steep climb's 0.07 m/s
for 46 s. Lower, the base counts as fallen although it stands: at 0.40 m over 15 cm risers its origin passed 0.25 m
above the tread under it (the fall threshold) at 14.8 s with every foot loaded and no QP failure. Higher, the front feet
do not reach the tread below: at 0.48 m over 17 cm the front-left foot touched down 8 cm above it and the walk fell at
19.4 s. The torso keeps the walk's full pitch along the footholds (TERRAIN_PITCH_SHARE); at half or three quarters of it
the front feet fell short too (17 cm, 0.44 and 0.48 m; seed 0). At 0.44 m 15 cm held on reset seeds 0-8, 17 cm on 6 of
seeds 0-7 (measured: docs/results.md)."""
TROT_STAIRS_VX_MPS = 0.3
"""The trot's command on the 10 cm stairs [m/s] (the off-the-flat issue asks 15 cm at ≥ 0.3 m/s)."""
RUNS = (  # name, terrain, gait, command vx [m/s], duration [s] (, the walk's torso height [m])
    ("walk_stairs_up_10cm", {**STAIRS, "rise_m": 0.10, "direction": "up"}, "walk", 0.1, WALK_S),
    ("walk_stairs_down_10cm", {**STAIRS, "rise_m": 0.10, "direction": "down"}, "walk", 0.1, WALK_S),
    ("walk_stairs_up_15cm", {**STAIRS, "rise_m": 0.15, "direction": "up"}, "walk", STEEP_STAIRS_VX_MPS, STEEP_STAIRS_S,
     STEEP_STAIRS_HEIGHT_M),
    ("walk_stairs_down_15cm", {**STAIRS, "rise_m": 0.15, "direction": "down"}, "walk", STEEP_STAIRS_VX_MPS,
     STEEP_STAIRS_S, STEEP_DESCENT_HEIGHT_M),
    ("walk_stairs_down_17cm", {**STAIRS, "rise_m": 0.17, "direction": "down"}, "walk", STEEP_STAIRS_VX_MPS,
     STEEP_STAIRS_S, STEEP_DESCENT_HEIGHT_M),
    ("walk_heightfield_3cm", {"kind": "heightfield", "amplitude_m": 0.03}, "walk", 0.1, WALK_S),
    ("trot_stairs_up_10cm", {**STAIRS, "rise_m": 0.10, "direction": "up"}, "trot", TROT_STAIRS_VX_MPS, TROT_S),
    ("trot_stairs_down_10cm", {**STAIRS, "rise_m": 0.10, "direction": "down"}, "trot", TROT_STAIRS_VX_MPS, TROT_S),
    ("trot_heightfield_3cm", {"kind": "heightfield", "amplitude_m": 0.03}, "trot", 0.5, TROT_S),
    ("trot_blocks_5cm", {"kind": "blocks", "height_m": 0.05}, "trot", 0.4, TROT_S),
    ("walk_course", COURSE, "walk", 0.1, 40.0),
)
RISE_SCAN_M = (0.11, 0.12, 0.13, 0.14, 0.16, 0.17, 0.18)
"""Rises [m] walked up (6 steps, the steep-stairs walk above) besides the runs' 10 and 15 cm: ``max_rise_climbed_m`` is
the largest rise of the scan, in 1 cm steps from 10 cm, below which every rise was climbed without a fall."""
DESCENT_SCAN_M = (0.13, 0.18)
"""Rises [m] walked down (6 steps, the steep descent above) besides the runs' 10, 15 and 17 cm:
``max_rise_descended_m`` is the largest rise of the scan and the rows below which every rise was descended without a
fall (coarser than the climb's scan: each run is 46 s)."""
TROT_RISE_SCAN_M = (0.12, 0.15)
"""Rises [m] trotted up and down (6 steps, at :data:`TROT_STAIRS_VX_MPS` for :data:`TROT_S`) besides the runs' 10 cm:
``max_rise_by_gait["trot"]`` is the largest rise below which every rise was trotted without a fall (the issue asks
15 cm up and down)."""
SWING_WINDOW = (0.1, 0.9)
"""A leg touching the terrain between these shares of its swing counts as a swing collision (before them it is
still lifting off, after them landing)."""
PC_ONLY = "the terrain experiment runs the proposed controller"
CLIMBING_GAIT = "walk"
TROT_GAIT = "trot"
"""The gait of the trot's rise scan (:data:`TROT_RISE_SCAN_M`)."""
"""The gait whose stair climb the rise scan measures (its rows also report the torso height above the footholds)."""


@dataclass(frozen=True)
class TerrainJob:
    """One rollout on a terrain (picklable, for ``--jobs``): returns (log, metrics)."""

    settings: Settings
    name: str
    terrain: dict
    gait: str
    vx_mps: float
    duration_s: float
    out: Path | None = None
    height_m: float | None = None
    """The static walk's torso height above its footholds' level [m] (None: the robot's standing height)."""

    def __call__(self):
        scenario = scenario_for(self.settings, terrain=self.terrain)
        settings = self.settings.replace(gait=self.gait, command_vx_mps=self.vx_mps, command_vy_mps=0.0, yaw_rate_radps=0.0)
        changes = {} if self.height_m is None else {"height_m": self.height_m}
        gait = make_gait(settings, scenario, **changes)
        controller = make_controller(settings)
        video = video_path(self.settings, self.out, f"terrain_{self.name}") if self.out is not None else None
        log = run_controller(make_env(scenario, render=video is not None), controller, gait, self.duration_s,
                             self.settings.seed, self.settings.progress, self.name, video, leg_contacts=True, realism=self.settings.realism)
        return log, terrain_metrics(log, scenario, gait.config.start_s, self.vx_mps, self.duration_s)


def swing_collisions(stance: np.ndarray, leg_contacts: np.ndarray, window=SWING_WINDOW) -> int:
    """Swings (a leg's runs of ticks out of stance) in which the leg touched the terrain between ``window``'s shares
    of the swing; a swing cut by the end of the record is judged on the part recorded."""
    st = np.asarray(stance, dtype=bool)
    touch = np.asarray(leg_contacts, dtype=bool)
    count = 0
    for leg in range(st.shape[1]):
        swinging = ~st[:, leg]
        edges = np.flatnonzero(np.diff(np.r_[0, swinging.astype(int), 0]))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            n = b - a
            lo, hi = a + int(np.ceil(window[0] * n)), a + int(np.floor(window[1] * n))
            if hi > lo and touch[lo:hi, leg].any():
                count += 1
    return count


def terrain_metrics(log, scenario, start_s: float, vx_mps: float, duration_s: float) -> dict[str, Any]:
    """The terrain issue's figures of one run of ``duration_s`` [s]; progress is measured against the whole run's
    commanded distance, so a fall counts as the distance it stopped short."""
    dt = scenario.control_dt_s
    walked_s = max(0.0, duration_s - start_s)
    distance = float(log.base_pos[-1, 0] - log.base_pos[0, 0]) if len(log.t) else 0.0
    commanded = vx_mps * walked_s
    speeds = settled_stance_slip_speeds(log.t, log.foot_vel, log.stance, log.normals, dt)
    edge = getattr(scenario.ground, "edge_distance", None)
    steps = touchdowns(log, log.robot)
    edge_min = None
    if edge is not None and steps:
        edge_min = float(np.min(edge(np.array([p[:2] for _, p in steps]))))
    return {
        "fell": bool(log.fell),
        "fall_time_s": log.fall_time_s,
        "duration_s": float(log.t[-1] + dt) if len(log.t) else 0.0,
        "distance_m": distance,
        "commanded_distance_m": commanded,
        "progress_ratio": distance / commanded if commanded > 0 else None,
        "max_stance_slip_speed_mps": float(speeds.max()) if speeds.size else 0.0,
        "foothold_edge_distance_min_m": edge_min,
        "swing_collisions": swing_collisions(log.stance, log.leg_contacts),
        "qp_failures": int(np.sum(log.qp_failed)),
        "_steps": steps,
    }


def run(settings: Settings, out: Path) -> dict[str, Any]:
    """The runs of :data:`RUNS` and the rise scan; write ``terrain.json`` and ``terrain.png``."""
    pc = dataclasses.replace(settings, controller="pc")
    cap = settings.duration_s or np.inf  # --duration shortens every run (a smoke test), it lengthens none
    jobs = [TerrainJob(pc, name, terrain, gait, vx, min(dur, cap), out, *height) for name, terrain, gait, vx, dur, *height
            in RUNS]
    jobs += [TerrainJob(pc, f"walk_stairs_up_{round(r * 100)}cm", {**STAIRS, "rise_m": r, "direction": "up"}, "walk",
                        STEEP_STAIRS_VX_MPS, min(STEEP_STAIRS_S, cap), None, STEEP_STAIRS_HEIGHT_M) for r in RISE_SCAN_M]
    jobs += [TerrainJob(pc, f"walk_stairs_down_{round(r * 100)}cm", {**STAIRS, "rise_m": r, "direction": "down"},
                        "walk", STEEP_STAIRS_VX_MPS, min(STEEP_STAIRS_S, cap), None, STEEP_DESCENT_HEIGHT_M)
             for r in DESCENT_SCAN_M]
    jobs += [TerrainJob(pc, f"trot_stairs_{d}_{round(r * 100)}cm", {**STAIRS, "rise_m": r, "direction": d}, TROT_GAIT,
                        TROT_STAIRS_VX_MPS, min(TROT_S, cap)) for r in TROT_RISE_SCAN_M for d in ("up", "down")]
    results = run_jobs(jobs, settings.jobs, "terrain")
    runs, logs = [], {}
    for job, (log, m) in zip(jobs, results, strict=True):
        steps = m.pop("_steps")
        row = {"name": job.name, "terrain": describe(scenario_for(pc, terrain=job.terrain).ground), "gait": job.gait,
               "command_vx_mps": job.vx_mps, **m}
        if job.gait == CLIMBING_GAIT:
            row["torso_height_m"] = job.height_m or robot(settings.robot).spec.standing_height_m
        runs.append(row)
        logs[job.name] = (log, steps, job)
    climbed, climb_scan = largest_rise_held(runs, "up")
    descended, descent_scan = largest_rise_held(runs, "down")
    trot_up, trot_scan = largest_rise_held(runs, "up", TROT_GAIT)
    trot_down, _ = largest_rise_held(runs, "down", TROT_GAIT)
    result = {"runs": runs, "max_rise_climbed_m": climbed, "rise_scan_m": climb_scan,
              "max_rise_descended_m": descended, "descent_scan_m": descent_scan,
              "max_rise_by_gait": {CLIMBING_GAIT: {"up": climbed, "down": descended},
                                   TROT_GAIT: {"up": trot_up, "down": trot_down}},
              "trot_rise_scan_m": trot_scan, "trot_stairs_vx_mps": TROT_STAIRS_VX_MPS,
              "trot_rise_scan_runs": [job.name for job in jobs if job.gait == TROT_GAIT and job.terrain["kind"] == "stairs"],
              "steep_stairs_walk": {"above_rise_m": 0.10, "torso_height_m": STEEP_STAIRS_HEIGHT_M,
                                    "command_vx_mps": STEEP_STAIRS_VX_MPS, "duration_s": STEEP_STAIRS_S},
              "steep_descent_walk": {"above_rise_m": 0.10, "torso_height_m": STEEP_DESCENT_HEIGHT_M,
                                     "command_vx_mps": STEEP_STAIRS_VX_MPS, "duration_s": STEEP_STAIRS_S},
              "edge_margin_m": TERRAIN_EDGE_MARGIN_M,
              "planned_edge_margin_m": TERRAIN_EDGE_MARGIN_M + robot(settings.robot).foot_radius,
              "swing_window": list(SWING_WINDOW), "seed": settings.seed, "robot": settings.robot}
    write_json(out, "terrain", result)
    _plot(logs, out)
    if settings.video:

        frame_strip(out / "terrain_walk_stairs_up_10cm.mp4", out, (6.0, 12.0, 18.0, 24.0), name="terrain_frames",
                    title="The static walk up six 10 cm stairs (ANYmal B, the P.C., 0.1 m/s)")
    return result


def largest_rise_held(runs: list[dict[str, Any]], direction: str,
                      gait: str = CLIMBING_GAIT) -> tuple[float | None, list[float]]:
    """The largest stair rise [m] of ``gait``'s ``direction`` ("up" or "down") rows below which no row fell (None
    when the lowest fell), and the rises those rows cover, sorted."""
    by_rise: dict[float, bool] = {}
    for row in runs:
        t = row["terrain"]
        if row["gait"] == gait and t["kind"] == "stairs" and t["direction"] == direction:
            rise = round(t["rise_m"], 3)
            by_rise[rise] = by_rise.get(rise, True) and not row["fell"]
    held = None
    for rise in sorted(by_rise):
        if not by_rise[rise]:
            break
        held = rise
    return held, sorted(by_rise)


def _plot(logs: dict, out: Path) -> None:
    """Side views: the terrain under the torso's path, the torso and the footholds (x, z)."""
    names = [run[0] for run in RUNS]
    fig, axes = plt.subplots(len(names), 1, figsize=(10, 2.2 * len(names)))
    for ax, name in zip(axes, names, strict=True):
        log, steps, job = logs[name]
        terrain = scenario_for(job.settings, terrain=job.terrain).ground
        x = np.linspace(-0.5, max(3.2, float(log.base_pos[:, 0].max()) + 0.6), 600)
        h = terrain.heights_and_normals(np.c_[x, np.zeros_like(x)])[0]
        ax.fill_between(x, h, h.min() - 0.05, color="0.85", step="post" if job.terrain["kind"] != "heightfield" else None)
        ax.plot(log.base_pos[:, 0], log.base_pos[:, 2], lw=1.0, color="k", label="torso")
        for leg, colour in enumerate(("tab:blue", "tab:orange", "tab:green", "tab:red")):
            p = np.array([s for k, s in steps if k == leg]).reshape(-1, 3)
            ax.plot(p[:, 0], p[:, 2], ".", ms=4, color=colour)
        ax.set_title(f"{name}{' (fell)' if log.fell else ''}", fontsize=9)
        ax.set_ylabel("z [m]")
        ax.set_aspect("equal", adjustable="datalim")
    axes[-1].set_xlabel("x [m] (dots: footholds, LF/LH/RF/RH)")
    fig.suptitle("Terrain: side view of the torso and the footholds over the terrain (y = 0 profile)")
    fig.tight_layout()
    savefig(fig, out, "terrain")


def summary(result: dict[str, Any]) -> str:
    """One line of ``quad-eval``'s output for a result of :func:`run`."""
    return "terrain " + "  ".join(
        f"{r['name']}: {'fell at ' + format(r['fall_time_s'], '.1f') + ' s' if r['fell'] else 'ok'} "
        f"({100 * (r['progress_ratio'] or 0):.0f} %)" for r in result["runs"]) + (
        f"  max rise climbed: {result['max_rise_climbed_m']} m") + (
        f"  max rise descended: {result['max_rise_descended_m']} m" if "max_rise_descended_m" in result else "")
