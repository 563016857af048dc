"""The generalized Gauss principle with strict priorities: acceleration constraints -> torques.

A robot ``M q̈ = u + F`` with ``F = −(C q̇ + G)`` (4.1) is given tasks ``A q̈ = b`` (4.3),
grouped into priority levels. The command minimizes ``(u − u1)ᵀ N (u − u1)`` (4.4, 4.12)
subject to the levels in strict lexicographic order:

* Theorem 13: one level, ``u = N^{-1/2} (A M⁻¹ N^{-1/2})⁺ (b − A M⁻¹ F)`` (4.6).
* Theorem 16: a joint-space law ``u1`` acts in the null space of the tasks,
  ``u = u1 + N^{-1/2} (A M⁻¹ N^{-1/2})⁺ (b − A M⁻¹ (F + u1))``.
* Strict priorities: level k is solved, in the coordinates ``z = N^{1/2} u``, inside the
  null space of levels < k (the recursive null-space form); a lower level never changes
  what a higher level achieves.

Any factor ``W`` with ``W Wᵀ = N⁻¹`` gives the same ``u`` as the symmetric ``N^{-1/2}``
(the minimiser of a convex quadratic does not depend on how it is written), so each metric
uses its cheapest factor: ``N = M⁻²`` -> ``W = M``; ``N = M⁻¹`` -> the Cholesky factor of
``M``; ``N = I`` -> ``W = I``; a constant SPD ``N`` -> the Cholesky factor of ``N⁻¹``. No
matrix square root is ever formed.

An over-actuated plant ``D u = M q̈ + C q̇ + G`` (4.18) is the same problem with ``M q̈ =
D u + F``; pass ``actuation=D`` (shape (nv, m)); the metric then lives in actuator space.
"""
from __future__ import annotations


import math
import numpy as np
from scipy.linalg import lapack

from .active_set import INFEASIBLE, OPTIMAL, solve_qp
from .errors import ControlError

__all__ = ["ControlError", "GaussSolution", "GaussSolver", "gauss_solve", "METRICS"]

METRICS = ("M^-2", "M^-1", "I", "torque")


class GaussSolution:
    """The result of one solve.

    Attributes
    ----------
    u : ndarray, shape (m,)
        Motor command [N m] (m = nv, or the number of actuators with ``actuation``).
    qdd : ndarray, shape (nv,)
        Joint accelerations the model predicts, ``M⁻¹ (D u + F)`` [rad/s²].
    damping : tuple of float, one per level
        Damping λ of the pseudo-inverse of that level (0.0 = exact pseudo-inverse), in the
        units of the level's singular values.
    rank : tuple of int, one per level
        Number of directions the level controls in the null space of the levels above.
    residual : tuple of float, one per level
        ``‖A_k q̈ − b_k‖₂`` achieved by the model (0 when the level is fully achievable);
        computed when first read, so a tick that does not look pays nothing for it.
    limited : bool
        Whether a bound (``solve(..., bounds=...)``) changed the command (False: the
        equality-only Gauss solution met every bound and is returned unchanged).
    active : tuple of (kind, joint, side)
        The bounds that hold with equality: kind ``"acceleration"`` or ``"torque"``, the
        joint (or actuator) index, side ``"lower"``/``"upper"``.
    relaxed : bool
        The acceleration bounds could not all be met within the torque bounds; they were
        relaxed by the least amount (least squares) and the torque bounds kept.
    free_residual : ndarray (rows,) or None
        When ``limited``: ``A q̈_free − b`` per stacked row of the solve without the bounds
        (what the bounds took from a primitive is its rows' residual beyond this); else None.
    """

    __slots__ = ("u", "qdd", "damping", "rank", "_res", "_bounds", "_residual", "limited", "active", "relaxed",
                 "free_residual")

    def __init__(self, u, qdd, damping, rank, res, bounds, limited=False, active=(), relaxed=False,
                 free_residual=None):
        self.u = u
        self.qdd = qdd
        self.damping = damping
        self.rank = rank
        self._res = res  # A_all q̈ − b_all, stacked over the levels
        self._bounds = bounds
        self._residual = None
        self.limited = limited
        self.active = active
        self.relaxed = relaxed
        self.free_residual = free_residual

    @property
    def row_residual(self) -> np.ndarray:
        """``A q̈ − b`` per stacked row (rows,), the levels in order."""
        return self._res

    @property
    def residual(self) -> tuple:
        if self._residual is None:
            res = self._res
            self._residual = tuple(math.sqrt(float(res[lo:hi] @ res[lo:hi])) for lo, hi in self._bounds)
        return self._residual

    def __repr__(self) -> str:
        return (f"GaussSolution(u={self.u!r}, qdd={self.qdd!r}, damping={self.damping}, rank={self.rank}, "
                f"residual={self.residual})")


