"""The per-tick fast paths give the numbers of the general paths they stand in for, bit for bit."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import quad_env  # noqa: F401
from controllers.dynamics.terms import compute_terms
from controllers.reference import Reference
from controllers.state import RobotState
from controllers.wbc.config import ControllerConfig
from controllers.wbc.pc import ImpedanceQPController
from quad_env.envs.torque_env import float32_torque_action


def _trotting_env(steps: int = 30):
    env = gym.make("quad_env/AnymalResidual-v0", gait="trot", task="velocity").unwrapped
    env.reset(seed=1)
    for _ in range(steps):
        env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    return env


def test_the_combined_foot_read_gives_the_contact_forces_and_the_foot_velocities_bit_for_bit():
    sim = _trotting_env().torque_env.sim
    forces, velocities = np.full((4, 3), np.nan), np.full((4, 3), np.nan)
    sim.foot_reads_into(forces, velocities)
    assert np.array_equal(forces, sim.contact_forces()) and np.array_equal(velocities, sim.foot_velocities())
    assert np.any(forces[:, 2] > 50.0)  # feet carry the robot: the read is not of an empty contact list


def _twin_sims(env):
    from quad_env.sim.simulation import Simulation

    sim = env.torque_env.sim
    twin = Simulation(sim.scenario, sim.falls)
    twin.reset(qpos=sim.data.qpos.copy(), qvel=sim.data.qvel.copy())
    twin.data.time = sim.data.time
    twin.data.qacc_warmstart[:] = sim.data.qacc_warmstart  # MuJoCo's solver starts where the other one would
    return sim, twin


def test_step_rounded_applies_the_torques_of_the_float32_torque_action_and_reports_the_fall_check():
    env = _trotting_env()
    sim, twin = _twin_sims(env)
    tau = np.linspace(-120.0, 120.0, 12)  # beyond the 80 N·m limit at both ends: clipped
    limit = sim.torque_limit_Nm
    fell = sim.step_rounded(tau)
    twin.step(float32_torque_action(tau, limit) * limit)
    assert np.array_equal(sim.data.ctrl, twin.data.ctrl)
    assert np.array_equal(sim.data.qpos, twin.data.qpos) and np.array_equal(sim.data.qvel, twin.data.qvel)
    assert fell is False and fell == twin.fallen()
    sim.data.qpos[2] = 1.0  # the base in the air, turned 1.2 rad about x (the fall limit is 1 rad): fallen
    sim.data.qpos[3:7] = [np.cos(0.6), np.sin(0.6), 0.0, 0.0]
    assert sim.step_rounded(np.zeros(12)) is True and sim.fallen()


def test_a_diverging_tick_of_the_control_loop_truncates_and_is_not_a_fall():
    env = _trotting_env(5)
    torque_env = env.torque_env
    torque_env.sim.data.qvel[:] = 1e14  # MuJoCo flags this as an unstable simulation
    terminated, truncated = torque_env.apply_torques(np.zeros(12))
    assert truncated and not terminated and torque_env.sim.diverged
    assert np.all(np.isfinite(torque_env.sim.data.qpos))  # the state before the tick, restored


def _standing(robot):
    q = np.array(robot.nominal_q)
    q[2] = 0.48
    return RobotState(q=q, v=np.zeros(18))


def test_the_controller_follows_new_terrain_normals_and_mu_under_its_stance_row_cache(robot):
    """The last stance rows are matched by identity: new normals (another array) or a new μ must not reuse them.
    ``reset`` forgets the warm starts and the last tick's forces, not the row caches: the two controllers then differ
    only in what their caches hold."""
    state = _standing(robot)
    base_pos = compute_terms(robot, state, np.tile([0.0, 0.0, 1.0], (4, 1))).base_pos
    tilted = np.tile([0.0, np.sin(0.2), np.cos(0.2)], (4, 1))

    def ref(normals):
        return Reference(stance=(True,) * 4, torso_pos=base_pos, torso_rot=np.eye(3), normals=normals)

    flat = ref(np.tile([0.0, 0.0, 1.0], (4, 1)))
    used = ImpedanceQPController(ControllerConfig(), robot)
    used.compute(state, flat)
    used.reset()
    fresh = ImpedanceQPController(ControllerConfig(), robot)
    assert np.array_equal(used.compute(state, ref(tilted)).contact_forces, fresh.compute(state, ref(tilted)).contact_forces)
    slope = ref(tilted)  # friction binds on it at μ 0.1 (gravity along the slope: 0.2 of the normal force)
    used.compute(state, slope)
    used.set_adjustments(mu=0.1)  # the same reference object (its normals array too), another μ
    used.reset()
    fresh = ImpedanceQPController(ControllerConfig(), robot)
    fresh.set_adjustments(mu=0.1)
    low = fresh.compute(state, slope).contact_forces
    assert np.array_equal(used.compute(state, slope).contact_forces, low)
    default = ImpedanceQPController(ControllerConfig(), robot).compute(state, slope).contact_forces
    assert not np.array_equal(default, low)  # μ 0.1 changes the answer: reusing the old rows would fail the test


def test_repeated_adjustments_keep_the_gains_and_a_bad_scale_is_still_refused(robot):
    ctrl = ImpedanceQPController(ControllerConfig(), robot)
    ctrl.set_adjustments(2.0, 0.5, 0.4)
    gains = (ctrl._K.copy(), ctrl._D.copy(), ctrl._Ks.copy(), ctrl._Ds.copy())
    ctrl.set_adjustments(2.0, 0.5, 0.4)
    assert all(np.array_equal(a, b) for a, b in zip(gains, (ctrl._K, ctrl._D, ctrl._Ks, ctrl._Ds), strict=True))
    with pytest.raises(ValueError, match="torso_stiffness_scale"):
        ctrl.set_adjustments(float("nan"), 0.5, 0.4)
    ctrl.set_adjustments()
    assert np.array_equal(ctrl._K, np.diag(ctrl.config.torso.K))


def test_the_residual_observation_is_the_concatenation_of_its_blocks():
    env = _trotting_env(12)
    state = env.torque_env.robot_state()
    obs = env._observation(state)
    from quad_env.envs.observations import gravity_in_base

    out, phase = env._last_out, env._gait.phase(state.t)
    expected = np.concatenate([
        gravity_in_base(state), state.v[:3], state.v[3:6], state.joint_positions, state.joint_velocities,
        [math.sin(2 * math.pi * phase), math.cos(2 * math.pi * phase)],
        np.array(env._last_ref.stance, dtype=float), env.commands.command, out.torso_error, out.disturbance / 100.0,
        env._last_action]).astype(np.float32)
    assert obs.dtype == np.float32 and np.array_equal(obs, expected)
    assert obs.shape == env.observation_space.shape


@pytest.mark.parametrize("full_form", [False, True])
def test_the_fused_torso_error_and_estimate_equal_eq_26_of_the_torso_errors(full_form):
    from controllers.wbc.estimation import disturbance_estimate, torso_errors_and_estimate_into
    from controllers.wbc.impedance import torso_errors

    rng = np.random.default_rng(3)
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    R *= np.sign(np.linalg.det(R))
    args = (rng.normal(size=3), R, rng.normal(size=6), rng.normal(size=3), np.eye(3), *rng.normal(size=(4, 3)))
    K, D = rng.uniform(100, 2000, 6), rng.uniform(10, 200, 6)
    e, e_dot, acc, F = (np.full(6, np.nan) for _ in range(4))
    torso_errors_and_estimate_into(*args, K, D, full_form, e, e_dot, acc, F)
    e_ref, e_dot_ref, acc_ref = torso_errors(*args)
    assert np.array_equal(e, e_ref) and np.array_equal(e_dot, e_dot_ref) and np.array_equal(acc, acc_ref)
    expected = disturbance_estimate(K, e_ref, D, e_dot_ref) if full_form else disturbance_estimate(K, e_ref)
    assert np.array_equal(F, expected)


@pytest.mark.parametrize("diamond", [False, True])
def test_the_stance_rows_are_each_feet_s_contact_rows_bit_for_bit_when_mu_changes_on_cached_normals(diamond):
    """A policy moving μ every step rebuilds the pyramid rows (31) from each normal's cached basis: the rows must be
    contact_rows' own and T_i = I − n nᵀ, at every μ, also for the second μ on the same normals."""
    from controllers.wbc.qp import contact_rows, stance_rows

    rng = np.random.default_rng(3)
    normals = rng.normal(size=(3, 3)) + np.array([0.0, 0.0, 3.0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    for mu in (0.5, 0.3137, 0.5 * 2 ** -0.71):
        C, T = stance_rows(normals, mu, diamond)
        for i in range(3):
            rows = contact_rows(normals[i], mu, diamond)
            assert np.array_equal(C[5 * i:5 * i + 5, 3 * i:3 * i + 3], rows)
            assert np.array_equal(T[3 * i:3 * i + 3, 3 * i:3 * i + 3], np.eye(3) - np.outer(rows[4], rows[4]))
        off = C.copy()
        for i in range(3):
            off[5 * i:5 * i + 5, 3 * i:3 * i + 3] = 0.0
        assert not off.any()


def test_the_compiled_stairs_queries_give_the_numpy_heights_and_riser_distances_bit_for_bit():
    from controllers.terrain.stairs import stairs

    rng = np.random.default_rng(5)
    for direction in ("up", "down"):
        s = stairs(rise_m=0.12, tread_m=0.3, n_steps=6, direction=direction, half_width_m=1.5)
        xy = np.c_[rng.uniform(-1.0, 4.0, 400), rng.uniform(-2.0, 2.0, 400)]
        xy[:6, 0] = s.riser_x_m  # a riser's own x is on the tread after it (right-continuous)
        passed = np.searchsorted(s.riser_x_m, xy[:, 0], side="right")
        expected = s.level(passed).astype(float)
        expected[np.abs(xy[:, 1]) > s.half_width_m] = 0.0
        h, n = s.heights_and_normals(xy)
        assert np.array_equal(h, expected) and np.array_equal(n, np.tile([0.0, 0.0, 1.0], (400, 1)))
        assert np.array_equal(s.edge_distance(xy), np.min(np.abs(xy[:, :1] - s.riser_x_m[None, :]), axis=1))


def test_the_compiled_clearance_check_gives_the_numpy_apex_bit_for_bit():
    """clearing_apex's compiled probes and need against the NumPy expression they replaced, over swings that cross
    risers up and down (raised apexes) and swings on a tread (the configured apex)."""
    from controllers.gaits import trot_terrain as tt
    from controllers.terrain.stairs import stairs

    def numpy_apex(terrain, p0, goal, share, mode, apex_m, radius):
        sh, sz, lift = tt._profile_samples(float(share), int(mode))
        d = goal - p0
        xy = p0[:2] + sh[:, None] * d[None, :2]
        level = p0[2] + sz * d[2]
        ring = radius * tt.RING
        ground = terrain.heights_and_normals((xy[:, None, :] + ring[None, :, :]).reshape(-1, 2))[0]
        ground = ground.reshape(len(tt.SAMPLES), len(ring)).max(axis=1)
        short = (lift > 0.05) & (ground > level + tt.POKE_M) & (ground + tt.CLEARANCE_M > level + apex_m * lift)
        need = np.max((ground[short] + tt.CLEARANCE_M - level[short]) / lift[short]) if short.any() else apex_m
        return float(min(max(need, apex_m), tt.MAX_APEX_M))

    rng = np.random.default_rng(7)
    raised = 0
    for direction in ("up", "down"):
        s = stairs(rise_m=0.15, direction=direction)
        for _ in range(200):
            x0 = rng.uniform(0.5, 2.5)
            p0 = np.array([x0, rng.uniform(-0.3, 0.3), s.height(x0, 0.0) - 0.006])
            x1 = x0 + rng.uniform(0.0, 0.35)
            goal = np.array([x1, p0[1] + rng.uniform(-0.05, 0.05), s.height(x1, 0.0)])
            mode = tt.level_mode(goal[2] - p0[2])
            args = (s, p0, goal, 0.8, mode, rng.uniform(0.06, 0.14), 0.031)
            got = tt.clearing_apex(*args)
            assert got == numpy_apex(*args)
            raised += got > args[5]
    assert raised > 20  # the riser-crossing branch ran
