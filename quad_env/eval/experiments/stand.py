"""Standing: the torso holds its pose on four feet (baseline sanity of the whole pipeline)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from quad_env.eval.driver import run_controller  # noqa: E402
from quad_env.eval.experiments.common import (  # noqa: E402
    Settings,
    make_controller,
    make_env,
    make_gait,
    savefig,
    scenario_for,
    video_path,
    write_json,
)
from quad_env.metrics import friction_ratios, rmse  # noqa: E402

DEFAULT_DURATION_S = 10.0


def run(settings: Settings, out: Path) -> dict[str, Any]:
    """Stand for ``duration_s`` (default 10 s); write ``stand.json`` and ``stand.png``."""
    duration = settings.duration_s or DEFAULT_DURATION_S
    scenario = scenario_for(settings, floor_mu=settings.floor_mu, slope_deg=settings.slope_deg, payload_kg=settings.payload_kg)
    env = make_env(scenario, render=settings.video)
    controller = make_controller(settings)
    gait = make_gait(settings, scenario, "stand")
    log = run_controller(env, controller, gait, duration, settings.seed, settings.progress, "stand",
                         video_path(settings, out, "stand"), realism=settings.realism)
    settle = log.t >= gait.config.transition_s
    if not settle.any():  # a run shorter than the transition: measure all of it
        settle = np.ones_like(log.t, dtype=bool)
    err = log.torso_error[settle]
    ratios = friction_ratios(log.contact_measured, log.stance, log.normals)
    result = {
        "fell": log.fell,
        "robot": settings.robot,
        "duration_s": float(log.t[-1] + scenario.control_dt_s) if len(log.t) else 0.0,
        "height_rmse_m": float(rmse(err[:, 2])),
        "orientation_rmse_rad": float(rmse(np.linalg.norm(err[:, 3:], axis=1))),
        "position_rmse_m": {k: float(v) for k, v in zip("xyz", rmse(err[:, :3]), strict=True)},
        "max_friction_ratio": float(ratios.max()) if ratios.size else 0.0,
        "qp_failures": int(controller.qp_failures),
        "controller": settings.controller,
        "regulariser": settings.qp_regulariser,
        "qp_cost_mean": float(np.mean(log.qp_cost)),
        "contact_force_prediction_error_N": float(np.abs(log.contact_predicted[settle] - log.contact_measured[settle]).max()),
        "tick_us_median": float(np.median(log.tick_us)),
        "seed": settings.seed,
        "floor_mu": settings.floor_mu,
        "controller_mu": settings.controller_mu,
    }
    write_json(out, "stand", result)
    fig, ax = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    ax[0].plot(log.t, 1e3 * log.torso_error[:, 2], label="z error")
    ax[0].plot(log.t, 1e3 * log.torso_error[:, 0], label="x error", alpha=0.7)
    ax[0].plot(log.t, 1e3 * log.torso_error[:, 1], label="y error", alpha=0.7)
    ax[0].set_ylabel("torso error [mm]")
    ax[0].legend(loc="upper right")
    for i, leg in enumerate(("LF", "LH", "RF", "RH")):
        ax[1].plot(log.t, log.contact_measured[:, i, 2], label=f"{leg} measured")
        ax[1].plot(log.t, log.contact_predicted[:, i, 2], "--", color=ax[1].lines[-1].get_color(), alpha=0.6)
    ax[1].set_ylabel("normal force [N] (dashed: QP prediction)")
    ax[1].set_xlabel("time [s]")
    ax[1].legend(ncol=4, fontsize=8)
    fig.suptitle("Standing: torso error and contact forces")
    savefig(fig, out, "stand")
    return result


def summary(result: dict[str, Any]) -> str:
    """One line of ``quad-eval``'s output for a result of :func:`run`."""
    return (f"stand  fell={result['fell']!s:5}  height_rmse={1e3 * result['height_rmse_m']:.2f} mm  "
            f"orient_rmse={result['orientation_rmse_rad']:.4f} rad  max_friction_ratio="
            f"{result['max_friction_ratio']:.3f}  qp_failures={result['qp_failures']}")
