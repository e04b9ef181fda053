"""Input checks that run at every control tick, compiled (NumPy's ``isfinite(a).all()`` costs ~3 µs per array)."""

from __future__ import annotations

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


def all_finite(*arrays: np.ndarray) -> bool:
    """Whether every entry of every (float64) array is finite (no NaN, no ±inf)."""
    return bool(all_finite_nb(arrays))
