"""Static walking up an incline (the paper's Figure 8): 30° (and 20°) with a floor of μ = 0.8.

The controller is told the slope normal (the gait's references and the QP's contact normals follow
the plane). Three choices make a 30° climb physically possible for ANYmal B's 40 N·m joints, each
stated in the JSON:

* posture: the legs stand along gravity, not along the slope normal (``Simulation`` turns each leg
  by the slope angle about its HFE axis at reset; the gaits hold the base at ``height_m·cos θ``
  along the normal). With the legs normal to a 30° plane the CoM lies 0.28 m downhill of the
  support centre and the hind knees saturate at once (measured).
* friction model: a 30° slope needs a friction ratio of tan 30° = 0.577 at every foot, more than
  the default inner pyramid admits along the slope (μc/√2). The ``"diamond"`` pyramid
  |t1·λ| + |t2·λ| ≤ μc n·λ is inside the cone too but admits the full μc along t1 (uphill), with
  μc = floor μ − 0.1 as the controller's margin for a known surface.
* start: from the exact nominal posture (no reset noise): the env's ±0.02 rad joint noise puts a
  foot up to 1 cm above the ground, and at 58 % friction use from the first tick the robot cannot
  recover from a foot landing late.

The QP's tangential regulariser is load-weighted (``QPConfig.load_weighted_tangential``, the
default), so every stance foot uses about the same fraction of its friction.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from controllers.wbc.config import ControllerConfig  # noqa: E402
from controllers.wbc.registry import controller_entry  # noqa: E402
from quad_env.eval.experiments.common import Settings, savefig, write_json  # noqa: E402
from quad_env.eval.experiments.walk import rollout  # noqa: E402
from quad_env.metrics import max_friction_ratio_per_tick  # noqa: E402
from quad_env.sim.scene import ScenarioConfig  # noqa: E402

SLOPES_DEG = (30.0, 20.0)
"""The main run (top-level JSON keys) first, then the second claim's run."""
CONTROLLER_MU_MARGIN = 0.1
"""Controller μ = floor μ − this [-]."""
PYRAMID = "diamond"
DEFAULT_DURATION_S = 20.0
REQUIRED_DISTANCE_M = 1.5
PC_ONLY = ("the slope experiment needs the proposed controller (--controller pc): it climbs with the diamond "
           "pyramid and the load-weighted regulariser of QPConfig, which the HQP's configuration does not have")


def climb(settings: Settings, slope_deg: float, floor_mu: float, duration: float, out: Path | None):
    """One uphill walk; returns (log, scenario, result dict)."""
    scenario = ScenarioConfig(floor_mu=floor_mu, slope_deg=slope_deg)
    controller_mu = floor_mu - CONTROLLER_MU_MARGIN
    if controller_mu <= 0:
        raise ValueError(f"slope floor μ must exceed {CONTROLLER_MU_MARGIN}, got {floor_mu}")
    base = ControllerConfig()
    config = dataclasses.replace(base, qp=dataclasses.replace(base.qp, pyramid=PYRAMID))
    s = dataclasses.replace(settings, controller_mu=controller_mu, floor_mu=floor_mu, slope_deg=slope_deg)
    log, m = rollout(s, scenario, duration, f"slope_{slope_deg:g}deg", config=config, out=out, reset_noise_scale=0.0)
    along = float((log.base_pos[-1] - log.base_pos[0]) @ scenario.uphill_direction) if len(log.t) else 0.0
    result = {
        "slope_deg": slope_deg,
        "floor_mu": floor_mu,
        "controller_mu": controller_mu,
        "pyramid": PYRAMID,
        "fell": m["fell"],
        "duration_s": m["duration_s"],
        "distance_along_slope_m": along,
        "commanded_distance_m": m["commanded_distance_m"],
        "max_friction_ratio": m["max_friction_ratio"],
        "required_friction_ratio": math.tan(math.radians(slope_deg)),
        "demanded_friction_ratio_max": m["demanded_friction_ratio_max"],
        "max_stance_slip_speed_mps": m["max_stance_slip_speed_mps"],
        "slip_distance_m": m["slip_distance_m"],
        "tracking_rmse_m": m["tracking_rmse_m"],
        "qp_cost_mean": m["qp_cost_mean"],
        "qp_failures": m["qp_failures"],
    }
    return log, scenario, result


def run(settings: Settings, out: Path) -> dict[str, Any]:
    """Climb 30° and 20° (or only ``settings.slope_deg`` when it is set) for 20 s; write ``slope.json`` / ``.png``."""
    if not controller_entry(settings.controller).proposed:
        raise ValueError(f"{PC_ONLY}; got --controller {settings.controller}")
    duration = settings.duration_s or DEFAULT_DURATION_S
    slopes = (settings.slope_deg,) if settings.slope_deg > 0 else SLOPES_DEG
    runs, logs = [], []
    for deg in slopes:
        log, scenario, r = climb(settings, deg, settings.slope_floor_mu, duration, out)
        runs.append(r)
        logs.append((log, scenario, r))
    result = {**runs[0], "runs": runs, "required_distance_m": REQUIRED_DISTANCE_M, "seed": settings.seed,
              "regulariser": settings.regulariser,
              "start": "exact nominal posture (no reset noise), legs along gravity"}
    write_json(out, "slope", result)
    fig, ax = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for log, scenario, r in logs:
        label = f"{r['slope_deg']:g}° (fell={r['fell']})"
        along = (log.base_pos - log.base_pos[0]) @ scenario.uphill_direction
        ax[0].plot(log.t, along, label=label)
        ax[1].plot(log.t, max_friction_ratio_per_tick(log.contact_measured, log.stance, log.normals), lw=0.6, label=label)
    ax[0].axhline(REQUIRED_DISTANCE_M, color="k", ls=":", lw=0.8)
    ax[0].set_ylabel("torso progress along slope [m]")
    ax[0].legend()
    ax[1].axhline(settings.slope_floor_mu, color="r", ls="--", lw=0.8, label="floor μ")
    ax[1].set_ylabel("max stance friction ratio (MuJoCo)")
    ax[1].set_xlabel("time [s]")
    ax[1].legend(fontsize=8)
    fig.suptitle(f"Static walking uphill, floor μ = {settings.slope_floor_mu} (Figure 8)")
    savefig(fig, out, "slope")
    return result


def summary(result: dict[str, Any]) -> str:
    """One line of ``quad-eval``'s output for a result of :func:`run`."""
    return "slope  " + "  ".join(
        f"{r['slope_deg']:g}°: fell={r['fell']} along={r['distance_along_slope_m']:.2f} m max_ratio={r['max_friction_ratio']:.2f}"
        for r in result["runs"])
