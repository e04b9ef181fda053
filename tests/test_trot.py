"""The trot: its schedule (diagonal pairs, four-foot phases with unloading ramps), its references (smooth swing
feet that land on the Raibert foothold), its validation, and — slow — 10 s trots in its measured envelope."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.gaits.trot import PAIRS, TrotConfig, TrotGait
from controllers.state import RobotState
from quad_env.sim.scene import ScenarioConfig
from tests import trot_trace

DT = 1.0 / 400.0


def _gait(robot, terrain=None, **config):
    """A trot standing at the nominal posture at t = 0, on ``terrain`` (None: the flat floor)."""
    gait = TrotGait(robot, TrotConfig(**config), terrain=ScenarioConfig().ground if terrain is None else terrain)
    q = np.array(robot.nominal_q)
    q[2] = robot.spec.standing_height_m
    gait.reset(RobotState(q=q, v=np.zeros(18), t=0.0))
    return gait


@pytest.mark.parametrize("ground", ["flat", "slope"])
def test_the_compiled_plane_reference_reproduces_the_numpy_trot_it_replaced_on_a_recorded_drive(robot, ground):
    """Commands, period/apex/gain residuals mid-swing, a lagging and bobbing base (lead limit, early touchdowns),
    ticks without a state, and a stop: every field of every kept tick, to 1e-10 (products in another order)."""
    recorded = np.load(trot_trace.TRACE_PATH)[ground]
    replayed = trot_trace.drive(robot, slope=ground == "slope")
    assert replayed.shape == recorded.shape
    np.testing.assert_array_equal(replayed[:, :4], recorded[:, :4])  # the stance flags exactly
    np.testing.assert_allclose(replayed, recorded, rtol=0, atol=1e-10)


def _trotting_state(robot, t, v_world):
    """The nominal posture at its standing height, moving at ``v_world`` [m/s] (level, so base frame = world)."""
    q = np.array(robot.nominal_q)
    q[2] = robot.spec.standing_height_m
    v = np.zeros(18)
    v[:3] = v_world
    return RobotState(q=q, v=v, t=t)


@pytest.mark.parametrize("terrain_aware", [False, True])
def test_a_pushed_torsos_reference_velocity_stays_within_its_lead_of_the_measured_one(robot, terrain_aware):
    """A body pushed to 1.5 m/s sideways while the command is 0.5 m/s forward: the torso's reference velocity is the
    command moved towards the body's until they differ by max_velocity_lead_mps, on the plane (compiled) and on terrain
    (NumPy) alike; a body at the commanded velocity gets the command itself."""
    from controllers.terrain import stairs

    terrain = stairs(rise_m=0.1, n_steps=2, start_x_m=5.0) if terrain_aware else None
    gait = _gait(robot, terrain=terrain, vx_mps=0.5)
    assert gait.terrain_aware == terrain_aware
    lead = gait.config.max_velocity_lead_mps
    t = gait.config.start_s + 1.0  # the command's ramp (1 m/s²) is over
    for k in range(1, int(t / DT)):
        gait.reference(k * DT, _trotting_state(robot, k * DT, (0.5, 0.0, 0.0)))
    ref = gait.reference(t, _trotting_state(robot, t, (0.5, 0.0, 0.0)))
    np.testing.assert_allclose(ref.torso_vel[:2], [0.5, 0.0], atol=1e-12)
    pushed = np.array([0.5, -1.5, 0.0])
    ref = gait.reference(t + DT, _trotting_state(robot, t + DT, pushed))
    gap = ref.torso_vel[:2] - pushed[:2]
    assert np.linalg.norm(gap) == pytest.approx(lead, abs=1e-9)
    np.testing.assert_allclose(gap / np.linalg.norm(gap), [0.0, 1.0], atol=1e-9)  # towards the command


@pytest.mark.parametrize("terrain_aware", [False, True])
def test_the_torso_eases_from_where_it_stood_down_to_the_trots_height_over_the_start_stand(robot, terrain_aware):
    """Reset standing at the robot's standing height: the torso reference starts there, reaches TROT_HEIGHT_SHARE of
    it by the end of the start's stand and stays; its vertical velocity is the derivative of its height, on the plane
    (compiled) and on terrain (NumPy) alike."""
    from controllers.gaits.trot import TROT_HEIGHT_SHARE
    from controllers.terrain import stairs

    terrain = stairs(rise_m=0.1, n_steps=2, start_x_m=5.0) if terrain_aware else None
    gait = _gait(robot, terrain=terrain)
    h0, start = robot.spec.standing_height_m, gait.config.start_s
    n = int(round(start / DT)) + 40
    refs = [gait.reference(k * DT, _trotting_state(robot, k * DT, (0.0, 0.0, 0.0))) for k in range(n)]
    z = np.array([r.torso_pos[2] for r in refs])
    vz = np.array([r.torso_vel[2] for r in refs])
    assert z[0] == pytest.approx(h0, abs=1e-9)
    assert np.all(np.diff(z[: int(start / DT) + 1]) <= 1e-12)  # down, never up
    np.testing.assert_allclose(z[int(start / DT) + 1:], TROT_HEIGHT_SHARE * h0, atol=2e-4)  # terrain: the support level
    np.testing.assert_allclose(np.gradient(z, DT)[1:-1], vz[1:-1], atol=2e-3)


def test_a_velocity_lead_that_is_not_positive_is_refused():
    for bad in (0.0, -0.1, math.nan):
        with pytest.raises(ValueError, match="max_velocity_lead_mps"):
            TrotConfig(max_velocity_lead_mps=bad)
    TrotConfig(max_velocity_lead_mps=math.inf)  # no limit


def test_the_diagonal_pairs_swing_in_turn_with_four_foot_phases_between(robot):
    gait = _gait(robot, vx_mps=0.3)
    c = gait.config
    refs = [gait.reference(k * DT) for k in range(int((c.start_s + 2 * c.period_s) / DT))]
    stances = np.array([r.stance for r in refs])
    t = np.arange(len(refs)) * DT
    assert stances[t < c.start_s].all()  # stands first
    swinging = stances[t >= c.start_s]
    for row in swinging:
        n = int(row.sum())
        assert n in (2, 4)
        if n == 2:
            assert tuple(~row) in PAIRS
    assert np.mean(swinging.sum(axis=1) == 2) == pytest.approx(2 * (1 - c.duty), abs=0.02)


def test_a_leg_is_unloaded_before_it_lifts_and_loaded_after_it_lands(robot):
    gait = _gait(robot, vx_mps=0.3)
    c = gait.config
    refs = [gait.reference(k * DT) for k in range(int((c.start_s + 2 * c.period_s) / DT))]
    f_max = np.array([r.f_max_N for r in refs])
    stance = np.array([r.stance for r in refs])
    for leg in range(4):
        lifts = np.flatnonzero(stance[:-1, leg] & ~stance[1:, leg])
        for k in lifts:
            assert f_max[k, leg] <= 0.11 * c.f_max_N  # ramped down before lift-off (the last tick: one of 10)
        lands = np.flatnonzero(~stance[:-1, leg] & stance[1:, leg]) + 1
        for k in lands:
            assert f_max[k, leg] < 0.2 * c.f_max_N and f_max[k + int(c.unload_s / DT) + 1, leg] == c.f_max_N


def test_swing_feet_move_smoothly_and_their_velocity_is_the_derivative_of_their_position(robot):
    gait = _gait(robot, vx_mps=0.4, yaw_rate_radps=0.2)
    c = gait.config
    t = np.arange(c.start_s, c.start_s + c.period_s, DT)
    refs = [gait.reference(x) for x in t]
    for leg in range(4):
        rows = [k for k in range(1, len(refs) - 1) if not (refs[k - 1].stance[leg] or refs[k].stance[leg]
                                                            or refs[k + 1].stance[leg])]
        assert rows
        for k in rows:
            fd = (refs[k + 1].foot_pos[leg] - refs[k - 1].foot_pos[leg]) / (2 * DT)
            np.testing.assert_allclose(refs[k].foot_vel[leg], fd, atol=0.02)  # replanning adds a little
            apex = refs[k].foot_pos[leg][2]
            assert -c.touchdown_depth_m - 1e-3 <= apex <= c.apex_m + c.touchdown_depth_m + 1e-3


def test_a_swing_foot_reaches_its_foothold_along_the_ground_before_it_descends_the_last_part(robot):
    gait = _gait(robot, vx_mps=0.3)
    c = gait.config
    t = np.arange(c.start_s, c.start_s + c.swing_s - DT / 2, DT)
    refs = [gait.reference(x) for x in t]
    s = (t - c.start_s) / c.swing_s
    along = np.array([np.linalg.norm(r.foot_vel[0][:2]) for r in refs])  # LF swings first
    assert along[(s > 0.2) & (s < 0.6)].min() > 0.1
    np.testing.assert_allclose(along[s > c.horizontal_share + 1e-9], 0.0, atol=1e-9)
    assert refs[-1].foot_vel[0][2] < 0  # still descending


def test_a_descending_swing_foot_that_met_the_ground_early_is_not_pulled_back_up(robot):
    gait = _gait(robot)
    c = gait.config
    t_mid = c.start_s + 0.75 * c.swing_s  # LF and RH in the descending half of their swing
    high = gait.reference(t_mid)
    q = np.array(robot.nominal_q)
    q[2] = robot.spec.standing_height_m - 0.03  # every foot 3 cm lower than standing: below the swing reference
    from controllers.gaits.geometry import foot_contact_points

    feet = foot_contact_points(robot, q, np.array([0.0, 0.0, 1.0]))
    low = gait.reference(t_mid + DT, RobotState(q=q, v=np.zeros(18), t=t_mid + DT))
    for leg in (0, 3):
        assert not low.stance[leg] and high.foot_pos[leg][2] > feet[leg][2] + 0.02
        assert low.foot_pos[leg][2] == pytest.approx(feet[leg][2], abs=1e-12)
        assert low.foot_vel[leg][2] == 0.0 and low.foot_acc[leg][2] == 0.0


@pytest.mark.parametrize("command", [(1.1, 0.0, 0.0), (0.0, 0.5, 0.0), (0.0, 0.0, 1.5), (0.95, 0.35, -0.85),
                                     (math.nan, 0.0, 0.0)])
def test_a_command_outside_the_measured_envelope_or_nan_is_refused(robot, command):
    with pytest.raises(ValueError, match="envelope|finite"):
        TrotConfig(vx_mps=command[0], vy_mps=command[1], yaw_rate_radps=command[2])
    gait = _gait(robot)
    with pytest.raises(ValueError, match="envelope|finite"):
        gait.set_command(*command)


@pytest.mark.parametrize("duty, unload", [(0.5, 0.025), (0.55, 0.02)])
def test_a_duty_factor_without_a_four_foot_phase_for_the_ramps_is_refused(duty, unload):
    with pytest.raises(ValueError, match="duty|unload_s"):
        TrotConfig(duty=duty, unload_s=unload, period_s=0.6 if duty != 0.55 else 0.3)


def _envelope_points():
    """The trot envelope's six corners (reset seeds 0-2) and the midpoints of its edges (seed 0)."""
    from controllers.gaits.trot import TROT_ENVELOPE

    return [(c, seed) for c in TROT_ENVELOPE.corners() for seed in range(3)] + [(m, 0) for m in TROT_ENVELOPE.edge_midpoints()]


