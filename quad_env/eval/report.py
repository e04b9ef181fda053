"""``DIR/report.md``: every experiment's claim beside the measured value, pass/fail, and its plot."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from controllers.wbc.registry import DEFAULT_CONTROLLER, controller_entry
from quad_env.eval.experiments.walk import claim as walk_claim
from quad_env.metrics import walked
from quad_env.outputs import write_text_atomic
from quad_env.realism import label as realism_label


def _load(out: Path, name: str) -> dict[str, Any] | None:
    path = out / f"{name}.json"
    return json.loads(path.read_text()) if path.exists() else None


REPORTED = "reported"
"""The verdict of a row that is a measurement, not a claim (with its explanation in the report)."""


def _row(experiment: str, claim: str, measured: str, ok: bool | str | None, plot: str) -> str:
    verdict = "—" if ok is None else REPORTED if ok == REPORTED else ("PASS" if ok else "FAIL")
    return f"| {experiment} | {claim} | {measured} | {verdict} | ![{experiment}]({plot}) |"


def _ice_verdict(runs: list[dict[str, Any]]) -> tuple[bool, dict | None, dict | None]:
    by_mu = {x["controller_mu"]: x for x in runs}
    lo, hi = by_mu.get(0.2), by_mu.get(0.5)
    if not (lo and hi):
        return False, lo, hi
    ok_lo = walked(lo) and lo["slip_distance_m"] < 0.05
    ok_hi = hi["fell"] or hi["slip_distance_m"] >= 5 * lo["slip_distance_m"]
    return ok_lo and ok_hi, lo, hi


def _ice_measured(lo: dict, hi: dict) -> str:
    def one(x: dict) -> str:
        if x["fell"]:  # what a falling body slides and the forces predicted for it say nothing of walking
            return f"μ {x['controller_mu']}: fell after {x['duration_s']:.2f} s, {x['distance_m']:.2f} m walked"
        return (f"μ {x['controller_mu']}: no fall, slip {x['slip_distance_m']:.3f} m, "
                f"{x['distance_m']:.2f} m walked, demanded ratio p99 {x['demanded_friction_ratio_p99']:.3f} "
                f"(max {x['demanded_friction_ratio_max']:.3f})")
    return f"{one(lo)}; {one(hi)}"


def _ice_rows(ice: dict[str, Any]) -> list[str]:
    """The ice claim as decided (issue: the robustness envelope): judged by the paper's own wording with the paper's
    minimum-torque regulariser (every controller μ ≤ 0.2 walks, μ 0.5 falls or slips ≥ 5× more), and for the
    default regulariser by μ 0.2's slip (< 0.05 m); the strict slip bound with the paper's regulariser (and its
    literal outer pyramid) is reported as a measurement, with the explanation."""
    out = []
    mu = ice["floor_mu"]
    ok, lo, hi = _ice_verdict(ice["runs"])
    paper = ice.get("paper_regulariser_runs")
    if not controller_entry(ice.get("controller", DEFAULT_CONTROLLER)).proposed:  # --controller hqp: the baseline
        # under the paper's whole claim
        claim = (f"floor μ = {mu}: controller μ = 0.2 walks without slipping (< 0.05 m, ≥ 80 % of the distance); "
                 "μ = 0.5 slips ≥ 5× more or falls")
        if lo and hi:
            out.append(_row("ice (Fig. 7), HQP baseline", claim, _ice_measured(lo, hi), ok, "ice.png"))
        return out
    if paper:
        out.append(_ice_threshold_row(mu, paper))
    if lo and hi:
        ok_slip = walked(lo) and lo["slip_distance_m"] < 0.05
        out.append(_row("ice (Fig. 7), default regulariser",
                        f"floor μ = {mu}: controller μ = 0.2 walks (≥ 80 % of the distance) and slides < 0.05 m",
                        _ice_measured(lo, hi), ok_slip, "ice.png"))
    _, plo, phi = _ice_verdict(paper) if paper else (False, None, None)
    if plo and phi:
        out.append(_row("ice (Fig. 7), paper's regulariser, the strict slip bound",
                        "measured: controller μ 0.2's slide against 0.05 m, and μ 0.5's (explained below)",
                        _ice_measured(plo, phi), REPORTED, "ice.png"))
    outer = ice.get("paper_outer_pyramid_runs")
    _, olo, ohi = _ice_verdict(outer) if outer else (False, None, None)
    if olo and ohi:
        out.append(_row("ice (Fig. 7), paper's regulariser and outer pyramid",
                        "measured: the paper's literal pyramid (μ·√2 along its diagonals)", _ice_measured(olo, ohi),
                        REPORTED, "ice.png"))
    if lo and hi and plo and phi:
        out.append(f"| | *why*: {_ice_why(ice, lo, hi, plo, phi, olo)} | | | |")
    return out


def _ice_threshold_row(floor_mu: float, runs: list[dict[str, Any]]) -> str:
    """The paper's E4 as stated ("walks with controller μ ≤ 0.2; a larger μ slips") over every μ that was run."""
    by_mu = {x["controller_mu"]: x for x in runs}
    ref = by_mu.get(0.2)
    low = [x for mu, x in sorted(by_mu.items()) if mu <= 0.2]
    high = [x for mu, x in sorted(by_mu.items()) if mu > 0.2]
    judged = by_mu.get(0.5)
    ok = (ref is not None and judged is not None and all(walked(x) for x in low)
          and (judged["fell"] or judged["slip_distance_m"] >= 5 * ref["slip_distance_m"]))
    measured = ", ".join(f"μ {x['controller_mu']}: " + ("fell" if x["fell"] else
                                                        f"{x['distance_m']:.2f} m, slip {x['slip_distance_m']:.3f} m")
                         for x in low + high)
    return _row("ice (Fig. 7), the paper's wording, paper's regulariser",
                f"floor μ = {floor_mu}: every controller μ ≤ 0.2 walks (no fall, ≥ 80 % of the distance); μ 0.5 "
                "slips ≥ 5× more than μ 0.2 or falls (no slip bound)", measured, ok, "ice_threshold.png")


