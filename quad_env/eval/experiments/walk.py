"""Static walking on flat ground: tracking, QP cost, stance-foot slip."""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import re
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import multiprocessing
from concurrent.futures import ProcessPoolExecutor, as_completed

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin
from tqdm.auto import tqdm

from controllers.gaits.geometry import foot_contact_points  # noqa: E402
from controllers.gaits.registry import DEFAULT_GAIT, gait_entry  # noqa: E402
from controllers.robots.legs import LEGS  # noqa: E402
from quad_env.eval.driver import run_controller  # noqa: E402
from quad_env.eval.experiments.common import (  # noqa: E402
    Settings,
    make_controller,
    make_env,
    make_gait,
    robot,
    savefig,
    scenario_for,
    video_path,
    write_json,
)
from quad_env.metrics import (  # noqa: E402
    at_friction_cone,
    early_swing,
    friction_ratios,
    lightly_loaded,
    normal_components,
    rmse,
    settled_stance_slip_speeds,
    stance_slip_distances,
    stance_slip_speeds,
    uniform_normal,
    walked,
)
from quad_env.odometry import Odometer  # noqa: E402
from quad_env.processes import die_with_parent  # noqa: E402
from quad_env.sim.scene import ScenarioConfig  # noqa: E402

DEFAULT_DURATION_S = 30.0


def _per_foot(ratios: dict[str, np.ndarray], statistic) -> dict[str, float]:
    return {leg: float(statistic(r)) if r.size else 0.0 for leg, r in ratios.items()}


def slip_breakdown(foot_vel, stance, measured, predicted, dt: float, normals, floor_mu: float) -> dict[str, Any]:
    """Where the stance feet slid and how close to the floor's cone they worked (the ice experiment's "why").

    Args: per-tick foot velocities (T×4×3) [m/s], stance flags (T×4), measured and predicted contact
    forces (T×4×3) [N], the tick [s], the ground normal under each foot (T×4×3), the floor's friction
    coefficient.
    """
    slip = stance_slip_distances(foot_vel, stance, dt, normals)
    light = lightly_loaded(measured, normals)
    three_feet = (np.sum(stance, axis=1) == 3)[:, None]  # another leg is swinging
    at_cone = at_friction_cone(measured, stance, normals, floor_mu)
    light_stance = light & stance.astype(bool)
    force_error = np.linalg.norm(measured - predicted, axis=-1)[light_stance]
    demanded = {leg: friction_ratios(predicted[:, [i]], stance[:, [i]], normals[:, [i]]) for i, leg in enumerate(LEGS)}
    return {
        "slip_distance_m": float(np.sum(slip)),
        "slip_distance_per_foot_m": {leg: float(x) for leg, x in zip(LEGS, slip, strict=True)},
        # the part slid while the foot carried < 10 % of the load (see metrics.lightly_loaded)
        "light_load_slip_distance_m": float(np.sum(stance_slip_distances(foot_vel, stance, dt, normals, where=light))),
        "light_load_slip_in_three_stance_m":  # the part while another leg swings
        float(np.sum(stance_slip_distances(foot_vel, stance, dt, normals, where=light & three_feet))),
        # of that, the part while the swing foot accelerates upwards (the first 28 % of the swing)
        "light_load_slip_while_swing_foot_accelerates_up_m": float(np.sum(stance_slip_distances(
            foot_vel, stance, dt, normals, where=light & three_feet & early_swing(stance)[:, None]))),
        # stance foot-ticks whose measured force reached ≥ 99 % of the floor's cone, and those of them lightly loaded
        "floor_cone_ticks": int(np.sum(at_cone)),
        "floor_cone_light_load_ticks": int(np.sum(at_cone & light)),
        # how far MuJoCo's contact force is from the QP's prediction (35) on lightly loaded stance feet
        "light_load_force_error_median_N": float(np.median(force_error)) if force_error.size else 0.0,
        "light_load_normal_force_median_N": float(np.median(normal_components(measured, normals)[light_stance])) if force_error.size
        else 0.0,
        "demanded_friction_ratio_p99_per_foot": _per_foot(demanded, lambda r: np.percentile(r, 99)),
        "demanded_friction_ratio_median_per_foot": _per_foot(demanded, np.median),
    }