@pytest.mark.slow
@pytest.mark.parametrize("command,seed", _envelope_points())
def test_the_trot_holds_every_corner_of_its_envelope_for_10_s_at_the_commanded_speed(command, seed):
    from quad_env.eval.driver import run_controller
    from quad_env.eval.experiments.common import Settings, make_controller, make_env, robot
    from quad_env.eval.experiments.trot import trot_metrics, yaw_angles

    scenario = ScenarioConfig()
    gait = TrotGait(robot(), TrotConfig(vx_mps=command[0], vy_mps=command[1], yaw_rate_radps=command[2]),
                    terrain=scenario.ground)
    log = run_controller(make_env(scenario), make_controller(Settings(progress=False), gait="trot"), gait, 10.0, seed, False)
    assert not log.fell and int(np.sum(log.qp_failed)) == 0
    slip = trot_metrics(log, command, gait.config.period_s, scenario.control_dt_s)["max_stance_slip_speed_mps"]
    assert slip < 0.1, f"stance slip {slip:.3f} m/s after the first 20 ms of a stance (the trot issue's bound: 0.1)"
    steady = log.t > 3.0
    yaw = yaw_angles(log.q[steady])
    yaw_rate = (yaw[-1] - yaw[0]) / (log.t[steady][-1] - log.t[steady][0])
    assert yaw_rate == pytest.approx(command[2], abs=0.1 * abs(command[2]) + 0.02)
    if command[2] == 0.0:  # straight lines: the mean velocity within 0.15 m/s of the command (the trot issue's bound)
        span = log.t[steady][-1] - log.t[steady][0]
        v = (log.base_pos[steady][-1, :2] - log.base_pos[steady][0, :2]) / span
        assert np.linalg.norm(v - np.array(command[:2])) < 0.15, f"mean velocity {v} for the command {command[:2]}"


