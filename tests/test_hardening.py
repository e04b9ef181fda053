"""Bad input and pathological situations get a defined answer, never a silent NaN."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import quad_env  # noqa: F401
from controllers.dynamics.terms import compute_terms
from controllers.reference import Reference
from controllers.state import RobotState
from controllers.wbc.config import ControllerConfig, QPConfig
from controllers.wbc.pc import ImpedanceQPController

UP = np.tile([0.0, 0.0, 1.0], (4, 1))


@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**16), scale=st.floats(0.0, 1.0))
def test_random_valid_torque_actions_for_1000_steps_never_produce_nan(seed, scale):
    """Random in-range torques for 1000 ticks (falls, resets): observations, rewards, torques stay finite."""
    env = gym.make("quad_env/AnymalTorque-v0")
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(1000):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-scale, scale, 12).astype(np.float32))
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        assert np.all(np.isfinite(env.unwrapped.sim.data.ctrl))
        assert info["action_clipped"] == 0
        if terminated or truncated:
            env.reset()


@settings(max_examples=10, deadline=None)
@given(values=st.lists(st.floats(-1e6, 1e6), min_size=12, max_size=12))
def test_finite_out_of_range_torque_actions_are_clipped_and_counted(values):
    env = gym.make("quad_env/AnymalTorque-v0")
    env.reset(seed=0)
    a = np.array(values)
    _, _, _, _, info = env.step(a)
    assert info["action_clipped"] == int(np.count_nonzero(np.abs(a) > 1.0))
    sim = env.unwrapped.sim
    np.testing.assert_array_equal(sim.map.ctrl_to_torques(sim.data.ctrl), 40.0 * np.clip(a, -1.0, 1.0))


_BAD_ACTIONS = st.one_of(
    st.integers(0, 30).filter(lambda n: n != 12).map(lambda n: (np.zeros(n), r"shape \(12,\)")),
    st.tuples(st.integers(0, 11), st.sampled_from([np.nan, np.inf, -np.inf])).map(
        lambda t: (np.where(np.arange(12) == t[0], t[1], 0.0), "NaN or inf")),
    st.sampled_from([np.zeros(12, dtype=complex), np.zeros(12, dtype=bool), np.array(["0.1"] * 12), "forward",
                     np.zeros((3, 4)), None]).map(lambda a: (a, "action must")),
)


@settings(max_examples=25, deadline=None)
@given(case=_BAD_ACTIONS)
def test_invalid_torque_actions_raise_a_value_error_naming_the_problem(case):
    _assert_step_rejects("quad_env/AnymalTorque-v0", *case)


def _assert_step_rejects(env_id: str, action, message: str) -> None:
    env = gym.make(env_id)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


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


def test_fewer_than_two_stance_feet_are_rejected_naming_what_is_accepted():
    for stance in ((True, False, False, False), (False, False, False, False)):
        with pytest.raises(ValueError, match=r"has [01] stance feet; the controller accepts 2 to 4"):
            Reference(stance=stance, torso_pos=np.zeros(3), torso_rot=np.eye(3))
        with pytest.raises(ValueError, match="at least 2 stance feet"):
            Reference.trusted(stance, torso_pos=np.zeros(3), torso_rot=np.eye(3))


def test_a_diagonal_pair_is_a_valid_stance():
    ref = Reference(stance=(True, False, False, True), torso_pos=np.zeros(3), torso_rot=np.eye(3))
    assert ref.stance == (True, False, False, True)


def test_non_positive_mu_is_rejected():
    with pytest.raises(ValueError, match="mu must be a finite number > 0, got 0.0"):
        QPConfig(mu=0.0)


@pytest.mark.parametrize("bound", [0, 2.5, "200"])
def test_a_qp_bound_after_failure_that_is_not_a_positive_integer_is_rejected(bound):
    with pytest.raises(ValueError, match=f"max_iter_after_failure must be None or an integer >= 1, got {bound!r}"):
        QPConfig(max_iter_after_failure=bound)


@pytest.mark.parametrize("offset", [(0.0, 0.0, -1.0), (0.0, 0.0, 2.0), (3.0, -2.0, 0.0)])
def test_impossible_torso_references_give_finite_bounded_torques(robot, offset):
    state = _standing(robot)
    terms = compute_terms(robot, state, UP)
    ctrl = ImpedanceQPController(ControllerConfig(), robot)
    out = ctrl.compute(state, Reference(stance=(True,) * 4, torso_pos=terms.base_pos + offset, torso_rot=np.eye(3)))
    assert np.all(np.isfinite(out.tau)) and np.all(np.abs(out.tau) <= 40.0 + 1e-6)
    assert np.isfinite(out.qp_cost) and out.qp_cost > 1.0  # the trade-off is visible


def test_swing_foot_commanded_out_of_reach_gives_finite_bounded_torques(robot):
    state = _standing(robot)
    terms = compute_terms(robot, state, UP)
    feet = terms.foot_pos.copy()
    feet[1] += [2.0, 0.0, 1.0]  # 2 m ahead, 1 m up
    ref = Reference(stance=(True, False, True, True), torso_pos=terms.base_pos, torso_rot=np.eye(3), foot_pos=feet)
    out = ImpedanceQPController(ControllerConfig(), robot).compute(state, ref)
    assert np.all(np.isfinite(out.tau)) and np.all(np.abs(out.tau) <= 40.0 + 1e-6)


def test_short_soak_counts_no_nan_and_no_escaping_exception():
    from quad_env.eval.bench import soak

    r = soak(0.1, seed=1, progress=False)  # 6 s of wall time across every task
    assert r["steps"] > 0 and r["episodes"] >= 1
    assert r["nans"] == 0 and r["exceptions"] == 0
    for key in ("resets", "falls", "qp_fallbacks", "rss_growth_fraction"):
        assert key in r


@settings(max_examples=2, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**16), task=st.sampled_from(["hard", "mixed"]))
def test_random_valid_residual_actions_for_1000_steps_never_produce_nan(seed, task):
    """1000 policy steps (20 s at 50 Hz) of random in-range residual actions on randomised tasks."""
    env = gym.make("quad_env/AnymalResidual-v0", task=task)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(1000):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1.0, 1.0, 9).astype(np.float32))
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        assert np.all(np.isfinite(env.unwrapped.torque_env.sim.data.ctrl))
        assert info["action_clipped"] == 0 and np.isfinite(info["qp_cost"])
        if terminated or truncated:
            env.reset()


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**16))
def test_out_of_range_residual_actions_are_clipped_counted_and_stay_finite(seed):
    env = gym.make("quad_env/AnymalResidual-v0", task="mixed")
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(20):
        a = rng.uniform(-5.0, 5.0, 9)
        obs, reward, terminated, truncated, info = env.step(a)
        assert info["action_clipped"] == int(np.count_nonzero(np.abs(a) > 1.0))
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        if terminated or truncated:
            env.reset()


@settings(max_examples=15, deadline=None)
@given(case=st.sampled_from([(np.zeros(12), r"shape \(9,\)"), (np.full(9, np.nan), "NaN or inf"),
                             (np.r_[np.zeros(8), np.inf], "NaN or inf"), (np.zeros(9, dtype=complex), "dtype"),
                             (np.array(["x"] * 9), "action must"), (None, "action must")]))
def test_invalid_residual_actions_raise_a_value_error_naming_the_problem(case):
    _assert_step_rejects("quad_env/AnymalResidual-v0", *case)


def test_varying_mu_does_not_grow_the_controller_caches(robot):
    """A residual policy changes μ every step: the per-(stance, normals, μ) row cache stays bounded."""
    state = _standing(robot)
    terms = compute_terms(robot, state, UP)
    ctrl = ImpedanceQPController(ControllerConfig(), robot)
    ref = Reference(stance=(True,) * 4, torso_pos=terms.base_pos, torso_rot=np.eye(3))
    for mu in np.linspace(0.2, 0.9, 300):
        ctrl.set_adjustments(mu=float(mu))
        ctrl.compute(state, ref)
    assert len(ctrl._rows) <= 64


def test_quad_bench_writes_every_key_the_issues_name(tmp_path):
    import json

    from quad_env.eval.bench import main

    assert main(["--env", "--controller", "--repeats", "1", "--seconds", "0.2", "--out", str(tmp_path)]) == 0
    bench = json.loads((tmp_path / "bench.json").read_text())
    for key in ("torque_env_steps_per_s", "terrain_torque_env_steps_per_s", "mj_step_per_s", "residual_env_steps_per_s",
                "residual_step_over_physics", "residual_trot_step_over_in_situ_physics",
                "residual_vec2_steps_per_s", "residual_vec2_spin_steps_per_s"):
        assert bench["env"][key] > 0, key
    from quad_env.eval.bench import SPLIT_CASES

    ratios = bench["env"]["residual_trot_step_over_in_situ_physics_by_case"]
    assert set(ratios) == set(SPLIT_CASES) and all(r > 1 for r in ratios.values())
    for kind in ("pc", "hqp"):
        for phase, qps in (("four_stance", 3), ("one_swing", 4), ("two_stance", 4)):
            section = bench[kind][phase]
            for key in ("tick_us_median", "tick_us_p99", "qp_us_median"):
                assert section[key] > 0, (kind, phase, key)
            assert section["qps_per_tick"] == (1 if kind == "pc" else qps)
        assert bench[kind]["tick_us_median"] > 0 and bench[kind]["tick_us_p99"] >= bench[kind]["tick_us_median"]
    assert set(bench["ratio_hqp_over_pc"]) == {"four_stance", "one_swing", "two_stance"}
    assert bench["pc"]["two_stance_over_four_stance"] > 0  # a trot's diagonal pairs (issue: ≤ 1.5× measured)
    assert bench["pc"]["four_stance"]["qp_quadprog_us_median"] > 0
    for phase, claims in bench["table1"].items():  # the paper's Table 1 comparisons, from the same medians
        hqp, pc = bench["hqp"][phase], bench["pc"][phase]
        assert 0 < hqp["parts_us_median"]["qp1"] <= hqp["qp_us_median"]
        assert hqp["tick_us_median_without_qp1"] < hqp["tick_us_median"]
        assert claims["pc_faster_than_hqp"] == (hqp["tick_us_median"] > pc["tick_us_median"])
        assert claims["hqp_qp_solves_over_pc_tick"] == pytest.approx(hqp["qp_us_median"] / pc["tick_us_median"])


def test_the_in_situ_step_split_accounts_for_the_whole_residual_trot_step_and_times_every_physics_call():
    """quad-bench's split of a residual-trot step: its parts sum to the step, each tick's physics is one timed
    ``mj_step(nstep)`` call (a part that missed MuJoCo would read 0 calls), and ``mujoco.mj_step`` is restored."""
    import mujoco

    from quad_env.eval.step_split import PARTS, residual_trot_step_split

    before = mujoco.mj_step
    split = residual_trot_step_split(seconds=0.2)
    assert mujoco.mj_step is before
    parts = split["parts_us_per_tick"]
    assert tuple(parts) == PARTS
    assert sum(parts.values()) == pytest.approx(split["tick_us"], rel=1e-9)
    assert split["ticks"] == 8 * split["steps"]  # no step ended early at zero action on the flat floor
    assert split["mj_step_calls_per_tick"] == 1.0
    assert all(v > 0 for k, v in parts.items() if k != "env_rest"), parts
    assert 0 < split["physics_share"] < 1
    assert split["step_over_in_situ_physics_split"] == pytest.approx(1 / split["physics_share"])
    lean = split["lean_pass"]  # the pass with only mj_step timed gives the headline ratio
    assert lean["ticks"] == 8 * lean["steps"] and 0 < lean["mj_step_us_per_tick"] < lean["tick_us"]
    assert split["step_over_in_situ_physics"] == pytest.approx(lean["tick_us"] / lean["mj_step_us_per_tick"])


def test_the_step_split_times_the_height_field_s_own_physics_step_and_restores_it():
    """On rough ground the simulation steps MuJoCo's stages itself (one contact per foot sphere), not mj_step: the
    split times that call as the physics (it read 0 µs and divided by zero before) and puts it back."""
    from quad_env.eval.step_split import residual_trot_step_split
    from quad_env.sim import simulation

    env = gym.make("quad_env/AnymalResidual-v0", gait="trot", task="terrain_velocity")
    env.reset(seed=5)
    assert type(env.unwrapped.torque_env.scenario.ground).__name__ == "Heightfield"  # the case the split runs
    env.close()
    before = simulation.step_merging_sphere_contacts
    split = residual_trot_step_split(seconds=0.2, task="terrain_velocity", seed=5)
    assert simulation.step_merging_sphere_contacts is before
    assert split["mj_step_calls_per_tick"] == 1.0 and split["parts_us_per_tick"]["mj_step"] > 0
    assert split["step_over_in_situ_physics"] > 1
