"""The compiled Gauss solver (runtime/control/core/gauss.cpp, active_set.cpp) against its
Python reference (runtime/control/gauss.py, active_set.py) on random Panda states.

Properties (each could fail):
- u and q̈ equal the reference's to 1e-10 of their scale, with the same ranks, damping,
  `limited`, `relaxed` and `active`, for every metric ("M^-2", "M^-1", "I", "torque", an SPD
  array), 1-4 levels of frame rows, joint rows and both mixed in one level, a rank-deficient
  level, a near-singular level that is damped, a level fully determined by the levels
  above, an empty level; with the QR fast path and without; with u1 and without; with and
  without bounds that bind (torque and acceleration, and the relaxation when the torques
  cannot meet the acceleration bounds); over-actuated (an (nv, m) map D) too;
- where the reference itself is not reproducible to 1e-10 — its answer moves by more when
  M changes by about one rounding error (bounded solves with many active bounds, where
  each level's QP weighs its free directions by NULL_WEIGHT = 1e-9; bounded solves whose
  QP meets a bound row that is numerically zero in the level's free space) — the compiled
  answer is held to 20x that measured spread and its active set to one the reference gives
  under such perturbations; each test counts these cases and bounds their share;
- a bound that does not bind returns the equality solution bit for bit;
- the compiled active-set QP equals active_set.solve_qp (status, active rows, y);
- bad inputs raise ControlError with the reference's message (and the reference's one
  silent non-finite command is mirrored, not hidden).
"""
from __future__ import annotations

import types

import numpy as np
import pytest

from motorik.robots import load_robot
from motorik.runtime.control import _core
from motorik.runtime.control.active_set import solve_qp
from motorik.runtime.control.errors import ControlError
from motorik.runtime.control.gauss import GaussSolver

TOL = 1e-10
NV = 7
# the reference's active-set QP can call a feasible level infeasible (its dependence test in
# the H⁻¹ metric, whose eigenvalues span ~1e9 with NULL_WEIGHT); rounding decides when
FALSE_INFEASIBLE = "bounded solve: the relaxed bounds are still infeasible"


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda").model


def spd(n, seed):
    A = np.random.default_rng(seed).normal(size=(n, n))
    return A @ A.T + n * np.eye(n)


METRICS = {"M^-2": "M^-2", "M^-1": "M^-1", "I": "I", "torque": "torque", "array": spd(NV, 4)}


def random_state(model, rng):
    """M, F and the Jacobians of the hand (6, nv) and of link 4's origin (3, nv) at a random state inside the limits."""
    q = model.q_lower + (model.q_upper - model.q_lower) * rng.uniform(0.05, 0.95, model.nv)
    qd = rng.uniform(-1.0, 1.0, model.nv)
    model.compute(q, qd)
    return model.M.copy(), -model.h.copy(), model.jacobian("panda_hand").copy(), model.jacobian("panda_link4")[:3].copy()


def level_sets(rng, Jh, J4):
    """name -> levels (index 0 highest), each level a list of (A, b)."""
    E = np.eye(NV)
    b = lambda k: rng.normal(scale=5.0, size=k)  # noqa: E731  [rad/s², m/s²]
    a = Jh[0]
    near = np.vstack((a, a + 1e-5 * np.linalg.norm(a) * rng.normal(size=NV)))  # σ_min ~ 1e-5 ‖A‖ < damping_eps ‖A‖
    return {
        "frame": [[(Jh[:3], b(3))]],
        "frame2": [[(Jh[:3], b(3))], [(Jh[3:], b(3))]],
        "frame2+joints": [[(Jh[:3], b(3))], [(Jh[3:], b(3))], [(E, b(NV))]],
        "joints": [[(E[[0, 3]], b(2))], [(E[[1, 2, 5]], b(3))]],
        "mixed": [[(Jh[:3], b(3)), (E[[6]], b(1))], [(J4, b(3)), (E[[0]], b(1))], [(E, b(NV))]],
        "rank_deficient": [[(np.vstack((Jh[:2], Jh[0] + Jh[1])), b(3))], [(Jh[3:], b(3))], [(E, b(NV))]],
        "damped": [[(near, np.array([1.0, 2.0]))], [(E, b(NV))]],
        "determined": [[(Jh[:3], b(3))], [(Jh[3:], b(3))], [(2.0 * Jh[[0, 4]], b(2))], [(E, b(NV))]],
        "empty_level": [[(Jh[:3], b(3))], [], [(E[[2, 3]], b(2))]],
        "single_pair": [(Jh[:3], b(3)), [(E, b(NV))]],  # a level given as (A, b) without its list
    }


