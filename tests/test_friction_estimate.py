"""The floor's friction from sliding feet (controllers/wbc/friction_estimate.py) and the residual env's cap on the QP's μ."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import quad_env  # noqa: F401
from controllers.wbc.friction_estimate import FloorFrictionEstimate, FrictionEstimateConfig, contact_friction_evidence
from quad_env.metrics import normal_and_tangential, tangential_speeds

UP = np.tile([0.0, 0.0, 1.0], (4, 1))


def _split(forces: np.ndarray, velocities: np.ndarray, normals: np.ndarray = UP):
    """(fn, ft, vt) of T ticks of forces and contact-point velocities, split about ``normals`` as the env splits them."""
    return *normal_and_tangential(forces, normals), tangential_speeds(velocities, normals)


def _ticks(force_by_foot: dict[int, tuple], velocity_by_foot: dict[int, tuple] | None = None, T: int = 2):
    forces, velocities = np.zeros((T, 4, 3)), np.zeros((T, 4, 3))
    for i, f in force_by_foot.items():
        forces[:, i] = f
    for i, v in (velocity_by_foot or {}).items():
        velocities[:, i] = v
    return _split(forces, velocities)


def test_a_loaded_foot_sliding_on_the_cone_edge_reveals_the_floor_mu_and_caps_the_qp_below_it():
    evidence = _ticks({0: (24.0, 18.0, 100.0), 1: (5.0, 0.0, 200.0)}, {0: (0.3, 0.0, 0.0)})
    assert contact_friction_evidence(*evidence, FrictionEstimateConfig()) == (pytest.approx(0.3), True)
    est = FloorFrictionEstimate()
    est.update(*evidence)
    assert est.mu_lower_bound == pytest.approx(0.3) and est.cap() == pytest.approx(0.9 * 0.3)


def test_feet_that_hold_bound_mu_from_below_but_do_not_cap_the_qp():
    evidence = _ticks({0: (30.0, 0.0, 100.0)}, {0: (0.05, 0.0, 0.0)})  # creeping below the slide speed
    est = FloorFrictionEstimate()
    est.update(*evidence)
    assert est.mu_lower_bound == pytest.approx(0.3) and not est.slid and est.cap() is None


def test_an_unloaded_foot_is_no_evidence_even_when_it_drags_on_the_cone_edge():
    evidence = _ticks({2: (8.0, 0.0, 10.0)}, {2: (0.5, 0.0, 0.0)})  # a foot lifting off: 10 N < 20 N
    assert contact_friction_evidence(*evidence, FrictionEstimateConfig()) == (0.0, False)


def test_the_ratio_is_taken_about_the_ground_normal_on_a_slope():
    n = np.array([np.sin(0.3), 0.0, np.cos(0.3)])
    normals = np.tile(n, (4, 1))
    t = np.array([np.cos(0.3), 0.0, -np.sin(0.3)])  # in the slope's plane
    forces = np.zeros((1, 4, 3))
    forces[0, 0] = 100.0 * n + 40.0 * t
    r, slid = contact_friction_evidence(*_split(forces, np.zeros((1, 4, 3)), normals), FrictionEstimateConfig())
    assert r == pytest.approx(0.4) and not slid


def test_the_estimate_only_grows_and_the_cap_never_tells_less_than_mu_min():
    est = FloorFrictionEstimate(FrictionEstimateConfig(mu_min=0.15))
    est.update(*_ticks({0: (5.0, 0.0, 100.0)}, {0: (0.5, 0.0, 0.0)}))
    assert est.cap() == 0.15  # 0.9 * 0.05 is below mu_min
    est.update(*_ticks({0: (40.0, 0.0, 100.0)}))
    est.update(*_ticks({0: (10.0, 0.0, 100.0)}))
    assert est.mu_lower_bound == pytest.approx(0.4) and est.cap() == pytest.approx(0.36)
    est.reset()
    assert est.mu_lower_bound == 0.0 and est.cap() is None


@pytest.mark.parametrize("field, value", [("margin", 0.0), ("margin", 1.5), ("slip_speed_mps", -0.1),
                                          ("min_normal_N", float("nan")), ("mu_min", 0.0)])
def test_a_bad_estimator_setting_is_refused_by_name(field, value):
    with pytest.raises(ValueError, match=f"FrictionEstimateConfig.{field}"):
        FrictionEstimateConfig(**{field: value})


def _trot(seed: int, steps: int, friction_estimate: bool):
    env = gym.make("quad_env/AnymalResidual-v0", gait="trot", task="velocity_hard", friction_estimate=friction_estimate)
    obs, info0 = env.reset(seed=seed)
    rows = [(obs, None)]
    for _ in range(steps):
        obs, reward, term, trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
        rows.append((obs, info))
        if term or trunc:
            break
    env.close()
    return info0["scenario"].floor_mu, rows


def test_the_measured_bound_never_exceeds_the_floors_mu_and_reaches_it_once_a_foot_slides():
    # velocity_hard seed 30001: a floor of μ 0.305, below the 0.5 the analytic trot's QP is told.
    mu, rows = _trot(30001, 60, True)
    assert mu < 0.5 / 0.9
    bounds = [info["floor_mu_lower_bound"] for _, info in rows[1:]]
    assert max(bounds) <= mu + 1e-9  # every loaded contact force lies in the floor's cone
    assert rows[-1][1]["foot_slid"] and bounds[-1] >= 0.95 * mu  # a slide is on the cone's edge: the bound is μ
    told = [info["qp_mu"] for _, info in rows[1:]]
    assert told[0] == 0.5 and told[-1] == pytest.approx(0.9 * bounds[-2], rel=1e-9)  # capped from the next action


def test_on_a_floor_grippier_than_the_told_mu_the_estimate_changes_nothing():
    # velocity_hard seed 30004: μ 0.70, so 0.9 μ̂ stays above the told 0.5 whatever slides: the analytic trot, bit
    # for bit, through its pushes.
    mu, with_estimate = _trot(30004, 150, True)
    _, without = _trot(30004, 150, False)
    assert 0.9 * mu > 0.5 and len(with_estimate) == len(without)
    for (a, info_a), (b, _) in zip(with_estimate, without, strict=True):
        np.testing.assert_array_equal(a, b)
        assert info_a is None or info_a["qp_mu"] == 0.5


def test_the_residual_env_refuses_a_friction_estimate_that_is_not_a_bool():
    with pytest.raises(ValueError, match=r"friction_estimate must be True or False, got 'yes'"):
        gym.make("quad_env/AnymalResidual-v0", gait="trot", task="velocity", friction_estimate="yes")


def test_quad_train_records_the_friction_estimate_for_the_residual_and_refuses_it_for_joint_pd():
    from training.train import env_kwargs

    assert env_kwargs("residual", "trot", friction_estimate=True) == {"gait": "trot", "friction_estimate": True}
    assert env_kwargs("residual", "trot") == {"gait": "trot"}  # off: the runs before it keep their keywords
    with pytest.raises(ValueError, match="--friction-estimate applies to --env residual"):
        env_kwargs("joint_pd", "walk", friction_estimate=True)
