"""Rhythmic shapes for inline primitives: ``shape: sine | figure_eight | {demo: file}`` -> weights.

A rhythmic DMP (primitives/FORMULATION.md) moves on the limit cycle
``tau² ÿ = K (u − y) − D tau ẏ`` with ``u(p) = g + amplitude · w(p)``, ``tau = period / 2π``.
For the robot to *follow* a unit waveform ``s(p)`` (``y = g + amplitude · s``), the attractor
must lead it by the spring's lag: with ``p = t / period``,

    w(p) = s(p) + (s''(p) / (4π²) + D s'(p) / (2π)) / K,

which does not depend on the period (the spring's time constant scales with it), so a
shape fitted once keeps its form at any ``period`` and ``amplitude``. The weights are the
least-squares fit of ``w`` on the von Mises basis, done by `RhythmicDMP.fit` on the
analytic waveform (two cycles, 1 ms, exact derivatives).

Shapes (``a`` = amplitude per dimension, ``φ = 2π p``):

* ``sine``: every dimension ``a_i sin φ`` (in phase; zero amplitudes stay still).
* ``figure_eight``: a planar "8" in the two dimensions with non-zero amplitude
  (``[0, 0.1, 0.05]``: the y-z plane), ``a_first sin 2φ``, ``a_second sin φ`` (as the
  Table 4.1 study, `lab/control/figure_eight.py`).
* ``{demo: file.csv}``: one or more recorded cycles (CSV/NPZ as `motorik segment` reads
  them: a ``t`` column, then one column per dimension); ``period`` of the demonstration
  estimated unless ``{demo: f, period: T}`` states it; the anchor defaults to its mean and
  ``amplitude`` (a scale) to 1.
"""
from __future__ import annotations

import math

import numpy as np

from motorik import primitives as mp

__all__ = ["SHAPES", "shaped_dmp", "demo_dmp", "figure_eight_axes"]

SHAPES = ("sine", "figure_eight")
_DT = 1e-3  # [s] sampling of the unit waveform (period 1 s)


def figure_eight_axes(amplitude: np.ndarray) -> tuple[int, int] | None:
    """The two dimensions a figure-eight draws in: the non-zero amplitudes (or both of two)."""
    if amplitude.size == 2:
        return 0, 1
    nz = np.flatnonzero(amplitude)
    return (int(nz[0]), int(nz[1])) if nz.size == 2 else None


def _waveform(shape: str, n: int, axes: tuple[int, int] | None) -> tuple[np.ndarray, ...]:
    """``t, s, ṡ, s̈`` (T,) and (T, n) of the unit waveform over two cycles of 1 s."""
    t = np.arange(0.0, 2.0, _DT)
    phi = 2 * math.pi * t
    s, sd, sdd = (np.zeros((t.size, n)) for _ in range(3))
    if shape == "sine":
        s[:] = np.sin(phi)[:, None]
        sd[:] = (2 * math.pi * np.cos(phi))[:, None]
        sdd[:] = (-(2 * math.pi) ** 2 * np.sin(phi))[:, None]
    else:  # figure_eight: a sin 2φ in the first axis, b sin φ in the second
        i, j = axes
        s[:, i], sd[:, i], sdd[:, i] = np.sin(2 * phi), 4 * math.pi * np.cos(2 * phi), -(4 * math.pi) ** 2 * np.sin(2 * phi)
        s[:, j], sd[:, j], sdd[:, j] = np.sin(phi), 2 * math.pi * np.cos(phi), -(2 * math.pi) ** 2 * np.sin(phi)
    return t, s, sd, sdd


def shaped_dmp(shape: str, n_dims: int, n_basis: int, *, period: float, amplitude: np.ndarray,
               anchor: np.ndarray) -> "mp.RhythmicDMP":
    """A `RhythmicDMP` whose limit cycle is ``anchor + amplitude · s(t / period)``.

    Parameters
    ----------
    shape : {"sine", "figure_eight"}
    n_dims, n_basis : int
    period : float [s]
    amplitude, anchor : (n_dims,) arrays, units of the space ([m] or [rad])
    """
    axes = figure_eight_axes(amplitude) if shape == "figure_eight" else None
    t, s, sd, sdd = _waveform(shape, n_dims, axes)
    dmp = mp.RhythmicDMP.fit(t, s, period=1.0, n_basis=n_basis, yd=sd, ydd=sdd)
    dmp.period = period
    dmp.amplitude = amplitude
    dmp.g = anchor
    dmp.y0, dmp.yd0 = anchor, np.zeros(n_dims)
    return dmp


def demo_dmp(path: str, n_dims: int, n_basis: int, *, period: float | None = None) -> "mp.RhythmicDMP":
    """A `RhythmicDMP` fitted to a recorded periodic demonstration (CSV/NPZ).

    Raises
    ------
    PrimitiveError
        Unreadable file, a column count that is not `n_dims`, too short for one period.
    """
    demo = mp.read_demonstration(path)
    if demo.n_dims != n_dims:
        raise mp.PrimitiveError(f"{path}: the demonstration has {demo.n_dims} channels "
                                f"({', '.join(demo.names)}), the primitive's space has {n_dims}")
    dmp = mp.RhythmicDMP.fit(demo.t, demo.y, period=period, n_basis=n_basis)
    dmp.y0, dmp.yd0 = dmp.g, np.zeros(n_dims)
    return dmp
