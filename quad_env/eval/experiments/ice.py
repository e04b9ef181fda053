"""Walking on "ice" (the paper's Figure 7): floor μ = 0.22, controller μ 0.2 and 0.5 and around them.

Run three times: with the controller's default QP regulariser (a small load-weighted penalty on
tangential contact forces, see ``QPConfig``) and inner pyramid; with the paper's own regulariser,
minimum torque alone (``tangential_weight = 0``); and with the paper's regulariser on the paper's
literal 4-edge pyramid (``pyramid = "outer"``, which admits μ·√2 along its diagonals). The paper's
contrast comes from the internal forces its regulariser chooses: minimum torque puts large
tangential forces on the feet, bounded only by the controller's pyramid, so the controller's μ
decides whether they exceed the floor's. The demanded friction ratios (tangential / normal force the
QP asks of each stance foot) and the slip of lightly loaded feet are written for every run.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from controllers.wbc.config import ControllerConfig  # noqa: E402
from controllers.wbc.registry import REGULARISERS as QP_REGULARISERS  # noqa: E402
from controllers.wbc.registry import controller_entry  # noqa: E402
from quad_env.eval.experiments.common import Settings, savefig, write_json  # noqa: E402
from quad_env.eval.experiments.walk import controller_mu_jobs, run_jobs  # noqa: E402
from quad_env.metrics import tangential_speeds, walked  # noqa: E402

FLOOR_MU = 0.22
CONTROLLER_MUS = (0.1, 0.15, 0.2, 0.25, 0.3, 0.5)  # the paper's 0.2 and 0.5, and around the floor's 0.22
DEFAULT_DURATION_S = 30.0
REGULARISERS = {
    "default": "load-weighted tangential-force penalty (QPConfig default)",
    "paper": "minimum torque only, as the paper's (37)/(38) (tangential_weight = 0)",
    "hqp": "the HQP baseline's own (HQPConfig default: tangential weight in its last level, pyramid at 0.9 mu)",
}
VARIANTS = {  # JSON key of the runs: (regulariser, pyramid)
    "runs": ("default", "inner"),
    "paper_regulariser_runs": ("paper", "inner"),
    "paper_outer_pyramid_runs": ("paper", "outer"),
}
PYRAMIDS = {
    "inner": "inner (mu/sqrt(2) per tangent axis)",
    "outer": "outer, the paper's literal 4-edge pyramid (mu per tangent axis, mu*sqrt(2) along its diagonals)",
}


def variants(controller: str) -> dict[str, tuple[str, str]]:
    """The sets of runs for ``controller``: the three above for the proposed one, its defaults for the HQP."""
    entry = controller_entry(controller)
    return VARIANTS if entry.proposed else {"runs": (entry.regulariser_label, "inner")}


def _config(regulariser: str, pyramid: str = "inner") -> ControllerConfig | None:
    if regulariser not in QP_REGULARISERS:
        return None  # a baseline's own (the HQP's): its default configuration, with the settings' μ
    base = ControllerConfig()
    weight = 0.0 if regulariser == "paper" else base.qp.tangential_weight
    return dataclasses.replace(base, qp=dataclasses.replace(base.qp, tangential_weight=weight, pyramid=pyramid))


RUN_KEYS = ("fell", "duration_s", "distance_m", "commanded_distance_m", "slip_distance_m", "slip_distance_per_foot_m",
            "light_load_slip_distance_m", "light_load_slip_in_three_stance_m",
            "light_load_slip_while_swing_foot_accelerates_up_m", "cop_minus_com_in_hind_swings_m", "floor_cone_ticks",
            "floor_cone_light_load_ticks", "light_load_force_error_median_N", "light_load_normal_force_median_N",
            "max_stance_slip_speed_mps", "demanded_friction_ratio_max", "demanded_friction_ratio_p99",
            "demanded_friction_ratio_p99_per_foot", "demanded_friction_ratio_median_per_foot", "qp_failures")
"""The walk metrics each ice run keeps (see ``walk.walk_metrics``)."""


def _run_entry(mu: float, m: dict[str, Any], regulariser: str, pyramid: str) -> dict[str, Any]:
    return ({"controller_mu": mu, "regulariser": regulariser, "pyramid": pyramid} | {k: m[k] for k in RUN_KEYS}
            | {"measured_friction_ratio_max": m["max_friction_ratio"]})


def walking_threshold(runs: list[dict[str, Any]]) -> dict[str, float | None]:
    """The largest controller μ up to which every run walks, and the smallest μ whose run falls."""
    ordered = sorted(runs, key=lambda x: x["controller_mu"])
    walking = None
    for x in ordered:
        if not walked(x):
            break
        walking = x["controller_mu"]
    falls = [x["controller_mu"] for x in ordered if x["fell"]]
    return {"largest_walking_mu": walking, "smallest_falling_mu": falls[0] if falls else None}


def _slip_summary(ax, result: dict[str, Any], sets: dict[str, tuple[str, str]]) -> None:
    """Slip distance against controller μ for each set of runs; a fall is a cross above the curves."""
    for k, (key, (reg, pyr)) in enumerate(sets.items()):
        runs = sorted(result[key], key=lambda x: x["controller_mu"])
        mus = [x["controller_mu"] for x in runs]
        slip = [x["slip_distance_m"] if not x["fell"] else np.nan for x in runs]
        line, = ax.plot(mus, slip, "o-", label=f"{reg} regulariser, {pyr} pyramid")
        fell = [x["controller_mu"] for x in runs if x["fell"]]
        ax.plot(fell, [1.5**k] * len(fell), "x", ms=9, color=line.get_color())  # one height per variant
    ax.axvline(FLOOR_MU, color="k", ls=":", lw=1, label=f"floor μ = {FLOOR_MU}")
    ax.axhline(0.05, color="gray", ls="--", lw=1, label="0.05 m")
    ax.set_yscale("log")
    ax.set_xlabel("controller μ")
    ax.set_ylabel("stance slip in 30 s, summed over feet [m] (× = fell)")
    ax.legend(fontsize=8)


def run(settings: Settings, out: Path) -> dict[str, Any]:
    """Walk 30 s on μ = 0.22 with each controller μ in each variant; write ``ice.json`` / ``ice.png``.

    ``runs`` holds the default regulariser's runs (the controller as shipped); ``paper_regulariser_runs``
    the same with the paper's minimum-torque regulariser; ``paper_outer_pyramid_runs`` with that
    regulariser on the paper's literal pyramid. With ``--controller hqp``, ``runs`` are the HQP's.
    ``settings.regulariser`` is not used: the sets name their own.
    """
    duration = settings.duration_s or DEFAULT_DURATION_S
    sets = variants(settings.controller)
    settings = settings.replace(regulariser="default")  # each set's configuration says which it uses
    jobs = {key: controller_mu_jobs(settings, FLOOR_MU, CONTROLLER_MUS, duration, f"ice_{reg}_{pyr}", out,
                                    config=_config(reg, pyr)) for key, (reg, pyr) in sets.items()}
    done = iter(run_jobs([job for js in jobs.values() for job in js], settings.jobs, "ice"))
    series = {key: {mu: next(done) for mu in CONTROLLER_MUS} for key in jobs}
    result: dict[str, Any] = {"floor_mu": FLOOR_MU, "pyramid": PYRAMIDS["inner"]}
    for key, (reg, pyr) in sets.items():
        result[key] = [_run_entry(mu, m, reg, pyr) for mu, (_, m) in series[key].items()]
    result["thresholds"] = {key: walking_threshold(result[key]) for key in sets}
    result.update(controller=settings.controller, regularisers=REGULARISERS, pyramids=PYRAMIDS,
                  light_load="foot carries < 10 % of the summed normal force", seed=settings.seed)
    write_json(out, "ice", result)
    fig, ax = plt.subplots(2, len(sets), figsize=(5 * len(sets), 5.5), sharex=True, squeeze=False)
    for col, (key, (reg, pyr)) in enumerate(sets.items()):
        for mu, (log, _) in series[key].items():
            vt = tangential_speeds(log.foot_vel, log.normals) * log.stance
            ax[0, col].plot(log.t, np.maximum(vt.max(axis=1), 1e-4), lw=0.5, label=f"controller μ = {mu}")
            ax[1, col].plot(log.t, log.base_pos[:, 0], label=f"controller μ = {mu}")
        ax[0, col].set_title(f"{reg} regulariser, {pyr} pyramid", fontsize=10)
        ax[0, col].set_yscale("log")
        ax[0, col].legend(fontsize=8)
        ax[1, col].set_xlabel("time [s]")
    ax[0, 0].set_ylabel("max stance-foot slip speed [m/s]")
    ax[1, 0].set_ylabel("torso x [m]")
    fig.suptitle(f"Static walking on a μ = {FLOOR_MU} floor (Figure 7)")
    savefig(fig, out, "ice")
    fig, ax = plt.subplots(figsize=(7, 4.5))
    _slip_summary(ax, result, sets)
    ax.set_title(f"Stance slip against the controller's μ on a μ = {FLOOR_MU} floor")
    savefig(fig, out, "ice_threshold")
    return result


def summary(result: dict[str, Any]) -> str:
    """One line of ``quad-eval``'s output for a result of :func:`run`."""
    return "ice    " + "  ".join(
        f"{label}: " + ", ".join(f"μc {r['controller_mu']} " + ("fell" if r["fell"] else f"slip {r['slip_distance_m']:.3f} m")
                                 for r in result[key])
        for label, key in ((result["runs"][0]["regulariser"] if result["runs"] else "default", "runs"),
                          ("paper regulariser", "paper_regulariser_runs"))
        if key in result)