def test_quad_eval_walks_with_the_trot_and_refuses_a_command_outside_its_envelope(tmp_path, capsys):
    import json

    from quad_env.eval.cli import main as quad_eval

    args = ["--experiment", "walk", "--gait", "trot", "--no-progress", "--out", str(tmp_path)]
    assert quad_eval([*args, "--command-vx", "0.9", "--command-vy", "0.35", "--yaw-rate", "-0.9"]) == 2
    err = capsys.readouterr().err
    assert "outside the trot's measured envelope" in err and "0.4 m/s" in err
    assert quad_eval([*args, "--command-vx", "0.5", "--command-vy", "0.1", "--yaw-rate", "0.2", "--duration", "2"]) == 0
    result = json.loads((tmp_path / "walk.json").read_text())
    assert result["gait"] == "trot" and not result["fell"] and result["qp_failures"] == 0
    assert (result["command_vx_mps"], result["command_vy_mps"], result["yaw_rate_radps"]) == (0.5, 0.1, 0.2)
    with pytest.raises(ValueError, match="gait must be one of"):
        from quad_env.eval.experiments.common import Settings

        Settings(gait="gallop")


def test_a_gait_schedule_hands_over_only_where_every_foot_is_down(robot):
    from controllers.gaits.schedule import GaitSchedule, Phase

    phases = [Phase("stand", 0.5), Phase("trot", 2.5, vx_mps=0.4), Phase("walk", 1.0, vx_mps=0.1), Phase("stand", 1.0)]
    schedule = GaitSchedule(robot, phases, terrain=ScenarioConfig().ground)
    q = np.array(robot.nominal_q)
    q[2] = robot.spec.standing_height_m
    schedule.reset(RobotState(q=q, v=np.zeros(18), t=0.0))
    previous = None
    for k in range(int(6.0 / DT)):
        t = k * DT
        n_before = len(schedule.switches)
        ref = schedule.reference(t, RobotState(q=q, v=np.zeros(18), t=t))
        if len(schedule.switches) > n_before:
            assert all(previous.stance) and all(ref.stance), f"a hand-over at {t:.4f} s with a foot in the air"
        previous = ref
    assert [(s.from_phase, s.to_phase) for s in schedule.switches] == [(0, 1), (1, 2), (2, 3)]
    times = [s.t for s in schedule.switches]
    assert times[0] == pytest.approx(0.5, abs=DT) and 3.0 <= times[1] < 3.6 and times[2] >= times[1] + 1.0
    # the trot stopped (its command ramped to zero) before it handed over
    assert schedule.phase_index == 3


