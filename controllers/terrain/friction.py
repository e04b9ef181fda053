"""Whether the controller's friction can hold a foot on the ground's steepest face.

A foot standing still on ground inclined by θ needs μ ≥ tan θ for a force that holds gravity inside its friction
cone. A height field's steepest triangle is known from its samples; a controller told μ below its gradient cannot
stand there, so such a terrain is refused before a run (a ``ValueError`` naming the amplitude). Stairs and blocks have
level treads and tops (their risers and sides are edges the footholds keep away from); planes are exempt: a slope
steeper than the controller's friction is an experiment in itself (the slope runs, the robustness envelope).
"""

from __future__ import annotations

import math

from controllers.terrain.composite import Composite
from controllers.terrain.heightfield import Heightfield


def height_fields_of(terrain) -> list:
    """The height fields in ``terrain`` (itself, or a composite's parts)."""

    if isinstance(terrain, Heightfield):
        return [terrain]
    if isinstance(terrain, Composite):
        return [p.terrain for p in terrain.parts if isinstance(p.terrain, Heightfield)]
    return []


def check_friction_holds(terrain, mu: float) -> None:
    """Raise ``ValueError`` when a height field of ``terrain`` is steeper (its largest gradient) than ``mu`` holds."""
    for hf in height_fields_of(terrain):
        g = hf.max_gradient
        if g > mu:
            raise ValueError(
                f"heightfield amplitude_m {hf.amplitude_m} m with wavelength_m {hf.wavelength_m} m makes the ground up to "
                f"{math.degrees(math.atan(g)):.1f}° steep (gradient {g:.2f}), steeper than the controller's friction "
                f"μ {mu} can hold (at most {math.degrees(math.atan(mu)):.1f}°): lower the amplitude or lengthen the "
                "wavelength")
