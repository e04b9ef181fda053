"""The state estimator on a 1 m/s trot: how well the contact-aided EKF knows the base from noisy sensors alone.

The controller still runs on the simulator's state (this measures the estimator, not the closed loop); beside it the
EKF (:mod:`controllers.state_estimation`) reads the simulated IMU, encoders and joint torques
(:mod:`quad_env.estimated_state`, ideal actuators) and the terrain map its stance feet stand on, nothing else. Per run
(flat floor, ANYmal B, 20 s, the sensors' and the reset's seed ``settings.seed + k``), against the simulator's truth:

* ``velocity_rmse_mps``: RMSE of the base velocity's error vector (world frame), over the whole run;
* ``roll_rmse_deg``, ``pitch_rmse_deg``: RMSE of the roll and pitch errors;
* ``yaw_drift_deg``: the yaw error at the end (yaw is not observable: it drifts);
* ``position_drift_pct``: the base position's error at the end (3-D) over the distance walked, and
  ``horizontal_drift_pct`` / ``height_drift_m`` its parts;
* ``blind_runs``: the same runs with an estimator that does not know the terrain (no eq. E6): its height drifts
  (docs/equations.md §10);
* ``closed_loop``: the stand, the walk at 0.1 m/s and the trot at ±1 m/s, 0.4 m/s sideways and 1 rad/s with the
  gait and the controller on the estimate (ideal actuators), each beside the same run on the simulator's state: fall,
  QP failures, mean velocity in the heading frame, and the estimate's velocity RMSE;
* ``contact_agreement``: the share of ticks and feet where the detected contact (schedule + joint torques) agrees with
  the simulator's (a normal force above 1 N), a diagnostic the estimator never reads.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from quad_env.episode import Episode  # noqa: E402
from quad_env.estimated_state import EstimatedState  # noqa: E402
from quad_env.eval.experiments.common import (  # noqa: E402
    Settings,
    make_controller,
    make_env,
    make_gait,
    savefig,
    scenario_for,
    write_json,
)
from quad_env.eval.experiments.walk import run_jobs  # noqa: E402
from quad_env.metrics import rmse  # noqa: E402
from quad_env.sim.sensors import XSENS_MTI_300, EncoderSpec  # noqa: E402

PC_ONLY = "the estimator is measured beside the proposed controller"
VX_MPS = 1.0
DURATION_S = 20.0
N_SEEDS = 3
TARGETS = {"velocity_rmse_mps": 0.05, "roll_pitch_rmse_deg": 1.0, "yaw_drift_deg": 2.0, "position_drift_pct": 3.0}
"""The acceptance's bounds (issue 41, item 2)."""


