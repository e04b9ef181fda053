"""Small statistics of the evaluations: a mean's normal-approximation 95 % interval."""

from __future__ import annotations

import math

import numpy as np


def mean_ci95(x: list[float]) -> list[float]:
    """Normal-approximation 95 % interval of a mean."""
    a = np.asarray(x, dtype=float)
    if a.size < 2:
        return [float(a.mean()), float(a.mean())] if a.size else [0.0, 0.0]
    half = 1.96 * a.std(ddof=1) / math.sqrt(a.size)
    return [float(a.mean() - half), float(a.mean() + half)]