def _rel(x, ref):
    return float(np.abs(x - ref).max() / max(np.abs(ref).max(), 1e-300))


def _perturbed(M, seed):
    """M with each entry changed by about one rounding error (symmetric)."""
    E = np.random.default_rng(seed).normal(size=M.shape)
    return M * (1.0 + 1.1e-16 * (E + E.T))


class Tally:
    """How many cases met 1e-10 outright, and how many needed the reference's own spread."""

    def __init__(self):
        self.strict = self.spread = self.errors = self.flips = 0
        self.worst = self.worst_spread = 0.0

    def __repr__(self):
        return (f"{self.strict} cases within {TOL:g} (worst {self.worst:.1e}), {self.spread} within 20x the "
                f"reference's own spread (worst spread {self.worst_spread:.1e}), {self.errors} the same ControlError, "
                f"{self.flips} false infeasibility in one of the two")


def _outcome(solver, *args, **kwargs):
    try:
        return solver.solve(*args, **kwargs)
    except ControlError as exc:
        return str(exc)


def check(ref, core, tally, M, F, levels, u1=None, bounds=None, seed=0):
    """One case: the compiled solve against the reference (see the module docstring).

    An outcome is a solution or a ControlError's message. Equal messages, or u and q̈
    within 1e-10 with the same discrete outcome, pass outright; otherwise the reference is
    solved again with M changed by about one rounding error, and the compiled outcome must
    be among the reference's (solution or error, active set) with u and q̈ within 20x the
    spread of the reference's solutions."""
    a = _outcome(ref, M, F, levels, u1, bounds=bounds)
    b = _outcome(core, M, F, levels, u1, bounds=bounds)
    if isinstance(a, str) and a == b:
        tally.errors += 1
        return a, b
    if not isinstance(a, str) and not isinstance(b, str):
        du, dq = _rel(b.u, a.u), _rel(b.qdd, a.qdd)
        assert b.rank == a.rank
        np.testing.assert_allclose(b.damping, a.damping, rtol=1e-9, atol=0.0)
        assert b.limited == a.limited and b.relaxed == a.relaxed
        if du <= TOL and dq <= TOL and b.active == a.active:
            tally.strict += 1
            tally.worst = max(tally.worst, du, dq)
            for r_ref, r_got, level in zip(a.residual, b.residual, levels):  # ‖A_k q̈ − b_k‖ to the accuracy of q̈
                level = [level] if isinstance(level, tuple) else level
                scale = sum(np.abs(A).max() * np.abs(a.qdd).max() + np.abs(bk).max() for A, bk in level) if level else 0.0
                assert abs(r_got - r_ref) <= 10 * TOL * (scale + 1e-300)
            return a, b
    outcomes = [a] + [_outcome(ref, _perturbed(M, seed + k), F, levels, u1, bounds=bounds) for k in range(6)]
    if isinstance(b, str):  # an error the reference gives too, or the false infeasibility
        assert b in outcomes or b == FALSE_INFEASIBLE, f"compiled: {b!r}; reference: {outcomes}"
        tally.flips += b not in outcomes
    elif all(isinstance(o, str) for o in outcomes):  # the reference trips where the compiled solver does not
        assert set(outcomes) == {FALSE_INFEASIBLE}, f"compiled solved; reference: {outcomes}"
        tally.flips += 1
    else:
        sols = [o for o in outcomes if not isinstance(o, str)]
        base = sols[0]
        su = max([_rel(o.u, base.u) for o in sols[1:]] + [0.0])
        sq = max([_rel(o.qdd, base.qdd) for o in sols[1:]] + [0.0])
        du, dq = _rel(b.u, base.u), _rel(b.qdd, base.qdd)
        assert du <= max(TOL, 20 * su) and dq <= max(TOL, 20 * sq), \
            f"u differs by {du:.2e} (reference spread {su:.1e}), qdd by {dq:.2e} (spread {sq:.1e})"
        assert b.rank == base.rank
        if b.active not in [o.active for o in sols]:  # then only in bounds that hold to 1e-5 in both
            for kind, j, side in set(b.active) ^ set(base.active):
                x, lo, hi = (b.u, bounds.u_lo, bounds.u_hi) if kind == "torque" else (b.qdd, bounds.qdd_lo, bounds.qdd_hi)
                bound = hi[j] if side == "upper" else lo[j]
                assert abs(x[j] - bound) <= 1e-5 * (1.0 + abs(bound)), (kind, j, side, x[j], bound)
        tally.worst_spread = max(tally.worst_spread, su, sq)
    tally.spread += 1
    return a, b


