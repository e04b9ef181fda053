"""The runs against the baseline episode by episode: both run the same held-out seeds, so their difference is taken
per seed (a paired comparison), which removes the seeds' own spread (a hard command or a strong push is hard for
both) from the interval of the difference.

For seed i, the policy's value is the mean over the runs (seeds of training) of run r's episode i and the baseline's
is its own episode i. The pooled success rate is the mean of the per-seed policy values, so the paired mean
difference equals the pooled difference ``success_rate_difference`` exactly; only its interval changes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from training.stats import mean_ci95

BOOTSTRAP_RESAMPLES = 10_000
"""Resamples of the seeds for the interval of the relative velocity-error reduction (a ratio of means)."""

BOOTSTRAP_SEED = 0
"""Seed of the bootstrap's generator: the same episodes give the same interval."""


def paired_comparison(run_episodes: list[list[dict[str, Any]]], baseline_episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """Paired differences of the runs' episodes (``run_episodes[r][i]``, seed i) against the baseline's
    (``baseline_episodes[i]``), with 95 % intervals: success rate (points, normal approximation over seeds), mean
    velocity error [m/s] (the same) and its relative reduction 1 − ē_policy / ē_baseline (percentile bootstrap over
    seeds, :data:`BOOTSTRAP_RESAMPLES`, seeded). ``ValueError`` when a run's episode count differs from the
    baseline's."""
    n = len(baseline_episodes)
    if n == 0 or not run_episodes:
        raise ValueError("a paired comparison needs at least one run and one baseline episode")
    for r, eps in enumerate(run_episodes):
        if len(eps) != n:
            raise ValueError(f"run {r} has {len(eps)} episodes, the baseline {n}: the comparison pairs them by seed")
    success = np.array([[float(e["success"]) for e in eps] for eps in run_episodes]).mean(axis=0)
    error = np.array([[e["velocity_error_mps"] for e in eps] for eps in run_episodes]).mean(axis=0)
    success0 = np.array([float(e["success"]) for e in baseline_episodes])
    error0 = np.array([e["velocity_error_mps"] for e in baseline_episodes])
    d_success, d_error = success - success0, error - error0
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    idx = rng.integers(0, n, size=(BOOTSTRAP_RESAMPLES, n))
    base_means = error0[idx].mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        reductions = 1.0 - error[idx].mean(axis=1) / base_means
    reductions = reductions[np.isfinite(reductions)]
    e0 = float(error0.mean())
    return {
        "episodes": n,
        "runs": len(run_episodes),
        "success_rate_difference": float(d_success.mean()),
        "success_rate_difference_ci95": mean_ci95(d_success),
        "velocity_error_difference_mps": float(d_error.mean()),
        "velocity_error_difference_mps_ci95": mean_ci95(d_error),
        "velocity_error_reduction": 1.0 - float(error.mean()) / e0 if e0 > 0 else None,
        "velocity_error_reduction_ci95": ([float(np.percentile(reductions, 2.5)), float(np.percentile(reductions, 97.5))]
                                          if reductions.size else None),
        "method": "per held-out seed: the runs' mean minus the baseline; success and error by the normal "
                  "approximation over seeds, the relative error reduction by a seeded percentile bootstrap over seeds",
    }