def _per_foot(run: dict, before: str = "; ", after: str = "") -> str:
    """The range over the four feet of each foot's median demanded friction ratio, when the JSON has it."""
    med = run.get("demanded_friction_ratio_median_per_foot")
    if not med:
        return ""
    return f"{before}median per foot {min(med.values()):.3f}–{max(med.values()):.3f}{after}"


def _ice_why(ice: dict[str, Any], lo: dict, hi: dict, plo: dict, phi: dict, olo: dict | None) -> str:
    """The measured friction ratios and slips that explain the ice verdicts (issue #5, acceptance 2)."""
    mu = ice["floor_mu"]
    light, total = plo.get("light_load_slip_distance_m"), plo["slip_distance_m"]
    text = (
        "the contrast depends on the internal contact forces the QP's regulariser picks, not on the gait (unchanged). "
        f"With the default load-weighted tangential penalty the QP asks each stance foot for a friction ratio of at most "
        f"{lo['demanded_friction_ratio_p99']:.3f} (p99{_per_foot(lo)}) with μ 0.2 and "
        f"{hi['demanded_friction_ratio_p99']:.3f} with μ 0.5{_per_foot(hi, ' (', ')')}, "
        f"below the floor's {mu}: the controller's μ hardly matters and neither run slips much. With the paper's "
        "minimum-torque regulariser the internal forces are limited only by the controller's pyramid: with μ 0.2 every "
        f"foot works at its edge (p99 {plo['demanded_friction_ratio_p99']:.3f}, "
        f"{100 * plo['demanded_friction_ratio_p99'] / mu:.0f} % of the floor's cone{_per_foot(plo)}); the robot walks "
        f"{plo['distance_m']:.2f} m without a fall but its feet slide {total:.3f} m in all")
    if light is not None and total > 0:
        three = plo.get("light_load_slip_in_three_stance_m")
        lift = plo.get("light_load_slip_while_swing_foot_accelerates_up_m")
        cop = plo.get("cop_minus_com_in_hind_swings_m") or {}
        behind = cop.get("swing_foot_accelerating_up")
        early = "" if lift is None else (
            f" ({lift:.3f} m while the swing foot accelerated upwards, the first 28 % of its swing, whose reaction "
            "pushes the torso down at that hip" + (f": during a hind leg's the centre of pressure was {-100 * behind:.1f} "
                                                   "cm behind the CoM, away from the diagonal front foot" if behind else "")
            + ")")
        where = (f"{three:.3f} m of it while another leg swung and the robot's weight rested almost on the line "
                 f"through the other two stance feet{early}, the rest while a leg was unloaded before lift-off or "
                 "loaded after touch-down"
                 if three is not None else "as a leg is unloaded or loaded")
        text += (f", {light:.3f} m ({100 * light / total:.0f} %) of it while a foot carried < 10 % of the load ({where}), "
                 f"where a small error of the predicted contact "
                 f"force is a large error of its ratio (MuJoCo's force is a median "
                 f"{plo['light_load_force_error_median_N']:.2f} N from the QP's prediction (35) at a median normal force "
                 f"of {plo['light_load_normal_force_median_N']:.0f} N, a ratio error of about "
                 f"{plo['light_load_force_error_median_N'] / max(plo['light_load_normal_force_median_N'], 1e-9):.2f} "
                 f"against the margin of {mu - plo['demanded_friction_ratio_p99']:.2f} between the pyramid's edge and "
                 f"the floor's cone): {plo['floor_cone_light_load_ticks']} of the "
                 f"{plo['floor_cone_ticks']} stance foot-ticks whose measured force reached the floor's cone were such "
                 "lightly loaded ones")
    text += (f"; with μ 0.5 the demand exceeds the floor at once{_per_foot(phi, ' (', ')')} and the robot "
             f"{'falls' if phi['fell'] else 'slides'} ({phi['duration_s']:.2f} s), as in the paper. "
             f"Pyramid: {ice.get('pyramid', 'inner')}")
    if olo is not None:
        text += (f"; the paper's literal pyramid (outer, μ·√2 = {0.2 * 2 ** 0.5:.3f} along its diagonals, above the "
                 f"floor's {mu}) with μ 0.2 {'falls' if olo['fell'] else 'walks'} ({olo['duration_s']:.2f} s)")
    thresholds = ice.get("thresholds", {})
    widest = {"paper_regulariser_runs": ("inner", 1.0), "paper_outer_pyramid_runs": ("outer", 2 ** 0.5)}
    parts, bracketed = [], True
    for key, (pyramid, corner) in widest.items():
        th = thresholds.get(key) or {}
        walk_mu, fall_mu = th.get("largest_walking_mu"), th.get("smallest_falling_mu")
        if walk_mu is not None and fall_mu is not None:
            parts.append(f"on the {pyramid} pyramid it walks up to μ {walk_mu} (widest ratio {corner * walk_mu:.3f}) and "
                         f"falls from μ {fall_mu} ({corner * fall_mu:.3f})")
            bracketed &= corner * walk_mu < mu < corner * fall_mu
    if parts:
        rule = (f"the robot falls once the widest friction ratio its pyramid admits exceeds the floor's {mu}" if bracketed
                else f"the widest friction ratio of the pyramid does not alone decide, against the floor's {mu}")
        text += f". Over every controller μ run with the paper's regulariser, {'; '.join(parts)}: {rule}"
    return text + "."


