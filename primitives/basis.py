"""Basis functions of the forcing terms.

Discrete: Gaussians in *normalised time* ``p = t / tau`` (``p = -ln(s) / alpha_s``), centres
equally spaced on ``[0, 1]``; equivalent to the usual Gaussians in the exponential phase ``s``
with centres ``exp(-alpha_s c_j)`` and widths adapted to their spacing, but written in ``p``
so that the basis is uniform in time and needs no width bookkeeping.

Rhythmic: von Mises bumps ``exp(h (cos(2 pi (p - c_j)) - 1))`` on the cycle ``p mod 1``.

In both, neighbouring bumps cross at ``OVERLAP`` of their peak.
"""

from __future__ import annotations

import math

import numpy as np

OVERLAP = 0.5  # value of a bump at the centre of its neighbour's half-way point


def gaussian_basis(n_basis: int) -> tuple[np.ndarray, float]:
    """Centres ``c`` (n_basis,) on [0, 1] and the width ``h`` [1] of Gaussians in p.

    ``psi_j(p) = exp(-h (p - c_j)^2)``; ``psi_j`` has value ``OVERLAP`` half-way to its
    neighbour.
    """
    if n_basis == 1:
        return np.array([0.5]), 1.0
    c = np.linspace(0.0, 1.0, n_basis)
    half = 0.5 / (n_basis - 1)
    return c, -math.log(OVERLAP) / half**2


def von_mises_basis(n_basis: int) -> tuple[np.ndarray, float]:
    """Centres ``c`` (n_basis,) on [0, 1) and concentration ``h`` of von Mises bumps in p.

    ``psi_j(p) = exp(h (cos(2 pi (p - c_j)) - 1))``.
    """
    c = np.arange(n_basis) / n_basis
    if n_basis == 1:
        return c, 1.0
    return c, -math.log(OVERLAP) / (1.0 - math.cos(math.pi / n_basis))


def gaussian_features(p: np.ndarray, centers: np.ndarray, h: float) -> np.ndarray:
    """Normalised activations ``psi_j(p) / sum_k psi_k(p)``, shape (T, n_basis).

    ``p`` is clipped to [0, 1] first: beyond the nominal end the forcing term is gated off by
    ``s`` anyway, and clipping keeps ``sum psi`` away from underflow (0/0).
    """
    psi = np.subtract.outer(np.clip(p, 0.0, 1.0), centers)
    psi *= psi
    psi *= -h
    np.exp(psi, out=psi)
    psi /= psi.sum(axis=1, keepdims=True)
    return psi


def von_mises_features(p: np.ndarray, centers: np.ndarray, h: float) -> np.ndarray:
    """Normalised von Mises activations, shape (T, n_basis); ``p`` in cycles."""
    psi = np.exp(h * (np.cos(2.0 * np.pi * (p[:, None] - centers[None, :])) - 1.0))
    psi /= psi.sum(axis=1, keepdims=True)
    return psi
