"""The figures quad-eval pools over episodes (training.evaluate.summary), on episodes made up by hand."""

from __future__ import annotations

import pytest

from training.evaluate import summary


def _episode(error: float, fell: bool) -> dict:
    return {"success": not fell and error < 0.2, "velocity_error_mps": error, "stride_velocity_error_mps": error / 2,
            "return": 100.0, "simulated_s": 3.0 if fell else 10.0, "progress_m": 1.0, "fell": fell,
            "slip_distance_m": 0.0, "qp_failures": 0, "torque_saturation_ticks": 0, "friction_cone_violation_ticks": 0}


def test_the_error_of_the_episodes_that_did_not_fall_leaves_the_fallen_ones_out_and_their_share_is_reported():
    s = summary([_episode(0.05, False), _episode(0.07, False), _episode(0.48, True)])
    assert s["mean_velocity_error_mps"] == pytest.approx(0.2)  # the pooled figure keeps every episode
    assert s["mean_velocity_error_no_fall_mps"] == pytest.approx(0.06)
    assert s["mean_velocity_error_no_fall_mps_ci95"][0] < 0.06 < s["mean_velocity_error_no_fall_mps_ci95"][1]
    assert s["velocity_error_share_of_falls"] == pytest.approx(0.8)
    assert s["falls"] == 1


def test_when_every_episode_falls_there_is_no_upright_error_to_report():
    s = summary([_episode(0.3, True), _episode(0.4, True)])
    assert s["mean_velocity_error_no_fall_mps"] is None and s["mean_velocity_error_no_fall_mps_ci95"] is None
    assert s["velocity_error_share_of_falls"] == pytest.approx(1.0)
    assert summary([_episode(0.0, False)])["velocity_error_share_of_falls"] == 0.0
