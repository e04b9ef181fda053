"""The hierarchical-QP baseline is dynamically consistent and meets its tasks by priority."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.dynamics.terms import compute_terms
from controllers.reference import Reference
from controllers.state import RobotState
from controllers.wbc.hqp import HQPController
from controllers.wbc.qp import contact_rows
from quad_env.eval.experiments import walk
from quad_env.eval.experiments.common import Settings

UP = np.tile([0.0, 0.0, 1.0], (4, 1))


def _state(robot, seed):
    rng = np.random.default_rng(seed)
    q = np.array(robot.nominal_q)
    q[2] = 0.48
    q[7:] += rng.uniform(-0.05, 0.05, 12)
    return RobotState(q=q, v=rng.normal(0.0, 0.05, 18))


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("stance", [(True, True, True, True), (True, True, False, True)])
def test_hqp_torques_satisfy_the_floating_base_equations_of_motion(robot, seed, stance):
    state = _state(robot, seed)
    terms = compute_terms(robot, state, UP)
    foot_target = terms.foot_pos.copy()
    foot_target[:, 2] += 0.02
    ref = Reference(stance=stance, torso_pos=terms.base_pos + [0.01, 0.0, -0.01], torso_rot=np.eye(3),
                    foot_pos=foot_target)
    hqp = HQPController(robot=robot)
    out = hqp.compute(state, ref)
    assert not out.qp_failed, out.status
    assert out.timings_us["qps"] == (3 if all(stance) else 4)
    qdd, lam = hqp.last_solution
    idx = [i for i in range(4) if stance[i]]
    Jc = terms.foot_jac[idx].reshape(-1, 18)
    residual = terms.M @ qdd + terms.h - np.r_[np.zeros(6), out.tau] - Jc.T @ lam
    np.testing.assert_allclose(residual, 0.0, atol=1e-5)
    np.testing.assert_allclose(Jc @ qdd + terms.foot_drift[idx].reshape(-1), 0.0, atol=1e-5)
    # Torso task (priority 2) met when feasible, up to the level's Tikhonov bias (ε = 1e-6).
    desired = -hqp._K * out.torso_error - hqp._D * out.torso_error_rate
    achieved = terms.base_jac @ qdd + terms.base_drift
    assert np.abs(achieved - desired).max() < 5e-3 * max(1.0, np.abs(desired).max())
    for i in idx:
        rows = contact_rows(UP[i], hqp.config.pyramid_mu)
        assert np.all(rows[:4] @ out.contact_forces[i] >= -1e-4)


def test_hqp_disturbance_estimate_is_an_acceleration(robot):
    state = _state(robot, 0)
    terms = compute_terms(robot, state, UP)
    ref = Reference(stance=(True,) * 4, torso_pos=terms.base_pos + [0.0, 0.0, 0.03], torso_rot=np.eye(3))
    out = HQPController(robot=robot).compute(state, ref)
    assert out.disturbance[2] == pytest.approx(-38.0 * 0.03)  # K [1/s²] × e [m] = m/s²


def test_hqp_walks_statically_without_qp_failures(tmp_path):
    result = walk.run(Settings(duration_s=8.0, controller="hqp", progress=False), tmp_path)
    assert not result["fell"]
    assert result["distance_m"] >= 0.8 * result["commanded_distance_m"]
    assert result["tracking_rmse_m"]["z"] < 0.02
    assert result["max_stance_slip_speed_mps"] < 0.05  # the controller issue's walking thresholds, all of them
    assert result["qp_failures"] == 0
    assert result["controller"] == "hqp"


@pytest.mark.slow
@pytest.mark.parametrize("floor_mu", [1.0, 0.5])
def test_hqp_thirty_second_static_walk(tmp_path, floor_mu):
    result = walk.run(Settings(duration_s=30.0, floor_mu=floor_mu, controller="hqp", progress=False), tmp_path)
    assert not result["fell"]
    assert result["distance_m"] >= 0.8 * 0.1 * 29.5
    assert result["tracking_rmse_m"]["z"] < 0.02
    assert result["max_stance_slip_speed_mps"] < 0.05  # the controller issue's walking thresholds, all of them
    assert result["qp_failures"] == 0


def test_experiments_build_the_hqp_from_its_own_config_and_refuse_the_wrong_kind():
    import dataclasses

    from controllers.wbc.config import ControllerConfig
    from controllers.wbc.hqp import HQPConfig
    from quad_env.eval.experiments.common import make_controller

    settings = Settings(controller="hqp", controller_mu=0.4)
    hqp = make_controller(settings, dataclasses.replace(HQPConfig(), friction_margin=0.8))
    assert hqp.config.friction_margin == 0.8 and hqp.config.mu == 0.4  # μ comes from the settings
    assert hqp.config.pyramid_mu == pytest.approx(0.8 * 0.4 / np.sqrt(2.0))
    with pytest.raises(ValueError, match="HQPConfig"):
        make_controller(settings, ControllerConfig())