def _stand_rows(s: dict[str, Any]) -> list[str]:
    return [_row("stand", "holds the pose: no fall, height RMSE < 5 mm, 0 QP failures",
                 f"fell={s['fell']}, RMSE {1e3 * s['height_rmse_m']:.2f} mm, {s['qp_failures']} failures",
                 not s["fell"] and s["height_rmse_m"] < 0.005 and s["qp_failures"] == 0, "stand.png")]


def _push_rows(p: dict[str, Any]) -> list[str]:
    pc, hqp = p["pc"], p["hqp"]
    f = p["applied_force_N"]
    rows = [_row("push (Fig. 4)", f"P.C. Kd·e ≈ applied {f:.0f} N (±10 %); HQP gain·error ≪ force (< 20 %); similar drops (±30 %)",
                 f"P.C. {pc['estimated_force_N']:.2f} N, HQP {hqp['estimated_force_N']:.2f} m/s²; drops "
                 f"{1e3 * pc['height_drop_m']:.1f} / {1e3 * hqp['height_drop_m']:.1f} mm",
                 abs(pc["estimated_force_N"] - f) <= 0.1 * f and abs(hqp["estimated_force_N"]) < 0.2 * f
                 and abs(hqp["height_drop_m"] - pc["height_drop_m"]) <= 0.3 * abs(pc["height_drop_m"]), "push.png")]
    if "converted_force_N" in hqp:  # JSON files from before the conversion was measured lack it
        rows.append(_row("push (Fig. 4), HQP's conversion",
                         f"the HQP's gain·error becomes the force only through the configuration-dependent torso "
                         f"inertia: Λc(q)·K·e ≈ applied {f:.0f} N (±10 %)",
                         f"Λc·K·e = {hqp['converted_force_N']:.2f} N (Λc along the push "
                         f"{hqp['torso_inertia_along_push_kg']:.1f} kg, eq. (15) at the pushed configuration)",
                         abs(hqp["converted_force_N"] - f) <= 0.1 * f, "push.png"))
    return rows


def _walk_rows(w: dict[str, Any]) -> list[str]:
    return [_row("walk", *walk_claim(w), "walk.png")]


def _payload_rows(pl: dict[str, Any]) -> list[str]:
    return [_row("payload (Figs. 5–6)", f"F̂0 ≈ {pl['payload_kg']:g} kg · g (±10 %); mean abs. z error after < 20 % of before; no fall",
                 f"{pl['estimated_force_N']:.1f} N of {pl['payload_weight_N']:.1f} N; z error {1e3 * pl['z_error_before_m']:.1f} → "
                 f"{1e3 * pl['z_error_after_m']:.1f} mm"
                 + (f" (before the load {1e3 * pl['z_error_unloaded_m']:.1f} mm)" if "z_error_unloaded_m" in pl else ""),
                 abs(pl["estimated_force_N"] - pl["payload_weight_N"]) <= 0.1 * pl["payload_weight_N"]
                 and pl["z_error_after_m"] < 0.2 * pl["z_error_before_m"] and not pl["fell"], "payload.png")]


def _slope_rows(sl: dict[str, Any]) -> list[str]:
    need = sl.get("required_distance_m", 1.5)
    return [_row(f"slope {x['slope_deg']:g}° (Fig. 8)",
                 f"floor μ = {x['floor_mu']}: climbs ≥ {need:g} m along the slope without a fall "
                 f"(needs friction ratio tan θ = {x['required_friction_ratio']:.3f})",
                 f"{x['distance_along_slope_m']:.2f} m in {x['duration_s']:.0f} s, fell={x['fell']}, max measured ratio "
                 f"{x['max_friction_ratio']:.3f}, stance slip ≤ {x['max_stance_slip_speed_mps']:.3f} m/s "
                 f"(controller μ {x['controller_mu']:.2f}, {x['pyramid']} pyramid)",
                 not x["fell"] and x["distance_along_slope_m"] >= need, "slope.png") for x in sl["runs"]]


def _friction_sweep_rows(fs: dict[str, Any]) -> list[str]:
    runs = sorted(fs["runs"], key=lambda x: -x["controller_mu"])
    costs = [x["qp_cost_mean"] for x in runs]
    monotone = all(b >= a * 0.98 for a, b in zip(costs, costs[1:], strict=False))  # non-decreasing within 2 % noise
    z_hi, z_lo = runs[0]["tracking_rmse_m"]["z"], runs[-1]["tracking_rmse_m"]["z"]
    return [_row("friction sweep (Fig. 9)", "QP cost grows as μ falls; z error at μ = 0.08 > at 0.5; no fall",
                 "cost " + ", ".join(f"{x['controller_mu']}: {x['qp_cost_mean']:.3f}" for x in runs)
                 + f"; z RMSE {1e3 * z_hi:.2f} → {1e3 * z_lo:.2f} mm",
                 monotone and z_lo > z_hi and not any(x["fell"] for x in runs), "friction_sweep.png")]


def _timing_rows(t: dict[str, Any]) -> list[str]:
    phases = ("four_stance", "one_swing")
    claims = t["table1"]

    def times(phase: str) -> str:
        pc, hqp = t["pc"][phase], t["hqp"][phase]
        return (f"{phase.replace('_', ' ')}: P.C. {pc['tick_us_median']:.0f} µs, HQP {hqp['tick_us_median']:.0f} µs "
                f"({t['ratio_hqp_over_pc'][phase]:.1f}×), HQP without QP1 {hqp['tick_us_median_without_qp1']:.0f} µs "
                f"({claims[phase]['hqp_without_qp1_over_pc']:.1f}×)")

    def split(phase: str) -> str:
        c, hqp = claims[phase], t["hqp"][phase]
        return (f"{phase.replace('_', ' ')}: QP solves {hqp['qp_us_median']:.0f} µs = "
                f"{c['hqp_qp_solves_over_pc_tick']:.1f}× the P.C.'s tick, projections "
                f"{hqp['parts_us_median']['projections']:.0f} µs = {c['hqp_projections_over_pc_tick']:.1f}×")

    faster = all(claims[p]["pc_faster_than_hqp"] and claims[p]["hqp_without_qp1_over_pc"] > 1 for p in phases)
    return [
        _row("computation time (Table 1)", "(a) the P.C.'s tick is faster than the HQP's in both gait phases; (b) the "
             "HQP's is slower even without its QP1 (median tick times, same run, interleaved)",
             "; ".join(times(p) for p in phases), faster, "timing.png"),
        _row("computation time (Table 1), (c)", "the HQP's QP solves alone cost about the P.C.'s whole tick; the rest of "
             "its extra cost is the null-space projectors (no numbers in the paper: not judged)",
             "; ".join(split(p) for p in phases), None, "timing.png"),
    ]


