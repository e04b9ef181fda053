"""The trot (the paper's future work): commanded body velocities, a slippery floor, the HQP, pushes.

Every run trots ``DEFAULT_DURATION_S`` from a stand (ANYmal B, ``controllers.gaits.trot.TrotGait``); the velocities are
measured over whole gait periods after the command's ramp (``MEASURE_AFTER_S``), in the heading frame. Runs may
command beyond the trot's measured envelope (``TrotConfig.beyond_envelope``): they are the envelope's measurement.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import imageio.v2 as imageio
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from controllers.gaits.schedule import GaitSchedule, Phase
from controllers.gaits.trot import TROT_ENVELOPE  # noqa: E402
from controllers.robots.legs import LEGS
from quad_env.eval.driver import run_controller  # noqa: E402
from quad_env.eval.envelope.rollout import DIRECTIONS_DEG, random_phase_offset_s  # noqa: E402
from quad_env.eval.envelope.rollout import push_axis as envelope_push_axis  # noqa: E402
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
from quad_env.eval.experiments.walk import run_jobs  # noqa: E402
from quad_env.metrics import settled_stance_slip_speeds  # noqa: E402
from quad_env.odometry import heading_frame, heading_of  # noqa: E402
from quad_env.sim.scene import Push  # noqa: E402

GAIT = "trot"
"""The gait this experiment measures (a key of controllers.gaits.registry.GAITS)."""
DEFAULT_DURATION_S = 20.0
MEASURE_AFTER_S = 2.5
"""Velocities and errors are measured after this time [s]: the stand (0.5 s) and the command's ramp (1 m/s²)."""
SETTLE_S = 0.25
"""Stance slip counts from this time [s]: the env's reset drops the standing robot onto the floor at t = 0 and its
feet settle (the trot's first lift-off is at 0.5 s)."""
PC_ONLY = "the trot experiment picks its own controllers (the P.C.'s runs and one HQP run)"
"""Why ``all`` with ``--controller hqp`` skips it (named alone, it runs as always)."""

RUNS = (  # name, controller, floor μ, controller μ, (vx, vy, yaw rate)
    ("forward_1.0", "pc", 1.0, 0.5, (1.0, 0.0, 0.0)),
    ("backward_0.5", "pc", 1.0, 0.5, (-0.5, 0.0, 0.0)),
    ("lateral_0.4", "pc", 1.0, 0.5, (0.0, 0.4, 0.0)),
    ("turn_1.0", "pc", 1.0, 0.5, (0.0, 0.0, 1.0)),
    ("combined", "pc", 1.0, 0.5, (0.6, 0.2, 0.5)),
    ("forward_0.6_floor_mu_0.5", "pc", 0.5, 0.4, (0.6, 0.0, 0.0)),
    ("hqp_forward_0.5", "hqp", 1.0, 0.5, (0.5, 0.0, 0.0)),
)
PUSH_IMPULSES_NS = (15.0, 20.0, 25.0, 30.0)
"""Pushes of 0.15 s during a 0.5 m/s trot, each direction: the trot issue's 15 N·s and up to its 30 N·s anchor (what
legged_gym's 1 m/s pushes are for ANYmal); ``max_impulse_survived_Ns`` is the largest without a fall."""
PUSH_DURATION_S = 0.15
PUSHES = tuple((impulse, direction, PUSH_DURATION_S) for direction in ("lateral", "forward") for impulse in PUSH_IMPULSES_NS)
"""(impulse [N·s], direction, duration [s])."""
PUSH_START_S = 5.0
ESTIMATE_AFTER_S = 0.2
"""The P.C.'s estimate of a push, Kd·e along it less its mean over the 0.5 s before (the trot's steady lag), is
reported as its mean during the push (``estimated_force_N``) and its peak up to this long after it
(``estimated_force_peak_N``) [s]. Neither is a force measurement for a push this short: the body takes most of the
impulse as momentum, and the trot keeps its torso reference within ``max_position_lead_m`` of the body, so Kd·e
cannot exceed Kd × 5 cm = 50 N."""
PUSH_AT_SPEED_CASES = ((1.0, 20.0), (0.5, 30.0))
"""(trot speed [m/s], impulse [N·s]) of the trot issue's pushes at speed: 0.15 s pushes from each of the eight
horizontal directions (:data:`quad_env.eval.envelope.rollout.DIRECTIONS_DEG`) on :data:`PUSH_AT_SPEED_SEEDS` reset
seeds (from ``--seed`` on); run by the full-length experiment only (``--duration`` ≥ 20 s, as ``make eval``)."""
PUSH_AT_SPEED_SEEDS = 5
PUSH_AT_SPEED_START_S = 3.0
"""A push at speed starts at a seeded random time within one gait cycle after this [s] (the envelope's random phase:
the same time for every direction and speed of a seed)."""
PUSH_AT_SPEED_DURATION_S = 8.0
"""How long each push-at-speed run trots [s]; every fall measured came within 1.5 s of the push."""
SWITCHING = (  # gait, duration [s], command (vx, vy, yaw rate): the trot issue's stand → walk → stand → trot → stand
    ("stand", 3.0, (0.0, 0.0, 0.0)),
    ("walk", 10.0, (0.1, 0.0, 0.0)),
    ("stand", 3.0, (0.0, 0.0, 0.0)),
    ("trot", 15.0, (0.6, 0.0, 0.0)),
    ("stand", 9.0, (0.0, 0.0, 0.0)),
)
SWITCH_WINDOW_S = 0.1
"""QP failures "at a switch" are those within this time of it [s]."""


