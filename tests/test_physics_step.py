"""The default physics step (1.25 ms, two per 400 Hz tick) is converged: 0.5 ms gives the same walk."""

from __future__ import annotations

import numpy as np
import pytest

from quad_env.eval.experiments import walk
from quad_env.eval.experiments.common import Settings
from quad_env.sim.scene import ScenarioConfig


def test_the_default_physics_step_is_two_steps_per_control_tick():
    scenario = ScenarioConfig()
    assert scenario.timestep_s == pytest.approx(1.25e-3)
    assert scenario.substeps == 2


def test_a_static_walk_is_the_same_with_a_0p5_ms_physics_step():
    settings = Settings(progress=False)
    outcomes = {}
    for dt in (0.5e-3, 1.25e-3):
        log, metrics = walk.rollout(settings, ScenarioConfig(timestep_s=dt), 6.0, f"dt{dt}")
        assert not metrics["fell"]
        assert metrics["qp_failures"] == 0
        outcomes[dt] = (log, metrics)
    (fine, m_fine), (coarse, m_coarse) = outcomes[0.5e-3], outcomes[1.25e-3]
    # Same progress and torso height to a millimetre after 6 s of walking (measured: 0.06 mm) ...
    assert m_coarse["distance_m"] == pytest.approx(m_fine["distance_m"], abs=0.001)
    np.testing.assert_allclose(coarse.base_pos[-1], fine.base_pos[-1], atol=0.001)
    assert m_coarse["tracking_rmse_m"]["z"] == pytest.approx(m_fine["tracking_rmse_m"]["z"], abs=1e-4)
    # ... the same ground reaction force on every foot, tick by tick, after the first second (measured:
    # 0.06 N apart on average, the vertical sums 0.1 N apart on 299 N) ...
    settled = slice(400, None)
    assert np.abs(coarse.contact_measured - fine.contact_measured)[settled].mean() < 1.0
    fz_fine = fine.contact_measured[settled, :, 2].sum(axis=1)
    fz_coarse = coarse.contact_measured[settled, :, 2].sum(axis=1)
    assert np.abs(fz_coarse - fz_fine).mean() < 0.005 * fz_fine.mean()
    # ... and no stance slip at either step.
    assert m_fine["max_stance_slip_speed_mps"] < 0.02
    assert m_coarse["max_stance_slip_speed_mps"] < 0.02