def _trot_rows(t: dict[str, Any]) -> list[str]:
    """The trot issue's claims: speeds and turn, a slippery floor, pushes, the HQP (fallen runs read "fell")."""
    runs = {r["name"]: r for r in t["runs"]}

    def v(r: dict[str, Any]) -> str:
        if r["fell"]:
            return f"fell after {r['fall_time_s']:.1f} s"
        m, e = r["mean_velocity"], r["velocity_error_rmse"]
        return (f"mean ({m['vx_mps']:.2f}, {m['vy_mps']:.2f}, {m['yaw_rate_radps']:.2f}), error {e['xy_mps']:.2f} m/s, "
                f"slip ≤ {r['max_stance_slip_speed_mps']:.3f} m/s")

    def ok_xy(r: dict[str, Any]) -> bool:
        return not r["fell"] and r["velocity_error_rmse"]["xy_mps"] < 0.15 and r["max_stance_slip_speed_mps"] < 0.1

    f, turn = runs["forward_1.0"], runs["turn_1.0"]
    rows = [_row("trot, forward 1.0 m/s", "20 s, no fall; mean forward speed ≥ 0.9 m/s, velocity error < 0.15 m/s",
                 v(f), ok_xy(f) and f["mean_velocity"]["vx_mps"] >= 0.9, "trot.png")]
    for name in ("backward_0.5", "lateral_0.4", "combined"):
        r = runs[name]
        c = r["command"]
        rows.append(_row(f"trot, {name.replace('_', ' ')}", f"command ({c['vx_mps']}, {c['vy_mps']}, "
                         f"{c['yaw_rate_radps']}): 20 s, no fall, velocity error < 0.15 m/s, slip < 0.1 m/s", v(r),
                         ok_xy(r), "trot.png"))
    rows.append(_row("trot, turn in place", "1.0 rad/s: 20 s, no fall, mean yaw rate within 10 %", v(turn),
                     not turn["fell"] and abs(turn["mean_velocity"]["yaw_rate_radps"] - 1.0) <= 0.1, "trot.png"))
    slippery, hqp = runs["forward_0.6_floor_mu_0.5"], runs["hqp_forward_0.5"]
    rows.append(_row("trot, floor μ 0.5", "0.6 m/s with controller μ 0.4: no fall", v(slippery), not slippery["fell"],
                     "trot.png"))
    rows.append(_row("trot, HQP", "the HQP trots 20 s at 0.5 m/s without a fall", v(hqp), not hqp["fell"], "trot.png"))
    pushes = t["pushes"]
    base = [p for p in pushes if p["impulse_Ns"] == 15.0]
    best = t.get("max_impulse_survived_Ns", {})
    rows.append(_row("trot, pushes", "15 N·s lateral and forward during a 0.5 m/s trot: no fall (largest survived "
                     "reported, up to 30 N·s)",
                     "; ".join(f"{p['impulse_Ns']:g} N·s {p['direction']} ({p['applied_force_N']:.0f} N for "
                               f"{p['duration_s']} s): {'fell' if p['fell'] else 'held'}, Kd·e "
                               f"{p['estimated_force_N']:.0f} N (peak {p.get('estimated_force_peak_N', 0.0):.0f})"
                               for p in pushes)
                     + "; largest held: " + ", ".join(f"{d} {'none' if v is None else f'{v:g} N·s'}"
                                                      for d, v in best.items()),
                     bool(base) and all(not p["fell"] for p in base), "trot.png"))
    at_speed = t.get("pushes_at_speed")
    if at_speed:
        rows.append(_pushes_at_speed_row(at_speed))
    sw = t.get("switching")
    if sw:
        steps = ", ".join(f"{x['from']}→{x['to']} at {x['t_s']:.1f} s" for x in sw["switches"])
        rows.append(_row("trot, gait switching", "stand → static walk → stand → trot → stand in one 40 s run: no fall, "
                         "no QP failure at the switches",
                         f"{'fell after ' + format(sw['fall_time_s'], '.1f') + ' s' if sw['fell'] else 'no fall'}; "
                         f"{steps}; QP failures within {sw['switch_window_s']} s of a switch: "
                         f"{sw['qp_failures_at_switches']} ({sw['qp_failures']} in the run)",
                         not sw["fell"] and sw["qp_failures_at_switches"] == 0
                         and len(sw["switches"]) == len(sw["phases"]) - 1, "trot.png"))
    return rows


