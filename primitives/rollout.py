"""The result of integrating a primitive over time."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Rollout:
    """Sampled trajectory of a primitive.

    Attributes
    ----------
    t : (T,) [s] sample times, ``t[0] = 0``.
    y, yd, ydd : (T, n) positions, velocities [/s], accelerations [/s^2] in the primitive's
        units per dimension; batched rollouts have (B, T, n).
    phase : (T,) phase at each sample (discrete: in [0, 1]; rhythmic: cycle progress, in
        cycles, not wrapped).
    """

    t: np.ndarray
    y: np.ndarray
    yd: np.ndarray
    ydd: np.ndarray
    phase: np.ndarray
