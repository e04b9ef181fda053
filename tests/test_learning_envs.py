"""The learning envs of the velocity task: the residual trot and the from-scratch joint-PD baseline."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import quad_env  # noqa: F401
from controllers.gaits.trot import TROT_ENVELOPE, TrotConfig, TrotGait
from quad_env.envs.joint_pd_env import PD_TABLE
from quad_env.envs.safety import measured_step_safety
from quad_env.envs.tasks import TASKS, sample_velocity_command
from quad_env.eval.driver import run_controller
from quad_env.eval.experiments.common import Settings, make_controller, make_env, robot
from quad_env.sim.scene import ScenarioConfig

RESIDUAL = "quad_env/AnymalResidual-v0"
JOINT_PD = "quad_env/AnymalJointPD-v0"


@pytest.mark.parametrize("env_id, kwargs", [(JOINT_PD, {}), (RESIDUAL, {"gait": "trot", "task": "velocity"}),
                                            (RESIDUAL, {"gait": "trot", "task": "velocity", "action_table": "trot_wide"}),
                                            (RESIDUAL, {"gait": "trot", "task": "velocity",
                                                        "action_table": "trot_wide_accel"}),
                                            (RESIDUAL, {"gait": "trot", "task": "velocity",
                                                        "action_table": "trot_references"}),
                                            (RESIDUAL, {"gait": "trot", "task": "velocity",
                                                        "held_knobs": {"torso_dx": 0.0, "period": -0.5}}),
                                            (RESIDUAL, {"gait": "trot", "task": "velocity_hard",
                                                        "friction_estimate": True})])
def test_gymnasium_and_sb3_env_checkers_pass(env_id, kwargs):
    check_env(gym.make(env_id, **kwargs).unwrapped, skip_render_check=True)
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_checker.check_env(gym.make(env_id, **kwargs).unwrapped, warn=True)


def test_zero_action_residual_trot_is_the_analytic_trot_bit_for_bit():
    """Zero residual for 60 policy steps (1.2 s, into the trot) = the trot controller driving AnymalTorque-v0."""
    env = gym.make(RESIDUAL, gait="trot", task="velocity").unwrapped
    _, info = env.reset(seed=5)
    for _ in range(60):
        _, _, terminated, truncated, _ = env.step(np.zeros(11, dtype=np.float32))
        assert not (terminated or truncated)
    qpos_residual = env.torque_env.sim.data.qpos.copy()
    vx, vy, yaw = info["command"]
    torque_env = make_env(ScenarioConfig())
    gait = TrotGait(robot(), TrotConfig(vx_mps=vx, vy_mps=vy, yaw_rate_radps=yaw), terrain=ScenarioConfig().ground)
    run_controller(torque_env, make_controller(Settings(progress=False), gait="trot"), gait, 60 * 8 / 400, 5, False)
    np.testing.assert_array_equal(qpos_residual, torque_env.sim.data.qpos)


@pytest.mark.parametrize("task", ["velocity_hard", "terrain"])
def test_zero_action_is_the_same_trot_in_every_action_table_of_the_trot(task):
    """The wide tables change what a nonzero period knob means, or add a knob, and the references table has knobs of
    its own, not what zero means (40 steps of velocity_hard, bit for bit, rewards included; the command's rate limit
    acts from the start of the trot; and on the terrain task's stairs, where the trot plans in NumPy)."""
    def run(**kw):
        env = gym.make(RESIDUAL, gait="trot", task=task, **kw).unwrapped
        env.reset(seed=4)
        rewards = [env.step(np.zeros(env.action_space.shape, dtype=np.float32))[1] for _ in range(40)]
        return env.torque_env.sim.data.qpos.copy(), rewards

    qpos, rewards = run()
    for table in ("trot_wide", "trot_wide_accel", "trot_references"):
        qpos_t, rewards_t = run(action_table=table)
        np.testing.assert_array_equal(qpos, qpos_t)
        assert rewards == rewards_t


@pytest.mark.parametrize("a, accel_mps2", [(1.0, 4.0), (-1.0, 0.25), (0.5, 2.0)])
def test_the_command_accel_knob_scales_both_rate_limits_of_the_reference_by_four_to_the_action(a, accel_mps2):
    env = gym.make(RESIDUAL, gait="trot", task="velocity", action_table="trot_wide_accel").unwrapped
    assert env.action_names[-1] == "command_accel" and env.action_space.shape == (12,)
    env.reset(seed=1)
    action = np.zeros(12, dtype=np.float32)
    action[11] = a
    env.step(action)
    c = env._gait.config
    assert c.accel_mps2 == pytest.approx(accel_mps2) and c.yaw_accel_radps2 == pytest.approx(2.0 * accel_mps2)
    assert c.period_s == env._base_config.period_s  # the other knobs at zero leave the trot's timing
    env.step(np.zeros(12, dtype=np.float32))
    assert env._gait.config.accel_mps2 == 1.0 and env._gait.config.yaw_accel_radps2 == 2.0


def test_a_faster_command_ramp_brings_the_reference_velocity_to_a_new_command_sooner():
    """From a stand at 1 s (the trot starts at TrotConfig.start_s), the torso reference reaches a 0.5 m/s forward
    command in 0.5 s at 1 m/s², and in an eighth of it at 4 m/s² (the reference's rate-limited velocity command)."""
    def reference_speed_after(a: float, seconds: float) -> float:
        env = gym.make(RESIDUAL, gait="trot", task="velocity", action_table="trot_wide_accel").unwrapped
        env.reset(seed=2, options={"command": (0.5, 0.0, 0.0)})
        action = np.zeros(12, dtype=np.float32)
        action[11] = a
        start = env._gait.config.start_s
        while env.torque_env.sim.time - env._t_reset < start + seconds:
            env.step(action)
        return float(env._gait._vel_cmd[0])

    slow, fast = reference_speed_after(0.0, 0.2), reference_speed_after(1.0, 0.2)
    assert slow == pytest.approx(0.2, abs=0.03) and fast == pytest.approx(0.5, abs=1e-9)


@pytest.mark.parametrize("table, period_s, unload_s", [("trot", 0.52, 0.025), ("trot_wide", 0.44, 0.025 * 0.44 / 0.6)])
def test_the_period_knob_at_minus_one_sets_the_tables_shortest_trot_with_ramps_that_fit_its_four_foot_phase(
        table, period_s, unload_s):
    env = gym.make(RESIDUAL, gait="trot", task="velocity", action_table=table).unwrapped
    env.reset(seed=1)
    a = np.zeros(11, dtype=np.float32)
    a[10] = -1.0
    for _ in range(5):
        _, _, terminated, _, _ = env.step(a)
        assert not terminated
    c = env._gait.config
    assert c.period_s == pytest.approx(period_s) and c.unload_s == pytest.approx(unload_s)
    assert 2 * c.unload_s <= (c.duty - 0.5) * c.period_s + 1e-12
    a[10] = 1.0  # a longer period keeps the configured ramps
    env.step(a)
    assert env._gait.config.period_s == pytest.approx(0.68 if table == "trot" else 0.76)
    assert env._gait.config.unload_s == 0.025


def test_held_knobs_are_the_whole_tables_action_with_those_values_bit_for_bit():
    """A policy over the free knobs, with the held ones fixed, drives the same trot as the whole table's action with
    the held values in place (60 random policy steps, velocity_hard, the wide table)."""
    held = {"torso_dy": 0.25, "torso_droll": -0.5, "torso_dpitch": 0.0}
    env_held = gym.make(RESIDUAL, gait="trot", task="velocity_hard", action_table="trot_wide", held_knobs=held).unwrapped
    env_all = gym.make(RESIDUAL, gait="trot", task="velocity_hard", action_table="trot_wide").unwrapped
    names = env_all.action_names
    free = [n for n in names if n not in held]
    assert env_held.action_names == tuple(free) and env_held.action_space.shape == (len(free),)
    assert env_held.observation_structure["last_action"] == len(free)
    assert env_held.observation_space.shape[0] == env_all.observation_space.shape[0] - len(held)
    obs_held, _ = env_held.reset(seed=3)
    obs_all, _ = env_all.reset(seed=3)
    rng = np.random.default_rng(0)
    for k in range(60):
        a = rng.uniform(-1.0, 1.0, len(free)).astype(np.float32)
        whole = np.array([held.get(n, 0.0) for n in names], dtype=np.float32)
        whole[[names.index(n) for n in free]] = a
        obs_held, r_held, *_ = env_held.step(a)
        obs_all, r_all, *_ = env_all.step(whole)
        np.testing.assert_array_equal(obs_held[:-len(free)], obs_all[:-len(names)])
        np.testing.assert_array_equal(obs_held[-len(free):], a)
        if k:  # the first step's action-rate term differs: the policy's own action rate leaves out the held knobs
            assert r_held == r_all
    np.testing.assert_array_equal(env_held.torque_env.sim.data.qpos, env_all.torque_env.sim.data.qpos)


@pytest.mark.parametrize("held, message", [
    ({"torso_dw": 0.0}, r"unknown knobs \['torso_dw'\] of the trot action table"),
    ({"period": 1.5}, r"held_knobs period=1.5: an action value is a finite number in \[-1, 1\]"),
    ({"period": float("nan")}, r"held_knobs period=nan"),
    ({n: 0.0 for n in ("torso_dx", "torso_dy", "torso_dz", "torso_droll", "torso_dpitch", "torso_stiffness",
                       "swing_stiffness", "swing_apex", "qp_mu", "feedback_gain", "period")}, "leave the policy at least one"),
    ("period=0", r"held_knobs must be a dict"),
])
def test_bad_held_knobs_are_refused_naming_the_knob_or_the_value(held, message):
    with pytest.raises(ValueError, match=message):
        gym.make(RESIDUAL, gait="trot", task="velocity", held_knobs=held)


def test_an_action_table_of_another_gait_or_an_unknown_one_is_refused_naming_the_gaits_tables():
    with pytest.raises(ValueError, match=r"unknown action_table 'trot_wide' for gait 'walk'; expected one of \['walk'\]"):
        gym.make(RESIDUAL, gait="walk", action_table="trot_wide")
    with pytest.raises(ValueError, match=r"'wide'.*\['trot', 'trot_references', 'trot_wide', 'trot_wide_accel'\]"):
        gym.make(RESIDUAL, gait="trot", task="velocity", action_table="wide")


def test_load_ramps_that_do_not_fit_the_shorter_period_are_refused():
    gait = TrotGait(robot(), TrotConfig(vx_mps=0.3))
    with pytest.raises(ValueError, match="unload_s 0.025 s must fit twice"):
        gait.set_timing(0.44, 0.1, 0.05)
    gait.set_timing(0.44, 0.1, 0.05, unload_s=0.02)
    assert (gait.config.period_s, gait.config.unload_s) == (0.44, 0.02)


def test_velocity_commands_lie_inside_the_trots_envelope_and_are_resampled_every_4_s():
    task = TASKS["velocity"]
    rng = np.random.default_rng(0)
    commands = np.array([sample_velocity_command(task, rng) for _ in range(2000)])
    shares = [TROT_ENVELOPE.share(*c) for c in commands]
    assert max(shares) <= task.command_share + 1e-9
    assert np.mean(np.all(commands == 0, axis=1)) == pytest.approx(task.zero_command_probability, abs=0.03)
    assert commands[:, 0].max() > 0.5 and commands[:, 0].min() < -0.5 and np.abs(commands[:, 1]).max() > 0.2
    env = gym.make(JOINT_PD, task="velocity").unwrapped
    _, info = env.reset(seed=0)  # seed 3 draws the zero command twice (p = 0.01)
    seen = [info["command"]]
    for _ in range(250):  # 5 s at 50 Hz
        _, _, terminated, truncated, info = env.step(np.zeros(12, dtype=np.float32))
        seen.append(info["command"])
        if terminated:
            break
    changes = [i for i in range(1, len(seen)) if not np.array_equal(seen[i], seen[i - 1])]
    assert changes == [201]  # drawn as the step that starts at 4.0 s (index 200) begins, seen in its info


def test_the_terrain_velocity_task_draws_stairs_to_15_cm_slopes_to_20_deg_of_any_heading_and_rough_ground_to_5_cm():
    from quad_env.envs.tasks import sample

    task = TASKS["terrain_velocity"]
    rng = np.random.default_rng(0)
    kinds, rises, inclines, headings, amplitudes = [], [], [], [], []
    for _ in range(600):
        scenario, _ = sample(task, rng)
        t = scenario["terrain"]
        kinds.append(t["kind"])
        assert scenario["slope_deg"] == 0.0 and len(scenario["pushes"]) == 1
        if t["kind"] == "stairs":
            rises.append(t["rise_m"])
        elif t["kind"] == "plane":
            n = np.array(t["normal_w"])
            assert np.linalg.norm(n) == pytest.approx(1.0)
            inclines.append(np.degrees(np.arccos(n[2])))
            headings.append(np.degrees(np.arctan2(-n[1], -n[0])) % 360.0)
        else:
            amplitudes.append(t["amplitude_m"])
    assert {kinds.count(k) for k in ("stairs", "plane", "heightfield")} <= set(range(150, 251))  # a third each
    assert 0.01 <= min(rises) and max(rises) <= 0.15 and max(rises) > 0.14
    assert max(inclines) <= 20.0 + 1e-9 and max(inclines) > 19.0
    assert np.histogram(headings, bins=4, range=(0.0, 360.0))[0].min() > 20  # uphill in every quadrant
    assert max(amplitudes) <= 0.05 and max(amplitudes) > 0.045
    # a plane drawn uphill towards +y rises along +y
    from quad_env.envs.tasks import slope_normal

    n = np.array(slope_normal(20.0, 90.0))
    assert n[1] < 0 and abs(n[0]) < 1e-12 and -n[1] / n[2] == pytest.approx(np.tan(np.radians(20.0)))


@pytest.mark.parametrize("env_id, kwargs", [(RESIDUAL, {"gait": "trot"}), (JOINT_PD, {})])
def test_the_terrain_velocity_task_passes_gymnasiums_env_checker_and_zero_action_stays_finite(env_id, kwargs):
    env = gym.make(env_id, task="terrain_velocity", **kwargs)
    check_env(env.unwrapped, skip_render_check=True)
    for seed in (0, 1, 2):  # stairs, a slope and rough ground among them
        obs, _ = env.reset(seed=seed)
        for _ in range(25):
            obs, r, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
            assert np.all(np.isfinite(obs)) and np.isfinite(r)
            if terminated or truncated:
                break


def test_every_velocity_task_has_hyperparameters_and_the_extreme_one_spans_the_whole_envelope():
    from training.train import load_config

    for name, task in TASKS.items():
        if task.velocity:
            assert load_config(name)["ppo"]["n_steps"] > 0
    extreme = TASKS["velocity_extreme"]
    rng = np.random.default_rng(1)
    shares = [TROT_ENVELOPE.share(*sample_velocity_command(extreme, rng)) for _ in range(2000)]
    assert max(shares) <= 1.0 + 1e-9 and max(shares) > 0.9  # up to the measured envelope's edge, not past it
    env = gym.make(RESIDUAL, gait="trot", task="velocity_extreme").unwrapped
    env.reset(seed=3)
    world = env.torque_env.sim.scenario
    assert 0.2 <= world.floor_mu <= 0.5 and len(world.pushes) == 2
    assert all(60.0 <= np.hypot(*p.force_N[:2]) <= 140.0 for p in world.pushes)


def test_both_envs_share_one_reward_and_report_the_same_safety_figures():
    infos = []
    for env_id, kwargs, n in ((JOINT_PD, {}, 12), (RESIDUAL, {"gait": "trot"}, 11)):
        env = gym.make(env_id, task="velocity_hard", **kwargs)
        env.reset(seed=1)
        _, reward, _, _, info = env.step(np.zeros(n, dtype=np.float32))
        assert reward == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward_")))
        infos.append(info)
    keys = [{k for k in i if k.startswith("reward_")} for i in infos]
    assert keys[0] == keys[1]
    for key in ("torque_saturation_ticks", "friction_cone_violation_ticks", "fell", "mean_velocity_error_mps"):
        assert key in infos[0] and key in infos[1]


def test_the_joint_pd_torque_is_kp_times_the_target_error_minus_kd_times_the_velocity():
    env = gym.make(JOINT_PD, task="velocity").unwrapped
    env.reset(seed=0)
    a = np.linspace(-0.2, 0.2, 12).astype(np.float32)
    state = env.torque_env.robot_state()
    expected = (PD_TABLE["stiffness_Nm_per_rad"] * (env.q_nominal + PD_TABLE["action_scale_rad"] * a - state.joint_positions)
                - PD_TABLE["damping_Nms_per_rad"] * state.joint_velocities)
    sim = env.torque_env.sim
    applied = []  # the torques in MuJoCo's ctrl as each tick's physics starts
    original = sim._advance
    sim._advance = lambda: (applied.append(sim.map.ctrl_to_torques(sim.data.ctrl)), original())[1]
    env.step(a)
    limit = sim.torque_limit_Nm
    np.testing.assert_allclose(applied[0], np.clip(expected, -limit, limit), rtol=1e-6, atol=1e-4)  # float32 rounding
    assert len(applied) == env.ticks_per_step


def test_a_foot_whose_force_reaches_the_cone_edge_counts_and_a_lifting_foot_does_not():
    n = np.tile([0.0, 0.0, 1.0], (4, 1))
    forces = np.zeros((3, 4, 3))
    forces[:, :, 2] = 100.0
    forces[1, 2] = [49.6, 0.0, 100.0]  # μ 0.5: on the edge (≥ 0.99 μ f_n)
    forces[2, 1] = [5.0, 0.0, 5.0]  # a foot lifting off drags on its last newtons: not loaded
    vel = np.zeros((3, 4, 3))
    vel[1, 2] = [0.3, 0.4, 0.0]
    taus = np.zeros((3, 12))
    taus[2, 4] = 40.0
    sat, cone, slip_max, _ = measured_step_safety(taus, forces, vel, n, 40.0, 0.5)
    assert (sat, cone) == (1, 1) and slip_max == pytest.approx(0.5)


def test_the_trots_period_can_change_mid_stride_without_a_jump_in_swing_progress():
    gait = TrotGait(robot(), TrotConfig(vx_mps=0.3))
    env = make_env(ScenarioConfig())
    env.reset(seed=0)
    state = env.unwrapped.robot_state()
    gait.reset(state)
    t = 0.5 + 0.6 * 1.3  # 1.3 cycles into the trot
    gait.reference(t, None)
    before = [gait._leg_swing_s(t, leg) for leg in range(4)]
    phase = gait.phase(t)
    gait.set_timing(0.68, gait.config.apex_m, gait.config.feedback_gain_s)
    assert gait.phase(t) == pytest.approx(phase)
    after = [gait._leg_swing_s(t, leg) for leg in range(4)]
    for b, a in zip(before, after, strict=True):
        assert (b is None) == (a is None)
        if b is not None:
            assert a / (0.4 * 0.68) == pytest.approx(b / (0.4 * 0.6))
    with pytest.raises(ValueError, match="period_s"):
        gait.set_timing(3.0, 0.1, 0.05)


def test_sim_to_real_knobs_are_off_by_default_and_each_does_what_it_says():
    def first_steps(**kw):
        env = gym.make(RESIDUAL, gait="trot", task="velocity", **kw).unwrapped
        obs0, _ = env.reset(seed=2)
        a = np.full(11, 0.8, dtype=np.float32)
        obs, *_ = env.step(a)
        return obs0, obs, env.torque_env.sim.data.qpos.copy()

    o0, o1, q = first_steps()
    n0, n1, qn = first_steps(observation_noise=1.0)
    assert not np.array_equal(o0, n0) and np.array_equal(q, qn)  # noise on what the policy sees only
    _, _, q_delay = first_steps(action_delay_ticks=8)
    env = gym.make(RESIDUAL, gait="trot", task="velocity").unwrapped
    env.reset(seed=2)
    env.step(np.zeros(11, dtype=np.float32))
    np.testing.assert_array_equal(q_delay, env.torque_env.sim.data.qpos)  # a full step of delay: zero's motion
    _, _, q_state = first_steps(state_noise=1.0)
    assert not np.array_equal(q, q_state)
    for bad in ({"observation_noise": -1.0}, {"action_delay_ticks": 9}, {"action_delay_ticks": 1.5},
                {"state_noise": float("nan")}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            gym.make(RESIDUAL, gait="trot", task="velocity", **bad)


@pytest.mark.parametrize("env_id, kwargs, n", [(JOINT_PD, {}, 12), (RESIDUAL, {"gait": "trot"}, 11)])
def test_the_precise_reward_is_the_legged_gym_reward_plus_a_fine_tracking_kernel_and_a_friction_cone_penalty(
        env_id, kwargs, n):
    import math

    from quad_env.envs import velocity_rewards as vr

    rng = np.random.default_rng(2)
    actions = [rng.uniform(-0.5, 0.5, n).astype(np.float32) for _ in range(40)]
    runs = {}
    for name in ("legged_gym", "precise"):
        env = gym.make(env_id, task="velocity_hard", velocity_reward=name, **kwargs)
        env.reset(seed=7)  # μ 0.51: the trot's feet reach the cone's edge within its first strides
        runs[name] = [env.step(a) for a in actions]
    cone_steps = 0
    for (o0, r0, *_, i0), (o1, r1, *_, i1) in zip(runs["legged_gym"], runs["precise"], strict=True):
        assert np.array_equal(o0, o1)  # the reward changes nothing the robot does
        assert i1["velocity_error_mps"] == i0["velocity_error_mps"]
        fine = math.exp(-i0["velocity_error_mps"] ** 2 / vr.FINE_TRACKING_SIGMA)
        cone_share = i0["friction_cone_violation_ticks"] / 8  # 8 ticks of 400 Hz a 50 Hz step
        cone_steps += cone_share > 0
        assert i1["reward_tracking_lin_vel_fine"] == pytest.approx(2.0 * fine, rel=1e-9)
        assert i1["reward_friction_cone"] == pytest.approx(-2.0 * cone_share, abs=1e-12)
        assert r1 == pytest.approx(r0 + 2.0 * fine - 2.0 * cone_share, rel=1e-12, abs=1e-12)
        assert "reward_tracking_lin_vel_fine" not in i0 and "reward_friction_cone" not in i0
    assert cone_steps >= 2  # the penalty was exercised
    assert vr.REWARDS["precise"].items() >= vr.VELOCITY_WEIGHTS.items()


def test_an_unknown_velocity_reward_or_one_for_the_walk_is_refused():
    for env_id, kwargs in ((JOINT_PD, {}), (RESIDUAL, {"gait": "trot", "task": "velocity"})):
        with pytest.raises(ValueError, match="unknown velocity reward 'sparse'.*legged_gym.*precise"):
            gym.make(env_id, velocity_reward="sparse", **kwargs)
    with pytest.raises(ValueError, match="applies to the velocity tasks"):
        gym.make(RESIDUAL, task="flat", velocity_reward="precise")


def test_unknown_gaits_and_tasks_and_a_velocity_task_for_the_walk_are_refused():
    with pytest.raises(ValueError, match="gait 'gallop'"):
        gym.make(RESIDUAL, gait="gallop")
    with pytest.raises(ValueError, match="unknown task 'sprint'"):
        gym.make(JOINT_PD, task="sprint")
    with pytest.raises(ValueError, match="gait='trot'"):
        gym.make(RESIDUAL, task="velocity")


def test_joint_pd_env_pickles_and_same_seed_gives_the_same_rollout():
    def rollout():
        env = gym.make(JOINT_PD, task="velocity_hard")
        obs, _ = env.reset(seed=4)
        rng = np.random.default_rng(0)
        out = [obs]
        for _ in range(20):
            obs, r, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 12).astype(np.float32))
            out.append(np.r_[obs, r])
            if terminated or truncated:
                break
        return np.concatenate(out)

    assert np.array_equal(rollout(), rollout())
    env = pickle.loads(pickle.dumps(gym.make(JOINT_PD).unwrapped))
    env.reset(seed=0)