def _pushes_at_speed_row(p: dict[str, Any]) -> str:
    """The trot issue's pushes at speed (acceptance 3) on the run's seeds: every direction, both cases, no fall; each
    case's falls per direction are listed."""
    seeds = p["seeds"]
    scope = f"reset seeds {seeds[0]}–{seeds[-1]}" if len(seeds) > 1 else f"reset seed {seeds[0]}"
    n = len(seeds)
    parts = []
    for speed, impulse in dict.fromkeys((c["speed_mps"], c["impulse_Ns"]) for c in p["cases"]):
        cases = [c for c in p["cases"] if (c["speed_mps"], c["impulse_Ns"]) == (speed, impulse)]
        parts.append(f"{speed:g} m/s, {impulse:g} N·s: falls " + ", ".join(
            f"{c['direction']} {c['falls']}/{n}" for c in cases)
            + f" (total {sum(c['falls'] for c in cases)}/{n * len(cases)})")
    claim = (f"{p['duration_s']:g} s pushes at a random phase from all 8 directions, {scope}: 20 N·s during a 1 m/s "
             "trot and 30 N·s during a 0.5 m/s trot, no fall (issue #39; unseen seeds: docs/results.md)")
    return _row("trot, pushes at speed", claim, "; ".join(parts),
                bool(p["cases"]) and all(falls == 0 for falls in p["falls"].values()), "trot.png")


def _terrain_rows(t: dict[str, Any]) -> list[str]:
    """The terrain issue's claims: 10 cm stairs up and down, 15 cm up (and the largest rise climbed), 15 and 17 cm
    down (and the largest rise descended), rough ground and blocks trotted."""
    runs = {r["name"]: r for r in t["runs"]}
    margin = t["edge_margin_m"]

    def v(r: dict[str, Any]) -> str:
        edge = r["foothold_edge_distance_min_m"]
        return (f"{'fell after ' + format(r['fall_time_s'], '.1f') + ' s' if r['fell'] else 'no fall'}, "
                f"{r['distance_m']:.2f} m ({100 * (r['progress_ratio'] or 0):.0f} %), swing collisions "
                f"{r['swing_collisions']}" + ("" if edge is None else f", footholds ≥ {edge:.3f} m from an edge")
                + f", slip ≤ {r['max_stance_slip_speed_mps']:.2f} m/s, {r['qp_failures']} QP failures")

    rows = []
    for name in ("walk_stairs_up_10cm", "walk_stairs_down_10cm"):
        r = runs[name]
        ok = (not r["fell"] and (r["progress_ratio"] or 0) >= 0.9 and r["swing_collisions"] == 0
              and r["foothold_edge_distance_min_m"] is not None and r["foothold_edge_distance_min_m"] >= margin - 1e-3)
        rows.append(_row(f"terrain, {name.replace('_', ' ')}", f"6 stairs of 10 × 30 cm, static walk 0.1 m/s, 30 s: no "
                         f"fall, progress ≥ 90 %, no swing collision, footholds (contact points at touchdown) ≥ {margin:.2f} m from an "
                         f"edge (planned ≥ {t.get('planned_edge_margin_m', margin):.3f} m)", v(r), ok,
                         "terrain.png"))
    r = runs["walk_stairs_up_15cm"]
    steep = t.get("steep_stairs_walk")
    how = (f", static walk {r['command_vx_mps']:g} m/s with the torso {r.get('torso_height_m', 0.48):g} m above its "
           f"footholds, {r['duration_s']:g} s" if steep else "")
    rows.append(_row("terrain, walk stairs up 15cm", f"6 stairs of 15 × 30 cm up{how}: no fall (largest rise climbed "
                     "reported, 1 cm steps)", v(r) + f"; largest rise climbed: {t['max_rise_climbed_m']} m (scan "
                     f"{', '.join(format(x, 'g') for x in t['rise_scan_m'])} m)", not r["fell"], "terrain.png"))
    descent = t.get("steep_descent_walk")
    for name in ("walk_stairs_down_15cm", "walk_stairs_down_17cm"):
        if name not in runs or descent is None:  # a terrain.json from before the descent rows existed
            continue
        r = runs[name]
        rise = round(100 * r["terrain"]["rise_m"])
        rows.append(_row(f"terrain, walk stairs down {rise}cm",
                         f"6 stairs of {rise} × 30 cm down, static walk {r['command_vx_mps']:g} m/s with the torso "
                         f"{r.get('torso_height_m', descent['torso_height_m']):g} m above its footholds, "
                         f"{r['duration_s']:g} s: no fall (this run's seed; 15 cm held on reset seeds 0-8, 17 cm on 6 "
                         f"of seeds 0-7: docs/results.md; largest rise descended reported)",
                         v(r) + f"; largest rise descended: {t.get('max_rise_descended_m')} m (scan "
                         f"{', '.join(format(x, 'g') for x in t.get('descent_scan_m', []))} m)", not r["fell"],
                         "terrain.png"))
    for name, claim in (("walk_heightfield_3cm", "static walk 0.1 m/s over ±3 cm rough ground, 30 s: no fall, "
                         "progress ≥ 80 %"),
                        ("trot_stairs_up_10cm", "trot 0.3 m/s up 6 stairs of 10 × 30 cm, 20 s: no fall, progress ≥ 80 %"),
                        ("trot_stairs_down_10cm", "trot 0.3 m/s down 6 stairs of 10 × 30 cm, 20 s: no fall, progress ≥ "
                         "80 %"),
                        ("trot_heightfield_3cm", "trot 0.5 m/s over ±3 cm rough ground, 20 s: no fall, progress ≥ 80 %"),
                        ("trot_blocks_5cm", "trot 0.4 m/s over 5 cm blocks, 20 s: no fall, progress ≥ 80 %")):
        if name not in runs:  # a terrain.json from before the run existed
            continue
        r = runs[name]
        rows.append(_row(f"terrain, {name.replace('_', ' ')}", claim, v(r),
                         not r["fell"] and (r["progress_ratio"] or 0) >= 0.8, "terrain.png"))
    trot = t.get("max_rise_by_gait", {}).get("trot")
    if trot is not None:  # a terrain.json from before the trot's rise scan
        scan = t["trot_rise_scan_m"]
        scan_runs = set(t.get("trot_rise_scan_runs", ()))
        falls = "; ".join(f"{r['terrain']['direction']} {round(100 * r['terrain']['rise_m'])} cm fell at "
                          f"{r['fall_time_s']:.1f} s" for r in t["runs"] if r["name"] in scan_runs and r["fell"])
        rows.append(_row("terrain, trot largest rise", f"trot {t['trot_stairs_vx_mps']:g} m/s up and down 6 stairs "
                         "(30 cm treads), 20 s, this run's seed: the largest rise below which none fell is at least "
                         "12 cm each way (issue #39 asks 15 cm: "
                         + ("held on this seed" if (trot["up"] or 0) >= 0.15 and (trot["down"] or 0) >= 0.15 else
                            "not held on this seed")
                         + "; other seeds: docs/results.md, pushes at speed and the trot's height)",
                         f"up {trot['up']} m, down "
                         f"{trot['down']} m (scan {', '.join(format(x, 'g') for x in scan)} m)"
                         + (f"; {falls}" if falls else ""),
                         (trot["up"] or 0) >= 0.12 and (trot["down"] or 0) >= 0.12, "terrain.png"))
    return rows


