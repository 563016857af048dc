"""The constraint interface: ``compute(model, q, qd) -> (A, b)`` for ``A q̈ = b`` (4.3)."""
from __future__ import annotations

import abc

import numpy as np


class Constraint(abc.ABC):
    """An acceleration constraint ``A(q, q̇, t) q̈ = b(q, q̇, t)`` (4.3) for the Gauss solver.

    Lives in the tick: ``compute`` is called once per control step (1 kHz), after the
    runtime has called ``model.compute(q, qd)``; it reads the model's cached terms
    (``M``, ``h``, ``jacobian(frame)``, ``jdot_qd(frame)``, ``position(frame)``,
    ``rotation(frame)``), must be almost instantaneous and never blocks. Targets are set
    between ticks with ``set_target``. Attractors keep the task error ``x_d − x`` of their
    last ``compute`` in ``error`` (k,), so callers need not evaluate the kinematics again.
    """

    @abc.abstractmethod
    def compute(self, model, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(A, b)``: ``A`` of shape (k, nv), ``b`` of shape (k,)."""