@pytest.mark.parametrize("phase, match", [(("gallop", 1.0), "gait must be one of"), (("stand", 0.0), "duration_s"),
                                          (("trot", 1.0, 1.5), "envelope"), (("walk", 1.0, math.nan), "finite"),
                                          (("stand", 1.0, 0.1), "no command")])
def test_a_phase_with_a_bad_gait_duration_or_command_is_refused(phase, match):
    from controllers.gaits.schedule import Phase

    with pytest.raises(ValueError, match=match):
        Phase(*phase)


@pytest.mark.slow
def test_stand_walk_stand_trot_stand_in_one_40_s_run_without_a_fall_or_a_qp_failure_at_a_switch():
    from quad_env.eval.experiments.common import Settings
    from quad_env.eval.experiments.trot import SWITCHING, TrotJob

    duration = sum(d for _, d, _ in SWITCHING)
    _, m = TrotJob(Settings(progress=False), "switching", 1.0, (0.0, 0.0, 0.0), duration)()
    assert not m["fell"] and m["duration_s"] == pytest.approx(duration, abs=0.01)
    assert [(s["from"], s["to"]) for s in m["switches"]] == [("stand", "walk"), ("walk", "stand"), ("stand", "trot"),
                                                             ("trot", "stand")]
    assert m["qp_failures_at_switches"] == 0
    assert m["distance_m"] > 0.9 + 0.6 * 10  # the walk's 1 m and most of the trot's 15 s at 0.6 m/s