def _limit(v, unit: str = "", digits: int = 1) -> str:
    if v is None:
        return "—"
    return v if isinstance(v, str) else f"{v:.{digits}f}{unit}"


def _envelope_rows(e: dict[str, Any]) -> list[str]:
    """One row per envelope row: its limits as measured (a measurement, no claim)."""
    out = []
    for r in e["rows"]:
        parts = []
        for key, label in (("push_impulse_Ns", "push"), ("push_impulse_random_phase_Ns", "push at a random phase")):
            if r.get(key):
                nums = {d: v for d, v in r[key].items() if isinstance(v, (int, float))}
                below = [d for d, v in r[key].items() if isinstance(v, str)]
                if nums:
                    weakest = min(nums, key=nums.get)
                    parts.append(f"{label} {min(nums.values()):.1f}–{max(nums.values()):.1f} N·s (least: {weakest})")
                if below:
                    parts.append(f"{label} below range: {', '.join(below)}")
        if r.get("min_floor_mu"):
            m = r["min_floor_mu"]
            parts.append(f"floor μ ≥ {_limit(m.get('told_true'), digits=2)} told, {_limit(m.get('told_0_5'), digits=2)} "
                         "told 0.5")
        if r.get("max_payload_kg"):
            p = r["max_payload_kg"]
            parts.append(f"payload {_limit(p.get('compensated'), ' kg')} with (29), {_limit(p.get('uncompensated'), ' kg')}"
                         " without")
        if r.get("max_slope_deg"):
            parts.append(f"slope {_limit(r['max_slope_deg'].get('up'), '°')} up, {_limit(r['max_slope_deg'].get('down'), '°')}"
                         " down")
        if r.get("max_command"):
            c = r["max_command"]
            parts.append(f"command {_limit(c.get('vx_mps'), ' m/s', 2)} fwd, {_limit(c.get('vy_mps'), ' m/s', 2)} side, "
                         f"{_limit(c.get('yaw_rate_radps'), ' rad/s', 2)} turn")
        if r.get("at_range_end"):
            parts.append(f"at the range's end: {', '.join(r['at_range_end'])}")
        st = e.get("settings", {})
        claim = (f"the largest disturbance {st.get('need', 4)} of {len(st.get('seeds', range(5)))} seeds stand for "
                 f"{st.get('rollout_duration_s', 10.0):g} s (bisection)")
        out.append(_row(f"envelope, {r['row']}", claim,
                        "; ".join(parts) + f" ({r['rollouts']} rollouts)", REPORTED, "envelope_push.png"))
        if r.get("command_grid"):
            out.append(_command_grid_row(r, e.get("settings", {}).get("command_grid", {})))
    by_row = {r["row"]: r for r in e["rows"]}
    if "pc_trot" in by_row and "pc_walk" in by_row:
        out.append(_trot_over_walk_row(by_row["pc_trot"], by_row["pc_walk"]))
    for r in e["rows"]:
        base = by_row.get(f"pc_{r['gait']}")
        if r.get("controller") == "residual" and base is not None:
            out.append(_policy_over_pc_row(r, base))
    return out


COMMAND_BOX_TARGET = {"vx_mps": 0.8, "vy_mps": 0.3, "yaw_rate_radps": 0.8}
"""The command box the trot's grid should hold (the off-the-flat issue's target)."""


def _command_grid_row(r: dict[str, Any], settings: dict[str, Any]) -> str:
    """The command grid of an envelope row: how many points held, the largest held box, and the target box's points."""
    g = r["command_grid"]
    box = g["accepted_box"]
    box_text = "none" if box is None else ", ".join(f"{a} {lo:g}…{hi:g}" for a, (lo, hi) in box.items())
    inside = [p for p in g["points"] if all(abs(v) <= COMMAND_BOX_TARGET[a] + 1e-9
                                            for a, v in zip(COMMAND_BOX_TARGET, p["command"], strict=True))]
    failing = [tuple(p["command"]) for p in inside if not p["held"]]
    seeds = settings.get("seeds", [0, 1, 2])
    claim = (f"the commands held on every one of {len(seeds)} seeds (10 s, no fall or lost control, velocity error < "
             f"{settings.get('max_velocity_error_mps', 0.15)} m/s, yaw-rate error < "
             f"{settings.get('max_yaw_rate_error_radps', 0.15)} rad/s); target: all of |vx| ≤ 0.8, |vy| ≤ 0.3, "
             "|yaw rate| ≤ 0.8")
    measured = (f"{g['held']} of {g['total']} grid points held; largest held box: {box_text}; the target box's "
                f"{len(inside)} points: {len(inside) - len(failing)} held"
                + (f", failing {', '.join(str(c) for c in failing[:6])}{' …' if len(failing) > 6 else ''}"
                   if failing else ""))
    return _row(f"command grid, {r['row']}", claim, measured, not failing,
                "envelope_command_grid.png")


