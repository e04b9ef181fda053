"""The fused compiled tick equals the equation-by-equation reference tick (projection, impedance,
underactuation, QP), for every kind of stance: four feet, three, and a trot's two."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.dynamics.terms import compute_terms
from controllers.state import RobotState
from controllers.wbc.config import ControllerConfig
from controllers.wbc.impedance import orientation_error
from controllers.wbc.qp import stance_rows
from controllers.wbc.tick import FORM_CODES, TickInputs, fused_tick
from controllers.wbc.tick_reference import reference_tick

UP = np.tile([0.0, 0.0, 1.0], (4, 1))
STANCES = [
    (True, True, True, True),
    (True, True, False, True),
    (True, False, False, True),  # LF + RH: a trot's diagonal pair
    (False, True, True, False),  # LH + RF
]


def tick_inputs(robot, stance, form, seed=4, load_weighted=False, torso_offset=(0.01, -0.01, 0.02)) -> TickInputs:
    """A tick at a perturbed nominal posture with random velocities, the torso off its reference and the
    swing feet 3 cm below theirs (the controller's default gains)."""
    rng = np.random.default_rng(seed)
    q = np.array(robot.nominal_q)
    q[2] = 0.48
    q[7:] += rng.uniform(-0.1, 0.1, 12)
    state = RobotState(q=q, v=rng.normal(0.0, 0.1, 18))
    terms = compute_terms(robot, state, UP)
    cfg = ControllerConfig()
    torso_ref = terms.base_pos + np.asarray(torso_offset)
    e = np.r_[terms.base_pos - torso_ref, orientation_error(terms.base_rot, np.eye(3))]
    idx = [i for i in range(4) if stance[i]]
    Cs, Ts = stance_rows(UP[idx], cfg.qp.pyramid_mu)
    return TickInputs(
        terms.M, terms.h, terms.foot_jac, terms.foot_drift, terms.foot_pos, terms.foot_pos_jac, terms.foot_pos_drift,
        state.v, terms.base_jac, terms.base_drift, np.array(stance), e, terms.base_twist.copy(), np.zeros(6),
        np.diag(cfg.torso.K).copy(), np.diag(cfg.torso.D).copy(), np.zeros(6), terms.foot_pos + [0.0, 0.0, 0.03],
        np.zeros((4, 3)), np.zeros((4, 3)), np.array(cfg.swing.K_N_per_m), np.array(cfg.swing.D_Ns_per_m), Cs, Ts,
        np.full(4, 10.0), np.full(4, 1000.0), 40.0, cfg.qp.epsilon, cfg.qp.tangential_weight, FORM_CODES[form],
        cfg.svd_rel_tol, rng.uniform(5.0, 150.0, 4), 1.0, load_weighted,
    )


@pytest.mark.parametrize("stance", STANCES)
@pytest.mark.parametrize("form", ["tradeoff", "swing_nullspace", "hard"])
def test_fused_tick_matches_the_equation_by_equation_reference(robot, stance, form):
    x = tick_inputs(robot, stance, form)
    ok, H, g, C, l, u, lb, ub, A, y, tau_s, A_lam, b_lam, b_full = fused_tick(x)
    assert ok
    ref = reference_tick(x)
    for name, got, want in (("A_lam", A_lam, ref.A_lam), ("b_lam", b_lam, ref.b_lam), ("y", y, ref.y),
                            ("tau_s", tau_s, ref.tau_s), ("H", H, ref.H), ("g", g, ref.g), ("C", C, ref.C),
                            ("l", l, ref.l), ("lb", lb, ref.lb), ("ub", ub, ref.ub), ("A", A, ref.A),
                            ("b_full", b_full, ref.b_full)):
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9, err_msg=name)
    np.testing.assert_allclose(np.minimum(u, 1e19), np.minimum(ref.u, 1e19), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("stance", STANCES[:3])
def test_load_weighted_tangential_rows_match_the_reference(robot, stance):
    x = tick_inputs(robot, stance, "swing_nullspace", load_weighted=True)
    ok, H, g, *_ = fused_tick(x)
    ref = reference_tick(x)
    assert ok
    np.testing.assert_allclose(H, ref.H, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(g, ref.g, rtol=1e-9, atol=1e-9)


def test_one_stance_foot_is_refused_by_the_kernel(robot):
    x = tick_inputs(robot, (True, False, False, True), "swing_nullspace")._replace(
        stance=np.array([True, False, False, False]))
    assert not fused_tick(x)[0]
