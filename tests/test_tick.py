"""The fused compiled tick equals the module-by-module path (projection, impedance, underactuation, QP)."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.config import ControllerConfig
from controllers.impedance import impedance_task, orientation_error
from controllers.projection import project
from controllers.qp import build_qp, stance_rows
from controllers.state import RobotState
from controllers.terms import compute_terms
from controllers.tick import FORM_CODES, fused_tick
from controllers.underactuation import MotionSpaceActuation

UP = np.tile([0.0, 0.0, 1.0], (4, 1))


@pytest.mark.parametrize("stance", [(True, True, True, True), (True, True, False, True)])
@pytest.mark.parametrize("form", ["tradeoff", "swing_nullspace", "hard"])
def test_fused_tick_matches_the_modules(robot, stance, form):
    rng = np.random.default_rng(4)
    q = np.array(robot.nominal_q)
    q[2] = 0.48
    q[7:] += rng.uniform(-0.1, 0.1, 12)
    state = RobotState(q=q, v=rng.normal(0.0, 0.1, 18))
    terms = compute_terms(robot, state, UP)
    cfg = ControllerConfig()
    K = np.diag(cfg.torso.K).copy()
    D = np.diag(cfg.torso.D).copy()
    Ks, Ds = np.array(cfg.swing.K_N_per_m), np.array(cfg.swing.D_Ns_per_m)
    torso_ref = terms.base_pos + [0.01, -0.01, 0.02]
    e = np.r_[terms.base_pos - torso_ref, orientation_error(terms.base_rot, np.eye(3))]
    e_dot = terms.base_twist.copy()
    foot_ref = terms.foot_pos + [0.0, 0.0, 0.03]
    idx = [i for i in range(4) if stance[i]]
    Cs, Ts = stance_rows(UP[idx], cfg.qp.pyramid_mu)
    f_min, f_max = np.full(len(idx), 10.0), np.full(len(idx), 1000.0)
    f_min_legs, f_max_legs = np.full(4, 10.0), np.full(4, 1000.0)
    ok, H, g, C, l, u, lb, ub, A, y, tau_s, A_lam, b_lam, _ = fused_tick(
        terms.M, terms.h, terms.foot_jac, terms.foot_drift, terms.foot_pos, terms.foot_pos_jac, terms.foot_pos_drift,
        state.v, terms.base_jac, terms.base_drift, np.array(stance), e, e_dot, np.zeros(6), K, D, np.zeros(6),
        foot_ref, np.zeros((4, 3)), np.zeros((4, 3)), Ks, Ds, Cs, Ts, f_min_legs, f_max_legs, 40.0, cfg.qp.epsilon,
        cfg.qp.tangential_weight, FORM_CODES[form], cfg.svd_rel_tol, np.zeros(4), 1.0, False,
    )
    assert ok
    # The module-by-module path.
    pd = project(terms.foot_jac[idx].reshape(-1, 18), terms.foot_drift[idx].reshape(-1), terms.M, terms.h)
    G, g0 = pd.acceleration_map()
    A_lam_ref, b_lam_ref = pd.contact_force_map()
    act = MotionSpaceActuation(pd.Z)
    torso = impedance_task(pd, g0, terms.base_jac, terms.base_drift, e, e_dot, np.zeros(6), K, D, cfg.svd_rel_tol)
    b_torso = pd.Z.T @ (terms.base_jac.T @ torso.F)
    swing = [i for i in range(4) if not stance[i]]
    b_swing = np.zeros_like(b_torso)
    tau_s_ref = np.zeros(12)
    y_ref = b_torso
    for i in swing:
        J = terms.foot_pos_jac[i]
        sw = impedance_task(pd, g0, J, terms.foot_pos_drift[i], terms.foot_pos[i] - foot_ref[i], J @ state.v,
                            np.zeros(3), Ks, Ds, cfg.svd_rel_tol)
        b_swing = b_swing + pd.Z.T @ (J.T @ sw.F)
        if form == "swing_nullspace":
            y_ref = b_torso - sw.Y.T @ (sw.Lam @ (sw.Y @ pd.Ms_solve(b_torso)))
    if form == "swing_nullspace" and swing:
        tau_s_ref = act.torque(b_swing)
    else:
        y_ref = b_torso + b_swing
    p = build_qp(act.A, y_ref, A_lam_ref, b_lam_ref, UP[idx], cfg.qp.pyramid_mu, f_min, f_max, 40.0, cfg.qp.epsilon,
                 cfg.qp.tangential_weight, hard=form == "hard", tau_shift=tau_s_ref, A_pinv=act.pinv)
    for name, got, want in (("A_lam", A_lam, A_lam_ref), ("b_lam", b_lam, b_lam_ref), ("y", y, y_ref),
                            ("tau_s", tau_s, tau_s_ref), ("H", H, p.H), ("g", g, p.g), ("C", C, p.C), ("l", l, p.l),
                            ("lb", lb, p.lb), ("ub", ub, p.ub)):
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9, err_msg=name)
    np.testing.assert_allclose(np.minimum(u, 1e19), np.minimum(p.u, 1e19), rtol=1e-9, atol=1e-9)
