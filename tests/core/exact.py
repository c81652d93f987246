"""Comparisons shared by the bit-for-bit tests of the core's fast paths (imported as
``exact``: pytest puts this folder on ``sys.path`` for the test modules in it)."""

from __future__ import annotations

import numpy as np


def same_bits(a, b) -> bool:
    """Equal arrays, NaN where NaN, signs of zeros included."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.tobytes() == b.tobytes()
