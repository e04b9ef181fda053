"""The paper's experiments: payload compensation, ice, friction sweep, and the report."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quad_env.eval.driver import run_controller
from quad_env.eval.experiments import friction_sweep, ice, payload
from quad_env.eval.experiments.common import Settings, make_controller, make_env
from quad_env.eval.report import write_report
from quad_env.metrics import walked
from quad_env.sim.scene import ScenarioConfig


def _write(path, name, data):
    (path / f"{name}.json").write_text(json.dumps(data))


def test_report_marks_each_claim_pass_or_fail(tmp_path):
    _write(tmp_path, "stand", {"fell": False, "height_rmse_m": 0.001, "qp_failures": 0})
    _write(tmp_path, "payload", {"payload_kg": 10.0, "payload_weight_N": 98.1, "estimated_force_N": 80.0,
                                 "z_error_before_m": 0.06, "z_error_after_m": 0.002, "fell": False})
    text = write_report(tmp_path).read_text()
    assert "| stand |" in text and "PASS" in text
    payload_row = next(line for line in text.splitlines() if line.startswith("| payload"))
    assert "FAIL" in payload_row, "80 N is more than 10 % away from 98.1 N"
    assert "simulation" in text


def test_report_marks_an_incomplete_experiment_as_failed_instead_of_failing(tmp_path):
    _write(tmp_path, "push", {"applied_force_N": 30.0, "pc": {"estimated_force_N": None, "height_drop_m": None},
                              "hqp": {"estimated_force_N": None, "height_drop_m": None}})
    _write(tmp_path, "walk", {"fell": False})
    _write(tmp_path, "stand", {"fell": False, "height_rmse_m": 0.001, "qp_failures": 0})
    lines = write_report(tmp_path).read_text().splitlines()
    push_row = next(line for line in lines if line.startswith("| push"))
    walk_row = next(line for line in lines if line.startswith("| walk"))
    assert "FAIL" in push_row and "a value is missing (null)" in push_row
    assert "FAIL" in walk_row and "missing key 'distance_m'" in walk_row
    assert "PASS" in next(line for line in lines if line.startswith("| stand"))


def test_report_friction_sweep_requires_growing_cost(tmp_path):
    runs = [{"controller_mu": mu, "qp_cost_mean": c, "tracking_rmse_m": {"z": z}, "fell": False}
            for mu, c, z in ((0.5, 0.2, 0.001), (0.1, 0.1, 0.002))]
    _write(tmp_path, "friction_sweep", {"runs": runs})
    row = next(line for line in write_report(tmp_path).read_text().splitlines() if line.startswith("| friction"))
    assert "FAIL" in row


def _ice_run(mu, fell, slip, light=0.0, **extra):
    run = {"controller_mu": mu, "fell": fell, "slip_distance_m": slip, "distance_m": 2.9, "commanded_distance_m": 3.0,
           "duration_s": 30.0, "demanded_friction_ratio_p99": min(mu, 0.2), "demanded_friction_ratio_max": mu,
           "light_load_slip_distance_m": light, "floor_cone_ticks": 100, "floor_cone_light_load_ticks": 90,
           "light_load_force_error_median_N": 0.6, "light_load_normal_force_median_N": 14.0}
    return run | extra


def test_report_ice_rows_judge_the_decided_claims_and_report_the_strict_bound_as_a_measurement(tmp_path):
    _write(tmp_path, "ice", {"floor_mu": 0.22, "pyramid": "inner",
                             "runs": [_ice_run(0.2, False, 0.02), _ice_run(0.5, False, 0.03)],
                             "paper_regulariser_runs": [_ice_run(0.2, False, 0.08, light=0.06), _ice_run(0.5, True, 9.0)],
                             "paper_outer_pyramid_runs": [_ice_run(0.2, True, 9.0, duration_s=0.5),
                                                          _ice_run(0.5, True, 9.0)]})
    lines = write_report(tmp_path).read_text().splitlines()
    rows = [line for line in lines if line.startswith("| ice")]
    verdicts = [row.split(" | ")[3] for row in rows]
    assert verdicts == ["PASS", "PASS", "reported", "reported"], rows  # wording, default slip, strict, outer
    assert "paper's wording" in rows[0] and "default regulariser" in rows[1] and "strict slip bound" in rows[2]
    assert "μ 0.2: fell after 0.50 s" in rows[3] and "slip 9.000" not in rows[3], "a fallen run's slide is not slip"
    why = next(line for line in lines if "*why*" in line)
    assert "0.060 m (75 %)" in why and "90 of the 100" in why and "falls (0.50 s)" in why
    assert not any("FAIL" in row for row in rows)
    _write(tmp_path, "ice", {"floor_mu": 0.22, "runs": [_ice_run(0.2, False, 0.06), _ice_run(0.5, False, 0.2)],
                             "paper_regulariser_runs": [_ice_run(0.2, False, 0.04), _ice_run(0.5, True, 9.0)]})
    rows = [line for line in write_report(tmp_path).read_text().splitlines() if line.startswith("| ice")]
    assert "FAIL" in next(row for row in rows if "default regulariser" in row), "μ 0.2 slides 0.06 m ≥ 0.05"
    paper = [_ice_run(0.1, False, 0.01), _ice_run(0.2, False, 0.07), _ice_run(0.5, True, 9.0)]
    _write(tmp_path, "ice", {"floor_mu": 0.22, "runs": paper, "paper_regulariser_runs": paper})
    row = next(line for line in write_report(tmp_path).read_text().splitlines() if "paper's wording" in line)
    assert "PASS" in row, "every mu <= 0.2 walks and mu 0.5 falls, whatever the slip"
    paper[2] = _ice_run(0.5, False, 0.2)
    _write(tmp_path, "ice", {"floor_mu": 0.22, "runs": paper, "paper_regulariser_runs": paper})
    row = next(line for line in write_report(tmp_path).read_text().splitlines() if "paper's wording" in line)
    assert "FAIL" in row, "mu 0.5 slips less than 5x mu 0.2's 0.07 m"
    paper[1] = _ice_run(0.2, True, 9.0)
    _write(tmp_path, "ice", {"floor_mu": 0.22, "runs": paper, "paper_regulariser_runs": paper})
    row = next(line for line in write_report(tmp_path).read_text().splitlines() if "paper's wording" in line)
    assert "FAIL" in row, "mu 0.2 falls"


@pytest.mark.slow
@pytest.mark.parametrize("mass", [7.0, 10.0, 15.0])
def test_unknown_payload_is_estimated_and_compensated(tmp_path, mass):
    r = payload.run(Settings(payload_kg=mass, progress=False), tmp_path)
    assert not r["fell"] and r["qp_failures"] == 0
    assert r["estimated_force_N"] == pytest.approx(mass * 9.81, rel=0.10)
    assert r["z_error_after_m"] < 0.2 * r["z_error_before_m"]


@pytest.mark.slow
def test_friction_sweep_trades_tracking_for_feasibility(tmp_path):
    r = friction_sweep.run(Settings(progress=False), tmp_path)
    runs = sorted(r["runs"], key=lambda x: -x["controller_mu"])
    assert not any(x["fell"] for x in runs)
    costs = [x["qp_cost_mean"] for x in runs]
    assert all(b >= 0.98 * a for a, b in zip(costs, costs[1:], strict=False))
    assert runs[-1]["tracking_rmse_m"]["z"] > runs[0]["tracking_rmse_m"]["z"]


@pytest.fixture(scope="module")
def ice_result(tmp_path_factory):
    return ice.run(Settings(progress=False), tmp_path_factory.mktemp("ice"))


def _by_mu(runs):
    return {x["controller_mu"]: x for x in runs}


@pytest.mark.slow
def test_ice_walk_with_controller_mu_0_2_keeps_going(ice_result):
    lo = _by_mu(ice_result["runs"])[0.2]
    assert not lo["fell"] and lo["distance_m"] >= 0.8 * lo["commanded_distance_m"]
    assert lo["demanded_friction_ratio_max"] <= 0.2 + 1e-6  # the QP keeps inside its (inner) pyramid


@pytest.mark.slow
def test_with_the_papers_regulariser_controller_mu_0_2_walks_on_ice_and_0_5_falls(ice_result):
    """The paper's qualitative Figure 7 result, with its minimum-torque regulariser and the inner pyramid."""
    runs = _by_mu(ice_result["paper_regulariser_runs"])
    assert not runs[0.2]["fell"] and runs[0.2]["distance_m"] >= 0.8 * runs[0.2]["commanded_distance_m"]
    assert runs[0.5]["fell"]