@dataclass(frozen=True)
class TrotJob:
    """One trot rollout (picklable, for ``--jobs``): returns (log, metrics)."""

    settings: Settings
    name: str
    floor_mu: float
    command: tuple[float, float, float]
    duration_s: float
    push: tuple[float, str, float] | None = None
    out: Path | None = None  # where the run's video goes with --video
    push_start_s: float = PUSH_START_S

    def __call__(self):
        if self.name == "switching":
            return self._switching()
        pushes = ()
        if self.push is not None:
            impulse, direction, dur = self.push
            pushes = (Push(start_s=self.push_start_s, duration_s=dur, force_N=tuple(impulse / dur * push_axis(direction))),)
        scenario = scenario_for(self.settings, floor_mu=self.floor_mu, pushes=pushes)
        vx, vy, w = self.command
        settings = self.settings.replace(gait=GAIT, command_vx_mps=vx, command_vy_mps=vy, yaw_rate_radps=w)
        gait = make_gait(settings, scenario, beyond_envelope=True)
        video = video_path(self.settings, self.out, f"trot_{self.name}") if self.out is not None else None
        log = run_controller(make_env(scenario, render=video is not None), make_controller(settings), gait,
                             self.duration_s, self.settings.seed, self.settings.progress, self.name, video,
                             realism=self.settings.realism)
        return log, trot_metrics(log, self.command, gait.config.period_s, scenario.control_dt_s)


    def _switching(self):
        """The 40 s run of :data:`SWITCHING` (the trot's controller gains throughout)."""

        scenario = scenario_for(self.settings)
        phases = [Phase(g, d, *cmd) for g, d, cmd in SWITCHING]
        schedule = GaitSchedule(robot(scenario.robot), phases, terrain=scenario.ground)
        video = video_path(self.settings, self.out, "trot_switching") if self.out is not None else None
        log = run_controller(make_env(scenario, render=video is not None), make_controller(self.settings, gait=GAIT), schedule,
                             self.duration_s, self.settings.seed, self.settings.progress, self.name, video,
                             realism=self.settings.realism)
        failed = np.asarray(log.qp_failed, dtype=bool)
        near = np.zeros(len(log.t), dtype=bool)
        for sw in schedule.switches:
            near |= np.abs(log.t - sw.t) <= SWITCH_WINDOW_S
        return log, {
            "phases": [{"gait": g, "duration_s": d, "command": dict(zip(("vx_mps", "vy_mps", "yaw_rate_radps"), cmd,
                                                                         strict=True))} for g, d, cmd in SWITCHING],
            "switches": [{"t_s": sw.t, "from": SWITCHING[sw.from_phase][0], "to": SWITCHING[sw.to_phase][0]}
                         for sw in schedule.switches],
            "fell": bool(log.fell), "fall_time_s": log.fall_time_s,
            "duration_s": float(log.t[-1] + scenario.control_dt_s) if len(log.t) else 0.0,
            "distance_m": float(np.linalg.norm(log.base_pos[-1, :2] - log.base_pos[0, :2])) if len(log.t) else 0.0,
            "qp_failures": int(failed.sum()), "qp_failures_at_switches": int((failed & near).sum()),
            "switch_window_s": SWITCH_WINDOW_S,
        }