def _limit_pairs(policy: dict[str, Any], pc: dict[str, Any]):
    """(label, policy's limit, P.C.'s limit, larger is better) of every limit both rows measured as a number."""
    for key, lower_better in (("push_impulse_Ns", False), ("push_impulse_random_phase_Ns", False),
                              ("min_floor_mu", True), ("max_payload_kg", False), ("max_slope_deg", False),
                              ("max_command", False)):
        for sub, a in (policy.get(key) or {}).items():
            b = (pc.get(key) or {}).get(sub)
            if isinstance(a, (int, float)) and isinstance(b, (int, float)):
                yield f"{key}.{sub}", float(a), float(b), not lower_better


def _policy_over_pc_row(policy: dict[str, Any], pc: dict[str, Any]) -> str:
    """Where a residual policy's envelope lies beyond the P.C. gait's it adjusts, level with it, and short of it."""
    better, worse, same = [], [], 0
    for label, a, b, larger in _limit_pairs(policy, pc):
        if a == b:
            same += 1
        elif (a > b) == larger:
            better.append(f"{label} {a:g} vs {b:g}")
        else:
            worse.append(f"{label} {a:g} vs {b:g}")
    n = len(better) + len(worse) + same
    measured = (f"of {n} limits: {len(better)} further, {same} level, {len(worse)} short"
                + (f"; further: {', '.join(better)}" if better else "") + (f"; short: {', '.join(worse)}" if worse else ""))
    return _row(f"envelope, {policy['row']} against pc_{policy['gait']}",
                "where the residual policy's limits lie beyond the P.C.'s it adjusts (same worlds and seeds)",
                measured, REPORTED, "envelope_limits.png")


def _trot_over_walk_row(trot: dict[str, Any], walk: dict[str, Any]) -> str:
    """Where the P.C. trot survives more push impulse than the static walk, and where not."""
    parts, ok = [], True
    for key, label in (("push_impulse_Ns", "fixed phase"), ("push_impulse_random_phase_Ns", "random phase")):
        if not (trot.get(key) and walk.get(key)):
            continue
        pairs = {d: (trot[key][d], walk[key][d]) for d in trot[key]
                 if isinstance(trot[key][d], float) and isinstance(walk[key][d], float)}
        not_more = {d: p for d, p in pairs.items() if not p[0] > p[1]}
        ok &= not not_more
        parts.append(f"{label}: more in {len(pairs) - len(not_more)} of {len(pairs)} directions"
                     + (" (not: " + ", ".join(f"{d} {a:.1f} vs {b:.1f}" for d, (a, b) in not_more.items()) + ")"
                        if not_more else ""))
    why = ("" if ok else "; where not: the fixed-phase push (3.0 s) meets the trot on its LH–RF diagonal with LF and "
           "RH in the air until 3.14 s, and a push at right angles to that support line tips it before they land")
    return _row("envelope, P.C. trot against the static walk", "the trot survives more push impulse in every direction",
                "; ".join(parts) + why, ok, "envelope_push.png")


def _estimator_rows(e: dict[str, Any]) -> list[str]:
    w, t = e["worst"], e["targets"]
    rp = max(w["roll_rmse_deg"], w["pitch_rmse_deg"])
    ok = (not e["fell"] and w["velocity_rmse_mps"] <= t["velocity_rmse_mps"] and rp <= t["roll_pitch_rmse_deg"]
          and w["yaw_drift_deg"] <= t["yaw_drift_deg"] and w["position_drift_pct"] <= t["position_drift_pct"])
    heights = [r["height_drift_m"] for r in e["runs"]]
    blind = e["blind_worst"]
    measured = (f"worst of {len(e['runs'])} seeds: velocity RMSE {w['velocity_rmse_mps']:.3f} m/s, roll/pitch RMSE "
                f"{rp:.2f}°, yaw drift {w['yaw_drift_deg']:.2f}°, position drift {w['position_drift_pct']:.2f} % "
                f"(horizontal {w['horizontal_drift_pct']:.2f} %, height {min(heights):+.3f} … {max(heights):+.3f} m); "
                f"blind (no terrain map): velocity RMSE {blind['velocity_rmse_mps']:.3f} m/s, drift "
                f"{blind['position_drift_pct']:.2f} %, height {max(r['height_drift_m'] for r in e['blind_runs']):+.2f} m")
    claim = (f"EKF (IMU + leg kinematics + terrain map, {e['imu']['name']}), {e['command_vx_mps']:g} m/s trot, {e['duration_s']:g} s, "
             f"flat, ideal actuators, controller on the true state: velocity RMSE ≤ {t['velocity_rmse_mps']} m/s, "
             f"roll/pitch ≤ {t['roll_pitch_rmse_deg']}°, yaw drift ≤ {t['yaw_drift_deg']}°, drift ≤ "
             f"{t['position_drift_pct']} % of the distance")
    rows = [_row("state estimator", claim, measured, ok, "estimator.png")]
    if "closed_loop" in e:
        def velocity(x: dict[str, Any], c: list[float]) -> str:
            if x["fell"]:
                return f"fell at {x['fall_time_s']:.1f} s"
            k = 2 if c[2] else 1 if c[1] else 0
            return f"{x['mean_velocity'][k]:+.2f} {'rad/s' if k == 2 else 'm/s'}"

        parts = [f"{c['motion']}: {velocity(c['estimated_state'], c['command'])} (simulator's state "
                 f"{velocity(c['simulator_state'], c['command'])})" for c in e["closed_loop"]]
        rows.append(_row("controller on the estimated state", "the stand, the walk at 0.1 m/s and the trot at ±1 m/s, "
                         "0.4 m/s sideways and 1 rad/s with the gait and the controller reading the EKF (noisy "
                         "sensors, ideal actuators): no fall", "; ".join(parts), not e["closed_loop_fell"],
                         "estimator.png"))
    return rows


