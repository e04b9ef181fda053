"""Push test (the paper's Figure 4): a constant push on the standing torso, estimated as F̂ = Kd·e.

Both controllers run on the same scenario. The proposed controller's Kd·e is the pushing force; the
HQP's gain times the error is an acceleration, which cannot estimate a force without a
configuration-dependent conversion (the paper's point).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from controllers.wbc.impedance import torso_motion_space_inertia  # noqa: E402
from controllers.wbc.registry import CONTROLLERS  # noqa: E402
from quad_env.eval.driver import run_controller  # noqa: E402
from quad_env.eval.experiments.common import (  # noqa: E402
    PUSH_DIRECTIONS,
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
from quad_env.sim.scene import Push  # noqa: E402

PUSH_START_S = 2.0
PUSH_DURATION_S = 3.0
STEADY_AFTER_S = 1.0
"""The estimate is averaged from this long after the push starts to its end (the steady part)."""


def _converted(log, ticks: np.ndarray, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The HQP's acceleration-level estimate made a force at ``ticks``: Λc(q)·(K·e) along the push [N],
    with Λc the torso's motion-space inertia (15) at each tick's configuration (the paper's
    "configuration-dependent conversion"), and the inertia along the push dᵀΛc d [kg]."""
    forces, inertias = [], []
    for k in ticks:
        lam = torso_motion_space_inertia(robot(log.robot), log.q[k], log.normals[k])  # the normals the gait gave
        forces.append(direction @ (lam @ log.disturbance[k])[:3])
        inertias.append(direction @ lam[:3, :3] @ direction)
    return np.array(forces), np.array(inertias)


def run(settings: Settings, out: Path) -> dict[str, Any]:
    """Stand, push for 3 s from t = 2 s, release; write ``push.json`` and ``push.png``."""
    need = PUSH_START_S + PUSH_DURATION_S
    if settings.duration_s is not None and settings.duration_s < need:
        raise ValueError(f"the push experiment needs --duration ≥ {need:g} s (the push acts from {PUSH_START_S:g} s for "
                         f"{PUSH_DURATION_S:g} s), got {settings.duration_s:g}")
    direction = np.array(PUSH_DIRECTIONS[settings.push_dir])
    force = settings.push_N * direction
    duration = settings.duration_s or PUSH_START_S + PUSH_DURATION_S + 1.5
    push = Push(start_s=PUSH_START_S, duration_s=PUSH_DURATION_S, force_N=tuple(force))
    scenario = scenario_for(settings, floor_mu=settings.floor_mu, pushes=(push,))
    result: dict[str, Any] = {
        "applied_force_N": float(settings.push_N),
        "robot": settings.robot,
        "push_direction": settings.push_dir,
        "push_start_s": PUSH_START_S,
        "push_duration_s": PUSH_DURATION_S,
        "regulariser": settings.regulariser,  # the P.C.'s (the HQP has its own)
        "seed": settings.seed,
    }
    logs = {}
    for name in CONTROLLERS:
        env = make_env(scenario, render=settings.video)
        controller = make_controller(settings, kind=name)
        gait = make_gait(settings, scenario, "stand")
        log = run_controller(env, controller, gait, duration, settings.seed, settings.progress, f"push {name}",
                             video_path(settings, out, f"push_{name}"), realism=settings.realism)
        logs[name] = log
        steady = (log.t >= PUSH_START_S + STEADY_AFTER_S) & (log.t < PUSH_START_S + PUSH_DURATION_S)
        before = (log.t >= PUSH_START_S - 1.0) & (log.t < PUSH_START_S)
        estimate = log.disturbance[:, :3] @ direction
        pos_along = log.base_pos @ np.array([0, 0, 1.0])
        converted = {}
        if not CONTROLLERS[name].proposed and steady.any():  # the HQP's gain·error is an acceleration
            forces, inertias = _converted(log, np.flatnonzero(steady)[::20], direction)
            converted = {"converted_force_N": float(np.mean(forces)),
                         "torso_inertia_along_push_kg": float(np.mean(inertias))}
        result[name] = converted | {
            # P.C.: Kd·e is a force [N]; HQP: its gain times the error is an acceleration [m/s²].
            "estimated_force_N": float(np.mean(estimate[steady])) if steady.any() else float("nan"),
            "estimated_force_std_N": float(np.std(estimate[steady])) if steady.any() else float("nan"),
            "height_drop_m": float(np.mean(pos_along[before]) - np.mean(pos_along[steady])) if steady.any() else float("nan"),
            "displacement_along_push_m": float(np.mean(log.torso_error[steady, :3] @ direction)) if steady.any() else float("nan"),
            "fell": log.fell,
            "qp_failures": int(controller.qp_failures),
        }
    write_json(out, "push", result)
    fig, ax = plt.subplots(2, len(logs), figsize=(6 * len(logs), 5.5), sharex=True, squeeze=False)
    for col, (name, log) in enumerate(logs.items()):
        ax[0, col].plot(log.t, log.external_wrench[:, :3] @ direction, label="applied (MuJoCo)")
        unit = "N" if CONTROLLERS[name].proposed else "m/s² (an acceleration)"
        ax[0, col].plot(log.t, log.disturbance[:, :3] @ direction, label=f"gain·error [{unit}]")
        if not CONTROLLERS[name].proposed:  # the conversion that makes the HQP's estimate a force
            ticks = np.arange(0, len(log.t), 10)
            ax[0, col].plot(log.t[ticks], _converted(log, ticks, direction)[0], "--",
                            label="Λc(q)·gain·error [N]")
        ax[0, col].set_ylabel(f"along '{settings.push_dir}'")
        ax[0, col].set_title(f"{name.upper()}: applied force [N] vs gain·error")
        ax[0, col].legend()
        ax[1, col].plot(log.t, log.base_pos[:, 2], label="torso height")
        ax[1, col].plot(log.t, log.torso_ref[:, 2], "--", label="reference")
        ax[1, col].set_ylabel("height [m]")
        ax[1, col].set_xlabel("time [s]")
        ax[1, col].legend()
    savefig(fig, out, "push")
    return result


def summary(result: dict[str, Any]) -> str:
    """One line of ``quad-eval``'s output for a result of :func:`run`."""
    pc, hqp = result["pc"], result["hqp"]
    return (f"push   applied={result['applied_force_N']:.1f} N ({result['push_direction']})  "
            f"pc: Kd·e={pc['estimated_force_N']:.2f} N, drop={1e3 * pc['height_drop_m']:.1f} mm, fell={pc['fell']}  "
            f"hqp: K·e={hqp['estimated_force_N']:.2f} m/s² (Λc·K·e={hqp['converted_force_N']:.2f} N), "
            f"drop={1e3 * hqp['height_drop_m']:.1f} mm, fell={hqp['fell']}")