def test_the_stride_mean_error_keeps_a_velocity_bias_and_drops_a_sway_at_the_stride_frequency():
    from quad_env.envs.velocity_rewards import stride_velocity_error

    window = 30  # 0.6 s of 50 Hz steps
    t = np.arange(300)
    sway = 0.15 * np.c_[np.sin(2 * np.pi * t / window), np.cos(2 * np.pi * t / window)]
    bias = np.array([0.03, -0.04])
    assert stride_velocity_error(sway + bias, window) == pytest.approx(0.05, abs=1e-12)
    assert np.linalg.norm(sway + bias, axis=1).mean() > 0.1  # the instantaneous error counts the sway
    assert stride_velocity_error(np.zeros((0, 2)), window) == 0.0
    assert stride_velocity_error(np.array([[0.3, 0.4]]), window) == pytest.approx(0.5)


@pytest.mark.parametrize("env_id, kwargs, n", [(JOINT_PD, {}, 12), (RESIDUAL, {"gait": "trot"}, 11)])
def test_the_velocity_error_vector_is_the_heading_frame_error_whose_norm_the_mean_error_averages_over_the_steps_it_flags(
        env_id, kwargs, n):
    env = gym.make(env_id, task="velocity_hard", **kwargs)
    env.reset(seed=3)
    norms = []
    for _ in range(80):
        _, _, terminated, truncated, info = env.step(np.zeros(n, dtype=np.float32))
        assert np.linalg.norm(info["velocity_error_vector_mps"]) == pytest.approx(info["velocity_error_mps"], rel=1e-12)
        counted = env.unwrapped.torque_env.sim.time - env.unwrapped._t_reset >= 1.0
        assert info["velocity_error_counted"] is counted  # what quad-eval's stride error reads
        if counted:
            norms.append(info["velocity_error_mps"])
        assert not (terminated or truncated)
    assert len(norms) == 30 and info["mean_velocity_error_mps"] == pytest.approx(np.mean(norms), rel=1e-12)
