r"""The floor's friction coefficient from sliding feet: a cap on the μ the QP is told.

The QP's friction pyramid (paper, QP constraints) is only as good as the μ it is told. Told more than the floor has,
it plans tangential forces the floor cannot carry, the stance feet slide, and the trot's falls on ``velocity_hard``
are on exactly those floors (docs/results.md, "The friction the QP is told"). This is not in the paper; it is the
smallest estimator that closes that gap.

Physics. A loaded foot's contact force lies in the floor's cone, ‖f_t‖ ≤ μ f_n (MuJoCo's elliptic cone, and
Coulomb's law), so every loaded sample of the ratio r = ‖f_t‖ / f_n is a lower bound of μ, and a foot that slides is
on the cone's edge, where r = μ. Hence

    μ̂ = max over loaded samples of r                       (a lower bound of μ, always)
    μ̂ = μ   from the first tick a loaded foot slides        (the bound is reached)

and the QP may be told ``min(μ_told, margin · μ̂)`` once a foot has slid (before that, μ̂ bounds μ from below only,
and says nothing against the told value). The samples are the contact forces and contact-point velocities of the feet
(force sensing or estimation and leg odometry on a robot; the simulation's here), split about the ground normal by
the caller (``quad_env.metrics.normal_and_tangential`` and ``tangential_speeds``). A foot counts as loaded above
``min_normal_N`` and as sliding above ``slip_speed_mps`` of tangential speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FrictionEstimateConfig:
    """Thresholds of the estimator.

    Attributes:
        min_normal_N: a foot is loaded above this normal force [N] (safety.CONTACT_N, the trot's least stance load).
        slip_speed_mps: a loaded foot slides above this tangential speed of its contact point [m/s].
        margin: the QP is told ``margin · μ̂`` [-], in (0, 1]: below the edge, so that planned forces keep off it.
        mu_min: the least μ the cap tells the QP [-] (a floor below it is beyond the controller).
    """

    min_normal_N: float = 20.0
    slip_speed_mps: float = 0.1
    margin: float = 0.9
    mu_min: float = 0.1

    def __post_init__(self) -> None:
        for name in ("min_normal_N", "slip_speed_mps", "mu_min"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"FrictionEstimateConfig.{name} must be a finite number > 0, got {v!r}")
        if not (isinstance(self.margin, (int, float)) and 0 < self.margin <= 1):
            raise ValueError(f"FrictionEstimateConfig.margin must be in (0, 1], got {self.margin!r}")


def contact_friction_evidence(fn: np.ndarray, ft: np.ndarray, vt: np.ndarray,
                              config: FrictionEstimateConfig) -> tuple[float, bool]:
    """The evidence of T ticks: ``(r_max, slid)``.

    Args:
        fn, ft: (T×4) normal component and tangential magnitude of each foot's contact force [N]; vt: (T×4) the
            tangential speed of its contact point [m/s] (all about the ground normal under the foot).

    Returns the largest ratio ‖f_t‖ / f_n of a loaded foot [-] (0 when none is loaded), a lower bound of the floor's
    μ, and whether a loaded foot slid (its tangential speed above ``slip_speed_mps``).
    """
    loaded = fn > config.min_normal_N
    if not loaded.any():
        return 0.0, False
    r_max = float(np.max(ft[loaded] / fn[loaded]))
    return r_max, bool(np.any(vt[loaded] > config.slip_speed_mps))


class FloorFrictionEstimate:
    """μ̂ of one episode (see the module docstring); :meth:`update` with each batch of ticks, :meth:`cap` for the QP."""

    def __init__(self, config: FrictionEstimateConfig | None = None) -> None:
        self.config = config or FrictionEstimateConfig()
        self.reset()

    def reset(self) -> None:
        """No evidence: μ̂ = 0 and no foot has slid."""
        self.mu_lower_bound = 0.0  # μ̂ [-]
        self.slid = False

    def update(self, fn: np.ndarray, ft: np.ndarray, vt: np.ndarray) -> None:
        """Take the evidence of T more ticks (arrays as :func:`contact_friction_evidence`'s)."""
        r_max, slid = contact_friction_evidence(fn, ft, vt, self.config)
        self.mu_lower_bound = max(self.mu_lower_bound, r_max)
        self.slid = self.slid or slid

    def cap(self) -> float | None:
        """The most μ the QP should be told [-]: ``max(mu_min, margin · μ̂)`` once a foot has slid, else None."""
        if not self.slid:
            return None
        return max(self.config.mu_min, self.config.margin * self.mu_lower_bound)
