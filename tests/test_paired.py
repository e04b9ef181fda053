"""The paired comparison of runs and baseline on the same held-out seeds (training/paired.py)."""

import numpy as np
import pytest

from training.paired import paired_comparison


def _eps(success, error):
    return [{"success": bool(s), "velocity_error_mps": float(e)} for s, e in zip(success, error, strict=True)]


def test_the_paired_success_difference_is_the_pooled_difference_and_its_interval_is_narrower_when_seeds_are_hard_for_both():
    rng = np.random.default_rng(0)
    hard = rng.random(200) < 0.5  # a seed hard for every controller
    base = _eps(~hard, 0.2 + 0.1 * hard)
    runs = [_eps(~hard | (rng.random(200) < 0.2), 0.18 + 0.1 * hard) for _ in range(3)]
    p = paired_comparison(runs, base)
    pooled = np.mean([e["success"] for r in runs for e in r]) - np.mean([e["success"] for e in base])
    assert p["success_rate_difference"] == pytest.approx(pooled, abs=1e-12)
    lo, hi = p["success_rate_difference_ci95"]
    p1, p0 = pooled + np.mean([e["success"] for e in base]), np.mean([e["success"] for e in base])
    unpaired_half = 1.96 * np.sqrt(p1 * (1 - p1) / 600 + p0 * (1 - p0) / 200)
    assert lo < pooled < hi and (hi - lo) / 2 < 0.6 * unpaired_half


def test_a_constant_two_centimetre_per_second_gain_on_every_seed_is_measured_exactly():
    rng = np.random.default_rng(1)
    e0 = rng.uniform(0.1, 0.3, 100)
    p = paired_comparison([_eps(np.ones(100), e0 - 0.02)] * 2, _eps(np.ones(100), e0))
    assert p["velocity_error_difference_mps"] == pytest.approx(-0.02)
    assert p["velocity_error_difference_mps_ci95"] == pytest.approx([-0.02, -0.02], abs=1e-9)
    reduction = 0.02 / e0.mean()
    assert p["velocity_error_reduction"] == pytest.approx(reduction)
    lo, hi = p["velocity_error_reduction_ci95"]
    assert lo < reduction < hi and hi - lo < 0.03
    assert p["success_rate_difference_ci95"] == [0.0, 0.0]
    assert paired_comparison([_eps(np.ones(100), e0 - 0.02)] * 2, _eps(np.ones(100), e0)) == p  # seeded bootstrap


def test_runs_of_other_lengths_than_the_baseline_cannot_be_paired():
    with pytest.raises(ValueError, match="run 1 has 3 episodes, the baseline 4"):
        paired_comparison([_eps([1] * 4, [0.1] * 4), _eps([1] * 3, [0.1] * 3)], _eps([1] * 4, [0.1] * 4))
    with pytest.raises(ValueError, match="at least one run"):
        paired_comparison([], _eps([1], [0.1]))
