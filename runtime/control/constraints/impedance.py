"""Impedance control as an acceleration constraint, (4.32)-(4.33)."""
from __future__ import annotations

import numpy as np

from ..errors import ControlError
from ._frame import FrameTask
from ._gains import as_vector


def _matrix(value, k: int, name: str) -> np.ndarray:
    g = np.asarray(value, dtype=float)
    if g.ndim == 0:
        g = float(g) * np.eye(k)
    elif g.shape == (k,):
        g = np.diag(g)
    if g.shape != (k, k) or not np.all(np.isfinite(g)):
        raise ControlError(f"{name}: expected a finite scalar, ({k},) or ({k}, {k}), got shape {np.shape(value)}")
    return g


class Impedance(FrameTask):
    """Make a frame behave like ``M_d (ẍ_d − ẍ) + D_d (ẋ_d − ẋ) + P_d (x_d − x) = F_C`` (4.32).

    With ``ẍ = J q̈ + J̇ q̇`` (4.24): ``A = M_d J`` and
    ``b = M_d ẍ_d + D_d (ẋ_d − ẋ) + P_d (x_d − x) − F_C − M_d J̇ q̇``.

    (4.33) as printed reads ``b = F_C − M_d ẍ_d − D_d (J q̇ − ẋ_d) − P_d (f(q) − x_d) − M_d J̇ q̇``:
    the signs of ``F_C`` and ``M_d ẍ_d`` are flipped with respect to (4.32), from which the
    form above follows directly (Hogan's impedance, with ``F_C`` the force the robot exerts
    on the environment as in (4.31)). We implement the form derived from (4.32).

    Parameters
    ----------
    frame : str
        Frame name.
    Md : float or array_like
        Desired inertia ``M_d`` (k, k) [kg]; invertible.
    Dd : float or array_like
        Desired damping ``D_d`` (k, k) [N s/m].
    Pd : float or array_like
        Desired stiffness ``P_d`` (k, k) [N/m].
    mode : {"position", "orientation", "pose"}
        Constrained rows (k = 3, 3 or 6).
    """

    def __init__(self, frame: str, Md, Dd, Pd, mode: str = "position"):
        super().__init__(frame, mode, "Impedance")
        k = self.k
        self.Md = _matrix(Md, k, "Impedance.Md")
        if np.linalg.matrix_rank(self.Md) < k:
            raise ControlError("Impedance.Md: the desired inertia must be invertible")
        self.Dd = _matrix(Dd, k, "Impedance.Dd")
        self.Pd = _matrix(Pd, k, "Impedance.Pd")
        self.F_C = np.zeros(k)  # [N] measured contact force (robot on environment)

    def set_force(self, F_C) -> None:
        """Measured contact force ``F_C`` (k,) [N, N m] for the next ticks."""
        self.F_C = as_vector(F_C, self.k, "Impedance.F_C")

    def compute(self, model, q, qd):
        """``A = M_d J`` (k, nv) and ``b`` (k,) (corrected 4.33) from the cached model terms."""
        J, xd, e, jdqd = self.kinematics(model, qd)
        Md = self.Md
        return Md @ J, Md @ (self.xdd_d - jdqd) + self.Dd @ (self.xd_d - xd) + self.Pd @ e - self.F_C