@pytest.mark.slow
def test_a_lifting_hind_foot_moves_the_centre_of_pressure_behind_the_com_where_the_light_feet_slide(ice_result):
    """The ice "why": with minimum torque at μ 0.2 most of the three-foot-stance slip of lightly loaded feet
    happens while a swing foot accelerates upwards, when (for a hind leg) the CoP lies behind the CoM."""
    x = _by_mu(ice_result["paper_regulariser_runs"])[0.2]
    cop = x["cop_minus_com_in_hind_swings_m"]
    assert cop["swing_foot_accelerating_up"] < -0.005 and cop["rest_of_swing"] > 0.005
    assert x["light_load_slip_while_swing_foot_accelerates_up_m"] > 0.5 * x["light_load_slip_in_three_stance_m"]


@pytest.mark.slow
@pytest.mark.parametrize(("key", "corner"), [("paper_regulariser_runs", 1.0), ("paper_outer_pyramid_runs", 2 ** 0.5)])
def test_with_minimum_torque_the_robot_falls_exactly_when_its_pyramids_corners_leave_the_floors_cone(ice_result, key,
                                                                                                    corner):
    """Minimum torque drives the forces to the pyramid's corners (ratio μ on the inner pyramid, μ·√2 on the
    paper's literal one): a run walks while that ratio is inside the floor's 0.22 and falls once it is not."""
    for x in ice_result[key]:
        inside = corner * x["controller_mu"] < ice_result["floor_mu"]
        assert x["fell"] != inside, x
        assert (not inside) or walked(x), x


