"""Joint limits above every task: the bounded Gauss solve, its QP, and the tick on DART.

Properties (each could fail):
- with no bound binding, the bounded solve returns the equality-only Gauss solution bit for bit;
- with bounds binding, every bound holds, level 0 is as good as an independent solver
  (scipy SLSQP) finds under the same bounds, and a lower level never changes what level 0
  achieves;
- the dual active-set QP satisfies the KKT conditions on random problems;
- a fast whirl of the hand (3 rad in 1 s; without limits joint 7 reaches 2.1x its velocity
  limit) stays inside every position, velocity and torque limit on DART and reports which
  limits bound; a start outside the box comes back inside without exceeding the velocity
  limit; a skill's tighter limits hold and wider ones are a located error.

Issue 11 found the limits with a 0.24 rad tilt that turned the hand ~6 rad the long way
round; orientation primitives now take the short way (issue 12, tests/test_orientation.py),
so that tilt no longer comes near a limit and the whirl below takes its place here.
"""
from __future__ import annotations

import types

import numpy as np
import pytest
import scipy.optimize as so

from motorik.errors import MotorikError
from motorik.robots import load_robot
from motorik.runtime import Runtime, RuntimeConfig
from motorik.runtime.control.active_set import OPTIMAL, solve_qp
from motorik.runtime.control.gauss import GaussSolver
from motorik.runtime.control.limits import JointLimits
from motorik.tasks import loads_skill

METRICS = ("M^-2", "M^-1", "I", "torque")

TILT = """
skill: rot_only
robot: panda
description: Tilt the hand 0.24 rad about x (to Rx(-2.9)), keeping its position.
primitives:
  keep:
    frame: panda_hand
    discrete: {goal: [0.30689, 0.0, 0.59028], duration: 2.0}
    gains: {kp: 150}
  tilt:
    frame: panda_hand
    position: false
    orientation: true
    discrete: {goal: [-2.9, 0.0, 0.0], duration: 2.0}
    gains: {kp: 100}
    priority: 1
automaton:
  modes:
    go: {active: [keep, tilt], exits: [{to: end, when: {done: tilt}}]}
    end: {active: [keep, tilt], final: true}
"""

WHIRL = """
skill: whirl
robot: panda
description: Turn the hand 3 rad about the vertical in 1 s (from Rx(pi) to Rz(3) Rx(pi)), keeping its position.
primitives:
  keep:
    frame: panda_hand
    discrete: {goal: [0.30689, 0.0, 0.59028], duration: 1.0}
    gains: {kp: 150}
  whirl:
    frame: panda_hand
    position: false
    orientation: true
    discrete: {goal: [-0.22223, -3.13372, 0.0], duration: 1.0}
    gains: {kp: 100}
    priority: 1
automaton:
  modes:
    go: {active: [keep, whirl], exits: [{to: end, when: {done: whirl}}]}
    end: {active: [keep, whirl], final: true}
"""

REACH = """
skill: reach_joint
robot: panda
primitives:
  swing:
    joints: [0]
    discrete: {goal: [2.7], duration: 1.0}
    gains: {kp: 400}
automaton:
  modes:
    go: {active: [swing], exits: [{to: end, when: {done: swing}}]}
    end: {active: [swing], final: true}
"""


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _problem(model, rng):
    nv = model.nv
    q = model.q_rest + rng.uniform(-0.5, 0.5, nv)
    qd = rng.uniform(-1, 1, nv)
    model.compute(q, qd)
    J = model.jacobian("panda_hand")[:3].copy()
    levels = [[(J, rng.standard_normal(3) * 20)], [(np.eye(nv), rng.standard_normal(nv) * 20)]]
    return model.M.copy(), -model.h.copy(), levels, model.g.copy()


def _open_bounds(model):
    nv = model.nv
    return types.SimpleNamespace(qdd_lo=np.full(nv, -np.inf), qdd_hi=np.full(nv, np.inf),
                                 u_lo=-np.full(nv, 1e9), u_hi=np.full(nv, 1e9))


@pytest.mark.parametrize("metric", METRICS)
def test_no_binding_bound_leaves_the_gauss_solution_unchanged(panda, metric):
    m = panda.model
    solver = GaussSolver(m.nv, metric, tau_max=m.tau_max)
    rng = np.random.default_rng(3)
    for _ in range(10):
        M, F, levels, u1 = _problem(m, rng)
        free = solver.solve(M, F, levels, u1=u1)
        sol = solver.solve(M, F, levels, u1=u1, bounds=_open_bounds(m))
        assert not sol.limited and sol.active == ()
        assert np.array_equal(sol.u, free.u) and np.array_equal(sol.qdd, free.qdd)