def _near_singular_level(ref, M, F, a, rng):
    """Two almost parallel rows: the largest offset (relative to ‖a‖) at which the reference
    damps this level, so that σ_min stays well above rounding."""
    noise = rng.normal(size=NV)
    for eps in (3e-4, 1e-4, 3e-5, 1e-5, 3e-6):
        A = np.vstack((a, a + eps * np.linalg.norm(a) * noise))
        if ref.solve(M, F, [[(A, np.array([1.0, 2.0]))]]).damping[0] > 0.0:
            return A
    raise AssertionError("no offset down to 3e-6 makes the level near-singular")


@pytest.mark.parametrize("metric", list(METRICS))
def test_equality_solve_equals_the_reference(panda, metric):
    rng = np.random.default_rng(11)
    pairs = []
    for fast in (True, False):
        ref = GaussSolver(NV, METRICS[metric], tau_max=panda.tau_max, fast=fast)
        pairs.append((ref, _core.GaussSolver(ref)))
    tally = Tally()
    seen_damped = seen_blocked = seen_deficient = False
    for s in range(4):
        M, F, Jh, J4 = random_state(panda, rng)
        sets = level_sets(rng, Jh, J4)
        sets["damped"][0] = [(_near_singular_level(pairs[0][0], M, F, Jh[0], rng), np.array([1.0, 2.0]))]
        for name, levels in sets.items():
            for ref, core in pairs:
                for u1 in (None, rng.normal(scale=5.0, size=NV)):
                    _, b = check(ref, core, tally, M, F, levels, u1, seed=s)
                    assert not b.limited and b.active == () and not b.relaxed
                    seen_damped |= name == "damped" and b.damping[0] > 0.0
                    seen_blocked |= name == "determined" and b.rank[2] == 0
                    seen_deficient |= name == "rank_deficient" and b.rank[0] == 2
    assert seen_damped and seen_blocked and seen_deficient  # the cases are what their names say
    assert tally.spread == 0, tally  # without bounds the reference is reproducible: 1e-10 everywhere
    print(f"\n{metric}: {tally}")


@pytest.mark.parametrize("metric", ["I", "torque", "array"])
def test_over_actuated_equals_the_reference(panda, metric):
    """D (nv, m) with m = 10 actuators; the metric in actuator space; bounds on the 10 commands."""
    rng = np.random.default_rng(21)
    m = 10
    D = rng.normal(size=(NV, m))
    tau = rng.uniform(20.0, 90.0, m)  # [N m]
    N = {"I": "I", "torque": "torque", "array": spd(m, 5)}[metric]
    ref = GaussSolver(NV, N, tau_max=tau, actuation=D)
    core = _core.GaussSolver(ref)
    raw = _core.GaussSolver(NV, metric, W=ref._W if metric != "I" else None, actuation=D)
    assert core.m == raw.m == m
    free_tally, damped_tally, bound_tally = Tally(), Tally(), Tally()
    for s in range(5):
        M, F, Jh, J4 = random_state(panda, rng)
        sets = level_sets(rng, Jh, J4)
        sets["damped"][0] = [(_near_singular_level(ref, M, F, Jh[0], rng), np.array([1.0, 2.0]))]
        for name in ("frame", "frame2+joints", "mixed", "damped", "determined"):
            levels = sets[name]
            u1 = rng.normal(scale=3.0, size=m)
            # the damped level (σ_min ~ 1e-5 of the level in actuator space) is the one equality
            # case where the reference itself moves by more than 1e-10 under rounding
            tally = damped_tally if name == "damped" else free_tally
            a, _ = check(ref, core, tally, M, F, levels, u1, seed=s)
            check(ref, raw, tally, M, F, levels, u1, seed=s)
            # one torque and one acceleration bound inside the free solution
            lim = types.SimpleNamespace(qdd_lo=np.full(NV, -np.inf), qdd_hi=np.full(NV, np.inf),
                                        u_lo=-np.full(m, 1e3), u_hi=np.full(m, 1e3))
            i, j = rng.integers(NV), rng.integers(m)
            lim.qdd_hi[i] = a.qdd[i] - 0.2 * abs(a.qdd[i]) - 0.5
            lim.u_lo[j] = min(a.u[j] + 0.2 * abs(a.u[j]) + 0.1, 900.0)  # below u_hi
            _, b = check(ref, core, bound_tally, M, F, levels, u1, bounds=lim, seed=s)
            assert b.limited
    assert free_tally.spread == 0 and damped_tally.strict >= 5, (free_tally, damped_tally)
    # bounded: the last level's QP meets bound rows that are numerically zero in D's null
    # space; the reference's u then depends on rounding (its q̈ does not)
    assert bound_tally.strict >= 10, bound_tally
    print(f"\n{metric}: equality {free_tally}; damped {damped_tally}; bounded {bound_tally}")