HIND_LEGS = (LEGS.index("LH"), LEGS.index("RH"))


def cop_minus_com_in_hind_swings(q, forces, stance, normals, robot_name: str = "anymal_b") -> dict[str, float] | None:
    """Mean of (centre of pressure − whole-body CoM) along the body's heading while a hind leg's swing
    foot accelerates upwards (``metrics.early_swing``) and over the rest of its swing [m] (negative:
    the CoP behind the CoM), on a flat floor.

    The CoP is MuJoCo's measured normal forces on the feet's contact points (``gait.foot_contact_points``
    of the logged ``q``);
    the CoM is Pinocchio's. The lifting foot's upward acceleration pushes the torso down at the hind
    hip and moves the CoP behind the CoM, away from the front foot diagonal to the swinging leg (the
    ice experiment's light-load slip). Args: q (T×19), forces (T×4×3) [N], stance (T×4) flags, the
    ground normal under each foot (T×4×3). None unless the ground is one flat floor.
    """

    normal = uniform_normal(normals)
    if normal is None or abs(normal[2] - 1.0) > 1e-9:
        return None
    stance = np.asarray(stance, dtype=bool)
    early = early_swing(stance)
    hind = np.any(~stance[:, HIND_LEGS], axis=1) & (np.sum(stance, axis=1) == 3)
    rb = robot(robot_name)
    data = rb.create_data()
    out = {}
    for key, ticks in (("swing_foot_accelerating_up", hind & early), ("rest_of_swing", hind & ~early)):
        offsets = []
        for k in np.flatnonzero(ticks):
            com = pin.centerOfMass(rb.model, data, q[k])
            feet = foot_contact_points(rb, q[k], normal)
            fn = forces[k, :, 2] * stance[k]
            if fn.sum() <= 0.0:
                continue
            cop = fn @ feet[:, :2] / fn.sum()
            R = pin.Quaternion(np.array(q[k][3:7])).toRotationMatrix()
            heading = R[:2, 0] / np.linalg.norm(R[:2, 0])
            offsets.append((cop - com[:2]) @ heading)
        out[key] = float(np.mean(offsets)) if offsets else 0.0
    return out


def walk_metrics(log, settings: Settings, scenario: ScenarioConfig, start_s: float, qp_failures: int) -> dict[str, Any]:
    """The walking metrics of a rollout (shared by walk, ice, friction-sweep and payload)."""
    walking = log.t >= start_s
    if not walking.any():  # fell (or stopped) before walking began: measure what there is
        walking = np.ones(len(log.t), dtype=bool)
    err = log.torso_error[:, :3]
    n = log.normals[walking]  # the ground normal under each foot, per tick
    speeds = stance_slip_speeds(log.foot_vel[walking], log.stance[walking], n)
    ratios = friction_ratios(log.contact_measured[walking], log.stance[walking], n)
    demanded = friction_ratios(log.contact_predicted[walking], log.stance[walking], n)
    walked_s = max(0.0, float(log.t[-1]) - start_s) if len(log.t) else 0.0
    slips = slip_breakdown(log.foot_vel[walking], log.stance[walking], log.contact_measured[walking],
                           log.contact_predicted[walking], scenario.control_dt_s, n, scenario.floor_mu)
    return {
        "fell": log.fell,
        "robot": settings.robot,
        "duration_s": float(log.t[-1] + scenario.control_dt_s) if len(log.t) else 0.0,
        "gait": settings.gait,
        "command_vx_mps": settings.command_vx_mps,
        "command_vy_mps": settings.command_vy_mps,
        "yaw_rate_radps": settings.yaw_rate_radps,
        "commanded_distance_m": settings.command_vx_mps * walked_s,
        "distance_m": float(log.base_pos[-1, 0] - log.base_pos[0, 0]),
        "tracking_rmse_m": {k: float(v) for k, v in zip("xyz", rmse(err[walking]), strict=True)},
        "tracking_max_m": {k: float(v) for k, v in zip("xyz", np.abs(err[walking]).max(axis=0), strict=True)},
        "orientation_rmse_rad": float(rmse(np.linalg.norm(log.torso_error[walking, 3:], axis=1))),
        "qp_cost_mean": float(np.mean(log.qp_cost[walking])),
        "qp_cost_max": float(np.max(log.qp_cost[walking])),
        "max_stance_slip_speed_mps": float(speeds.max()) if speeds.size else 0.0,
        **slips,
        "cop_minus_com_in_hind_swings_m": cop_minus_com_in_hind_swings(
            log.q[walking], log.contact_measured[walking], log.stance[walking], n, log.robot),
        "max_friction_ratio": float(ratios.max()) if ratios.size else 0.0,
        "demanded_friction_ratio_max": float(demanded.max()) if demanded.size else 0.0,
        "demanded_friction_ratio_p99": float(np.percentile(demanded, 99)) if demanded.size else 0.0,
        "qp_failures": int(qp_failures),
        "floor_mu": scenario.floor_mu,
        "controller_mu": settings.controller_mu,
        "controller": settings.controller,
        "regulariser": settings.qp_regulariser,
        "seed": settings.seed,
        "tick_us_median": float(np.median(log.tick_us)),
    }