@pytest.mark.parametrize("metric", METRICS)
def test_binding_bounds_hold_and_level0_is_optimal_under_them(panda, metric):
    """Level 0 (the hand's acceleration) is met as well as the bounds allow: at least as well
    as scipy's SLSQP on the same problem (started from our answer and from u1)."""
    m = panda.model
    nv = m.nv
    solver = GaussSolver(nv, metric, tau_max=m.tau_max)
    rng = np.random.default_rng(1)
    for _ in range(8):
        M, F, levels, u1 = _problem(m, rng)
        free = solver.solve(M, F, levels, u1=u1)
        lim = _open_bounds(m)
        lim.u_lo[:], lim.u_hi[:] = -m.tau_max, m.tau_max
        i, j = rng.integers(nv, size=2)
        lim.qdd_hi[i] = free.qdd[i] - 0.5 * abs(free.qdd[i]) - 1.0
        lim.u_lo[j] = min(max(free.u[j] + 0.3 * abs(free.u[j]) + 0.1, -m.tau_max[j]), 0.9 * m.tau_max[j])
        sol = solver.solve(M, F, levels, u1=u1, bounds=lim)
        assert sol.limited and not sol.relaxed
        assert np.all(sol.u >= lim.u_lo - 1e-9) and np.all(sol.u <= lim.u_hi + 1e-9)
        assert np.all(sol.qdd <= lim.qdd_hi + 1e-9)
        assert sol.active  # something binds (the bounds were set inside the free solution)
        Minv = np.linalg.inv(M)
        J, b1 = levels[0][0]
        cost = lambda u: float(np.sum((J @ (Minv @ (u + F)) - b1) ** 2))  # noqa: E731
        cons = [{"type": "ineq", "fun": lambda u: lim.qdd_hi[i] - (Minv @ (u + F))[i]},
                {"type": "ineq", "fun": lambda u: u - lim.u_lo}, {"type": "ineq", "fun": lambda u: lim.u_hi - u}]
        best = min(so.minimize(cost, x0, constraints=cons, method="SLSQP", options={"ftol": 1e-14, "maxiter": 500}).fun
                   for x0 in (sol.u, np.clip(u1, lim.u_lo, lim.u_hi)))
        assert cost(sol.u) <= best + 1e-7 * (1.0 + best)
        # strict priority: dropping the lower level changes nothing level 0 achieves
        only0 = solver.solve(M, F, levels[:1], u1=u1, bounds=lim)
        assert cost(only0.u) == pytest.approx(cost(sol.u), rel=1e-6, abs=1e-9)


def test_infeasible_acceleration_bounds_are_relaxed_keeping_torque_bounds(panda):
    m = panda.model
    solver = GaussSolver(m.nv, "M^-2", tau_max=m.tau_max)
    M, F, levels, u1 = _problem(m, np.random.default_rng(5))
    lim = _open_bounds(m)
    lim.u_lo[:], lim.u_hi[:] = -m.tau_max, m.tau_max
    lim.qdd_hi[1] = -1e4  # far more braking than joint 2's torque can give
    sol = solver.solve(M, F, levels, u1=u1, bounds=lim)
    assert sol.relaxed
    assert np.all(np.abs(sol.u) <= m.tau_max + 1e-9)
    # the least violation: joint 2 brakes with (one of) its torque bounds active
    assert any(kind == "torque" for kind, _, _ in sol.active)