def _as_level_list(levels):
    if isinstance(levels, tuple) and len(levels) == 2 and isinstance(levels[0], np.ndarray):
        return [[levels]]
    out = []
    for level in levels:
        if isinstance(level, tuple) and len(level) == 2 and isinstance(level[0], np.ndarray):
            out.append([level])  # a single (A, b) given without its enclosing list
        else:
            out.append(level)
    return out


class GaussSolver:
    """A reusable Gauss-principle solver for one robot and one metric (lives in the tick).

    Parameters
    ----------
    nv : int
        Number of joints (velocity dimension).
    metric : str or ndarray
        ``"M^-2"`` (resolved acceleration, 4.28), ``"M^-1"`` (Khatib, 4.29), ``"I"`` (4.30),
        ``"torque"`` (``diag(1/tau_max)``, Sec. 4.3.2.3), or a constant SPD array (m, m).
    tau_max : ndarray, shape (m,), optional
        Torque limits [N m], needed for ``"torque"``.
    actuation : ndarray, shape (nv, m), optional
        The map ``D`` of an over-actuated plant, ``D u = M q̈ + C q̇ + G`` (4.18). Only
        actuator-space metrics (``"I"``, ``"torque"``, an (m, m) array) make sense then.
    underactuated : bool
        Accept a ``D`` without full row rank (a zero row for each passive joint, proposal
        4.5.2 item 2: "part of the system becomes a constraint"). A level is then met as far
        as the actuators reach it through the inertial coupling ``A M⁻¹ D``; what they cannot
        reach is solved in least squares and shows in ``GaussSolution.residual``.
    rank_tol : float
        Singular values below ``rank_tol * ‖D_k‖_F`` count as zero: that direction is already
        fixed by a higher level (or the rows are dependent) and is not inverted.
    damping_eps : float
        Singular values below ``ε = damping_eps * ‖D_k‖_F`` switch on the damped
        pseudo-inverse ``σ / (σ² + λ²)`` with ``λ² = ε² (1 − (σ_min/ε)²)`` (Nakamura-Hanafusa
        style), bounding the gain by ``1/(2ε)`` near a singularity.
    fast : bool
        Solve the leading levels that fit in the actuator space with one QR when none of
        them needs damping (same result as the per-level SVD recursion; see
        ``_leading_block``). ``False`` forces the SVD recursion (used by the tests to check
        that both agree).

    Notes
    -----
    ``solve`` is called once per control tick (1 kHz): it allocates only small arrays, calls
    LAPACK directly (one Cholesky of ``M``; one QR for the leading levels that fit, an SVD
    for each level after them or for all of them near a singularity) and loops over
    levels, never over joints.
    """

    def __init__(self, nv: int, metric="M^-2", *, tau_max=None, actuation=None, underactuated: bool = False,
                 rank_tol: float = 1e-10, damping_eps: float = 1e-3, fast: bool = True):
        self.nv = int(nv)
        self.fast = bool(fast)
        self._tril_cache = {}
        if self.nv <= 0:
            raise ControlError(f"GaussSolver: nv must be a positive integer, got {nv!r}")
        self.rank_tol = float(rank_tol)
        self.damping_eps = float(damping_eps)
        if actuation is not None:
            actuation = getattr(actuation, "D", actuation)
            actuation = np.array(actuation, dtype=float)
            if actuation.ndim != 2 or actuation.shape[0] != self.nv:
                raise ControlError(f"actuation: the map D must have shape ({self.nv}, m), got {actuation.shape}")
            if not np.all(np.isfinite(actuation)):
                raise ControlError("actuation: the map D contains NaN or inf")
            if not underactuated and np.linalg.matrix_rank(actuation) < self.nv:
                raise ControlError(f"actuation: the map D {actuation.shape} must have full row rank {self.nv} (every joint "
                                   f"actuated); pass underactuated=True for a plant with passive joints")
        self.actuation = actuation
        self.m = self.nv if actuation is None else actuation.shape[1]
        self._W = None  # constant factor W (W Wᵀ = N⁻¹) for constant metrics
        if isinstance(metric, str):
            if metric not in METRICS:
                raise ControlError(f"metric {metric!r} unknown; expected one of {', '.join(METRICS)} or an SPD ({self.m}, {self.m}) array")
            if actuation is not None and metric in ("M^-2", "M^-1"):
                raise ControlError(f"metric {metric!r} is a joint-space metric; with an actuation map D ({self.nv}x{self.m}) use 'I', 'torque' or an SPD ({self.m}, {self.m}) array")
            self.kind = metric
            if metric == "torque":
                if tau_max is None:
                    raise ControlError("metric 'torque' needs tau_max (N = diag(1/tau_max), Sec. 4.3.2.3)")
                tau = np.asarray(tau_max, dtype=float)
                if tau.shape != (self.m,) or not np.all(np.isfinite(tau)) or np.any(tau <= 0):
                    raise ControlError(f"tau_max must be ({self.m},) positive finite torques [N m], got {tau!r}")
                self._W = np.diag(np.sqrt(tau))  # N⁻¹ = diag(tau_max)
            elif metric == "I" and actuation is not None:
                self._W = np.eye(self.m)
        else:
            N = np.array(metric, dtype=float)
            if N.shape != (self.m, self.m) or not np.all(np.isfinite(N)):
                raise ControlError(f"metric array must be finite with shape ({self.m}, {self.m}), got {N.shape}")
            if not np.allclose(N, N.T, rtol=1e-12, atol=1e-14 * np.abs(N).max()):
                raise ControlError("metric array N must be symmetric")
            LN, info = lapack.dpotrf(N, lower=1)
            if info != 0:
                raise ControlError(f"metric array N is not positive definite (leading minor {info})")
            LNinv, _ = lapack.dtrtri(LN, lower=1)
            Ninv = LNinv.T @ LNinv
            W, info = lapack.dpotrf(0.5 * (Ninv + Ninv.T), lower=1)
            if info != 0:
                raise ControlError("metric array N is too ill-conditioned to invert")
            self.kind = "array"
            self._W = W
        # with a constant W and an actuation map, A M⁻¹ D W needs D W once
        self._DW = None
        if self._W is not None:
            self._DW = self._W if actuation is None else actuation @ self._W

    # -------------------------------------------------------------------------------------
    def solve(self, M, F, levels, u1=None, bounds=None, yields=None) -> GaussSolution:
        """Solve for the motor command of one tick.

        Parameters
        ----------
        M : ndarray, shape (nv, nv)
            Joint-space inertia (SPD) [kg m²].
        F : ndarray, shape (nv,)
            Generalized forces ``−(C q̇ + G)`` (4.1) [N m].
        levels : list of list of (A, b)
            Priority levels, index 0 highest; the constraints of one level are stacked.
            ``A`` has shape (k_i, nv) and ``b`` (k_i,) [rad/s² or m/s²].
        u1 : ndarray, shape (m,), optional
            Joint-space law acting in the remaining null space (Theorem 16), e.g.
            ``u0 + C q̇ + G``. Default zero (Theorem 13).
        bounds : object with ``qdd_lo, qdd_hi`` (nv,) and ``u_lo, u_hi`` (m,), optional
            Inequalities above every level (``JointLimits.bounds``): accelerations
            [rad/s²] and motor commands [N m]; ``±inf`` = unbounded. When the equality
            solution meets them it is returned unchanged (``limited`` False); otherwise the
            levels are solved again, each as well as the bounds allow (`_solve_bounded`).
        yields : sequence of int, optional
            Per level, how many of its last rows give way first when the bounds bind: the
            bounded solve meets the level's other rows as well as the bounds allow and these
            only in what that leaves (a pose keeps its position and lets its orientation lag,
            rather than trading the two in the metric). The equality path, and a level whose
            rows the bounds leave achievable, are not changed by it. None: no level splits.

        Returns
        -------
        GaussSolution

        Raises
        ------
        ControlError
            A non-finite or wrongly shaped input (the message names it), or ``M`` not SPD.
        """
        nv, m = self.nv, self.m
        limits = bounds  # `bounds` below is the row ranges of the levels
        if M.shape != (nv, nv) or F.shape != (nv,):
            raise ControlError(f"M must be ({nv}, {nv}) and F ({nv},), got M {np.shape(M)} and F {np.shape(F)}")
        if u1 is not None and u1.shape != (m,):
            raise ControlError(f"u1 must have shape ({m},), got {np.shape(u1)}")
        # stack all constraints once: one product builds every level's D_k
        As, bs, bounds = [], [], []
        row = 0
        for k, level in enumerate(levels):
            start = row
            if isinstance(level, tuple) and len(level) == 2 and isinstance(level[0], np.ndarray):
                level = [level]  # a single (A, b) given without its enclosing list
            for i, (A, b) in enumerate(level):
                if A.ndim != 2 or A.shape[1] != nv or b.shape != (A.shape[0],):
                    raise ControlError(f"levels[{k}][{i}]: A must be (k, {nv}) and b (k,), got A {np.shape(A)} and b {np.shape(b)}")
                As.append(A)
                bs.append(b)
                row += A.shape[0]
            bounds.append((start, row))
        if row == 0:
            A_all = np.zeros((0, nv))
            b_all = np.zeros(0)
        elif len(As) == 1:
            A_all, b_all = As[0], bs[0]
        else:
            A_all, b_all = np.concatenate(As), np.concatenate(bs)

        L, info = lapack.dpotrf(M, lower=1)
        if info != 0:
            self._raise_bad_input(M, F, levels, u1)
            raise ControlError(f"M is not positive definite (leading minor {info} of {nv})")
        # An explicit L⁻¹ (unblocked LAPACK for small nv) and plain products from here on:
        # multi-right-hand-side triangular solves (dtrsm) let OpenBLAS start threads, which
        # costs milliseconds per call on a loaded machine, far beyond a 1 ms tick.
        Linv, info = lapack.dtrtri(L, lower=1)
        if info != 0:
            raise ControlError(f"M is singular to working precision (pivot {info} of {nv})")
        Minv = Linv.T @ Linv
        if self.actuation is None:
            rhs = F if u1 is None else F + u1
        else:
            rhs = F if u1 is None else F + self.actuation @ u1
        qdd0 = Minv @ rhs  # the acceleration u1 alone would give
        kind = self.kind
        # D_all = A M⁻¹ W for all rows (Theorem 13's A M⁻¹ N^{-1/2})
        if row == 0:
            D_all = np.zeros((0, m))
        elif kind == "M^-2":
            D_all = A_all  # W = M: A M⁻¹ M = A, kinematics separated from dynamics (4.28)
        elif kind == "M^-1":
            D_all = A_all @ Linv.T  # W = L: A M⁻¹ L = A L⁻ᵀ
        elif kind == "I" and self.actuation is None:
            D_all = A_all @ Minv
        else:
            D_all = (A_all @ Minv) @ self._DW
        r_all = b_all - A_all @ qdd0  # what the levels still need beyond u1 (Theorem 16)

        n_levels = len(levels)
        damping = [0.0] * n_levels
        ranks = [0] * n_levels
        delta = None  # z − z1, the task part of the command in z = W⁻¹ u coordinates
        Z = None  # orthonormal basis of the still-free directions (None = all of R^m)
        free = m
        first = 0  # first level left to the SVD recursion
        if self.fast:
            first, delta, Z, free = self._leading_block(D_all, r_all, bounds, ranks)
        dgesdd = lapack.dgesdd
        for k in range(first, n_levels):
            lo, hi = bounds[k]
            if hi == lo or free == 0:
                continue
            Dk = D_all[lo:hi]
            r = r_all[lo:hi] if delta is None else r_all[lo:hi] - Dk @ delta
            Dp = Dk if Z is None else Dk @ Z  # the level seen inside the null space above
            # the last level needs no null-space basis: economy SVD
            U, s, Vt, info = dgesdd(Dp, compute_uv=1, full_matrices=1 if k + 1 < n_levels else 0)
            if info != 0:
                self._raise_bad_input(M, F, levels, u1)
                raise ControlError(f"levels[{k}]: SVD did not converge (info {info})")
            scale = math.sqrt(float(np.vdot(Dk, Dk)))  # ‖D_k‖_F of the unprojected level
            thr = self.rank_tol * scale
            # s is sorted descending: the common full-rank case needs one comparison
            rank = len(s) if s[-1] > thr else int(np.count_nonzero(s > thr))
            ranks[k] = rank
            if rank == 0:
                continue
            sr = s[:rank]
            eps = self.damping_eps * scale
            smin = float(sr[-1])
            if smin < eps:
                lam2 = eps * eps * (1.0 - (smin / eps) ** 2)
                damping[k] = math.sqrt(lam2)
                sinv = sr / (sr * sr + lam2)
            else:
                sinv = 1.0 / sr
            step = Vt[:rank].T @ (sinv * (r @ U[:, :rank]))  # (D_k Z)⁺ r in free coordinates
            if Z is not None:
                step = Z @ step
            delta = step if delta is None else delta + step
            if k + 1 < n_levels:
                Vnull = Vt[rank:].T
                Z = Vnull if Z is None else Z @ Vnull
                free = Z.shape[1]

        # back from z coordinates: u = u1 + W (z − z1), q̈ = q̈0 + M⁻¹ D W (z − z1)
        if delta is None:
            u = np.zeros(m) if u1 is None else u1.copy()
            qdd = qdd0
        else:
            if kind == "M^-2":
                Wd = M @ delta
                qdd = qdd0 + delta  # M⁻¹ M δ
            elif kind == "M^-1":
                Wd = L @ delta
                qdd = qdd0 + Linv.T @ delta  # M⁻¹ L δ = L⁻ᵀ δ
            else:
                Wd = delta if self._W is None else self._W @ delta
                qdd = qdd0 + Minv @ (Wd if self.actuation is None else self.actuation @ Wd)
            u = Wd if u1 is None else u1 + Wd
        res = A_all @ qdd - b_all
        # one finiteness check of what leaves (q̈ carries u, M and F; res carries A and b);
        # only if it fails are the inputs searched, so that the bad one is named
        if not math.isfinite(float(qdd @ qdd) + float(res @ res) + float(u @ u)):
            self._raise_bad_input(M, F, levels, u1)
            raise ControlError("solver produced a non-finite command from finite inputs (ill-conditioned M?)")
        if limits is not None and not (np.all(u >= limits.u_lo) and np.all(u <= limits.u_hi)
                                       and np.all(qdd >= limits.qdd_lo) and np.all(qdd <= limits.qdd_hi)):
            sol = self._solve_bounded(limits, M, F, L, Linv, Minv, u1, qdd0, D_all, r_all, A_all, b_all, bounds,
                                      yields)
            sol.free_residual = res
            return sol
        return GaussSolution(u, qdd, tuple(damping), tuple(ranks), res, bounds)

    # -- bounds above every level -------------------------------------------------------
    def _maps(self, M, L, Linv, Minv):
        """``W`` (m, m) with ``u = u1 + W δ`` and ``P`` (nv, m) with ``q̈ = q̈0 + P δ``."""
        kind = self.kind
        if kind == "M^-2":
            return M, np.eye(self.nv)
        if kind == "M^-1":
            return L, Linv.T
        if kind == "I" and self.actuation is None:
            return np.eye(self.nv), Minv
        W = self._W
        return W, Minv @ (W if self.actuation is None else self.actuation @ W)

    def _solve_bounded(self, limits, M, F, L, Linv, Minv, u1, qdd0, D_all, r_all, A_all, b_all, bounds,
                       yields=None) -> GaussSolution:
        """The strict-priority solve under the bounds (a hierarchical QP).

        In ``δ = z − z1`` (``u = u1 + W δ``, ``q̈ = q̈0 + P δ``) the bounds are rows ``C δ ≤ d``.
        Each level k, in priority order, is the least-squares problem of the equality path
        — its rows seen in the null space ``Z`` of the levels above, with the same rank
        decision and damping — now subject to ``C δ ≤ d``; a last level minimises ``‖δ‖``
        (the Gauss metric itself). The levels below keep what a level achieved (they move
        only in its null space) and every level keeps the bounds: strict priorities inside
        what the limits allow (Kanoun, Lamiraux & Wieber, "Kinematic control of redundant
        manipulators: generalizing the task-priority framework to inequality task", IEEE
        T-RO 27(4), 2011; Escande, Mansard & Wieber, "Hierarchical quadratic programming",
        IJRR 33(7), 2014). The directions a level leaves free carry a weight ``ε`` relative
        to its own (``NULL_WEIGHT``) so that each QP is strictly convex, as in OpenSoT's
        iHQP; that changes the level's result by O(ε).

        If the acceleration bounds cannot all be met with the torque bounds (a joint
        approaching its limit faster than the motors can brake), they are first relaxed by
        the least squares amount (torque bounds kept) and ``relaxed`` is set.

        ``yields``: a level's last ``yields[k]`` rows are solved as a level of their own right
        after the level's other rows (`solve`); rank and damping are reported per level (the
        ranks of its two parts summed, the larger damping).
        """
        m = self.m
        W, P = self._maps(M, L, Linv, Minv)
        levels = bounds  # the row ranges the residuals are reported for
        owner = list(range(len(bounds)))  # the level each range of the QPs belongs to
        if yields is not None and any(yields):
            bounds, owner = [], []
            for k, ((lo, hi), y) in enumerate(zip(levels, yields)):
                cut = hi - y if 0 < y < hi - lo else hi
                bounds += [(lo, cut)] + ([(cut, hi)] if cut < hi else [])
                owner += [k] * (1 + (cut < hi))
        u1v = np.zeros(m) if u1 is None else u1
        C, d, rows = _bound_rows(W, P, u1v, qdd0, limits)
        c_norms2 = np.einsum("ij,ij->i", C, C)
        relaxed = False
        n_levels = len(bounds)
        damping = [0.0] * len(levels)
        ranks = [0] * len(levels)
        for attempt in (0, 1):
            ranks[:] = [0] * len(levels)  # the second attempt counts again
            delta = np.zeros(m)
            Z = None
            free = m
            feasible = True
            solved = False
            for k in range(n_levels + 1):
                if free == 0:
                    break
                if k < n_levels:
                    lo, hi = bounds[k]
                    if hi == lo:
                        continue
                    Dk = D_all[lo:hi]
                    r = r_all[lo:hi] - Dk @ delta
                    Dp = Dk if Z is None else Dk @ Z
                    U, s, Vt, info = lapack.dgesdd(Dp, compute_uv=1, full_matrices=1)
                    if info != 0:
                        raise ControlError(f"levels[{k}]: SVD did not converge (info {info})")
                    scale = math.sqrt(float(np.vdot(Dk, Dk)))
                    thr = self.rank_tol * scale
                    rank = int(np.count_nonzero(s > thr))
                    ranks[owner[k]] += rank
                    if rank == 0:
                        continue
                    sr = s[:rank]
                    eps = self.damping_eps * scale
                    smin = float(sr[-1])
                    lam2 = 0.0
                    if smin < eps:
                        lam2 = eps * eps * (1.0 - (smin / eps) ** 2)
                        damping[owner[k]] = max(damping[owner[k]], math.sqrt(lam2))
                    V = Vt.T
                    # the QP in unit-metric coordinates w = T⁻¹ y, H⁻¹ = T Tᵀ = V diag(h) Vᵀ:
                    # the level's own directions weighted by σ² + λ², its free ones by NULL_WEIGHT
                    root_h = np.full(V.shape[1], 1.0 / (math.sqrt(NULL_WEIGHT) * scale))
                    root_h[:rank] = 1.0 / np.sqrt(sr * sr + lam2)
                    T = V * root_h
                    w0 = np.zeros(V.shape[1])
                    w0[:rank] = (sr / np.sqrt(sr * sr + lam2)) * (r @ U[:, :rank])  # T⁻¹ of the damped least squares
                    Vnull = V[:, rank:]
                else:  # the last level: the Gauss metric itself, min ‖δ‖ in what is left
                    T = None
                    w0 = -(delta if Z is None else Z.T @ delta)
                    Vnull = None
                Cz = C if Z is None else C @ Z
                dz = d - C @ delta
                if solved:  # the level above met the bounds up to the QP's tolerance: from here on they hold exactly
                    np.maximum(dz, 0.0, out=dz)
                    # a row this level cannot move (numerically zero in its free space) holds
                    # whatever it does: left out, its rounding noise cannot pass for a violation
                    movable = np.einsum("ij,ij->i", Cz, Cz) > (ZERO_ROW * ZERO_ROW) * c_norms2
                    if not movable.all():
                        Cz, dz = Cz[movable], dz[movable]
                w, _, status = solve_qp(Cz if T is None else Cz @ T, w0, dz)
                y = w if T is None else T @ w
                solved = True
                if status == INFEASIBLE:
                    feasible = False
                    break
                if status != OPTIMAL:
                    raise ControlError(f"bounded solve: the active-set QP of level {k} did not converge")
                delta = delta + (y if Z is None else Z @ y)
                if Vnull is not None:
                    Z = Vnull if Z is None else Z @ Vnull
                    free = Z.shape[1]
            if feasible:
                break
            if attempt == 1:
                raise ControlError("bounded solve: the relaxed bounds are still infeasible")
            d = _relax(C, d, rows, m)
            relaxed = True
        # the torque bounds hold up to the QP's tolerance (~1e-12 relative); clip that away so
        # that a command never exceeds them by rounding, and keep q̈ consistent with it
        u = np.clip(u1v + W @ delta, limits.u_lo, limits.u_hi)
        qdd = Minv @ ((u if self.actuation is None else self.actuation @ u) + F)
        res = A_all @ qdd - b_all
        if not math.isfinite(float(qdd @ qdd) + float(res @ res) + float(u @ u)):
            raise ControlError("bounded solve produced a non-finite command")
        slack = C @ delta - d
        tol = 1e-7 * (1.0 + np.abs(d))
        active = tuple(rows[i] for i in np.flatnonzero(np.abs(slack) <= tol))
        return GaussSolution(u, qdd, tuple(damping), tuple(ranks), res, levels, limited=True, active=active, relaxed=relaxed)

    def _leading_block(self, D_all, r_all, bounds, ranks):
        """Fast path: solve the leading levels that fit in R^m with one QR, if none needs damping.

        When the stacked leading rows are jointly full rank, the recursive strict-priority
        solution is the minimum-norm solution of the stacked system (every step lies in the
        row space of the levels and all of them are met). With ``D_leadᵀ = Q R`` (R upper
        triangular, its diagonal blocks R_kk carrying the singular values of each level
        projected into the null space of the levels above) that is ``δ = Q R⁻ᵀ r``. The
        damping rule is checked conservatively, first with ``σ_min(R_kk) ≥ 1/‖R⁻¹‖_F`` against
        ``damping_eps ‖D_lead‖_F ≥ damping_eps ‖D_k‖_F``, then level by level with
        ``σ_min(R_kk) ≥ 1/‖R_kk⁻¹‖_F``; if any level could be near the threshold the SVD
        recursion handles everything instead (same result whenever both apply).

        Returns ``(first, delta, Z, free)``: the first level not handled, the step, the
        null-space basis left (None = everything) and its dimension.
        """
        m = self.m
        n = 0
        lead = 0
        for lo, hi in bounds:
            if hi > m:
                break
            n = hi
            lead += 1
        if n == 0:
            return 0, None, None, m
        qr, tau, _, info = lapack.dgeqrf(D_all[:n].T)
        if info != 0:
            return 0, None, None, m
        more = lead < len(bounds) and bounds[-1][1] > n
        if more and n < m:
            full = np.zeros((m, m), order="F")
            full[:, :n] = qr
            Qfull, _, info = lapack.dorgqr(full, tau)
            Q, Z = Qfull[:, :n], Qfull[:, n:]
        else:
            Q, _, info = lapack.dorgqr(qr, tau)
            Z = None
        R = qr[:n]
        R[self._tril(n)] = 0.0  # drop the Householder vectors below the diagonal (Q is built)
        Rinv, info = lapack.dtrtri(R, lower=0)
        if info != 0:
            return 0, None, None, m  # exactly singular: the SVD path reports the rank drop
        # σ_min(R_kk) ≥ σ_min(R) ≥ 1/‖R⁻¹‖_F and ‖D_k‖_F ≤ ‖D_lead‖_F: if
        # 1/‖R⁻¹‖_F > damping_eps ‖D_lead‖_F no level is near the damping threshold
        Dl = D_all[:n]
        eps2 = self.damping_eps * self.damping_eps
        if float(np.vdot(Rinv, Rinv)) * eps2 * float(np.vdot(Dl, Dl)) >= 1.0:
            # levels of different scale (e.g. N = I puts M⁻¹ in D): the per-level bound
            # σ_min(R_kk) ≥ 1/‖R_kk⁻¹‖_F (R_kk⁻¹ is the diagonal block of R⁻¹) against ‖D_k‖_F
            for lo, hi in bounds[:lead]:
                if hi == lo:
                    continue
                blk = Rinv[lo:hi, lo:hi]
                Dk = D_all[lo:hi]
                if float(np.vdot(blk, blk)) * eps2 * float(np.vdot(Dk, Dk)) >= 1.0:
                    return 0, None, None, m
        delta = Q @ (Rinv.T @ r_all[:n])  # Q R⁻ᵀ r
        for k in range(lead):
            lo, hi = bounds[k]
            ranks[k] = hi - lo
        return lead, delta, Z, m - n

    def _tril(self, n: int):
        """Cached indices of the strict lower triangle of an (n, n) matrix."""
        idx = self._tril_cache.get(n)
        if idx is None:
            idx = self._tril_cache[n] = np.tril_indices(n, -1)
        return idx

    @staticmethod
    def _raise_bad_input(M, F, levels, u1):
        """Raise a ControlError naming the first non-finite input, if there is one."""
        if not np.all(np.isfinite(M)):
            raise ControlError("M (mass matrix) contains NaN or inf; is the robot state (q) finite?")
        if not np.all(np.isfinite(F)):
            raise ControlError("F (= -(C qd + G)) contains NaN or inf; is the robot state (q, qd) finite?")
        if u1 is not None and not np.all(np.isfinite(u1)):
            raise ControlError("u1 (joint-space law) contains NaN or inf")
        for k, level in enumerate(_as_level_list(levels)):
            for i, (A, b) in enumerate(level):
                if not np.all(np.isfinite(A)):
                    raise ControlError(f"levels[{k}][{i}].A contains NaN or inf")
                if not np.all(np.isfinite(b)):
                    raise ControlError(f"levels[{k}][{i}].b contains NaN or inf (a NaN state or target?)")


