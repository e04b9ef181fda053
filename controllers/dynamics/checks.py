"""Input checks: those that run at every control tick, compiled (NumPy's ``isfinite(a).all()`` costs ~3 µs per
array), and the one check of a settings dataclass's numbers (:func:`refuse_bad_numbers`)."""

from __future__ import annotations

import math

import numpy as np
from numba import literal_unroll, njit


@njit(cache=True)
def all_finite_nb(arrays) -> bool:
    """:func:`all_finite` of a tuple of arrays, callable from compiled code."""
    for a in literal_unroll(arrays):
        for x in a.flat:
            if not np.isfinite(x):
                return False
    return True


def refuse_bad_numbers(settings, strictly_positive: bool, skip: tuple[str, ...] = ()) -> None:
    """``ValueError`` naming the first field of the dataclass ``settings`` (but those in ``skip``) that is not a finite
    number > 0 (``strictly_positive``) or >= 0."""
    bound = "> 0" if strictly_positive else ">= 0"
    for name, value in vars(settings).items():
        if name in skip:
            continue
        if not (isinstance(value, (int, float)) and math.isfinite(value)
                and (value > 0 if strictly_positive else value >= 0)):
            raise ValueError(f"{type(settings).__name__}.{name} must be a finite number {bound}, got {value!r}")


def all_finite(*arrays: np.ndarray) -> bool:
    """Whether every entry of every (float64) array is finite (no NaN, no ±inf)."""
    return bool(all_finite_nb(arrays))