def _bounded_problem(model, rng, u1_scale):
    """The hand's position and orientation (3 + 3 rows) over a joint posture (7 rows), u1 ~ the gravity torque."""
    q = model.q_rest + rng.uniform(-0.5, 0.5, NV)
    qd = rng.uniform(-1, 1, NV)
    model.compute(q, qd)
    J = model.jacobian("panda_hand")
    levels = [[(J[:3].copy(), rng.standard_normal(3) * 20)], [(J[3:].copy(), rng.standard_normal(3) * 20)],
              [(np.eye(NV), rng.standard_normal(NV) * 20)]]
    return model.M.copy(), -model.h.copy(), levels, u1_scale * model.g.copy()


def _limits(model, free, rng, torque_inside):
    """Torque bounds ±tau_max, one acceleration upper bound inside the free solution, and
    optionally one torque lower bound inside it."""
    lim = types.SimpleNamespace(qdd_lo=np.full(NV, -np.inf), qdd_hi=np.full(NV, np.inf),
                                u_lo=-model.tau_max.copy(), u_hi=model.tau_max.copy())
    i, j = rng.integers(NV, size=2)
    lim.qdd_hi[i] = free.qdd[i] - 0.5 * abs(free.qdd[i]) - 1.0
    if torque_inside:
        lim.u_lo[j] = min(max(free.u[j] + 0.3 * abs(free.u[j]) + 0.1, -model.tau_max[j]), 0.9 * model.tau_max[j])
    return lim


@pytest.mark.parametrize("metric", list(METRICS))
def test_bounded_solve_equals_the_reference(panda, metric):
    ref = GaussSolver(NV, METRICS[metric], tau_max=panda.tau_max)
    core = _core.GaussSolver(ref)
    rng = np.random.default_rng(31)
    kinds = set()
    tally = Tally()
    for s in range(12):
        M, F, levels, u1 = _bounded_problem(panda, rng, 0.05 if s % 2 else 1.0)
        for n in (1, 2, 3):
            free = ref.solve(M, F, levels[:n], u1)
            lim = _limits(panda, free, rng, torque_inside=s % 3 == 0)
            _, b = check(ref, core, tally, M, F, levels[:n], u1, bounds=lim, seed=100 * s + n)
            if not isinstance(b, str):  # (the reference's false infeasibility, mirrored, is counted)
                assert b.limited
                kinds |= {k for k, _, _ in b.active}
    assert kinds == {"torque", "acceleration"}
    assert tally.strict >= 20 and tally.errors + tally.flips <= 2, tally  # more than half of the 36 cases at 1e-10 outright
    print(f"\n{metric}: {tally}")


def test_many_active_bounds_are_where_the_reference_is_not_reproducible(panda):
    """With u1 = the gravity torque and a torque bound inside the free solution, five or
    more bounds bind; there the reference's own answer moves by more than 1e-10 under
    one-rounding-error changes of M (shown here), and the compiled one stays within 20x."""
    rng = np.random.default_rng(1)
    tally = Tally()
    for metric in ("M^-2", "M^-1", "I", "torque"):
        ref = GaussSolver(NV, metric, tau_max=panda.tau_max)
        core = _core.GaussSolver(ref)
        for s in range(8):
            M, F, levels, u1 = _bounded_problem(panda, rng, 1.0)
            levels = [levels[0], levels[2]]
            lim = _limits(panda, ref.solve(M, F, levels, u1), rng, torque_inside=True)
            check(ref, core, tally, M, F, levels, u1, bounds=lim, seed=s)
    print(f"\n{tally}")
    assert tally.spread >= 3 and tally.worst_spread > TOL, tally  # the finding itself


