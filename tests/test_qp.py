"""The torque QP respects every physical row, trades tracking for feasibility, and fails safely."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controllers.config import ControllerConfig, QPConfig
from controllers.controller import ImpedanceQPController
from controllers.qp import contact_rows
from controllers.reference import Reference
from controllers.state import RobotState
from controllers.terms import compute_terms

UP = np.tile([0.0, 0.0, 1.0], (4, 1))


def _standing_state(robot):
    q = np.array(robot.nominal_q)
    q[2] = 0.48
    return RobotState(q=q, v=np.zeros(18))


def _reference(robot, state, offset=(0.0, 0.0, 0.0), stance=(True, True, True, True)):
    terms = compute_terms(robot, state, UP)
    return Reference(stance=stance, torso_pos=terms.base_pos + np.array(offset), torso_rot=np.eye(3))


def _controller(robot, **qp):
    return ImpedanceQPController(ControllerConfig(qp=QPConfig(**qp)), robot)


@pytest.mark.parametrize("stance", [(True, True, True, True), (True, False, True, True)])
def test_qp_solution_satisfies_every_friction_unilateral_and_torque_row(robot, stance):
    state = _standing_state(robot)
    ctrl = _controller(robot, mu=0.3)
    out = ctrl.compute(state, _reference(robot, state, offset=(0.03, -0.02, 0.01), stance=stance))
    assert not out.qp_failed, out.status
    assert np.all(np.abs(out.tau) <= ctrl.config.torque_limit_Nm + 1e-6)
    for i, in_stance in enumerate(stance):
        lam = out.contact_forces[i]
        if not in_stance:
            assert np.all(lam == 0.0)
            continue
        rows = contact_rows(UP[i], 0.3)
        assert np.all(rows[:4] @ lam >= -1e-5), f"foot {i} leaves its friction pyramid: {lam}"
        assert rows[4] @ lam >= ctrl.config.qp.f_min_N - 1e-5


def test_tradeoff_cost_is_zero_when_nothing_is_active_and_grows_when_mu_is_tiny(robot):
    state = _standing_state(robot)
    ref = _reference(robot, state, offset=(0.04, 0.0, 0.0))  # asks for ~40 N forward
    costs = {mu: _controller(robot, mu=mu, form="tradeoff").compute(state, ref).qp_cost for mu in (0.5, 0.05, 0.01)}
    assert costs[0.5] < 0.05, costs
    assert costs[0.05] > 10 * costs[0.5] + 0.5, costs
    assert costs[0.01] > costs[0.05], costs


def test_hard_equality_form_reports_infeasible_where_the_tradeoff_form_still_solves(robot):
    state = _standing_state(robot)
    ref = _reference(robot, state, offset=(0.04, 0.0, 0.0))
    hard = _controller(robot, mu=0.02, form="hard")
    out_hard = hard.compute(state, ref)
    assert out_hard.qp_failed and out_hard.status.startswith("FALLBACK:")
    assert hard.qp_failures == 1
    assert np.all(np.isfinite(out_hard.tau)) and np.all(np.abs(out_hard.tau) <= 40.0 + 1e-9)
    out_soft = _controller(robot, mu=0.02, form="tradeoff").compute(state, ref)
    assert not out_soft.qp_failed and out_soft.qp_cost > 1.0
    # Feasible case: the hard form solves and tracks exactly.
    out_ok = _controller(robot, mu=0.5, form="hard").compute(state, ref)
    assert not out_ok.qp_failed and out_ok.qp_cost < 1e-5


def test_swing_nullspace_form_equals_the_tradeoff_form_in_four_stance(robot):
    state = _standing_state(robot)
    ref = _reference(robot, state, offset=(0.01, 0.01, -0.01))
    a = _controller(robot, form="swing_nullspace").compute(state, ref)
    b = _controller(robot, form="tradeoff").compute(state, ref)
    np.testing.assert_allclose(a.tau, b.tau, atol=1e-6)


def test_a_downward_torso_error_is_estimated_as_the_stiffness_times_the_error(robot):
    state = _standing_state(robot)
    ref = _reference(robot, state, offset=(0.0, 0.0, 0.03))  # torso 3 cm below its reference
    out = _controller(robot).compute(state, ref)
    np.testing.assert_allclose(out.disturbance[:3], [0.0, 0.0, -1000.0 * 0.03], atol=1e-9)


def test_inner_pyramid_is_the_outer_one_shrunk_by_sqrt2():
    cfg = QPConfig(mu=0.4, pyramid="inner")
    assert cfg.pyramid_mu == pytest.approx(0.4 / np.sqrt(2))
    assert dataclasses.replace(cfg, pyramid="outer").pyramid_mu == 0.4


def test_diamond_pyramid_admits_mu_along_the_tangent_axes_and_mu_over_sqrt2_on_the_diagonals():
    from controllers.qp import tangent_basis

    n = np.array([np.sin(0.5), 0.0, np.cos(0.5)])  # a tilted plane
    t1, t2 = tangent_basis(n)
    mu = 0.7
    C = contact_rows(n, mu, diamond=True)
    ok = lambda lam: np.all(C[:4] @ lam >= -1e-12)  # noqa: E731
    assert ok(n + mu * t1) and ok(n - mu * t2)
    assert not ok(n + 1.01 * mu * t1)
    d = (t1 + t2) / np.sqrt(2.0)
    assert ok(n + mu / np.sqrt(2.0) * d) and not ok(n + 1.01 * mu / np.sqrt(2.0) * d)
    # Inscribed in the cone of mu: every vertex direction has ratio exactly mu, nothing beyond.
    for lam in (n + mu * t1, n + mu * t2):
        assert np.linalg.norm(lam - (lam @ n) * n) / (lam @ n) == pytest.approx(mu)
    assert QPConfig(mu=mu, pyramid="diamond").pyramid_mu == mu