# weight of a level's free directions in its QP, relative to ‖D_k‖_F²: a level gives up at most
# O(1e-9) of its own objective to spare its free directions (strict priority to that level).
# Each QP's H then spans ~1e9: the QP works in unit-metric coordinates with QR-based steps
# (active_set.py) so that this does not square into its normal equations (1e-6 was tried:
# better conditioned, but level 0 then gave up 3e-5 of its acceleration).
NULL_WEIGHT = 1e-9
ZERO_ROW = 1e-12  # a bound row this small in a level's free space (relative to its norm) is left out of the level's QP


def _bound_rows(W, P, u1, qdd0, limits):
    """The bounds as rows ``C δ ≤ d`` with a (kind, joint, side) label each; infinite ones dropped."""
    blocks, rhs, rows = [], [], []
    for kind, G, base, lo, hi in (("torque", W, u1, limits.u_lo, limits.u_hi),
                                  ("acceleration", P, qdd0, limits.qdd_lo, limits.qdd_hi)):
        up = np.flatnonzero(np.isfinite(hi))
        dn = np.flatnonzero(np.isfinite(lo))
        blocks += [G[up], -G[dn]]
        rhs += [hi[up] - base[up], base[dn] - lo[dn]]
        rows += [(kind, int(i), "upper") for i in up] + [(kind, int(i), "lower") for i in dn]
    return np.concatenate(blocks), np.concatenate(rhs), rows