@pytest.mark.parametrize("metric", ["M^-2", "M^-1", "I", "torque"])
def test_relaxation_equals_the_reference(panda, metric):
    """Acceleration bounds the torques cannot meet: relaxed by least squares, torque bounds kept."""
    ref = GaussSolver(NV, metric, tau_max=panda.tau_max)
    core = _core.GaussSolver(ref)
    rng = np.random.default_rng(5)
    tally = Tally()
    for s in range(4):
        M, F, levels, u1 = _bounded_problem(panda, rng, 0.05)
        for n in (1, 2):
            lim = types.SimpleNamespace(qdd_lo=np.full(NV, -np.inf), qdd_hi=np.full(NV, np.inf),
                                        u_lo=-panda.tau_max.copy(), u_hi=panda.tau_max.copy())
            lim.qdd_hi[1 + s] = -1e4  # far more braking than the joint's torque can give
            _, b = check(ref, core, tally, M, F, levels[:n], u1, bounds=lim, seed=s)
            if not isinstance(b, str):
                assert b.relaxed and np.all(np.abs(b.u) <= panda.tau_max)
    assert tally.flips <= 1, tally
    print(f"\n{metric}: {tally}")


def test_bounds_that_do_not_bind_leave_the_equality_solution_bit_for_bit(panda):
    rng = np.random.default_rng(3)
    core = _core.GaussSolver(GaussSolver(NV, "M^-1"))
    open_bounds = types.SimpleNamespace(qdd_lo=np.full(NV, -np.inf), qdd_hi=np.full(NV, np.inf),
                                        u_lo=-np.full(NV, 1e9), u_hi=np.full(NV, 1e9))
    for _ in range(5):
        M, F, levels, u1 = _bounded_problem(panda, rng, 1.0)
        free = core.solve(M, F, levels, u1)
        sol = core.solve(M, F, levels, u1, bounds=open_bounds)
        assert not sol.limited and sol.active == () and not sol.relaxed
        assert np.array_equal(sol.u, free.u) and np.array_equal(sol.qdd, free.qdd)


def test_compiled_qp_equals_the_reference_qp():
    rng = np.random.default_rng(0)
    statuses = set()
    for _ in range(300):
        p, n = int(rng.integers(2, 8)), int(rng.integers(1, 20))
        A = rng.standard_normal((p, p))
        Hinv = np.linalg.inv(A @ A.T + 0.1 * np.eye(p))
        y0 = rng.standard_normal(p) * 3
        C = rng.standard_normal((n, p))
        d = rng.standard_normal(n) + 1.0
        y_ref, act_ref, st_ref = solve_qp(Hinv, y0, C, d)
        y, act, st = _core.solve_qp(Hinv, y0, C, d)
        assert st == st_ref and act == act_ref
        np.testing.assert_allclose(y, y_ref, rtol=0, atol=1e-9 * (1 + np.abs(y_ref).max()))
        statuses.add(st)
    assert statuses == {0, 1}  # optimal and infeasible problems both met


def _messages(ref, core, *args, **kwargs):
    out = []
    for solver in (ref, core):
        with pytest.raises(ControlError) as info:
            solver.solve(*args, **kwargs)
        out.append(str(info.value))
    return out


