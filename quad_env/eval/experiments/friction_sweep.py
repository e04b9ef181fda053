"""Friction sweep (the paper's Figure 9): high-traction floor, controller μ from 0.5 down to 0.08."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from quad_env.eval.experiments.common import Settings, savefig, write_json  # noqa: E402
from quad_env.eval.experiments.walk import controller_mu_series  # noqa: E402

CONTROLLER_MUS = (0.5, 0.3, 0.2, 0.15, 0.1, 0.08)
FLOOR_MU = 1.0
DEFAULT_DURATION_S = 30.0


def run(settings: Settings, out: Path) -> dict[str, Any]:
    """Walk 30 s per controller μ on a μ = 1 floor; write ``friction_sweep.json`` and ``friction_sweep.png``."""
    duration = settings.duration_s or DEFAULT_DURATION_S
    _, series = controller_mu_series(settings, FLOOR_MU, CONTROLLER_MUS, duration, "sweep", out)
    runs, logs = [], {}
    for mu, (log, m) in series.items():
        logs[mu] = log
        runs.append({k: m[k] for k in ("tracking_rmse_m", "tracking_max_m", "qp_cost_mean", "qp_cost_max", "fell",
                                       "qp_failures", "distance_m", "demanded_friction_ratio_max")}
                    | {"controller_mu": mu})
    result = {"floor_mu": FLOOR_MU, "runs": runs, "seed": settings.seed, "regulariser": settings.qp_regulariser}
    write_json(out, "friction_sweep", result)
    fig, ax = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    for mu, log in logs.items():
        for k in range(3):
            ax[k].plot(log.t, 1e3 * log.torso_error[:, k], lw=0.8, label=f"μ = {mu}")
        ax[3].plot(log.t, log.qp_cost, lw=0.8, label=f"μ = {mu}")
    for k, axis in enumerate("xyz"):
        ax[k].set_ylabel(f"{axis} error [mm]")
    ax[3].set_ylabel("QP cost [N·m]")
    ax[3].set_xlabel("time [s]")
    ax[0].legend(ncol=6, fontsize=8)
    fig.suptitle("Controller friction coefficient sweep on a μ = 1 floor (Figure 9)")
    savefig(fig, out, "friction_sweep")
    return result


def summary(result: dict[str, Any]) -> str:
    """One line of ``quad-eval``'s output for a result of :func:`run`."""
    return "sweep  " + "  ".join(
        f"μc={r['controller_mu']}: cost={r['qp_cost_mean']:.3f} z={1e3 * r['tracking_rmse_m']['z']:.2f}mm fell={r['fell']}"
        for r in result["runs"])