def _realism_rows(r: dict[str, Any]) -> list[str]:
    """A row per condition of the realism experiment: what held, the figures, and what fell."""
    def cell(x: dict[str, Any]) -> str:
        m = x["motion"]
        if x["fell"]:
            return f"{m} fell" + (f" at {x['fall_time_s']:.1f} s" if x.get("fall_time_s") is not None else "")
        if m in ("push", "payload"):
            return f"{m} F̂ {x['estimated_force_N']:.1f} N ({100 * x['estimate_error']:.1f} % off)"
        if m == "stairs":
            return f"stairs {100 * x['progress_ratio']:.0f} %"
        if m.startswith("trot"):
            v = x["mean_velocity"]
            k = "yaw_rate_radps" if "turn" in m else "vy_mps" if "lateral" in m else "vx_mps"
            if v[k] is None:  # a run shorter than the trot's measuring window
                return f"{m.removeprefix('trot_')} held"
            return f"{m.removeprefix('trot_')} {v[k]:+.2f} {'rad/s' if k == 'yaw_rate_radps' else 'm/s'}"
        if m == "static_walk":
            return f"walk {x['distance_m']:.2f} of {x['commanded_distance_m']:.2f} m"
        return f"stand height RMSE {1e3 * x['height_rmse_m']:.1f} mm"

    rows = []
    for c in r["conditions"]:
        mine = [x for x in r["runs"] if x["condition"] == c["name"]]
        zeta = "" if c["swing_damping_ratio"] is None else f", swing damping ζ {c['swing_damping_ratio']:g}"
        head = f"realism: {realism_label(c['realism'])}{zeta}"
        claim = (f"stand, 30 N push and 10 kg payload estimated within {100 * r['estimate_tolerance']:.0f} %, static "
                 "walk 0.1 m/s, trot ±1 m/s, 0.4 m/s sideways, 1 rad/s, walk up 10 cm stairs: no fall")
        measured = f"{c['held']} of {c['motions']} held: " + "; ".join(cell(x) for x in mine)
        rows.append(_row(head, claim, measured, c["held"] == c["motions"], "realism.png"))
    return rows


ROWS = {"stand": _stand_rows, "push": _push_rows, "walk": _walk_rows, "payload": _payload_rows, "ice": _ice_rows,
        "slope": _slope_rows, "friction_sweep": _friction_sweep_rows, "timing": _timing_rows,
        "trot": _trot_rows, "terrain": _terrain_rows, "envelope": _envelope_rows,
        "estimator": _estimator_rows, "realism": _realism_rows}
"""Each experiment's JSON name and the function that makes its table rows, in the report's order."""


VARIANT_LABELS = {"paper": "paper's regulariser", "hqp": "HQP baseline"}
"""The experiment cell's suffix for a JSON whose ``regulariser`` is not the default (ice labels its own rows)."""


def _labelled(row: str, data: dict[str, Any]) -> str:
    label = VARIANT_LABELS.get(data.get("regulariser") or "")
    head, sep, rest = row[2:].partition(" | ")
    if label is not None and "HQP" not in head:  # a row about the HQP alone is not the P.C.'s regulariser's
        head = f"{head}, {label}"
    return _realism_labelled(f"| {head}{sep}{rest}", data)


def _realism_labelled(row: str, data: dict[str, Any]) -> str:
    """``row`` with its experiment cell saying what the controller read, where that is not the simulator's state."""
    words = [] if data.get("realism", "ideal") == "ideal" else [realism_label(data["realism"])]
    if data.get("swing_damping_ratio") is not None:
        words.append(f"swing damping ζ {data['swing_damping_ratio']:g}")
    if not words:
        return row
    head, sep, rest = row[2:].partition(" | ")
    return f"| {head}, {', '.join(words)}{sep}{rest}"


def rows(out: Path) -> list[str]:
    """Table rows for the experiments whose JSON exists in ``out``.

    A JSON file with a missing value (``null``: a run that ended before its measuring window, e.g. a
    fall or a too short ``--duration``) or without a key this report reads gives a FAIL row that says
    so, instead of no report.
    """
    r: list[str] = []
    for name, make in ROWS.items():
        if (data := _load(out, name)) is None:
            continue
        try:
            r.extend([_realism_labelled(row, data) for row in make(data)] if name == "ice"
                     else [_labelled(row, data) for row in make(data)])
        except (TypeError, KeyError) as exc:
            what = f"missing key {exc}" if isinstance(exc, KeyError) else "a value is missing (null)"
            r.append(_row(name.replace("_", " "), "—",
                          f"incomplete {name}.json: {what}; the run ended before its measuring window or the file "
                          "predates this report", False, f"{name}.png"))
    return r


def write_report(out: Path) -> Path:
    """Write ``out/report.md`` from the JSON files in ``out``."""
    robots = sorted({json.loads(p.read_text()).get("robot", "anymal_b") for p in out.glob("*.json")
                     if p.name in ("stand.json", "push.json", "walk.json")}) or ["anymal_b"]
    robot_title = " and ".join(r.replace("anymal_", "ANYmal ").replace("ANYmal b", "ANYmal B").replace("ANYmal c", "ANYmal C")
                               for r in robots)
    lines = [
        "# Evaluation report",
        "",
        f"The paper (Xin et al. 2020) ran on ANYmal hardware; this is a MuJoCo simulation of {robot_title} with the same",
        "controller. Claims are the paper's qualitative results, made measurable as in the project's issues.",
        "The proposed controller's QP uses this project's regulariser (a load-weighted tangential-force penalty) where",
        "a row does not name the paper's (minimum torque alone, `quad-eval --regulariser paper`).",
        "",
        "| experiment | claim | measured | verdict | plot |",
        "|---|---|---|---|---|",
        *rows(out),
        "",
    ]
    return write_text_atomic(out / "report.md", "\n".join(lines))