def rollout(settings: Settings, scenario: ScenarioConfig, duration: float, name: str, config=None, out: Path | None = None,
            reset_noise_scale: float | None = None):
    """Walk ``duration`` seconds in ``scenario``; returns (log, metrics). Writes ``out/<name>.mp4`` with --video."""
    env = make_env(scenario, render=settings.video and out is not None, reset_noise_scale=reset_noise_scale)
    controller = make_controller(settings, config)
    gait = make_gait(settings, scenario)
    video = video_path(settings, out, re.sub(r"[^A-Za-z0-9_.-]+", "_", name)) if out is not None else None
    log = run_controller(env, controller, gait, duration, settings.seed, settings.progress, name, video,
                         realism=settings.realism)
    return log, walk_metrics(log, settings, scenario, gait.config.start_s, controller.qp_failures)


@dataclasses.dataclass(frozen=True)
class RolloutJob:
    """One independent rollout: the arguments of :func:`rollout`."""

    settings: Settings
    scenario: ScenarioConfig
    duration: float
    name: str
    config: Any = None
    out: Path | None = None
    reset_noise_scale: float | None = None

    def __call__(self):
        return rollout(self.settings, self.scenario, self.duration, self.name, self.config, self.out,
                       self.reset_noise_scale)


def _init_worker(level: int, parent_pid: int) -> None:
    """A rollout worker: logs as its parent does, and ends when its parent ends."""
    die_with_parent(parent_pid)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")


def run_jobs(jobs: list[RolloutJob], workers: int = 1, desc: str = "rollouts") -> list:
    """(log, metrics) of every job, in order. With ``workers`` > 1 they run in that many processes (each
    rollout is seeded and bit-identical in any process); the bar then counts finished rollouts."""
    workers = min(workers, len(jobs))
    if workers <= 1:
        return [job() for job in jobs]


    quiet = [dataclasses.replace(job, settings=dataclasses.replace(job.settings, progress=False)) for job in jobs]
    results: list = [None] * len(jobs)
    level = logging.getLogger().getEffectiveLevel()  # the workers log as this process does (quad-eval -v)
    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                             initializer=_init_worker, initargs=(level, os.getpid())) as pool:
        futures = {pool.submit(job): k for k, job in enumerate(quiet)}
        bar = tqdm(total=len(jobs), desc=desc, unit="rollout", disable=not jobs[0].settings.progress, leave=False)
        for future in as_completed(futures):
            results[futures[future]] = future.result()
            bar.update()
        bar.close()
    return results


