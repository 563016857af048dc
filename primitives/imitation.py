"""The design of the trajectory fit of a discrete DMP, computed once per demonstration length.

:meth:`.DiscreteDMP.fit` with ``method="trajectory"`` regresses the demonstrated positions on
the integrated responses of the transformation system (from rest) to each forcing feature
``s psi_j / sum psi`` (FORMULATION.md). For a uniformly sampled demonstration of ``T``
samples the phase is ``p_k = k / (T - 1)`` and the positions' response depends on time only
through ``dt / tau = 1 / (T - 1)``: everything but the demonstration's values depends on
``T`` (and the model's constants) alone. It is computed here in normalised time and cached,
so a fit is two small matrix products and an ``N x N`` solve; the first fit of a new length
pays for the features, the ``N`` IIR filters and the Gram matrix once.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import spring
from .basis import gaussian_basis, gaussian_features

__all__ = ["TrajectoryDesign", "trajectory_design"]


@dataclass(frozen=True)
class TrajectoryDesign:
    """Responses of a discrete DMP's transformation system over ``T`` uniform samples.

    Attributes
    ----------
    responses : ndarray (N, T)
        Position response from rest to each forcing feature ``s psi_j / sum psi`` (unit weight).
    gram : ndarray (N, N)
        ``responses @ responses.T``: the normal equations' matrix.
    start, goal : ndarray (T,)
        Position responses to the attractor's start and goal terms, ``u = y0 s + g (1 - s)``
        from ``y(0) = y0`` at rest: the base movement is ``start * y0 + goal * g``.
    """

    responses: np.ndarray
    gram: np.ndarray
    start: np.ndarray
    goal: np.ndarray


_BAND = 5  # Gaussians either side of the nearest one: the next is below exp(-69) of it


def _banded_features(p: np.ndarray, n_basis: int, h: float, out: np.ndarray) -> None:
    """``s``-free normalised activations ``psi_j(p) / sum psi`` (N, T) into ``out`` (zeros),
    evaluated only for the ``2 _BAND + 1`` Gaussians nearest each sample.

    The centres are uniform on [0, 1] (:func:`.basis.gaussian_basis`) and their width is tied
    to the spacing: ``h (m / (N - 1))^2 = ln 2 (2 m)^2``, so a Gaussian ``m = _BAND + 1/2``
    spacings away is below ``exp(-69)`` of the nearest one for every ``N``: the same numbers as
    :func:`.basis.gaussian_features` to rounding, at a fraction of the exponentials.
    """
    if n_basis <= 2 * _BAND + 1:
        centers, _ = gaussian_basis(n_basis)
        out[:] = gaussian_features(p, centers, h).T
        return
    near = np.rint(p * (n_basis - 1)).astype(np.intp)
    lo = np.clip(near - _BAND, 0, n_basis - 2 * _BAND - 1)
    idx = lo[:, None] + np.arange(2 * _BAND + 1)  # (T, 2 B + 1)
    z = p[:, None] - idx / (n_basis - 1)
    psi = np.exp(-h * z * z)
    psi /= psi.sum(axis=1, keepdims=True)
    out[idx.T, np.arange(p.size)] = psi.T


@lru_cache(maxsize=32)
def trajectory_design(T: int, n_basis: int, alpha_s: float, k: float, d: float) -> TrajectoryDesign:
    """The cached :class:`TrajectoryDesign` of ``T`` samples, ``n_basis`` Gaussians, phase
    decay ``alpha_s`` and spring gains ``k = alpha_z beta_z``, ``d = alpha_z``."""
    dt = 1.0 / (T - 1)  # normalised time: tau = 1
    p = np.arange(T) * dt
    s = np.exp(-alpha_s * p)
    _, h = gaussian_basis(n_basis)
    U = np.zeros((n_basis + 2, T))
    _banded_features(p, n_basis, h, U[:n_basis])
    U[:n_basis] *= s
    U[n_basis] = s
    U[n_basis + 1] = 1.0 - s
    y0 = np.zeros(n_basis + 2)
    y0[n_basis] = 1.0  # the start term's response begins at y0 (unit), the others at rest
    resp, _ = spring.simulate(U, y0, 0.0, dt, 1.0, k, d, velocity=False)
    R = np.ascontiguousarray(resp[:n_basis])
    out = TrajectoryDesign(R, R @ R.T, resp[n_basis].copy(), resp[n_basis + 1].copy())
    for arr in (out.responses, out.gram, out.start, out.goal):
        arr.setflags(write=False)
    return out