def test_walking_threshold_is_the_largest_mu_up_to_which_every_run_walks():
    def run(mu, fell, distance=3.0):
        return {"controller_mu": mu, "fell": fell, "distance_m": distance, "commanded_distance_m": 3.0}

    th = ice.walking_threshold([run(0.3, True), run(0.1, False), run(0.2, False, distance=1.0), run(0.5, True)])
    assert th == {"largest_walking_mu": 0.1, "smallest_falling_mu": 0.3}
    assert ice.walking_threshold([run(0.1, False)]) == {"largest_walking_mu": 0.1, "smallest_falling_mu": None}
    assert ice.walking_threshold([run(0.1, True)]) == {"largest_walking_mu": None, "smallest_falling_mu": 0.1}


@pytest.mark.slow
def test_the_ice_claim_as_decided_holds(ice_result):
    """The paper's wording with its minimum-torque regulariser (every controller μ ≤ 0.2 walks, μ 0.5 falls or slips
    ≥ 5× more) and, with the default regulariser, μ 0.2 slides < 0.05 m."""
    paper = _by_mu(ice_result["paper_regulariser_runs"])
    for mu, run_ in paper.items():
        if mu <= 0.2:
            assert not run_["fell"] and run_["distance_m"] >= 0.8 * run_["commanded_distance_m"], mu
    assert paper[0.5]["fell"] or paper[0.5]["slip_distance_m"] >= 5 * paper[0.2]["slip_distance_m"]
    lo = _by_mu(ice_result["runs"])[0.2]
    assert lo["slip_distance_m"] < 0.05


