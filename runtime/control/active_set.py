"""A small strictly convex QP with inequalities, by the dual active-set method.

Solves, in coordinates where the metric is the identity, ::

    minimise ½ ‖w − w0‖²   subject to   C w ≤ d

(a problem ``min ½ (y − y0)ᵀ H (y − y0)`` becomes this one with ``y = T w`` for any factor
``H⁻¹ = T Tᵀ``, ``C ← C T``, ``w0 = T⁻¹ y0``). This is the method of Goldfarb & Idnani, "A
numerically stable dual method for solving strictly convex quadratic programs", Math.
Programming 27, 1983: start at the unconstrained minimiser (dual feasible, λ = 0),
repeatedly pick the most violated constraint and move the primal and dual variables together
until it holds, dropping an active constraint whose multiplier would turn negative on the
way. It fits the tick: in the common case no bound is violated and the answer is ``w0`` after
one pass over ``C``; each bound that binds costs one iteration.

Numerics, as in Goldfarb & Idnani: the directions come from a QR factorisation of the active
rows (``Cₐᵀ = Q R``): the primal step is the part of the new row orthogonal to the active
rows, ``z = −(I − Q Qᵀ) n``, and the dual step solves ``R r = Qᵀ n``. Forming the normal
matrix ``Cₐ Cₐᵀ`` instead squares its condition number, and the Gauss solver's level QPs
(whose free directions carry a small weight, so their ``T`` spans ~1e4.5) then misjudge
independent rows and call feasible problems infeasible. The active set is small (≤ p), so
the QR is recomputed at each step instead of updated. Two more guards: a new row whose part
outside the active rows' span is at rounding level is dependent (no primal step), and a
dependent row with no multiplier to trade against that is violated only at rounding level
(``DEGENERATE_TOL``: a degenerate vertex) is taken as met instead of declaring the problem
infeasible. The compiled core (core/active_set.cpp) does the same arithmetic.

Returns the solution, the active rows, and a status: ``OPTIMAL``, ``INFEASIBLE`` (no w
satisfies the constraints; ``w`` is then the last iterate) or ``MAX_ITER``.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

__all__ = ["solve_qp", "OPTIMAL", "INFEASIBLE", "MAX_ITER", "VIOLATION_TOL"]

OPTIMAL, INFEASIBLE, MAX_ITER = 0, 1, 2
VIOLATION_TOL = 1e-12  # a row counts as violated above this, relative to its norm and the iterate's size
DEPENDENT_TOL = 1e-13  # a new row whose part outside the active rows' span is below this (relative) is dependent
DEGENERATE_TOL = 1e-9  # a dependent row violated by at most this (relative) is met up to rounding
_TINY = 1e-14


def solve_qp(C: np.ndarray, w0: np.ndarray, d: np.ndarray, *, max_iter: int | None = None):
    """``(w (p,), active (list of row indices), status)``; see the module docstring.

    ``C`` (n, p) and ``d`` (n,) may contain rows with ``d = +inf`` (never active)."""
    n, p = C.shape
    w = w0.copy()
    if n == 0:
        return w, [], OPTIMAL
    norms = np.sqrt(np.einsum("ij,ij->i", C, C))
    norms[norms == 0.0] = 1.0
    active: list[int] = []
    met: list[int] = []  # dependent rows met up to rounding (a degenerate vertex)
    lam = np.zeros(0)
    max_iter = 3 * (n + p) + 10 if max_iter is None else max_iter
    for _ in range(max_iter):
        viol = (C @ w - d) / norms
        if active:
            viol[active] = -np.inf
        if met:
            viol[met] = -np.inf
        k = int(np.argmax(viol))
        scale = 1.0 + float(np.abs(w).max())
        if not viol[k] > VIOLATION_TOL * scale:
            return w, active, OPTIMAL
        lam_k = 0.0
        nk = C[k]
        while True:
            a = len(active)
            if a:
                Q, R = _qr(C[active].T)  # (p, a), (a, a)
                qn = Q.T @ nk
                r = _upper_solve(R, qn)  # dual direction: λ_A decreases by t r
                z = Q @ qn - nk  # primal direction −(I − Q Qᵀ) n: keeps the active rows, lowers row k
            else:
                r = np.zeros(0)
                z = -nk
            zz = float(z @ z)  # = −n·z ≥ 0: the new row's part outside the active rows' span, squared
            independent = a < p and zz > (DEPENDENT_TOL * DEPENDENT_TOL) * float(nk @ nk)
            t_full = (float(nk @ w) - d[k]) / zz if independent else np.inf
            t_part, drop = np.inf, -1
            for j in range(a):
                if r[j] > _TINY and lam[j] / r[j] < t_part:
                    t_part, drop = lam[j] / r[j], j
            if t_full == np.inf and drop < 0:
                if (float(nk @ w) - d[k]) / norms[k] <= DEGENERATE_TOL * scale:
                    met.append(k)  # a degenerate vertex: violated by rounding only
                    break
                return w, active, INFEASIBLE
            if t_part < t_full:
                # a multiplier reaches zero first: drop that constraint, keep working on row k
                if independent:
                    w = w + t_part * z
                lam = lam - t_part * r
                lam_k += t_part
                active.pop(drop)
                lam = np.delete(lam, drop)
                continue
            w = w + t_full * z
            lam = np.append(lam - t_full * r, lam_k + t_full)
            active.append(k)
            w = _onto_active(w, C, d, active)
            break
    return w, active, MAX_ITER


def _qr(A: np.ndarray):
    """Thin Householder QR of A (p, a), a ≤ p: ``(Q (p, a), R (a, a))`` (LAPACK dgeqrf + dorgqr)."""
    qr, tau, _, _ = lapack.dgeqrf(A)
    a = A.shape[1]
    R = np.triu(qr[:a])
    Q, _, _ = lapack.dorgqr(qr[:, :a], tau)
    return Q, R


def _upper_solve(R: np.ndarray, b: np.ndarray) -> np.ndarray:
    x, _ = lapack.dtrtrs(R, b, lower=0)
    return x


def _onto_active(w, C, d, active):
    """``w`` moved (least distance) so that the active rows hold exactly again: the steps keep
    them only up to rounding, which would add up over many iterations. With ``Cₐᵀ = Q R``:
    ``w − Q R⁻ᵀ (Cₐ w − dₐ)``."""
    Q, R = _qr(C[active].T)
    res = C[active] @ w - d[active]
    x, _ = lapack.dtrtrs(R, res, lower=0, trans=1)
    return w - Q @ x