@dataclass(frozen=True)
class EstimatorJob:
    """One trot with the estimator beside the controller (picklable, for ``--jobs``): returns (series, metrics)."""

    settings: Settings
    seed: int
    vx_mps: float = VX_MPS
    duration_s: float = DURATION_S
    use_map: bool = True
    """The estimator knows the terrain its stance feet stand on (eq. E6); False: blind."""

    def __call__(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        settings = self.settings.replace(gait="trot", command_vx_mps=self.vx_mps, command_vy_mps=0.0,
                                         yaw_rate_radps=0.0, seed=self.seed)
        scenario = scenario_for(settings)
        gait = make_gait(settings, scenario)
        controller = make_controller(settings)
        env = make_env(scenario)
        env.reset(seed=self.seed)
        episode = Episode.through_env(env, controller, gait)
        episode.reset()
        sim = env.unwrapped.sim
        estimator = EstimatedState(sim, gait.robot, seed=self.seed, terrain=scenario.ground if self.use_map else None)
        estimator.reset()
        rows, agree, tick_us = [], [], []

        def each(tick) -> None:
            _, ref, out, (_, _, _, _, info) = tick
            t0 = time.perf_counter()
            estimator.update(out.tau, ref.stance)  # clipped there to the motors' limit
            tick_us.append(1e6 * (time.perf_counter() - t0))
            truth = sim.robot_state()
            R = pin.Quaternion(np.array(truth.q[3:7])).toRotationMatrix()
            ekf = estimator.ekf
            rpy_error = pin.rpy.matrixToRpy(ekf.R) - pin.rpy.matrixToRpy(R)
            rpy_error = (rpy_error + np.pi) % (2 * np.pi) - np.pi
            rows.append([truth.t, *(ekf.v - R @ truth.v[:3]), *(ekf.r - truth.q[:3]), *rpy_error, *truth.q[:3]])
            agree.append(estimator.detector.contact == (info["contact_forces_N"][:, 2] > 1.0))

        end = episode.run(int(round(self.duration_s * scenario.control_hz)), each)
        a = np.array(rows)
        series = {"t": a[:, 0], "velocity_error": a[:, 1:4], "position_error": a[:, 4:7], "rpy_error": a[:, 7:10]}
        metrics = _metrics(a, np.array(agree), np.array(tick_us), end.fell, self.seed)
        return series, {**metrics, "map": self.use_map}


CLOSED_LOOP = (("stand", "stand", (0.0, 0.0, 0.0), 10.0), ("walk 0.1 m/s", "walk", (0.1, 0.0, 0.0), 20.0),
               ("trot 1 m/s", "trot", (1.0, 0.0, 0.0), 20.0), ("trot -1 m/s", "trot", (-1.0, 0.0, 0.0), 20.0),
               ("trot 0.4 m/s sideways", "trot", (0.0, 0.4, 0.0), 20.0), ("trot 1 rad/s", "trot", (0.0, 0.0, 1.0), 20.0))
"""The motions the controller runs on the estimate, each beside the same run on the simulator's state: (name, gait,
command (vx [m/s], vy [m/s], yaw rate [rad/s]), duration [s])."""


@dataclass(frozen=True)
class ClosedLoopJob:
    """One motion with the controller and the gait on the estimated state, or on the simulator's (``estimated``
    False); picklable. Returns its metrics."""

    settings: Settings
    name: str
    gait: str
    command: tuple[float, float, float]
    duration_s: float
    estimated: bool

    def __call__(self) -> dict[str, Any]:
        vx, vy, wz = self.command
        settings = self.settings.replace(command_vx_mps=vx, command_vy_mps=vy, yaw_rate_radps=wz)
        scenario = scenario_for(settings)
        gait = make_gait(settings, scenario, self.gait)
        controller = make_controller(settings, gait=self.gait)
        env = make_env(scenario)
        env.reset(seed=settings.seed)
        sim = env.unwrapped.sim
        estimator = (EstimatedState(sim, gait.robot, seed=settings.seed, terrain=scenario.ground)
                     if self.estimated else None)
        episode = Episode.through_env(env, controller, gait, estimator=estimator, odometry_start=0)
        episode.reset()
        errors = []

        def each(tick) -> None:
            if estimator is not None:
                truth = sim.robot_state()
                R = pin.Quaternion(np.array(truth.q[3:7])).toRotationMatrix()
                errors.append(float(np.sum((estimator.ekf.v - R @ truth.v[:3]) ** 2)))

        end = episode.run(int(round(self.duration_s * scenario.control_hz)), each)
        return {"motion": self.name, "gait": self.gait, "command": list(self.command), "state": "estimated"
                if self.estimated else "simulator", "fell": bool(end.fell), "fall_time_s": end.fall_time_s,
                "qp_failures": int(controller.qp_failures), "mean_velocity": episode.mean_heading_velocity(),
                "velocity_rmse_mps": float(np.sqrt(np.mean(errors))) if errors else None}


def _metrics(a: np.ndarray, agree: np.ndarray, tick_us: np.ndarray, fell: bool, seed: int) -> dict[str, Any]:
    """The module docstring's figures of one run's rows (t, velocity error, position error, rpy error, true position)."""
    distance = float(np.sum(np.linalg.norm(np.diff(a[:, 10:13], axis=0), axis=1)))
    end = a[-1]
    drift = float(np.linalg.norm(end[4:7]))
    return {
        "seed": seed,
        "fell": bool(fell),
        "duration_s": float(a[-1, 0] - a[0, 0]),
        "distance_m": distance,
        "velocity_rmse_mps": float(np.sqrt(np.mean(np.sum(a[:, 1:4] ** 2, axis=1)))),
        "velocity_rmse_xyz_mps": [float(rmse(a[:, 1 + k])) for k in range(3)],
        "roll_rmse_deg": float(np.degrees(rmse(a[:, 7]))),
        "pitch_rmse_deg": float(np.degrees(rmse(a[:, 8]))),
        "yaw_drift_deg": float(np.degrees(abs(end[9]))),
        "position_drift_m": drift,
        "position_drift_pct": 100.0 * drift / distance if distance > 0 else None,
        "horizontal_drift_pct": 100.0 * float(np.linalg.norm(end[4:6])) / distance if distance > 0 else None,
        "height_drift_m": float(end[6]),
        "contact_agreement": float(agree.mean()),
        "estimator_tick_us_median": float(np.median(tick_us)),
    }


def run(settings: Settings, out: Path) -> dict[str, Any]:
    """Trot at 1 m/s for 20 s (``--duration`` overrides) on seeds ``settings.seed`` … + 2 with the estimator beside
    the controller; write ``estimator.json`` and ``estimator.png`` (the first seed's errors over time)."""
    duration = settings.duration_s or DURATION_S
    jobs = [EstimatorJob(settings, settings.seed + k, VX_MPS, duration, use_map)
            for use_map in (True, False) for k in range(N_SEEDS)]
    closed = [ClosedLoopJob(settings, name, gait, command, settings.duration_s or dur, estimated)
              for name, gait, command, dur in CLOSED_LOOP for estimated in (False, True)]
    done = run_jobs([*jobs, *closed], settings.jobs, "estimator")
    results, loop = done[:len(jobs)], done[len(jobs):]
    runs = [m for _, m in results if m["map"]]
    blind = [m for _, m in results if not m["map"]]

    def worst_of(rs: list[dict[str, Any]]) -> dict[str, float]:
        return {key: max(r[key] for r in rs) for key in ("velocity_rmse_mps", "roll_rmse_deg", "pitch_rmse_deg",
                                                          "yaw_drift_deg", "position_drift_pct",
                                                          "horizontal_drift_pct")}

    encoders = EncoderSpec()
    result = {
        "robot": settings.robot,
        "controller": settings.controller,
        "command_vx_mps": VX_MPS,
        "duration_s": duration,
        "terrain": "flat floor, μ 1",
        "controller_state": "the simulator's (the estimator runs beside the controller: open loop)",
        "actuators": "ideal (the applied torques, measured with noise)",
        "imu": {"name": XSENS_MTI_300.name, **{k: v for k, v in vars(XSENS_MTI_300).items() if k != "name"}},
        "encoders": {**vars(encoders), "sigma_rad": encoders.sigma_rad},
        "ground": "the terrain map (eq. E6), as the terrain-aware gaits have it",
        "runs": runs,
        "worst": worst_of(runs),
        "blind_runs": blind,
        "blind_worst": worst_of(blind),
        "closed_loop": [{"motion": ideal["motion"], "command": ideal["command"], "simulator_state": ideal,
                         "estimated_state": est} for ideal, est in zip(loop[::2], loop[1::2], strict=True)],
        "targets": TARGETS,
        "fell": any(r["fell"] for r in runs),
        "closed_loop_fell": any(x["fell"] for x in loop if x["state"] == "estimated"),
    }
    write_json(out, "estimator", result)
    _plot(results[0][0], runs[0], out)
    return result


def _plot(series: dict[str, np.ndarray], metrics: dict[str, Any], out: Path) -> None:
    t = series["t"]
    fig, ax = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    for k, axis in enumerate("xyz"):
        ax[0].plot(t, series["velocity_error"][:, k], label=f"v{axis}", lw=0.8)
    ax[0].set_ylabel("velocity error [m/s]")
    ax[0].legend(ncol=3, fontsize=8)
    for k, name in enumerate(("roll", "pitch", "yaw")):
        ax[1].plot(t, np.degrees(series["rpy_error"][:, k]), label=name, lw=0.8)
    ax[1].set_ylabel("attitude error [deg]")
    ax[1].legend(ncol=3, fontsize=8)
    for k, axis in enumerate("xyz"):
        ax[2].plot(t, series["position_error"][:, k], label=axis, lw=0.8)
    ax[2].set_ylabel("position error [m]")
    ax[2].set_xlabel("time [s]")
    ax[2].legend(ncol=3, fontsize=8)
    fig.suptitle(f"EKF on a {VX_MPS:g} m/s trot (seed {metrics['seed']}): velocity RMSE "
                 f"{metrics['velocity_rmse_mps']:.3f} m/s, drift {metrics['position_drift_pct']:.1f} % of "
                 f"{metrics['distance_m']:.1f} m")
    savefig(fig, out, "estimator")


def summary(result: dict[str, Any]) -> str:
    """One line of ``quad-eval``'s output for a result of :func:`run`."""
    w = result["worst"]
    return (f"estimator  {len(result['runs'])} seeds, worst: velocity_rmse={w['velocity_rmse_mps']:.3f} m/s  "
            f"roll/pitch_rmse={max(w['roll_rmse_deg'], w['pitch_rmse_deg']):.2f} deg  yaw_drift="
            f"{w['yaw_drift_deg']:.2f} deg  drift={w['position_drift_pct']:.2f} %")