@pytest.mark.filterwarnings("ignore:invalid value encountered in subtract:RuntimeWarning")  # the reference on NaN inputs
def test_bad_inputs_give_the_references_messages(panda):
    rng = np.random.default_rng(9)
    M, F, Jh, J4 = random_state(panda, rng)
    ref = GaussSolver(NV, "M^-2", tau_max=panda.tau_max)
    core = _core.GaussSolver(ref)
    good = [[(Jh[:3], np.ones(3))], [(Jh[3:], np.ones(3)), (np.eye(NV)[:2], np.ones(2))]]
    nan = lambda x, idx, v=np.nan: (lambda y: (y.__setitem__(idx, v), y)[1])(x.copy())  # noqa: E731
    cases = [
        (M[:6, :6], F, good, None),
        (M, F[:, None], good, None),
        (M, F, good, np.zeros(6)),
        (M, F, [[(Jh[:3, :6], np.ones(3))]], None),
        (M, F, [[(Jh[:3], np.ones(3))], [(Jh[3:], np.ones(2))]], None),
        (nan(M, (2, 1)), F, good, None),                 # NaN in M's lower triangle: Cholesky
        (M, nan(F, 3), good, None),
        (M, F, good, np.full(NV, np.nan)),
        (M, F, [good[0], [(Jh[3:], np.ones(3)), (np.eye(NV)[:2], np.array([1.0, np.nan]))]], None),
        (M, F, [good[0], [(nan(Jh[3:], (1, 1), np.inf), np.ones(3)), (np.eye(NV)[:2], np.ones(2))]], None),
        (-M, F, good, None),
    ]
    Mbad = M.copy()
    Mbad[2, 2] = -1.0
    cases.append((Mbad, F, good, None))
    for M_, F_, levels, u1 in cases:
        a, b = _messages(ref, core, M_, F_, levels, u1)
        assert a == b
        # a failed solve leaves nothing behind: the next good one is the reference's
        check(ref, core, Tally(), M, F, good)
    # the reference's one silent case (reported): under M^-2 an inf in M's upper triangle
    # reaches u = M δ but neither the Cholesky (lower triangle) nor the check of q̈ and the
    # residual; the compiled solver mirrors it
    upper_inf = M.copy()
    upper_inf[0, 5] = np.inf
    a, b = ref.solve(upper_inf, F, good), core.solve(upper_inf, F, good)
    assert not np.all(np.isfinite(a.u)) and np.array_equal(np.isfinite(a.u), np.isfinite(b.u))
    assert "leading minor 3 of 7" in _messages(ref, core, Mbad, F, good)[1]
    assert "levels[1][1].b contains NaN" in _messages(ref, core, *cases[8][:3])[1]
    # bounds: NaN (dropped from the rows, then poisons the clip) and torque bounds that cannot hold
    nan_bounds = types.SimpleNamespace(qdd_lo=np.full(NV, -np.inf), qdd_hi=np.full(NV, np.inf),
                                       u_lo=-np.full(NV, 1e9), u_hi=np.full(NV, 1e9))
    nan_bounds.u_hi[0] = np.nan
    crossed = types.SimpleNamespace(qdd_lo=np.full(NV, -np.inf), qdd_hi=np.full(NV, np.inf),
                                    u_lo=-np.full(NV, 1e9), u_hi=np.full(NV, 1e9))
    crossed.u_lo[0], crossed.u_hi[0] = 5.0, 4.0
    for lim, text in ((nan_bounds, "bounded solve produced a non-finite command"),
                      (crossed, "bounded solve: the torque bounds alone are infeasible")):
        a, b = _messages(ref, core, M, F, good, bounds=lim)
        assert a == b == text
    with pytest.raises(ControlError, match=r"bounds\.u_lo must have shape \(7,\), got \(6,\)"):
        core.solve(M, F, good, bounds=types.SimpleNamespace(qdd_lo=crossed.qdd_lo, qdd_hi=crossed.qdd_hi,
                                                            u_lo=np.zeros(6), u_hi=crossed.u_hi))
    with pytest.raises(ControlError, match=r"levels\[0\]\[0\]: expected a pair \(A, b\), got ndarray"):
        core.solve(M, F, [[Jh]])


def test_construction_errors_are_control_errors():
    with pytest.raises(ControlError, match="metric 'M\\^-3' unknown"):
        _core.GaussSolver(NV, "M^-3")
    with pytest.raises(ControlError, match="nv must be a positive integer, got 0"):
        _core.GaussSolver(0, "I")
    D = np.hstack((np.eye(NV), np.ones((NV, 2))))
    with pytest.raises(ControlError, match="'M\\^-2' is a joint-space metric"):
        _core.GaussSolver(NV, "M^-2", actuation=D)
    with pytest.raises(ControlError, match=r"full row rank 7"):
        _core.GaussSolver(NV, "I", actuation=np.ones((NV, 9)))
    with pytest.raises(ControlError, match=r"metric 'torque' needs its factor W"):
        _core.GaussSolver(NV, "torque")
    with pytest.raises(ControlError, match=r"expected a motorik.runtime.control.gauss.GaussSolver, got dict"):
        _core.GaussSolver({})