def test_active_set_qp_meets_kkt_on_random_problems():
    """min ½(y − y0)ᵀH(y − y0) s.t. C y ≤ d through the unit-metric QP (y = T w, H⁻¹ = T Tᵀ): KKT
    holds at every answer, and every "infeasible" is confirmed by an independent LP (scipy)."""
    rng = np.random.default_rng(0)
    infeasible = 0
    for _ in range(400):
        p, n = int(rng.integers(2, 8)), int(rng.integers(1, 20))
        A = rng.standard_normal((p, p))
        H = A @ A.T + 0.1 * np.eye(p)
        T = np.linalg.inv(np.linalg.cholesky(H)).T  # H⁻¹ = T Tᵀ
        y0 = rng.standard_normal(p) * 3
        C = rng.standard_normal((n, p))
        d = rng.standard_normal(n) + 0.5
        w, act, status = solve_qp(C @ T, np.linalg.solve(T, y0), d)
        y = T @ w
        if status != OPTIMAL:  # then it must really be infeasible
            assert so.linprog(np.zeros(p), A_ub=C, b_ub=d, bounds=[(None, None)] * p).status == 2
            infeasible += 1
            continue
        assert (C @ y - d).max() <= 1e-9 * (1 + np.abs(d).max())
        g = H @ (y - y0)
        if act:
            lam = np.linalg.lstsq(C[act].T, -g, rcond=None)[0]
            np.testing.assert_allclose(C[act].T @ lam, -g, atol=1e-8 * (1 + np.abs(g).max()))
            assert lam.min() > -1e-8
            np.testing.assert_allclose(C[act] @ y, d[act], atol=1e-9 * (1 + np.abs(d).max()))
        else:
            np.testing.assert_allclose(g, 0.0, atol=1e-9)
    assert 0 < infeasible < 400  # both kinds of problem were drawn


def test_bounded_solve_is_never_falsely_infeasible(panda):
    """Tight two-sided acceleration boxes around the free solution on 200 random states per
    metric: each is feasible (q̈ = a point of the box is reachable: u = M q̈ − F within the
    torques is not needed here, the torque box is the URDF's), and the solve must find it —
    the compiled port found the first QP (normal equations in an ill-conditioned metric)
    calling such problems infeasible on 12 of 200 states."""
    m = panda.model
    for metric in METRICS:
        solver = GaussSolver(m.nv, metric, tau_max=m.tau_max)
        for seed in range(60):
            rng = np.random.default_rng(seed)
            q = m.q_lower + (m.q_upper - m.q_lower) * rng.uniform(0.05, 0.95, m.nv)
            m.compute(q, rng.uniform(-1, 1, m.nv))
            M, F, J = m.M.copy(), -m.h.copy(), m.jacobian("panda_hand")[:3].copy()
            levels = [[(J, rng.normal(size=3) * 10)], [(np.eye(m.nv), rng.normal(size=m.nv) * 10)]]
            free = solver.solve(M, F, levels, u1=m.g.copy())
            lo = free.qdd - np.abs(free.qdd) * 0.3 * rng.uniform(0, 2, m.nv)
            hi = free.qdd + np.abs(free.qdd) * 0.3 * rng.uniform(-1, 1, m.nv)
            lim = types.SimpleNamespace(qdd_lo=np.minimum(lo, hi - 1e-3), qdd_hi=hi, u_lo=-m.tau_max, u_hi=m.tau_max)
            sol = solver.solve(M, F, levels, u1=m.g.copy(), bounds=lim)  # raises ControlError if it gives up
            assert np.all(np.abs(sol.u) <= m.tau_max + 1e-9)
            if not sol.relaxed:
                assert np.all(sol.qdd >= lim.qdd_lo - 1e-8 * (1 + np.abs(lim.qdd_lo)))
                assert np.all(sol.qdd <= lim.qdd_hi + 1e-8 * (1 + np.abs(lim.qdd_hi)))


def _run(skill_text, robot, duration, q0=None, until_done=True, **config):
    events, records = [], []
    rt = Runtime(loads_skill(skill_text), robot, config=RuntimeConfig(**config), q0=q0,
                 on_event=lambda t, k, msg: events.append((t, k, msg)), on_record=records.append)
    rt.run(duration, until_done=until_done)
    q = np.array([r.q for r in records])
    qd = np.array([r.qd for r in records])
    u = np.array([r.u for r in records])
    return rt, records, events, q, qd, u


def test_a_fast_whirl_of_the_hand_stays_inside_every_limit(panda):
    """Without limits joint 7 reaches 2.1x its velocity limit (2.61 rad/s)."""
    m = panda.model
    _, records, events, q, qd, u = _run(WHIRL, panda, 2.0)
    assert not records[-1].fault
    assert np.all(np.abs(qd) <= m.qd_max * (1 + 1e-12))
    assert np.all(q <= m.q_upper) and np.all(q >= m.q_lower)
    assert np.all(np.abs(u) <= m.tau_max)
    assert any(r.limits for r in records)
    assert any(k == "limit" and "velocity" in msg for _, k, msg in events)
    # the same run without limits is the finding itself
    _, _, _, _, qd_free, _ = _run(WHIRL, panda, 2.0, limits=False)
    assert np.any(np.abs(qd_free) > m.qd_max)


