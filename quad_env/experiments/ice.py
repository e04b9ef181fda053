"""Walking on "ice" (the paper's Figure 7): floor μ = 0.22, controller μ 0.2 and 0.5."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from quad_env.experiments.common import Settings, savefig, write_json  # noqa: E402
from quad_env.experiments.walk import controller_mu_series  # noqa: E402
from quad_env.metrics import tangential_speeds  # noqa: E402

FLOOR_MU = 0.22
CONTROLLER_MUS = (0.2, 0.5)
DEFAULT_DURATION_S = 30.0


def run(settings: Settings, out: Path) -> dict[str, Any]:
    """Walk 30 s on μ = 0.22 with each controller μ; write ``ice.json`` and ``ice.png``."""
    duration = settings.duration_s or DEFAULT_DURATION_S
    scenario, series = controller_mu_series(settings, FLOOR_MU, CONTROLLER_MUS, duration, "ice", out)
    runs, logs = [], {}
    for mu, (log, m) in series.items():
        logs[mu] = log
        runs.append({
            "controller_mu": mu,
            "fell": m["fell"],
            "distance_m": m["distance_m"],
            "commanded_distance_m": m["commanded_distance_m"],
            "slip_distance_m": m["slip_distance_m"],
            "max_stance_slip_speed_mps": m["max_stance_slip_speed_mps"],
            "demanded_friction_ratio_max": m["demanded_friction_ratio_max"],
            "demanded_friction_ratio_p99": m["demanded_friction_ratio_p99"],
            "measured_friction_ratio_max": m["max_friction_ratio"],
            "qp_failures": m["qp_failures"],
        })
    result = {"floor_mu": FLOOR_MU, "pyramid": "inner (mu/sqrt(2) per tangent axis)", "runs": runs,
              "seed": settings.seed}
    write_json(out, "ice", result)
    fig, ax = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    n = scenario.ground_normal
    for mu, log in logs.items():
        vt = tangential_speeds(log.foot_vel, n) * log.stance
        ax[0].plot(log.t, vt.max(axis=1), label=f"controller μ = {mu}")
        ax[1].plot(log.t, log.base_pos[:, 0], label=f"controller μ = {mu}")
    ax[0].set_ylabel("max stance-foot slip speed [m/s]")
    ax[0].legend()
    ax[1].set_ylabel("torso x [m]")
    ax[1].set_xlabel("time [s]")
    fig.suptitle(f"Static walking on a μ = {FLOOR_MU} floor (Figure 7)")
    savefig(fig, out, "ice")
    return result