def yaw_angles(q: np.ndarray) -> np.ndarray:
    """The base's heading (yaw about world z) at each configuration of ``q`` (…×nq, Pinocchio's x, y, z, w
    quaternion), unwrapped [rad]."""
    return np.unwrap([heading_of(qi) for qi in q])


def _heading_velocities(log, period_s: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times, the body velocity in the heading frame (vx, vy) and the yaw rate, each averaged over one gait period
    (a moving window) so that the strides' oscillation does not count as tracking error."""
    yaw = yaw_angles(log.q)
    n = max(1, int(round(period_s / dt)))
    if len(log.t) <= n:
        return np.zeros(0), np.zeros((0, 2)), np.zeros(0)
    dp = (log.base_pos[n:, :2] - log.base_pos[:-n, :2]) / (n * dt)
    dyaw = (yaw[n:] - yaw[:-n]) / (n * dt)
    mid = 0.5 * (yaw[n:] + yaw[:-n])
    v_h = np.c_[heading_frame(np.cos(mid), np.sin(mid), dp[:, 0], dp[:, 1])]
    return log.t[n:] - 0.5 * n * dt, v_h, dyaw


def trot_metrics(log, command, period_s: float, dt: float) -> dict[str, Any]:
    t, v_h, yaw_rate = _heading_velocities(log, period_s, dt)
    steady = t >= MEASURE_AFTER_S
    cmd = np.asarray(command, dtype=float)
    if steady.any():
        mean = {"vx_mps": float(v_h[steady, 0].mean()), "vy_mps": float(v_h[steady, 1].mean()),
                "yaw_rate_radps": float(yaw_rate[steady].mean())}
        err_xy = float(np.sqrt(np.mean(np.sum((v_h[steady] - cmd[:2]) ** 2, axis=1))))
        err_yaw = float(np.sqrt(np.mean((yaw_rate[steady] - cmd[2]) ** 2)))
    else:  # fell before the measuring window
        mean = {"vx_mps": None, "vy_mps": None, "yaw_rate_radps": None}
        err_xy = err_yaw = None
    # Stance slip after the first 20 ms of each stance (touch-down impacts excluded), as the trot issue measures it.
    speeds = settled_stance_slip_speeds(log.t, log.foot_vel, log.stance, log.normals, dt, from_s=SETTLE_S)
    return {
        "fell": bool(log.fell),
        "fall_time_s": log.fall_time_s,
        "duration_s": float(log.t[-1] + dt) if len(log.t) else 0.0,
        "mean_velocity": mean,
        "velocity_error_rmse": {"xy_mps": err_xy, "yaw_radps": err_yaw},
        "distance_m": float(np.linalg.norm(log.base_pos[-1, :2] - log.base_pos[0, :2])) if len(log.t) else 0.0,
        "max_stance_slip_speed_mps": float(speeds.max()) if speeds.size else 0.0,
        "qp_failures": int(np.sum(log.qp_failed)),
        "tick_us_median": float(np.median(log.tick_us)) if len(log.tick_us) else 0.0,
        "_velocity_trace": (t, v_h, yaw_rate),
    }


def push_axis(direction: str) -> np.ndarray:
    """The unit push direction (world) of ``direction``: "lateral" (+y) or a key of
    :data:`quad_env.eval.envelope.rollout.DIRECTIONS_DEG` ("forward" is +x)."""
    return np.array([0.0, 1.0, 0.0]) if direction == "lateral" else envelope_push_axis(direction)


def push_at_speed_start_s(seed: int) -> float:
    """When a push at speed starts for reset seed ``seed`` [s]: :data:`PUSH_AT_SPEED_START_S` plus the envelope's
    seeded random phase within one cycle of the trot."""
    return PUSH_AT_SPEED_START_S + random_phase_offset_s(seed, GAIT)


def push_at_speed_jobs(settings: Settings) -> list[TrotJob]:
    """The runs of :data:`PUSH_AT_SPEED_CASES`: every case, direction and seed."""
    return [TrotJob(dataclasses.replace(settings, controller="pc", seed=seed), f"push_at_{speed:g}_{direction}_s{seed}",
                    1.0, (speed, 0.0, 0.0), PUSH_AT_SPEED_DURATION_S, (impulse, direction, PUSH_DURATION_S),
                    push_start_s=push_at_speed_start_s(seed))
            for speed, impulse in PUSH_AT_SPEED_CASES for direction in DIRECTIONS_DEG
            for seed in range(settings.seed, settings.seed + PUSH_AT_SPEED_SEEDS)]


def pushes_at_speed(jobs: list[TrotJob], metrics: list[dict[str, Any]]) -> dict[str, Any]:
    """``trot.json``'s ``pushes_at_speed``: per case and direction every seed's run and the falls."""
    cases = []
    for speed, impulse in PUSH_AT_SPEED_CASES:
        for direction in DIRECTIONS_DEG:
            runs = [{"seed": job.settings.seed, "push_start_s": job.push_start_s, "fell": m["fell"],
                     "fall_time_s": m["fall_time_s"], "qp_failures": m["qp_failures"]}
                    for job, m in zip(jobs, metrics, strict=True)
                    if job.command[0] == speed and job.push[0] == impulse and job.push[1] == direction]
            cases.append({"speed_mps": speed, "impulse_Ns": impulse, "direction": direction, "runs": runs,
                          "falls": sum(r["fell"] for r in runs)})
    return {"duration_s": PUSH_DURATION_S, "run_s": PUSH_AT_SPEED_DURATION_S, "start_after_s": PUSH_AT_SPEED_START_S,
            "seeds": sorted({j.settings.seed for j in jobs}), "cases": cases,
            "falls": {f"{speed:g}_mps_{impulse:g}Ns": sum(c["falls"] for c in cases
                                                            if (c["speed_mps"], c["impulse_Ns"]) == (speed, impulse))
                      for speed, impulse in PUSH_AT_SPEED_CASES}}


def run(settings: Settings, out: Path) -> dict[str, Any]:
    """The runs of :data:`RUNS` and the pushes of :data:`PUSHES`; write ``trot.json`` and ``trot.png``."""
    duration = settings.duration_s or DEFAULT_DURATION_S
    need = PUSH_START_S + 1.0
    if duration < need:
        raise ValueError(f"the trot experiment needs --duration ≥ {need:g} s (its pushes act from {PUSH_START_S:g} s, "
                         f"its velocities are measured from {MEASURE_AFTER_S:g} s); got {duration:g} s")
    jobs = [TrotJob(dataclasses.replace(settings, controller=kind, floor_mu=floor_mu, controller_mu=mu), name, floor_mu,
                    command, duration, out=out) for name, kind, floor_mu, mu, command in RUNS]
    jobs += [TrotJob(dataclasses.replace(settings, controller="pc"), f"push_{direction}_{impulse:g}Ns", 1.0,
                     (0.5, 0.0, 0.0), min(duration, PUSH_START_S + 5.0), (impulse, direction, dur))
             for impulse, direction, dur in PUSHES]
    switching_s = sum(d for _, d, _ in SWITCHING)
    if duration >= DEFAULT_DURATION_S:  # the 40 s switching run belongs to the full-length experiment
        jobs.append(TrotJob(dataclasses.replace(settings, controller="pc"), "switching", 1.0, (0.0, 0.0, 0.0), switching_s,
                            out=out))
    # the pushes at speed belong to the full-length experiment, as the switching run does
    at_speed = push_at_speed_jobs(settings) if duration >= DEFAULT_DURATION_S else []
    results = run_jobs(jobs + at_speed, settings.jobs, "trot")
    at_speed_metrics = [m for _, m in results[len(jobs):]]
    results = results[:len(jobs)]
    dt = scenario_for(settings).control_dt_s
    runs, pushes, traces, switching = [], [], {}, None
    for job, (log, m) in zip(jobs, results, strict=True):
        if job.name == "switching":
            switching = m
            continue
        traces[job.name] = (m.pop("_velocity_trace"), job.command)
        if job.push is None:
            runs.append({"name": job.name, "controller": job.settings.controller, "floor_mu": job.floor_mu,
                         "controller_mu": job.settings.controller_mu,
                         "command": dict(zip(("vx_mps", "vy_mps", "yaw_rate_radps"), job.command, strict=True)), **m})
            continue
        impulse, direction, dur = job.push
        during = (log.t >= PUSH_START_S) & (log.t < PUSH_START_S + dur + 0.05)
        speed = np.linalg.norm(np.diff(log.base_pos[:, :2], axis=0), axis=1) / dt
        axis = 1 if direction == "lateral" else 0
        window = (log.t >= PUSH_START_S) & (log.t < PUSH_START_S + dur)
        after = (log.t >= PUSH_START_S) & (log.t < PUSH_START_S + dur + ESTIMATE_AFTER_S)
        before = (log.t >= PUSH_START_S - 0.5) & (log.t < PUSH_START_S)
        bias = float(np.mean(log.disturbance[before, axis])) if before.any() else 0.0
        pushes.append({"impulse_Ns": impulse, "direction": direction, "duration_s": dur, "fell": m["fell"],
                       "max_base_speed_mps": float(speed[during[1:]].max()) if during[1:].any() else None,
                       "estimated_force_N": float(np.mean(log.disturbance[window, axis])) - bias if window.any() else None,
                       "estimated_force_peak_N": float(np.max(log.disturbance[after, axis])) - bias if after.any() else None,
                       "applied_force_N": impulse / dur})
    survived = {d: max((p["impulse_Ns"] for p in pushes if p["direction"] == d and not p["fell"]), default=None)
                for d in ("lateral", "forward")}
    result = {"runs": runs, "pushes": pushes, "max_impulse_survived_Ns": survived,
              "pushes_at_speed": pushes_at_speed(at_speed, at_speed_metrics) if at_speed else None,
              "switching": switching,
              "duration_s": duration, "seed": settings.seed, "robot": settings.robot,
              "envelope": TROT_ENVELOPE.to_json(), "measure_after_s": MEASURE_AFTER_S}
    write_json(out, "trot", result)
    fig, ax = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for name, ((t, v_h, yaw_rate), cmd) in traces.items():
        line = ax[0].plot(t, v_h[:, 0], lw=0.9, label=name)[0]
        ax[0].axhline(cmd[0], color=line.get_color(), ls="--", lw=0.6)
        ax[1].plot(t, v_h[:, 1], lw=0.9, color=line.get_color())
        ax[1].axhline(cmd[1], color=line.get_color(), ls="--", lw=0.6)
        ax[2].plot(t, yaw_rate, lw=0.9, color=line.get_color())
        ax[2].axhline(cmd[2], color=line.get_color(), ls="--", lw=0.6)
    ax[0].set_ylabel("vx, heading [m/s]")
    ax[1].set_ylabel("vy, heading [m/s]")
    ax[2].set_ylabel("yaw rate [rad/s]")
    ax[2].set_xlabel("time [s] (dashed: command)")
    ax[0].legend(fontsize=7, ncol=3)
    fig.suptitle("Trot: measured (one-period averages) against commanded body velocity")
    savefig(fig, out, "trot")
    if settings.video:
        frame_strip(out / "trot_forward_1.0.mp4", out)
    plot_footholds({job.name: log for job, (log, _) in zip(jobs, results, strict=True) if job.name in FOOTHOLD_RUNS},
                   out, settings.robot)
    return result


def frame_strip(video: Path, out: Path, times_s=(3.0, 3.15, 3.3, 3.45), fps: float = 25.0, name: str = "trot_frames",
                title: str = "Trot at 1 m/s (ANYmal B, the P.C.), a quarter cycle apart") -> None:
    """``<name>.png``: frames of ``video`` at ``times_s`` side by side (default: one trot cycle of 0.6 s)."""

    if not video.exists():
        return
    frames = imageio.mimread(str(video), memtest=False)
    picked = [frames[min(len(frames) - 1, round(t * fps))] for t in times_s]
    fig, axes = plt.subplots(1, len(picked), figsize=(4 * len(picked), 3.2))
    for ax, frame, t in zip(axes, picked, times_s, strict=True):
        ax.imshow(frame)
        ax.set_title(f"t = {t:.2f} s", fontsize=9)
        ax.axis("off")
    fig.suptitle(title)
    savefig(fig, out, name)


FOOTHOLD_RUNS = ("forward_1.0", "lateral_0.4", "turn_1.0", "combined")
"""The runs whose footholds ``trot_footholds.png`` draws."""
LEG_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def plot_footholds(logs: dict[str, Any], out: Path, robot_name: str) -> None:
    """Top view of each run: the torso's path and every touchdown, coloured per leg (``trot_footholds.png``)."""

    fig, axes = plt.subplots(1, max(1, len(logs)), figsize=(4.2 * max(1, len(logs)), 4.4))
    for ax, (name, log) in zip(np.atleast_1d(axes), logs.items(), strict=False):
        ax.plot(log.base_pos[:, 0], log.base_pos[:, 1], color="0.4", lw=0.8, label="torso")
        steps = touchdowns(log, robot_name)
        for leg, label in enumerate(LEGS):
            p = np.array([x for k, x in steps if k == leg]).reshape(-1, 3)
            ax.plot(p[:, 0], p[:, 1], ".", ms=3, color=LEG_COLOURS[leg], label=label)
        ax.set_title(name + (" (fell)" if log.fell else ""), fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
    np.atleast_1d(axes)[0].set_ylabel("y [m]")
    np.atleast_1d(axes)[0].legend(fontsize=7, markerscale=3)
    fig.suptitle("Trot footholds (touchdown points) and the torso's path, top view")
    savefig(fig, out, "trot_footholds")


def summary(result: dict[str, Any]) -> str:
    """One line of ``quad-eval``'s output for a result of :func:`run`."""
    def v(r):
        m = r["mean_velocity"]
        return "fell" if r["fell"] else f"v=({m['vx_mps']:.2f}, {m['vy_mps']:.2f}, {m['yaw_rate_radps']:.2f})"
    return "trot   " + "  ".join(f"{r['name']}: {v(r)}" for r in result["runs"]) + "  pushes: " + "  ".join(
        f"{p['impulse_Ns']:g} N·s {p['direction']}: {'fell' if p['fell'] else 'held'}" for p in result["pushes"]) + (
        "  pushes at speed, falls: " + "  ".join(f"{k}: {v}" for k, v in result["pushes_at_speed"]["falls"].items())
        if result.get("pushes_at_speed") else "")
