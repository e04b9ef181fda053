"""Bad input and pathological situations get a defined answer, never a silent NaN."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import quad_env  # noqa: F401
from controllers.config import ControllerConfig, QPConfig
from controllers.controller import ImpedanceQPController
from controllers.reference import Reference
from controllers.state import RobotState
from controllers.terms import compute_terms

UP = np.tile([0.0, 0.0, 1.0], (4, 1))


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**16), scale=st.floats(0.0, 3.0))
def test_random_actions_never_produce_nan(seed, scale):
    """Random (also out-of-range) actions for 300 ticks: observations and rewards stay finite."""
    env = gym.make("quad_env/AnymalTorque-v0")
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(300):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-scale, scale, 12).astype(np.float32))
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        if terminated or truncated:
            env.reset()


def test_divergence_truncates_instead_of_raising():
    env = gym.make("quad_env/AnymalTorque-v0").unwrapped
    env.reset(seed=0)
    env.sim.data.qvel[:] = 1e14  # MuJoCo flags this as an unstable simulation
    obs, reward, terminated, truncated, info = env.step(np.zeros(12))
    assert truncated and not terminated and info["diverged"]
    assert np.all(np.isfinite(obs))


def _standing(robot):
    q = np.array(robot.nominal_q)
    q[2] = 0.48
    return RobotState(q=q, v=np.zeros(18))


def test_state_with_nan_is_rejected_with_a_message():
    q = np.zeros(19)
    q[6] = 1.0
    q[9] = np.nan
    with pytest.raises(ValueError, match="q contains NaN or inf"):
        RobotState(q=q, v=np.zeros(18))


def test_fewer_than_three_stance_feet_are_rejected():
    with pytest.raises(ValueError, match="needs at least 3"):
        Reference(stance=(True, False, False, True), torso_pos=np.zeros(3), torso_rot=np.eye(3))


def test_non_positive_mu_is_rejected():
    with pytest.raises(ValueError, match="mu must be a finite number > 0, got 0.0"):
        QPConfig(mu=0.0)


@pytest.mark.parametrize("offset", [(0.0, 0.0, -1.0), (0.0, 0.0, 2.0), (3.0, -2.0, 0.0)])
def test_impossible_torso_references_give_finite_bounded_torques(robot, offset):
    state = _standing(robot)
    terms = compute_terms(robot, robot.create_data(), state, UP)
    ctrl = ImpedanceQPController(ControllerConfig(), robot)
    out = ctrl.compute(state, Reference(stance=(True,) * 4, torso_pos=terms.base_pos + offset, torso_rot=np.eye(3)))
    assert np.all(np.isfinite(out.tau)) and np.all(np.abs(out.tau) <= 40.0 + 1e-6)
    assert np.isfinite(out.qp_cost) and out.qp_cost > 1.0  # the trade-off is visible


def test_swing_foot_commanded_out_of_reach_gives_finite_bounded_torques(robot):
    state = _standing(robot)
    terms = compute_terms(robot, robot.create_data(), state, UP)
    feet = terms.foot_pos.copy()
    feet[1] += [2.0, 0.0, 1.0]  # 2 m ahead, 1 m up
    ref = Reference(stance=(True, False, True, True), torso_pos=terms.base_pos, torso_rot=np.eye(3), foot_pos=feet)
    out = ImpedanceQPController(ControllerConfig(), robot).compute(state, ref)
    assert np.all(np.isfinite(out.tau)) and np.all(np.abs(out.tau) <= 40.0 + 1e-6)


def test_short_soak_counts_no_nan_and_no_escaping_exception():
    from quad_env.bench import soak

    r = soak(0.1, seed=1, progress=False)  # 6 s of wall time across every task
    assert r["steps"] > 0 and r["episodes"] >= 1
    assert r["nans"] == 0 and r["exceptions"] == 0
    for key in ("resets", "falls", "qp_fallbacks", "rss_growth_fraction"):
        assert key in r


@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**16), task=st.sampled_from(["flat", "hard", "mixed"]))
def test_random_residual_actions_never_produce_nan(seed, task):
    env = gym.make("quad_env/AnymalResidual-v0", task=task)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(40):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1.5, 1.5, 9).astype(np.float32))
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        assert np.all(np.isfinite(env.unwrapped.torque_env.sim.data.ctrl))
        if terminated or truncated:
            env.reset()


def test_varying_mu_does_not_grow_the_controller_caches(robot):
    """A residual policy changes μ every step: the per-(stance, normals, μ) row cache stays bounded."""
    state = _standing(robot)
    terms = compute_terms(robot, robot.create_data(), state, UP)
    ctrl = ImpedanceQPController(ControllerConfig(), robot)
    ref = Reference(stance=(True,) * 4, torso_pos=terms.base_pos, torso_rot=np.eye(3))
    for mu in np.linspace(0.2, 0.9, 300):
        ctrl.set_adjustments(mu=float(mu))
        ctrl.compute(state, ref)
    assert len(ctrl._rows) <= 64
