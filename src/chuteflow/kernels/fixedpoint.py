"""Fixed-point heights.

Heights are stored as signed 64-bit integers counting units of ``2**-FRAC_BITS`` height units.
Every transfer removes an integer from one cell and adds the same integer to another, so the
volume is conserved to the last bit and the sum of deposits does not depend on the order in
which they are added (no floating-point atomics, identical results on any number of threads).
"""

from __future__ import annotations

import numpy as np

FRAC_BITS = 24
SCALE = float(2**FRAC_BITS)
INV_SCALE = 1.0 / SCALE
#: heights must stay below this magnitude so that differences convert to float64 exactly
MAX_ABS_HEIGHT = 2.0**38


def to_fixed(values) -> np.ndarray:
    """Round heights (float, h.u.) to the nearest fixed-point unit."""
    a = np.asarray(values, dtype=np.float64)
    return np.rint(a * SCALE).astype(np.int64)


def to_float(q) -> np.ndarray:
    """Fixed-point units back to height units (exact for |q| < 2**53)."""
    return np.asarray(q, dtype=np.float64) * INV_SCALE


def scalar_to_fixed(x: float) -> int:
    return int(np.rint(float(x) * SCALE))


def exact_sum(q: np.ndarray) -> int:
    """The exact sum of int64 values, as a Python integer.

    An int64 sum wraps silently (a 1024 x 1024 layer 6e5 deep is 1.1e19 units). Each value is
    split as ``q = hi * 2**31 + lo`` with ``0 <= lo < 2**31`` and ``|hi| <= 2**32``; over at most
    2**28 cells (the grid's bound) neither partial sum can leave int64, and the two are combined
    in Python integers.
    """
    q = np.asarray(q, dtype=np.int64).reshape(-1)
    hi = int((q >> 31).sum(dtype=np.int64))
    lo = int((q & (2**31 - 1)).sum(dtype=np.int64))
    return (hi << 31) + lo
