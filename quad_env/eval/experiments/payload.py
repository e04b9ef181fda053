"""Model-error compensation with an unknown payload (the paper's Figures 5–6).

Static walking; a mass is lowered onto the torso from t = 10 s (ramped over 3 s, unknown to the
controller); at t = 23 s compensation (29) samples F̂0 = Kd·e once and holds it. The torso gains are
the paper's Table 3 set ([R] of docs/equations.md §6: Kd,z = 1500 N/m, Dd,z = 300 N·s/m).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from controllers.wbc.config import ControllerConfig, EstimationConfig, TorsoGains  # noqa: E402
from controllers.wbc.registry import controller_entry  # noqa: E402
from quad_env.eval.experiments.common import Settings, savefig, write_json  # noqa: E402
from quad_env.eval.experiments.walk import rollout  # noqa: E402
from quad_env.sim.scene import ScenarioConfig  # noqa: E402

LOAD_START_S = 10.0
LOAD_RAMP_S = 3.0
COMPENSATION_ON_S = 23.0
AFTER_S = 3.0
"""z_error_after_m is the mean |e_z| from this long after compensation switches on [s]."""
DEFAULT_DURATION_S = 35.0
G = 9.81
PC_ONLY = ("the payload experiment needs the proposed controller (--controller pc): compensation (29) holds the "
           "force-level estimate F̂0 = Kd·e, which the HQP, whose gains are accelerations, does not have")


def config() -> ControllerConfig:
    """The payload experiment's controller: Table 3 torso gains, compensation at 23 s."""
    torso = TorsoGains(K_lin_N_per_m=(1000.0, 1000.0, 1500.0), D_lin_Ns_per_m=(250.0, 250.0, 300.0))
    return ControllerConfig(torso=torso, estimation=EstimationConfig(compensation_on_s=COMPENSATION_ON_S))


def run(settings: Settings, out: Path) -> dict[str, Any]:
    """Walk with a payload of ``settings.payload_kg`` (10 kg if 0); write ``payload.json`` and ``payload.png``."""
    if not controller_entry(settings.controller).proposed:
        raise ValueError(f"{PC_ONLY}; got --controller {settings.controller}")
    need = COMPENSATION_ON_S + AFTER_S + 1.0
    if settings.duration_s is not None and settings.duration_s < need:
        raise ValueError(f"the payload experiment needs --duration ≥ {need:g} s (compensation switches on at "
                         f"{COMPENSATION_ON_S:g} s and the error after it is measured from {AFTER_S:g} s later), "
                         f"got {settings.duration_s:g}")
    mass = settings.payload_kg or 10.0
    settings = dataclasses.replace(settings, payload_kg=mass)
    duration = settings.duration_s or DEFAULT_DURATION_S
    scenario = ScenarioConfig(floor_mu=settings.floor_mu, payload_kg=mass, payload_start_s=LOAD_START_S,
                              payload_ramp_s=LOAD_RAMP_S)
    log, metrics = rollout(settings, scenario, duration, "payload", config(), out=out)
    ez = log.torso_error[:, 2]
    before = (log.t >= COMPENSATION_ON_S - 5.0) & (log.t < COMPENSATION_ON_S)
    after = log.t >= COMPENSATION_ON_S + AFTER_S
    held = log.compensation[log.t >= COMPENSATION_ON_S]
    result = {
        "payload_kg": mass,
        "payload_weight_N": mass * G,
        # F̂0,z = Kd,z·e_z < 0 under a load: the estimated external force points down; reported as its magnitude.
        "estimated_force_N": float(-held[0, 2]) if held.size else float("nan"),
        "compensation_z_N": float(held[0, 2]) if held.size else float("nan"),
        "z_error_before_m": float(np.mean(np.abs(ez[before]))) if before.any() else float("nan"),
        "z_error_after_m": float(np.mean(np.abs(ez[after]))) if after.any() else float("nan"),
        "z_error_unloaded_m": float(np.mean(np.abs(ez[(log.t >= 5.0) & (log.t < LOAD_START_S)]))),
        "fell": log.fell,
        "qp_failures": metrics["qp_failures"],
        "distance_m": metrics["distance_m"],
        "load_start_s": LOAD_START_S,
        "load_ramp_s": LOAD_RAMP_S,
        "compensation_on_s": COMPENSATION_ON_S,
        "regulariser": settings.regulariser,
        "seed": settings.seed,
    }
    write_json(out, "payload", result)
    fig, ax = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    ax[0].plot(log.t, 1e3 * ez, label="torso z error")
    ax[0].axvspan(LOAD_START_S, LOAD_START_S + LOAD_RAMP_S, color="orange", alpha=0.2, label="load lowered")
    ax[0].axvline(COMPENSATION_ON_S, color="k", ls="--", label="compensation on")
    ax[0].set_ylabel("z error [mm]")
    ax[0].legend()
    ax[1].plot(log.t, -log.disturbance[:, 2], label="−Kd,z·e_z [N]")
    ax[1].plot(log.t, -log.compensation[:, 2], label="held −F̂0,z [N]")
    ax[1].axhline(mass * G, color="gray", ls=":", label=f"{mass:g} kg · g")
    ax[1].set_ylabel("force [N]")
    ax[1].set_xlabel("time [s]")
    ax[1].legend()
    fig.suptitle(f"Unknown {mass:g} kg payload and model-error compensation (Figure 6)")
    savefig(fig, out, "payload")
    return result


def summary(result: dict[str, Any]) -> str:
    """One line of ``quad-eval``'s output for a result of :func:`run`."""
    return (f"payload {result['payload_kg']:g} kg  F̂0={result['estimated_force_N']:.1f} N of {result['payload_weight_N']:.1f} N  "
            f"|e_z| before={1e3 * result['z_error_before_m']:.1f} mm after={1e3 * result['z_error_after_m']:.1f} mm  "
            f"fell={result['fell']}")