def test_slip_of_a_lightly_loaded_stance_foot_is_counted_apart_and_per_foot():
    """Synthetic log: foot 0 slides at 0.1 m/s for 10 ticks of 2.5 ms, the first 4 while it carries 5 N of
    300 N; foot 2 slides 0.2 m/s (normal speed ignored) for 2 ticks; foot 3 is in swing and fast."""
    from quad_env.metrics import at_friction_cone, lightly_loaded, stance_slip_distances

    T, dt, n = 12, 0.0025, np.array([0.0, 0.0, 1.0])
    stance = np.ones((T, 4), dtype=bool)
    stance[:, 3] = False
    vel = np.zeros((T, 4, 3))
    vel[1:11, 0, 0] = 0.1
    vel[5:7, 2] = [0.0, 0.2, -0.3]
    vel[:, 3, 0] = 5.0
    forces = np.zeros((T, 4, 3))
    forces[:, :, 2] = [100.0, 100.0, 100.0, 0.0]
    forces[1:5, 0, 2] = 5.0
    forces[:, 1, 0] = 22.0  # foot 1 at a μ = 0.22 floor's cone
    per_foot = stance_slip_distances(vel, stance, dt, n)
    np.testing.assert_allclose(per_foot, [10 * 0.1 * dt, 0.0, 2 * 0.2 * dt, 0.0])
    light = lightly_loaded(forces, n)
    assert light[1:5, 0].all() and light.sum() == 4 + T  # foot 0 while at 5 N, and the unloaded swing foot
    np.testing.assert_allclose(stance_slip_distances(vel, stance, dt, n, where=light), [4 * 0.1 * dt, 0, 0, 0])
    cone = at_friction_cone(forces, stance, n, 0.22)
    assert cone[:, 1].all() and cone.sum() == T
    assert not at_friction_cone(forces, stance, n, 0.25).any()


def test_early_swing_flags_the_first_share_of_each_run_of_ticks_with_a_leg_out_of_stance():
    from quad_env.metrics import LIFT_SHARE, early_swing

    stance = np.ones((20, 4), dtype=bool)
    stance[0:3, 1] = False    # a swing cut by the start of the record: 3 ticks, the first 2 of a half
    stance[6:10, 0] = False   # 4 ticks: the first 2
    stance[12:15, 3] = False  # the next leg lifts as this one lands: one run of 5 ticks, the first 2 (2.5)
    stance[15:17, 2] = False
    expected = np.zeros(20, dtype=bool)
    expected[[0, 1, 6, 7, 12, 13]] = True
    np.testing.assert_array_equal(early_swing(stance, 0.5), expected)
    assert not early_swing(np.ones((5, 4), dtype=bool)).any()
    assert early_swing(np.ones((0, 4), dtype=bool)).shape == (0,)
    # The default share is where the swing height 64 s³(1−s)³ has a positive second derivative.
    s = np.linspace(0.0, 1.0, 100001)
    z = 64 * s**3 * (1 - s) ** 3
    upward = np.gradient(np.gradient(z, s), s) > 0
    assert s[np.flatnonzero(~upward[10:])[0] + 10] == pytest.approx(LIFT_SHARE, abs=1e-3)
    run = np.ones((140, 4), dtype=bool)
    run[:, 0] = False  # one 0.35 s swing of 140 ticks
    assert early_swing(run).sum() == round(LIFT_SHARE * 140)


def test_timing_writes_table_1s_comparisons_and_the_report_judges_a_and_b_only(tmp_path):
    from quad_env.eval.experiments import timing

    r = timing.run(Settings(progress=False), tmp_path)
    assert set(r["table1"]) == set(timing.PHASES) and (tmp_path / "timing.png").exists()
    for phase in timing.PHASES:
        assert r["hqp"][phase]["qps_per_tick"] == (3 if phase == "four_stance" else 4)
        assert r["pc"][phase]["qps_per_tick"] == 1
    rows = [line for line in write_report(tmp_path).read_text().splitlines() if line.startswith("| computation")]
    assert len(rows) == 2 and rows[1].count("| — |") == 1
    fast = all(c["pc_faster_than_hqp"] and c["hqp_without_qp1_over_pc"] > 1 for c in r["table1"].values())
    assert ("| PASS |" if fast else "| FAIL |") in rows[0]