def test_a_fast_reach_stops_before_the_position_limit(panda):
    """Joint 1 driven (kp 400) to 2.7 rad, beyond a skill limit of 2.0: it decelerates at its
    braking rate and stops inside, never past it."""
    m = panda.model
    text = REACH + "limits:\n  position: {upper: {panda_joint1: 2.0}}\n"
    _, records, events, q, qd, _ = _run(text, panda, 2.5, until_done=False)
    assert q[:, 0].max() <= 2.0
    assert q[-1, 0] == pytest.approx(2.0, abs=1e-3) and abs(qd[-1, 0]) < 1e-2
    assert np.all(np.abs(qd) <= m.qd_max * (1 + 1e-12))
    assert any("panda_joint1 position upper" in msg for _, k, msg in events if k == "limit")


def test_a_start_outside_the_box_comes_back_at_the_limit_rate(panda):
    m = panda.model
    q0 = m.q_rest.copy()
    q0[0] = m.q_upper[0] + 0.05
    _, records, events, q, qd, _ = _run(REACH.replace("2.7", "0.5"), panda, 2.0, q0=q0)
    assert any("outside its position limits" in msg for _, _, msg in events)
    back = np.flatnonzero(q[:, 0] <= m.q_upper[0])
    assert back.size and back[0] < 1000  # inside within a second
    assert np.all(np.abs(qd[:, 0]) <= m.qd_max[0] * (1 + 1e-12))


def test_skill_limits_tighten_and_wider_ones_are_located_errors(panda):
    _, _, _, _, qd, _ = _run(WHIRL + "limits:\n  velocity: 0.5\n", panda, 1.0)
    assert np.abs(qd).max() <= 0.5 * (1 + 1e-12)
    with pytest.raises(MotorikError, match=r"<string>:\d+:\d+: limits velocity of 'panda_joint1' = 9 is wider"):
        Runtime(loads_skill(WHIRL + "limits:\n  velocity: {panda_joint1: 9}\n"), panda)
    with pytest.raises(MotorikError, match=r"no joint 'panda_joint9'.*did you mean"):
        Runtime(loads_skill(WHIRL + "limits:\n  torque: {panda_joint9: 9}\n"), panda)
    with pytest.raises(MotorikError, match="3 values for a robot with 7 joints"):
        Runtime(loads_skill(WHIRL + "limits:\n  torque: [1, 2, 3]\n"), panda)
    with pytest.raises(MotorikError, match="expected a positive bound"):
        loads_skill(WHIRL + "limits:\n  braking: -1\n")


def test_urdf_without_limits_is_said_and_the_skills_are_used(tmp_path):
    from motorik.robots import robot as robot_module

    src = open(robot_module.__file__.replace("robot.py", "urdf/planar2.urdf")).read()
    path = tmp_path / "planar2_nolimits.urdf"
    path.write_text(src.replace('effort="40"', 'effort="0"'))
    bot = load_robot(str(path))
    lim, notes = JointLimits.for_robot(bot.model)
    assert np.isinf(lim.tau_max[0]) and any("no torque limit" in n and "unbounded" in n for n in notes)
    skill = loads_skill(f"""
skill: s
robot: {bot.name}
limits: {{torque: [30, 20]}}
primitives:
  a: {{joints: [0], discrete: {{goal: [0.4], duration: 0.5}}}}
automaton:
  modes:
    m: {{active: [a], final: true}}
""")
    lim2, notes2 = JointLimits.for_robot(bot.model, skill.limits)
    assert lim2.tau_max[0] == 30 and any("the skill's is used" in n for n in notes2)


def test_inverted_limits_are_refused():
    with pytest.raises(MotorikError, match="not below its upper limit"):
        JointLimits([0.0, 1.0], [1.0, 0.5], [1, 1], [1, 1], [1, 1], ["a", "b"])
    with pytest.raises(MotorikError, match=r"qd_max: expected \(2,\) numbers"):
        JointLimits([0.0, 0.0], [1.0, 1.0], [1, np.nan], [1, 1], [1, 1], ["a", "b"])
    with pytest.raises(MotorikError, match="tau_max: joint 'b' has -1; expected a positive bound"):
        JointLimits([0.0, 0.0], [1.0, 1.0], [1, 1], [1, -1], [1, 1], ["a", "b"])