def controller_mu_jobs(settings: Settings, floor_mu: float, controller_mus, duration: float, label: str,
                       out: Path | None = None, config=None) -> list[RolloutJob]:
    """One walk per controller friction coefficient on a floor of ``floor_mu``."""
    scenario = scenario_for(settings, floor_mu=floor_mu)
    return [RolloutJob(dataclasses.replace(settings, controller_mu=mu, floor_mu=floor_mu), scenario, duration,
                       f"{label}_mu{mu}", config, out) for mu in controller_mus]


def controller_mu_series(settings: Settings, floor_mu: float, controller_mus, duration: float, label: str,
                         out: Path | None = None, config=None):
    """Walk once per controller friction coefficient on a floor of ``floor_mu``; {μ: (log, metrics)}."""
    jobs = controller_mu_jobs(settings, floor_mu, controller_mus, duration, label, out, config)
    return jobs[0].scenario, dict(zip(controller_mus, run_jobs(jobs, settings.jobs, label), strict=True))


VELOCITY_FROM_S = 1.0
"""The walk experiment's mean velocity is measured from this long after its gait starts moving [s]."""
TROT_VELOCITY_ERROR_MPS = 0.1
TROT_SLIP_MPS = 0.1
"""The trot's claims (its measured envelope, ``controllers.gaits.trot.TROT_ENVELOPE``): mean velocity within 0.1 m/s
of the command, settled stance slip under 0.1 m/s."""


def velocity_metrics(log, settings: Settings, start_s: float, dt: float) -> dict[str, Any]:
    """The mean heading-frame velocity of the rollout from ``start_s`` + :data:`VELOCITY_FROM_S` (vx, vy [m/s], yaw
    rate [rad/s]; quad_env.odometry), its distance from the command ([m/s], [rad/s]), the fall time and the stance slip
    after each stance's first 20 ms (from the reset's settling on, as the trot experiment measures it)."""
    first = int(np.searchsorted(log.t, start_s + VELOCITY_FROM_S)) if len(log.t) else 0
    odometer = Odometer(start=first)
    for k in range(len(log.t)):
        odometer.update(k, float(log.t[k]), log.q[k])
    moved = first < len(log.t) - 1
    vx, vy, wz = odometer.mean_velocity()
    command = (settings.command_vx_mps, settings.command_vy_mps, settings.yaw_rate_radps)
    settled = settled_stance_slip_speeds(log.t, log.foot_vel, log.stance, log.normals, dt)
    return {
        "command": {"vx_mps": command[0], "vy_mps": command[1], "yaw_rate_radps": command[2]},
        "mean_velocity": {"vx_mps": vx, "vy_mps": vy, "yaw_rate_radps": wz} if moved else None,
        "velocity_error_mps": float(math.hypot(vx - command[0], vy - command[1])) if moved else None,
        "yaw_rate_error_radps": float(abs(wz - command[2])) if moved else None,
        "fall_time_s": log.fall_time_s,
        "max_settled_stance_slip_speed_mps": float(settled.max()) if settled.size else 0.0,
    }


def _walk_claim(w: dict[str, Any]) -> tuple[str, str, bool]:
    return ("static walk: no fall, ≥ 80 % of the commanded distance, z RMSE < 20 mm, stance slip < 0.05 m/s",
            f"{w['distance_m']:.2f} of {w['commanded_distance_m']:.2f} m, z RMSE {1e3 * w['tracking_rmse_m']['z']:.1f} mm, "
            f"slip {w['max_stance_slip_speed_mps']:.3f} m/s",
            walked(w) and w["tracking_rmse_m"]["z"] < 0.02 and w["max_stance_slip_speed_mps"] < 0.05)