def test_ice_and_sweep_write_the_documented_keys(tmp_path):
    r = ice.run(Settings(duration_s=1.0, progress=False), tmp_path)
    mus = [x["controller_mu"] for x in r["runs"]]
    assert r["floor_mu"] == 0.22 and mus == list(ice.CONTROLLER_MUS) and {0.2, 0.5} <= set(mus)
    variants = r["runs"] + r["paper_regulariser_runs"] + r["paper_outer_pyramid_runs"]
    k = len(mus)
    assert [x["regulariser"] for x in variants] == ["default"] * k + ["paper"] * 2 * k
    assert [x["pyramid"] for x in variants] == ["inner"] * 2 * k + ["outer"] * k
    assert set(r["thresholds"]) == {"runs", "paper_regulariser_runs", "paper_outer_pyramid_runs"}
    for key in ("controller_mu", "fell", "distance_m", "slip_distance_m", "max_stance_slip_speed_mps",
                "light_load_slip_distance_m", "floor_cone_ticks", "floor_cone_light_load_ticks",
                "demanded_friction_ratio_p99_per_foot", "demanded_friction_ratio_median_per_foot"):
        assert key in r["runs"][0]
    for x in variants:
        assert 0.0 <= x["light_load_slip_in_three_stance_m"] <= x["light_load_slip_distance_m"] <= x["slip_distance_m"] + 1e-12
        assert 0.0 <= x["light_load_slip_while_swing_foot_accelerates_up_m"] <= x["light_load_slip_in_three_stance_m"] + 1e-12
        assert sum(x["slip_distance_per_foot_m"].values()) == pytest.approx(x["slip_distance_m"])
        assert 0 <= x["floor_cone_light_load_ticks"] <= x["floor_cone_ticks"]
        assert set(x["demanded_friction_ratio_p99_per_foot"]) == {"LF", "LH", "RF", "RH"}
        assert max(x["demanded_friction_ratio_p99_per_foot"].values()) <= x["demanded_friction_ratio_max"] + 1e-12
    r = friction_sweep.run(Settings(duration_s=1.0, progress=False), tmp_path)
    assert [x["controller_mu"] for x in r["runs"]] == [0.5, 0.3, 0.2, 0.15, 0.1, 0.08]
    for key in ("controller_mu", "tracking_rmse_m", "tracking_max_m", "qp_cost_mean", "qp_cost_max", "fell"):
        assert key in r["runs"][0]
    assert set(r["runs"][0]["tracking_rmse_m"]) == {"x", "y", "z"}
    assert all((tmp_path / f).exists() for f in ("ice.png", "ice_threshold.png", "friction_sweep.png"))


def test_load_weighted_regulariser_gives_every_stance_foot_the_same_friction_use_on_a_20_degree_walk():
    """Mean spread (max − min over the loaded stance feet) of the demanded friction ratio over a 4 s
    uphill walk: 0.03 with the load-weighted tangential term, 0.28 with the uniform one (measured)."""
    import dataclasses

    from controllers.wbc.config import ControllerConfig
    from quad_env.eval.driver import run_controller
    from quad_env.eval.experiments.common import Settings, make_controller, make_env, make_gait
    from quad_env.metrics import normal_and_tangential
    from quad_env.sim.scene import ScenarioConfig

    scenario = ScenarioConfig(floor_mu=0.8, slope_deg=20.0)
    base = ControllerConfig()
    assert base.qp.load_weighted_tangential
    cfg = dataclasses.replace(base, qp=dataclasses.replace(base.qp, pyramid="diamond"))
    settings = Settings(controller_mu=0.7, progress=False)
    log = run_controller(make_env(scenario, reset_noise_scale=0.0), make_controller(settings, cfg),
                         make_gait(settings, scenario), 4.0, 0, False)
    assert not log.fell
    fn, ft = normal_and_tangential(log.contact_predicted, scenario.ground_normal)
    loaded = log.stance & (fn > 20.0)
    ratio = np.where(loaded, ft / np.maximum(fn, 1.0), np.nan)
    spread = np.nanmax(ratio, axis=1) - np.nanmin(ratio, axis=1)
    assert np.nanmean(spread) < 0.1


