"""AnymalTorque-v0 follows the Gymnasium API, is deterministic under a seed and pickles."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import quad_env  # noqa: F401  (registers the envs)

ENV_ID = "quad_env/AnymalTorque-v0"


def test_gymnasium_env_checker_passes():
    env = gym.make(ENV_ID)
    check_env(env.unwrapped, skip_render_check=True)


def test_stable_baselines3_env_checker_passes():
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_checker.check_env(gym.make(ENV_ID).unwrapped, warn=True)


def _rollout(seed: int, actions: np.ndarray):
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=seed)
    traj = [obs]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        traj.append(np.r_[obs, reward, info["contact_forces_N"].ravel()])
        if terminated or truncated:
            break
    return np.concatenate(traj)


def test_same_seed_and_actions_give_identical_trajectories():
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (60, 12)).astype(np.float32)
    a, b = _rollout(5, actions), _rollout(5, actions)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, _rollout(6, actions)), "a different seed must change the reset noise"


def test_env_pickles_and_the_copy_behaves_identically():
    env = gym.make(ENV_ID)
    clone = pickle.loads(pickle.dumps(env))
    o1, _ = env.reset(seed=3)
    o2, _ = clone.reset(seed=3)
    assert np.array_equal(o1, o2)
    a = np.full(12, 0.1, dtype=np.float32)
    assert np.array_equal(env.step(a)[0], clone.step(a)[0])


def test_observation_structure_sums_to_the_observation_size():
    env = gym.make(ENV_ID)
    structure = env.unwrapped.observation_structure
    assert sum(structure.values()) == env.observation_space.shape[0]
    obs, _ = env.reset(seed=0)
    assert obs[0] == pytest.approx(env.unwrapped.sim.base_height())


def test_episode_is_truncated_by_the_registered_time_limit():
    assert gym.spec(ENV_ID).max_episode_steps == 4000


def test_robot_state_is_in_pinocchio_conventions():
    env = gym.make(ENV_ID, reset_noise_scale=0.0)
    env.reset(seed=0)
    state = env.unwrapped.robot_state()
    assert state.q.shape == (19,) and state.v.shape == (18,)
    np.testing.assert_allclose(state.q[3:7], [0, 0, 0, 1])  # x, y, z, w: identity
    with pytest.raises(ValueError):
        state.q[0] = 1.0  # read-only


def test_out_of_range_actions_are_clipped_and_counted():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.r_[np.full(3, 2.0), np.zeros(9)])
    assert info["action_clipped"] == 3
    np.testing.assert_array_equal(env.unwrapped.sim.data.ctrl[:3], [40.0, 40.0, 40.0])


def test_falling_terminates_the_episode():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    for _ in range(800):
        _, _, terminated, _, _ = env.step(np.zeros(12))
        if terminated:
            break
    assert terminated, "with zero torque the robot collapses and must be flagged fallen"


def test_rgb_array_rendering_returns_an_image():
    env = gym.make(ENV_ID, render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    try:
        frame = env.render()
    except Exception as exc:  # pragma: no cover - depends on the machine's GL stack
        pytest.skip(f"offscreen OpenGL unavailable: {exc}")
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 0
    env.close()


def test_the_cameras_follow_the_robot_and_see_it_from_where_they_say():
    """Each camera keeps the robot in the middle of its frame wherever the robot is: the pixels that change when the
    robot is hidden (its geoms made transparent) lie around the image centre, at the start and 2 m further on."""
    env = gym.make(ENV_ID, render_mode="rgb_array", width=160, height=120, camera="track")
    env.reset(seed=0)
    try:
        env.render()
    except Exception as exc:  # pragma: no cover - depends on the machine's GL stack
        pytest.skip(f"offscreen OpenGL unavailable: {exc}")
    env.close()
    from quad_env.sim.scene import CAMERAS

    for camera in CAMERAS:
        env = gym.make(ENV_ID, render_mode="rgb_array", width=160, height=120, camera=camera)
        env.reset(seed=0)
        u = env.unwrapped
        for shift in (0.0, 2.0):
            u.sim.data.qpos[0] += shift
            import mujoco

            mujoco.mj_forward(u.sim.model, u.sim.data)
            with_robot = env.render().astype(int)
            robot_geoms = u.sim._geom_leg >= 0
            robot_geoms[u.sim.model.geom_bodyid > 0] = True
            rgba = u.sim.model.geom_rgba.copy()
            u.sim.model.geom_rgba[robot_geoms, 3] = 0.0
            without = env.render().astype(int)
            u.sim.model.geom_rgba[:] = rgba
            rows, cols = np.nonzero(np.abs(with_robot - without).sum(axis=2) > 30)
            assert len(rows) > 50, f"{camera}: the robot is not in view"
            assert abs(cols.mean() - 80) < 30 and abs(rows.mean() - 60) < 35, f"{camera}: the robot is off-centre"
        env.close()


def test_an_unknown_camera_and_a_human_viewer_without_a_display_are_refused(monkeypatch):
    with pytest.raises(ValueError, match="camera must be one of"):
        gym.make(ENV_ID, camera="drone")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = gym.make(ENV_ID, render_mode="human")  # built lazily: Gymnasium's check_env builds every declared mode
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match="needs a display"):
        env.render()
    env.close()


@pytest.mark.parametrize("env_id, kwargs", [(ENV_ID, {}), ("quad_env/AnymalResidual-v0", {}),
                                            ("quad_env/AnymalJointPD-v0", {})])
def test_every_env_builds_headless_in_human_mode_and_passes_gymnasiums_checker(env_id, kwargs, monkeypatch):
    from gymnasium.utils.env_checker import check_env

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    gym.make(env_id, render_mode="human", **kwargs).close()
    env = gym.make(env_id, **kwargs)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id, policy_hz, fps", [(ENV_ID, None, 400), ("quad_env/AnymalResidual-v0", 25.0, 25.0),
                                                     ("quad_env/AnymalJointPD-v0", 50.0, 50.0)])
def test_render_fps_is_the_envs_step_rate(env_id, policy_hz, fps):
    env = gym.make(env_id, **({} if policy_hz is None else {"policy_hz": policy_hz}))
    assert env.metadata["render_fps"] == fps
    env.close()


@pytest.mark.parametrize("env_id", [ENV_ID, "quad_env/AnymalResidual-v0", "quad_env/AnymalJointPD-v0"])
def test_a_deep_copy_of_an_env_is_refused_with_what_to_do_instead(env_id):
    import copy

    env = gym.make(env_id)
    env.reset(seed=0)
    with pytest.raises(TypeError, match="cannot be deep-copied.*gym.make"):
        copy.deepcopy(env.unwrapped)
    env.close()


def test_foot_slip_velocity_is_mujocos_own_object_velocity_at_the_contact_point():
    import mujoco

    from quad_env.sim.scene import ScenarioConfig
    from quad_env.sim.simulation import Simulation

    sim = Simulation(ScenarioConfig(slope_deg=10.0))
    rng = np.random.default_rng(3)
    qvel = rng.normal(0.0, 0.5, 18)
    sim.reset(qvel=qvel)
    for _ in range(3):
        sim.step(rng.uniform(-10.0, 10.0, 12))
    got = sim.foot_velocities()
    n, r = sim.ground_normal, sim.foot_radius
    vel = np.zeros(6)
    for k, sid in enumerate(sim.foot_center_site_ids):
        mujoco.mj_objectVelocity(sim.model, sim.data, mujoco.mjtObj.mjOBJ_SITE, sid, vel, 0)
        centre = sim.data.site_xpos[sid]
        depth = min(r, 0.5 * (r + centre @ n))
        want = vel[3:] + np.cross(vel[:3], -depth * n)
        np.testing.assert_allclose(got[k], want, atol=1e-12)


def test_fall_check_tilt_equals_the_angle_between_the_base_z_axis_and_the_normal():
    import mujoco

    from quad_env.sim.scene import ScenarioConfig
    from quad_env.sim.simulation import Simulation

    sim = Simulation(ScenarioConfig(slope_deg=20.0))
    rng = np.random.default_rng(1)
    for _ in range(20):
        quat = rng.normal(size=4) * rng.uniform(0.5, 2.0)  # not normalised: MuJoCo normalises on use
        sim.data.qpos[3:7] = quat
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, quat / np.linalg.norm(quat))  # MuJoCo's own conversion, independent of ours
        z_axis = R.reshape(3, 3)[:, 2]
        want = np.arccos(np.clip(z_axis @ sim.ground_normal, -1.0, 1.0))
        assert sim.base_tilt() == pytest.approx(want, abs=1e-12)


def test_the_float32_torque_action_is_what_the_env_makes_of_a_float32_action():
    from quad_env.envs.torque_env import float32_torque_action

    rng = np.random.default_rng(5)
    tau = np.r_[rng.normal(0.0, 30.0, 2000), [40.0, -40.0, 1e6, -1e6, 0.0, 40.0000001, 1e-30]]
    expected = np.clip((tau / 40.0).astype(np.float32).astype(np.float64), -1.0, 1.0)
    np.testing.assert_array_equal(float32_torque_action(tau, 40.0), expected)