def _relax(C, d, rows, m):
    """The acceleration rows of ``C δ ≤ d`` relaxed by the least amount that makes them
    compatible with the torque rows: ``min ‖s‖² s.t. C_τ δ ≤ d_τ, C_a δ − s ≤ d_a``."""
    acc = np.array([r[0] == "acceleration" for r in rows])
    na = int(acc.sum())
    Cx = np.zeros((len(rows), m + na))
    Cx[:, :m] = C
    Cx[np.flatnonzero(acc), m + np.arange(na)] = -1.0
    root_h = np.concatenate([np.full(m, 1.0 / np.sqrt(RELAX_WEIGHT)), np.ones(na)])  # H⁻¹ = diag(root_h²)
    w, _, status = solve_qp(Cx * root_h, np.zeros(m + na), d)
    x = root_h * w
    if status != OPTIMAL:
        raise ControlError("bounded solve: the torque bounds alone are infeasible")
    out = d.copy()
    out[acc] += np.maximum(x[m:], 0.0) * (1.0 + 1e-6) + 1e-9 * (1.0 + np.abs(d[acc]))
    return out


RELAX_WEIGHT = 1e-8  # weight of ‖δ‖² in the relaxation: only picks among the least-violation points

_SOLVERS: dict = {}


def gauss_solve(M, F, levels, N="M^-2", u1=None, tau_max=None, actuation=None, **options) -> GaussSolution:
    """Functional face of ``GaussSolver``: solve one tick's prioritized constraints.

    Parameters
    ----------
    M : array_like, shape (nv, nv)
        Joint-space inertia [kg m²].
    F : array_like, shape (nv,)
        ``−(C q̇ + G)`` (4.1) [N m].
    levels : list of list of (A, b)
        Priority levels (index 0 highest), each a list of constraints ``A q̈ = b``.
    N : str or array_like
        Metric: ``"M^-2"``, ``"M^-1"``, ``"I"``, ``"torque"`` or an SPD (m, m) array.
    u1 : array_like, shape (m,), optional
        Joint-space law in the null space (Theorem 16).
    tau_max : array_like, shape (m,), optional
        Torque limits for ``N="torque"``.
    actuation : array_like, shape (nv, m), optional
        Over-actuation map ``D`` (4.18).
    **options
        ``rank_tol``, ``damping_eps`` (see ``GaussSolver``).

    Returns
    -------
    GaussSolution
    """
    M = np.asarray(M, dtype=float)
    F = np.asarray(F, dtype=float)
    if M.ndim != 2:
        raise ControlError(f"M must be a square (nv, nv) array, got shape {M.shape}")
    nv = M.shape[0]
    if u1 is not None:
        u1 = np.asarray(u1, dtype=float)
    levels = [[(np.asarray(A, dtype=float), np.asarray(b, dtype=float)) for A, b in level]
              for level in _as_level_list(levels)]
    # string metrics without extra data are cached: repeated calls skip the setup
    if isinstance(N, str) and tau_max is None and actuation is None and not options:
        solver = _SOLVERS.get((nv, N))
        if solver is None:
            solver = _SOLVERS[(nv, N)] = GaussSolver(nv, N)
    else:
        solver = GaussSolver(nv, N, tau_max=tau_max, actuation=actuation, **options)
    return solver.solve(M, F, levels, u1)