@pytest.mark.slow
def test_slope_climbs_of_the_paper(tmp_path):
    from quad_env.eval.experiments import slope

    r = slope.run(Settings(progress=False), tmp_path)
    assert r["slope_deg"] == 30.0 and r["floor_mu"] == 0.8
    for key in ("slope_deg", "floor_mu", "distance_along_slope_m", "fell", "max_friction_ratio"):
        assert key in r
    for run in r["runs"]:
        assert not run["fell"] and run["distance_along_slope_m"] >= 1.5, run
    assert [x["slope_deg"] for x in r["runs"]] == [30.0, 20.0]


@pytest.mark.slow
def test_with_the_papers_own_regulariser_the_payload_slope_and_sweep_claims_hold_too(tmp_path):
    """This project's tangential penalty is not what makes these experiments pass: minimum torque alone
    (the paper's controller as published) passes them as well (README, "The paper's regulariser")."""
    from quad_env.eval.experiments import slope

    settings = Settings(regulariser="paper", progress=False, jobs=2)
    for module in (payload, slope, friction_sweep):
        assert module.run(settings, tmp_path)["regulariser"] == "paper"
    rows = [line for line in write_report(tmp_path).read_text().splitlines()
            if line.startswith("| ") and not line.startswith("| experiment |")]
    assert len(rows) == 4 and all(", paper's regulariser |" in row and "| PASS |" in row for row in rows), rows


def _envelope_points():
    """The six corners of the walk's command envelope (reset seeds 0-4) and the midpoints of its edges (seed 3)."""
    from controllers.gaits.static_walk import WALK_ENVELOPE

    return [(c, seed) for c in WALK_ENVELOPE.corners() for seed in range(5)] + [(m, 3) for m in WALK_ENVELOPE.edge_midpoints()]


@pytest.mark.slow
@pytest.mark.parametrize("command,seed", _envelope_points())
def test_the_static_walk_holds_every_corner_of_the_commands_it_accepts_for_20_s(command, seed):
    from controllers.gaits.static_walk import StaticWalkGait, WalkConfig
    from quad_env.eval.experiments.common import robot

    scenario = ScenarioConfig()
    gait = StaticWalkGait(robot(), WalkConfig(vx_mps=command[0], vy_mps=command[1], yaw_rate_radps=command[2]),
                          terrain=scenario.ground)
    log = run_controller(make_env(scenario), make_controller(Settings(progress=False)), gait, 20.0, seed, False)
    assert not log.fell, f"command {command} fell at {log.fall_time_s} s on seed {seed}"


@pytest.mark.slow
def test_anymal_c_passes_the_stand_push_and_walk_claims_with_the_gain_rule(tmp_path):
    """quad-eval --robot anymal_c: its gains are ANYmal B's × m/m_B (ControllerConfig.for_robot), nothing tuned."""
    from quad_env.eval.cli import main as quad_eval

    assert quad_eval(["--robot", "anymal_c", "--experiment", "all", "--out", str(tmp_path), "--no-progress"]) == 0
    push = json.loads((tmp_path / "push.json").read_text())
    walk = json.loads((tmp_path / "walk.json").read_text())
    assert push["robot"] == walk["robot"] == "anymal_c"
    assert abs(push["pc"]["estimated_force_N"] - 30.0) <= 3.0
    assert not walk["fell"] and walk["distance_m"] >= 0.8 * walk["commanded_distance_m"]
    assert walk["max_stance_slip_speed_mps"] < 0.05
    report = (tmp_path / "report.md").read_text()
    assert "ANYmal C" in report and "FAIL" not in report and report.count("PASS") >= 4
    assert not (tmp_path / "payload.json").exists()  # calibrated for ANYmal B only
