"""A small strictly convex QP with inequalities, by the dual active-set method.

Solves ::

    minimise ½ (y − y0)ᵀ H (y − y0)   subject to   C y ≤ d

given ``H⁻¹`` (p, p) and the unconstrained minimiser ``y0`` (p,). This is the method of
Goldfarb & Idnani, "A numerically stable dual method for solving strictly convex quadratic
programs", Math. Programming 27, 1983: start at the unconstrained minimiser (dual
feasible, λ = 0), repeatedly pick the most violated constraint and move the primal and
dual variables together until it holds, dropping an active constraint whose multiplier
would turn negative on the way. It fits the tick: in the common case no bound is violated
and the answer is ``y0`` after one pass over ``C``; each bound that binds costs one
iteration. The active set is small (≤ p), so each iteration solves its (|A|, |A|) normal
system ``Cₐ H⁻¹ Cₐᵀ`` afresh instead of updating factors (the compiled core does the same
arithmetic, so the two agree to rounding).

Returns the solution, the active rows, and a status: ``OPTIMAL``, ``INFEASIBLE`` (no y
satisfies the constraints; ``y`` is then the last iterate) or ``MAX_ITER``.
"""
from __future__ import annotations

import numpy as np

__all__ = ["solve_qp", "OPTIMAL", "INFEASIBLE", "MAX_ITER", "VIOLATION_TOL"]

OPTIMAL, INFEASIBLE, MAX_ITER = 0, 1, 2
VIOLATION_TOL = 1e-12  # a row counts as violated above this, relative to its norm and the iterate's size
_TINY = 1e-14
DEPENDENT_TOL = 1e-10  # a new row whose H⁻¹-norm the active rows explain up to this part is dependent on them


def solve_qp(Hinv: np.ndarray, y0: np.ndarray, C: np.ndarray, d: np.ndarray, *, max_iter: int | None = None):
    """``(y (p,), active (list of row indices), status)``; see the module docstring.

    ``C`` (n, p) and ``d`` (n,) may contain rows with ``d = +inf`` (never active)."""
    n, p = C.shape
    y = y0.copy()
    if n == 0:
        return y, [], OPTIMAL
    norms = np.sqrt(np.einsum("ij,ij->i", C, C))
    norms[norms == 0.0] = 1.0
    active: list[int] = []
    lam = np.zeros(0)
    max_iter = 3 * (n + p) + 10 if max_iter is None else max_iter
    for _ in range(max_iter):
        viol = (C @ y - d) / norms
        if active:
            viol[active] = -np.inf
        k = int(np.argmax(viol))
        if not viol[k] > VIOLATION_TOL * (1.0 + float(np.abs(y).max())):
            return y, active, OPTIMAL
        lam_k = 0.0
        nk = C[k]
        while True:
            Hn = Hinv @ nk
            if active:
                CA = C[active]  # (a, p)
                S = CA @ Hinv @ CA.T
                r = np.linalg.solve(S, CA @ Hn)  # dual direction: λ_A decreases by t r
                z = CA.T @ r
                z -= nk
                z = Hinv @ z  # primal direction −H⁻¹(n − Cₐᵀ r): keeps the active rows, lowers row k
            else:
                r = np.zeros(0)
                z = -Hn
            nz = float(nk @ z)  # −(the part of nᵀH⁻¹n that the active rows do not explain) ≤ 0
            # row k depends linearly on the active rows (or they fill the space): no primal step
            independent = len(active) < p and -nz > DEPENDENT_TOL * float(nk @ Hn)
            t_full = (float(nk @ y) - d[k]) / -nz if independent else np.inf
            t_part, drop = np.inf, -1
            for j in range(len(active)):
                if r[j] > _TINY and lam[j] / r[j] < t_part:
                    t_part, drop = lam[j] / r[j], j
            if t_full == np.inf and drop < 0:
                return y, active, INFEASIBLE
            if t_part < t_full:
                # a multiplier reaches zero first: drop that constraint, keep working on row k
                if independent:
                    y = y + t_part * z
                lam = lam - t_part * r
                lam_k += t_part
                active.pop(drop)
                lam = np.delete(lam, drop)
                continue
            y = y + t_full * z
            lam = np.append(lam - t_full * r, lam_k + t_full)
            active.append(k)
            y = _onto_active(Hinv, y, C, d, active)
            break
    return y, active, MAX_ITER


def _onto_active(Hinv, y, C, d, active):
    """``y`` moved (in the H metric) so that the active rows hold exactly again: the steps keep
    them only up to rounding, which would add up over many iterations."""
    CA = C[active]
    res = CA @ y - d[active]
    HC = Hinv @ CA.T
    return y - HC @ np.linalg.solve(CA @ HC, res)