def _trot_claim(w: dict[str, Any]) -> tuple[str, str, bool]:
    m, err = w.get("mean_velocity"), w.get("velocity_error_mps")
    measured = ("fell" if w["fell"] else "") if m is None else (
        f"v = ({m['vx_mps']:.2f}, {m['vy_mps']:.2f}) m/s, {m['yaw_rate_radps']:.2f} rad/s (error {err:.3f} m/s), settled "
        f"slip {w['max_settled_stance_slip_speed_mps']:.3f} m/s, {w['qp_failures']} QP failures")
    ok = (not w["fell"] and err is not None and err < TROT_VELOCITY_ERROR_MPS and w["qp_failures"] == 0
          and w["max_settled_stance_slip_speed_mps"] < TROT_SLIP_MPS)
    return (f"trot: no fall, no QP failure, mean velocity within {TROT_VELOCITY_ERROR_MPS} m/s of the command (heading "
            f"frame), settled stance slip < {TROT_SLIP_MPS} m/s", measured, ok)


def _no_fall_claim(w: dict[str, Any]) -> tuple[str, str, bool]:
    return (f"{w['gait']}: no fall", "fell" if w["fell"] else f"{w['distance_m']:.2f} m", not w["fell"])


CLAIMS = {"walk": _walk_claim, "trot": _trot_claim}
"""The claims a walk-experiment run is judged by, per gait (a gait without its own: no fall)."""


def claim(result: dict[str, Any]) -> tuple[str, str, bool]:
    """(claim, measured, held) of a walk-experiment result, by the claims of the gait it ran."""
    return CLAIMS.get(result.get("gait", DEFAULT_GAIT), _no_fall_claim)(result)


def run(settings: Settings, out: Path, name: str = "walk") -> dict[str, Any]:
    """Walk (``settings.gait``: the static walk or the trot) for ``duration_s`` (default 30 s) at the settings'
    command; write ``<name>.json`` and ``.png``. The result has the mean heading-frame velocity, its error and the fall
    time beside the walking metrics; the report judges it by its gait's claims (:func:`claim`)."""
    duration = settings.duration_s or DEFAULT_DURATION_S
    scenario = scenario_for(settings, floor_mu=settings.floor_mu, payload_kg=settings.payload_kg)
    log, result = rollout(settings, scenario, duration, name, out=out)
    result.update(velocity_metrics(log, settings, gait_entry(settings.gait).start_s, scenario.control_dt_s))
    write_json(out, name, result)
    err = log.torso_error[:, :3]
    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for k, axis in enumerate("xyz"):
        ax[0].plot(log.t, 1e3 * err[:, k], label=f"{axis} error")
    ax[0].set_ylabel("torso error [mm]")
    ax[0].legend(ncol=3)
    ax[1].plot(log.t, log.qp_cost)
    ax[1].set_ylabel("QP cost ‖PSᵀτ − τm‖ [N·m]")
    ax[2].plot(log.t, log.base_pos[:, 0], label="torso x")
    ax[2].plot(log.t, log.torso_ref[:, 0], "--", label="reference x")
    ax[2].set_ylabel("x [m]")
    ax[2].set_xlabel("time [s]")
    ax[2].legend()
    fig.suptitle(f"{gait_entry(settings.gait).label} ({settings.controller}) at ({settings.command_vx_mps} m/s, "
                 f"{settings.command_vy_mps} m/s, "
                 f"{settings.yaw_rate_radps} rad/s), floor μ = {settings.floor_mu}, "
                 f"controller μ = {settings.controller_mu}")
    savefig(fig, out, name)
    return result


def summary(result: dict[str, Any]) -> str:
    """One line of ``quad-eval``'s output for a result of :func:`run`."""
    r = result["tracking_rmse_m"]
    return (f"walk   fell={result['fell']!s:5}  distance={result['distance_m']:.3f} m of "
            f"{result['commanded_distance_m']:.3f}  rmse x/y/z={1e3 * r['x']:.1f}/{1e3 * r['y']:.1f}/"
            f"{1e3 * r['z']:.1f} mm  max_slip={result['max_stance_slip_speed_mps']:.4f} m/s  "
            f"qp_cost_mean={result['qp_cost_mean']:.3f}  qp_failures={result['qp_failures']}")
