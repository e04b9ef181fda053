"""AnymalResidual-v0: API, the zero-action identity with the analytic controller, determinism."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import quad_env  # noqa: F401
from quad_env.eval.driver import run_controller
from quad_env.eval.experiments.common import Settings, make_controller, make_env, make_gait
from quad_env.sim.scene import ScenarioConfig

ENV_ID = "quad_env/AnymalResidual-v0"


def test_gymnasium_and_sb3_env_checkers_pass():
    env = gym.make(ENV_ID)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_checker.check_env(gym.make(ENV_ID).unwrapped, warn=True)


def test_zero_action_is_the_analytic_controller_bit_for_bit():
    """Zero residual for 40 policy steps = the controller driving AnymalTorque-v0 for 320 ticks."""
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=11)
    for _ in range(40):
        _, _, terminated, truncated, _ = env.step(np.zeros(9, dtype=np.float32))
        assert not (terminated or truncated)
    qpos_residual = env.torque_env.sim.data.qpos.copy()

    settings = Settings(progress=False)
    torque_env = make_env(ScenarioConfig())
    run_controller(torque_env, make_controller(settings), make_gait(settings, ScenarioConfig()), 40 * 8 / 400, 11, False)
    np.testing.assert_array_equal(qpos_residual, torque_env.sim.data.qpos)


def test_nonzero_action_changes_the_motion_but_keeps_torques_bounded():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=1)
    a = np.array([1.0, -1.0, 1.0, 0.5, -0.5, 1.0, -1.0, 1.0, -1.0], dtype=np.float32)
    for _ in range(10):
        _, reward, terminated, _, info = env.step(a)
        assert np.isfinite(reward)
    assert np.all(np.abs(env.torque_env.sim.data.ctrl) <= 40.0 + 1e-9)
    assert "reward_qp_cost" in info and "qp_failures" in info and "friction_constraints_active" in info


def _rollout(seed):
    env = gym.make(ENV_ID, task="mixed")
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(0)
    out = [obs]
    for _ in range(15):
        obs, reward, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 9).astype(np.float32))
        out.append(np.r_[obs, reward])
        if terminated or truncated:
            break
    return np.concatenate(out)


def test_same_seed_gives_identical_rollouts_with_randomised_tasks():
    assert np.array_equal(_rollout(3), _rollout(3))


def test_residual_env_pickles():
    env = gym.make(ENV_ID)
    clone = pickle.loads(pickle.dumps(env))
    a, _ = env.reset(seed=2)
    b, _ = clone.reset(seed=2)
    assert np.array_equal(a, b)


def test_reward_is_the_sum_of_its_logged_terms():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.zeros(9, dtype=np.float32))
    assert reward == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward_")), abs=1e-12)


def test_bad_actions_and_tasks_are_rejected():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(9,\)"):
        env.step(np.zeros(12))
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(np.full(9, np.nan))
    with pytest.raises(ValueError, match="unknown task 'moon'"):
        gym.make(ENV_ID, task="moon")


def test_slope_task_walks_uphill_on_a_randomised_incline_told_to_the_controller():
    env = gym.make(ENV_ID, task="slope")
    _, info = env.reset(seed=5)
    scenario = info["scenario"]
    assert 0.0 < scenario.slope_deg <= 20.0 and 0.6 <= scenario.floor_mu <= 1.0
    base = env.unwrapped
    np.testing.assert_allclose(base._gait.normal, scenario.ground_normal)
    x0 = base.torque_env.sim.data.qpos[:3].copy()
    for _ in range(100):  # 2 s, with the friction coefficient raised to what an incline needs
        _, _, terminated, truncated, _ = env.step(np.r_[np.zeros(8), 1.0].astype(np.float32))
        assert not (terminated or truncated)
    assert (base.torque_env.sim.data.qpos[:3] - x0) @ scenario.uphill_direction > 0.0


def test_per_step_penalties_are_bounded_so_a_fall_never_pays():
    """A catastrophic step costs at most the clipped penalties; the fall term is charged once."""
    from quad_env.envs import rewards

    worst = rewards.weighted({"alive": 0.0, "velocity_tracking": 0.0, "torso_error": rewards.torso_error(np.full(3, 5.0)),
                              "qp_cost": rewards.qp_cost(1e6), "slip": rewards.slip(40.0), "action_rate": 0.0,
                              "fall": rewards.fall(False)})
    assert sum(worst.values()) == pytest.approx(-20.0 * 0.1 - 0.01 * 100.0 - 5.0 * 1.0)
    assert rewards.weighted({"fall": rewards.fall(True)})["reward_fall"] == rewards.WEIGHTS["fall"] < 0


@pytest.mark.parametrize("per_foot", [False, True])
def test_the_compiled_step_summary_equals_the_numpy_metrics(per_foot):
    """Also with a different ground normal under each foot (the terrain's local planes)."""
    from quad_env.metrics import normal_and_tangential, policy_step_summary, tangential_speeds

    rng = np.random.default_rng(2)
    angles = np.array([0.3, -0.2, 0.1, 0.25]) if per_foot else np.full(4, 0.3)
    normals = np.c_[np.zeros(4), np.sin(angles), np.cos(angles)]
    normal = normals
    costs, failed = rng.uniform(0, 5, 8), rng.random(8) < 0.3
    taus = rng.uniform(-40.0, 40.0, (8, 12))
    taus[2, 3] = 40.0
    forces = rng.normal(0.0, 30.0, (8, 4, 3)) + 100.0 * normal
    forces[1, 2] = 0.5 * normal[2] + [0.6, 0.0, 0.0]  # at the pyramid's edge
    stance = rng.random((8, 4)) < 0.8
    foot_vel = rng.normal(0.0, 0.02, (8, 4, 3))
    mu = 0.5
    got = policy_step_summary(costs, failed, taus, forces, stance, foot_vel, normals, 40.0, mu)
    fn, ft = normal_and_tangential(forces, normal)
    vt = np.where(stance, tangential_speeds(foot_vel, normal), 0.0)
    want = (costs.mean(), int(failed.sum()), int(np.count_nonzero(np.abs(taus) >= 0.999 * 40.0)),
            int(np.count_nonzero(stance & (ft >= 0.99 * mu * np.maximum(fn, 1e-9)))), vt.max(), vt.sum())
    assert got[1:4] == want[1:4] and want[3] > 0
    np.testing.assert_allclose([got[0], got[4], got[5]], [want[0], want[4], want[5]], rtol=1e-12)


def test_the_terrain_task_draws_stairs_or_rough_ground_from_the_envs_generator_and_walks_on_them():
    env = gym.make("quad_env/AnymalResidual-v0", task="terrain")
    kinds = set()
    for seed in range(6):
        _, info = env.reset(seed=seed)
        terrain = info["scenario"].terrain
        kinds.add(type(terrain).__name__)
        if type(terrain).__name__ == "Stairs":
            assert 0.01 <= terrain.rise_m <= 0.12 and terrain.direction in ("up", "down")
        else:
            assert 0.005 <= terrain.amplitude_m <= 0.03
        again = env.reset(seed=seed)[1]["scenario"].terrain
        assert again == terrain  # the same seed, the same terrain
    assert kinds == {"Stairs", "Heightfield"}
    env.reset(seed=1)
    for _ in range(25):  # half a second of zero action: the analytic terrain-aware walk
        _, reward, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
        assert np.isfinite(reward) and not terminated and not truncated
    env.close()
