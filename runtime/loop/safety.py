"""Safety of the loop: a state or torque that is not finite, the damped gravity-compensating hold."""
from __future__ import annotations

import math

import numpy as np

__all__ = ["finite"]


def finite(*arrays: np.ndarray) -> bool:
    """All entries finite? One dot product per array: NaN and inf propagate into it (an entry
    above ~1e154 also reads as non-finite, which no robot state is)."""
    for a in arrays:
        if not math.isfinite(a @ a):
            return False
    return True