@pytest.mark.parametrize("heading_deg", [0.0, 90.0, 225.0])
def test_on_a_slope_the_trots_torso_stands_above_its_footholds_centre_along_gravity(robot, heading_deg):
    """A 20° plane rising towards ``heading_deg``: after the start's stand the torso reference lies on the vertical
    through the centre of the four standing feet (within 1 mm), and stays at the trot's height above it (1 mm);
    with ``stand_along_gravity=False`` it lies h sin 20° (≈ 0.15 m) downhill of that line, along the normal."""
    from controllers.gaits.trot import gravity_shift
    from controllers.terrain import plane

    a, h = math.radians(20.0), math.radians(heading_deg)
    normal = np.array([-math.sin(a) * math.cos(h), -math.sin(a) * math.sin(h), math.cos(a)])
    ground = plane(point=(0.0, 0.0, 0.0), normal=tuple(normal))
    for along_gravity in (True, False):
        gait = TrotGait(robot, TrotConfig(stand_along_gravity=along_gravity), terrain=ground)
        q = np.array(robot.nominal_q)
        q[2] = robot.spec.standing_height_m
        gait.reset(RobotState(q=q, v=np.zeros(18), t=0.0))
        ref = gait.reference(gait.config.start_s - DT)  # the stand's last tick: every foot still down
        assert all(ref.stance)
        centre = gait._feet.mean(axis=0)  # where the four feet stand
        off = ref.torso_pos - centre
        horizontal = np.linalg.norm(off[:2])
        if along_gravity:
            assert horizontal < 1e-3
            np.testing.assert_allclose(gravity_shift(normal, 1.0) @ normal, 0.0, atol=1e-12)  # in the plane
        else:
            assert horizontal == pytest.approx(gait._height * math.sin(a), abs=2e-3)


@pytest.mark.slow
@pytest.mark.parametrize("uphill", [True, False])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_trot_walks_up_and_down_a_20_degree_slope_at_half_a_metre_a_second(uphill, seed):
    """Floor μ 0.8, the controller told 0.7, 20 s at 0.5 m/s up or down a 20° plane: no fall, mean speed ≥ 0.4 m/s."""
    from controllers.terrain import plane
    from quad_env.episode import Episode
    from quad_env.eval.experiments.common import Settings, make_controller, make_env, make_gait

    a = math.radians(20.0) * (1.0 if uphill else -1.0)
    scenario = ScenarioConfig(floor_mu=0.8, terrain=plane(point=(0.0, 0.0, 0.0),
                                                          normal=(-math.sin(a), 0.0, math.cos(a))))
    settings = Settings(controller_mu=0.7, progress=False, command_vx_mps=0.5)
    env = make_env(scenario)
    env.reset(seed=seed)
    episode = Episode.through_env(env, make_controller(settings, gait="trot"), make_gait(settings, scenario, "trot"),
                                  qp_loss_limit=40, odometry_start=600, controller_errors_end=True)
    episode.reset()
    end = episode.run(20 * 400)
    assert not end.fell
    assert episode.mean_heading_velocity()[0] >= 0.4
