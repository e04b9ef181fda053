"""The contact-aided EKF, the leg kinematics it reads and the simulated sensors that feed it (issue 41, item 2)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from controllers.state_estimation import ContactAidedEKF, ContactDetectorConfig, EKFConfig, LegKinematics
from controllers.state_estimation.ekf import (
    BF_,
    BW_,
    DIM,
    PHI_,
    R_,
    V_,
    foot_slice,
    kinematics_jacobian,
    kinematics_prediction,
    predict_mean,
    process_jacobian,
)
from quad_env.episode import Episode
from quad_env.estimated_state import EstimatedState
from quad_env.eval.experiments.common import Settings, make_controller, make_env, make_gait, robot, scenario_for
from quad_env.eval.experiments.estimator import TARGETS, ClosedLoopJob, EstimatorJob
from quad_env.sim.sensors import XSENS_MTI_300, EncoderSpec, ImuSpec, Sensors

RNG = np.random.default_rng(7)
QUIET_IMU = dataclasses.replace(XSENS_MTI_300, accel_noise_density=0.0, gyro_noise_density=0.0, accel_bias_walk=0.0,
                                gyro_bias_walk=0.0, accel_turn_on_bias=0.0, gyro_turn_on_bias=0.0)
EXACT_ENCODERS = EncoderSpec(resolution_rad=0.0, noise_rad=0.0, torque_noise_Nm=0.0)


def _random_state():
    r, v = RNG.normal(size=3), RNG.normal(size=3)
    R = pin.exp3(RNG.normal(size=3))
    p = RNG.normal(size=(4, 3))
    return r, v, R, p, 0.1 * RNG.normal(size=3), 0.05 * RNG.normal(size=3)


def test_process_jacobian_matches_finite_differences_of_the_prediction():
    r, v, R, _, b_f, b_w = _random_state()
    f, w, dt = RNG.normal(size=3) * 5 + [0, 0, 9.81], RNG.normal(size=3), 0.0025
    F = process_jacobian(R, f - b_f, w - b_w, dt)
    r1, v1, R1 = predict_mean(r, v, R, b_f, b_w, f, w, dt)
    eps = 1e-6
    for k in list(range(0, 9)) + list(range(21, 27)):
        dx = np.zeros(DIM)
        dx[k] = eps
        rp, vp, Rp = predict_mean(r + dx[R_], v + dx[V_], pin.exp3(dx[PHI_]) @ R, b_f + dx[BF_], b_w + dx[BW_], f, w,
                                  dt)
        got = np.concatenate([rp - r1, vp - v1, pin.log3(Rp @ R1.T)]) / eps
        want = F[:9, k]
        assert np.allclose(got, want, atol=1e-6), (k, got, want)


def test_kinematics_jacobian_matches_finite_differences_of_the_foot_in_the_base_frame():
    r, _, R, p, _, _ = _random_state()
    eps = 1e-7
    for leg in range(4):
        H = kinematics_jacobian(r, R, p[leg], leg)
        s0 = kinematics_prediction(r, R, p)[leg]
        for k in list(range(0, 3)) + list(range(6, 9)) + list(range(9, 21)):
            dx = np.zeros(DIM)
            dx[k] = eps
            pp = p + dx[9:21].reshape(4, 3)
            s = kinematics_prediction(r + dx[R_], pin.exp3(dx[PHI_]) @ R, pp)[leg]
            assert np.allclose((s - s0) / eps, H[:, k], atol=1e-5), (leg, k)
        assert not H[:, foot_slice((leg + 1) % 4)].any()  # another foot does not enter this one's measurement


@pytest.fixture(scope="module")
def standing_env():
    env = make_env(scenario_for(Settings()))
    env.reset(seed=0)
    return env


def test_leg_kinematics_put_the_feet_where_mujoco_has_them_in_the_base_frame(standing_env):
    sim = standing_env.sim
    state = sim.robot_state()
    R = pin.Quaternion(np.array(state.q[3:7])).toRotationMatrix()
    feet_b = LegKinematics(robot("anymal_b")).update(state.joint_positions)
    mujoco_b = (sim.foot_positions() - state.q[:3]) @ R
    assert np.allclose(feet_b, mujoco_b, atol=1e-9)


def _stand(duration_s: float, seed: int = 0, imu: ImuSpec = XSENS_MTI_300, encoders: EncoderSpec | None = None):
    settings = Settings(seed=seed, progress=False)
    scenario = scenario_for(settings)
    env = make_env(scenario)
    env.reset(seed=seed)
    gait = make_gait(settings, scenario, "stand")
    episode = Episode.through_env(env, make_controller(settings), gait)
    episode.reset()
    estimator = EstimatedState(env.sim, gait.robot, seed=seed, imu=imu, encoders=encoders)
    estimator.reset()
    limit = scenario.motor_torque_limit_Nm
    seen = []

    def each(tick):
        estimator.update(np.clip(tick.output.tau, -limit, limit), tick.reference.stance)
        seen.append((env.sim.robot_state(), tick.applied[4]["contact_forces_N"].copy()))

    episode.run(int(duration_s * scenario.control_hz), each)
    return env, estimator, seen


def test_the_imu_reads_the_tick_the_ekf_integrates_exactly_when_noiseless():
    """Noiseless readings predicted through the filter's own mean equations give the simulator's next velocity and
    orientation: the IMU model and the prediction (E1-E3) are one convention."""
    env, estimator, _ = _stand(0.2, imu=QUIET_IMU, encoders=EXACT_ENCODERS)
    sim = env.sim
    sensors = Sensors(sim, QUIET_IMU, EXACT_ENCODERS)
    before = sim.robot_state()
    R0 = pin.Quaternion(np.array(before.q[3:7])).toRotationMatrix()
    v0 = R0 @ before.v[:3]
    sim.step(np.zeros(12) + 1.0)  # any torque: the base accelerates
    reading = sensors.read(np.ones(12))
    after = sim.robot_state()
    R1 = pin.Quaternion(np.array(after.q[3:7])).toRotationMatrix()
    _, v1, R1_pred = predict_mean(before.q[:3], v0, R0, np.zeros(3), np.zeros(3), reading.specific_force_b,
                                  reading.angular_rate_b, sim.scenario.control_dt_s)
    assert np.allclose(v1, R1 @ after.v[:3], atol=1e-10)
    assert np.allclose(R1_pred, R1, atol=1e-10)


def test_a_standing_robot_reads_gravity_and_its_joint_torques_hold_its_weight():
    env, estimator, seen = _stand(1.0, imu=QUIET_IMU, encoders=EXACT_ENCODERS)
    reading = estimator.reading
    state = env.sim.robot_state()
    R = pin.Quaternion(np.array(state.q[3:7])).toRotationMatrix()
    assert np.allclose(R @ reading.specific_force_b, [0.0, 0.0, 9.81], atol=0.05)  # at rest: f = -g, in the base
    measured = seen[-1][1][:, 2]
    implied = estimator.normal_forces_N
    weight = env.sim.robot_mass_kg * 9.81
    assert abs(implied.sum() - weight) < 0.03 * weight, (implied.sum(), weight)
    assert np.allclose(implied, measured, atol=0.05 * weight / 4), (implied, measured)


def test_the_ekf_holds_a_standing_robot_with_noisy_sensors():
    env, estimator, _ = _stand(3.0, seed=3)
    state = env.sim.robot_state()
    R = pin.Quaternion(np.array(state.q[3:7])).toRotationMatrix()
    ekf = estimator.ekf
    assert np.linalg.norm(ekf.r - state.q[:3]) < 0.005
    assert np.linalg.norm(ekf.v - R @ state.v[:3]) < 0.01
    assert np.degrees(np.linalg.norm(pin.log3(ekf.R @ R.T))) < 0.2
    assert estimator.detector.contact.all()


def test_the_ekf_knows_the_velocity_of_a_short_1_mps_trot():
    _, m = EstimatorJob(Settings(progress=False), seed=5, duration_s=4.0)()
    assert not m["fell"]
    assert m["velocity_rmse_mps"] < TARGETS["velocity_rmse_mps"]
    assert max(m["roll_rmse_deg"], m["pitch_rmse_deg"]) < TARGETS["roll_pitch_rmse_deg"]
    assert m["horizontal_drift_pct"] < 2.0
    assert m["contact_agreement"] > 0.8


@pytest.mark.slow
def test_the_ekf_meets_its_targets_on_a_20_s_1_mps_trot_on_an_unseen_seed():
    _, m = EstimatorJob(Settings(progress=False), seed=11)()
    assert not m["fell"]
    assert m["velocity_rmse_mps"] <= TARGETS["velocity_rmse_mps"]
    assert max(m["roll_rmse_deg"], m["pitch_rmse_deg"]) <= TARGETS["roll_pitch_rmse_deg"]
    assert m["yaw_drift_deg"] <= TARGETS["yaw_drift_deg"]
    assert m["position_drift_pct"] <= TARGETS["position_drift_pct"]


def test_the_sensors_are_seeded():
    a = _stand(0.1, seed=4)[1].reading
    b = _stand(0.1, seed=4)[1].reading
    c = _stand(0.1, seed=5)[1].reading
    assert np.array_equal(a.specific_force_b, b.specific_force_b) and np.array_equal(a.joint_positions,
                                                                                       b.joint_positions)
    assert not np.array_equal(a.specific_force_b, c.specific_force_b)


def test_a_rolling_stance_foot_moves_its_centre_by_radius_times_the_turn():
    ekf = ContactAidedEKF()
    ekf.contact = np.array([True, False, True, True])
    before = ekf.p.copy()
    turn = np.zeros((4, 3))
    turn[:, 1] = 0.1  # every shank pitches 0.1 rad forward (about +y)
    ekf.roll_feet(turn, 0.03)
    moved = ekf.p - before
    assert np.allclose(moved[[0, 2, 3]], [[0.003, 0.0, 0.0]] * 3)  # rolls forward along +x, no slip
    assert not moved[1].any()  # a swing foot is not on the ground


@pytest.mark.parametrize("make, name", [
    (lambda: dataclasses.replace(XSENS_MTI_300, gyro_noise_density=-1e-4), "gyro_noise_density"),
    (lambda: EncoderSpec(noise_rad=float("nan")), "noise_rad"),
    (lambda: EKFConfig(foot_slip_mps=-0.01), "foot_slip_mps"),
    (lambda: ContactDetectorConfig(on_N=10.0, off_N=20.0), "on_N"),
])
def test_bad_sensor_and_filter_settings_are_refused_by_name(make, name):
    with pytest.raises(ValueError, match=name):
        make()


def test_a_non_positive_prediction_step_is_refused():
    with pytest.raises(ValueError, match="dt"):
        ContactAidedEKF().predict(np.zeros(3), np.zeros(3), 0.0)


def test_the_controller_trots_at_1_mps_on_the_estimated_state_as_fast_as_on_the_simulators():
    """The gait and the controller read the EKF (noisy sensors) instead of the simulator: a 6 s trot at 1 m/s holds and
    its speed, measured on the simulator's state, is within 0.05 m/s of the same run on the simulator's state."""
    settings = Settings(seed=2, progress=False)
    ideal = ClosedLoopJob(settings, "trot", "trot", (1.0, 0.0, 0.0), 6.0, estimated=False)()
    estimated = ClosedLoopJob(settings, "trot", "trot", (1.0, 0.0, 0.0), 6.0, estimated=True)()
    assert not ideal["fell"] and not estimated["fell"]
    assert estimated["qp_failures"] == 0
    assert abs(estimated["mean_velocity"][0] - ideal["mean_velocity"][0]) < 0.05
    assert estimated["velocity_rmse_mps"] < TARGETS["velocity_rmse_mps"]


def test_the_odometry_of_an_estimated_run_is_the_simulators():
    """An episode whose controller reads the estimate still measures its speed on the simulator's state."""
    settings = Settings(seed=0, progress=False).replace(gait="trot", command_vx_mps=0.5, command_vy_mps=0.0,
                                                        yaw_rate_radps=0.0)
    scenario = scenario_for(settings)
    env = make_env(scenario)
    env.reset(seed=0)
    gait = make_gait(settings, scenario)
    estimator = EstimatedState(env.sim, gait.robot, seed=0, terrain=scenario.ground)
    episode = Episode.through_env(env, make_controller(settings), gait, estimator=estimator, odometry_start=0)
    episode.reset()
    start = env.sim.robot_state().q[:2].copy()
    episode.run(800)
    travelled = env.sim.robot_state().q[0] - start[0]
    assert episode.mean_velocity()[0] == pytest.approx(travelled / (800 / scenario.control_hz), rel=0.02)
    assert estimator.ekf.r[0] != env.sim.robot_state().q[0]  # the estimate is not the truth


def test_the_map_measurement_pulls_a_stance_foot_onto_the_ground_and_skips_one_far_off_it():
    from controllers.terrain import plane

    ground = plane()
    ekf = ContactAidedEKF()
    feet_b = np.array([[0.3, 0.2, -0.45], [-0.3, 0.2, -0.45], [0.3, -0.2, -0.45], [-0.3, -0.2, -0.45]])
    ekf.reset(np.array([0.0, 0.0, 0.45]), np.eye(3), feet_b, np.tile(np.eye(3) * 1e-8, (4, 1, 1)))  # feet on z = 0
    ekf.p[0, 2] += 0.01  # 1 cm above where it should stand: pulled down
    ekf.p[1, 2] += 0.10  # 10 cm: off its map cell (the gate), left alone
    before = ekf.p.copy()
    ekf.update_ground(ground, radius_m=0.0, penetration_m=0.0, sigma_m=0.003)
    assert ekf.p[0, 2] < before[0, 2] - 0.005
    assert abs(ekf.p[1, 2] - before[1, 2]) < 0.002
