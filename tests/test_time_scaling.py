"""Time, not the path, gives way when the limits bind (issue 23, item 1).

A pose primitive on the Panda turns the hand 2 rad about its approach axis in 0.5 s with its
position held: joint 7's velocity limit binds at once. Before, position and orientation sat in
one level and were traded in the metric: the hand drifted 278 mm from where it was told to stay
(``on_limits: trade`` keeps that behaviour, and the test shows it still does). Now the bounded
solve keeps the pose's position rows first and its orientation rows in what they leave, and
the primitive's phase slows by the acceleration the bounds took from its rows
(runtime/loop/active_skill.py), so:

- the hand stays within 2 mm of its place (0.10 mm measured) and the turn is completed (goal
  angle under 5 mrad, `reached`), on both paths, with every commanded velocity and torque
  inside the limits; a ``time_scaled`` event says by how much the turn was stretched;
- a pose that moves and turns at once keeps the two together on its path (the position's
  progress along its line and the orientation's along its turn differ by at most 0.1; 0.40
  without the stretch, 2.2 traded in the metric);
- the reference path and the compiled core compute the same records (as the other bounded
  cases of test_core_tick.py, to 1e-9);
- the Gauss solver's split (``yields``) is the same in both solvers, and a level the bounds
  do not limit is not changed by it;
- a goal beyond a joint's range is not waited for: the stretch is bounded by the demand of the
  reference's own motion (x3.0 for a 1 s stroke to 3.3 rad; x14.7 without the bound);
- ``on_limits`` is validated like every key.
"""
from __future__ import annotations

import numpy as np
import pytest

from motorik.primitives.rotations import matrix_from_rotvec, rotvec_from_matrix
from motorik.robots import load_robot
from motorik.runtime.control import compiled as compiled_core
from motorik.runtime.control.gauss import GaussSolver
from motorik.runtime.loop.tick import Runtime, RuntimeConfig
from motorik.tasks import SkillError, loads_skill

CORES = ["reference"] + (["compiled"] if compiled_core.available() and compiled_core.bounded() else [])
HAND = "panda_hand"


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _rest_pose(robot):
    m = robot.model
    q0 = np.asarray(m.q_rest, float)
    m.compute(q0, np.zeros_like(q0))
    return m.position(HAND).copy(), m.rotation(HAND).copy()


def turn_skill(robot, angle=2.0, duration=0.5, move=(0.0, 0.0, 0.0), on_limits=None) -> str:
    """A pose primitive from the rest posture: the hand turned ``angle`` [rad] about its own z
    (approach) axis and moved by ``move`` [m] in ``duration`` [s]."""
    p0, R0 = _rest_pose(robot)
    goal = np.concatenate([p0 + np.asarray(move), rotvec_from_matrix(R0 @ matrix_from_rotvec(np.array([0, 0, angle])))])
    extra = f"\n    on_limits: {on_limits}" if on_limits else ""
    return f"""
skill: turn
robot: panda
primitives:
  turn:
    frame: {HAND}
    orientation: true
    discrete: {{goal: {goal.tolist()}, duration: {duration}}}
    gains: {{kp: 150}}{extra}
    done_when: {{reached: true}}
automaton:
  modes:
    turn: {{active: [turn], final: true}}
"""


def _run(robot, text, core, seconds=4.0, **config):
    records, events = [], []
    rt = Runtime(loads_skill(text), robot, config=RuntimeConfig(core=core, **config), on_record=records.append,
                 on_event=lambda t, k, m: events.append((t, k, m)))
    assert rt.config.core == core
    rt.run(seconds)
    return rt, records, events


def _hand(robot, records):
    m = robot.model
    xs, Rs = [], []
    for r in records:
        m.compute(r.q, r.qd)
        xs.append(m.position(HAND).copy())
        Rs.append(m.rotation(HAND).copy())
    return np.array(xs), np.array(Rs)


def _angle(Ra, Rb):
    return float(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1.0) / 2.0, -1.0, 1.0)))


@pytest.mark.parametrize("core", CORES)
def test_a_fast_turn_keeps_the_hand_in_place_and_completes(panda, core):
    rt, records, events = _run(panda, turn_skill(panda), core)
    p0, R0 = _rest_pose(panda)
    xs, Rs = _hand(panda, records)
    drift = np.linalg.norm(xs - p0, axis=1).max()
    assert drift < 2e-3, f"the hand drifted {drift * 1e3:.2f} mm"
    R_goal = R0 @ matrix_from_rotvec(np.array([0, 0, 2.0]))
    assert records[-1].done  # `reached`: within 1 mm and 5 mrad of the goal, slow
    assert _angle(Rs[-1], R_goal) < 5e-3
    assert _angle(R0, Rs[-1]) > 2.0 - 5e-3
    # the limits did bind (else this proves nothing), and were kept by every command
    kinds = [k for _, k, _ in events]
    assert any(k == "limit" and "panda_joint7 velocity" in m for _, k, m in events)
    lim = rt.robot_limits
    qd = np.array([r.qd for r in records])
    u = np.array([r.u for r in records])
    assert (np.abs(qd) <= lim.qd_max * (1 + 1e-6) + 1e-9).all()
    assert (np.abs(u) <= lim.tau_max * (1 + 1e-9)).all()
    # the turn was stretched, and says so: "turn: took 0.679 s for its 0.501 s (x1.36): ..."
    scaled = [m for _, k, m in events if k == "time_scaled"]
    assert kinds.count("time_scaled") == 1 and scaled[0].startswith("turn: took")
    factor = float(scaled[0].split("(x")[1].split(")")[0])
    assert 1.1 < factor < 3.0


def test_trading_in_the_metric_still_drifts(panda):
    """``on_limits: trade`` is the behaviour before: the same turn moves the hand by decimetres."""
    _, records, events = _run(panda, turn_skill(panda, on_limits="trade"), CORES[-1])
    p0, _ = _rest_pose(panda)
    xs, _ = _hand(panda, records)
    assert np.linalg.norm(xs - p0, axis=1).max() > 0.05
    assert not [m for _, k, m in events if k == "time_scaled"]


def _progress_gap(robot, records, move, angle):
    """max over the run of |the position's progress along its line − the turn's progress| (0..1 each)."""
    p0, R0 = _rest_pose(robot)
    xs, Rs = _hand(robot, records)
    d = np.asarray(move)
    s_pos = (xs - p0) @ d / (d @ d)
    s_ori = np.array([_angle(R0, R) for R in Rs]) / angle
    return float(np.abs(s_pos - s_ori).max())


def test_the_stretch_keeps_a_moving_turn_on_its_path(panda):
    """A pose that moves 0.15 m while it turns 2 rad in 0.5 s: position and orientation share the
    DMP's phase, so slowing it keeps them together; without the stretch (time_scale_gain 0) the
    position arrives on time while the orientation lags far behind."""
    move = (0.0, 0.15, 0.0)
    text = turn_skill(panda, move=move)
    _, stretched, ev = _run(panda, text, CORES[-1])
    _, unstretched, ev0 = _run(panda, text, CORES[-1], time_scale_gain=0.0)
    assert stretched[-1].done and unstretched[-1].done
    gap, gap0 = _progress_gap(panda, stretched, move, 2.0), _progress_gap(panda, unstretched, move, 2.0)
    assert gap < 0.1 and gap0 > 0.3, (gap, gap0)
    assert [k for _, k, _ in ev].count("time_scaled") == 1 and "time_scaled" not in [k for _, k, _ in ev0]


@pytest.mark.skipif(len(CORES) < 2, reason="the compiled core (with bounds) is not built")
@pytest.mark.parametrize("on_limits", ["stretch", "keep_orientation"])
def test_reference_and_compiled_stretch_alike(panda, on_limits):
    text = turn_skill(panda, move=(0.0, 0.1, 0.0), on_limits=on_limits)
    out = []
    for core in CORES:
        rt, records, events = _run(panda, text, core, seconds=0.9)
        assert (rt._active.compiled is not None) == (core == "compiled")
        out.append((records, events))
    (a, ea), (b, eb) = out
    assert len(a) == len(b) and any(r.limits for r in a)
    worst = 0.0
    for x, y in zip(a, b):
        assert x.label == y.label and x.limits == y.limits and x.active[0][0] == y.active[0][0]
        worst = max(worst, np.abs(x.u - y.u).max() / (1.0 + np.abs(x.u).max()), np.abs(x.q - y.q).max(),
                    np.abs(x.qd - y.qd).max(), abs(x.active[0][1] - y.active[0][1]))
    assert worst < 1e-9, worst
    assert [(k, m) for _, k, m in ea if k == "time_scaled"] == [(k, m) for _, k, m in eb if k == "time_scaled"] != []


def _bounded_case(seed):
    """A random 7-joint solve whose pose-like level (6 rows) the acceleration bounds limit."""
    rng = np.random.default_rng(seed)
    nv = 7
    B = rng.normal(size=(nv, nv))
    M = B @ B.T + nv * np.eye(nv)
    F = rng.normal(size=nv)
    levels = [[(rng.normal(size=(6, nv)), 20.0 * rng.normal(size=6))], [(np.eye(nv), rng.normal(size=nv))]]

    class Bounds:
        qdd_lo = np.full(nv, -5.0)
        qdd_hi = np.full(nv, 5.0)
        u_lo = np.full(nv, -np.inf)
        u_hi = np.full(nv, np.inf)
    return M, F, levels, Bounds()


@pytest.mark.parametrize("seed", range(2, 7))  # cases where the bounds leave the first three rows better off alone
def test_the_split_solve_keeps_the_first_rows_and_agrees_with_the_core(seed):
    M, F, levels, bounds = _bounded_case(seed)
    ref = GaussSolver(7, "M^-2")
    traded = ref.solve(M, F, levels, bounds=bounds)
    split = ref.solve(M, F, levels, bounds=bounds, yields=[3, 0])
    assert traded.limited and split.limited
    A, b = levels[0][0]
    first, rest = np.linalg.norm(A[:3] @ split.qdd - b[:3]), np.linalg.norm(A[:3] @ traded.qdd - b[:3])
    assert first < 0.9 * rest  # the kept rows are met better than when traded with the others
    assert split.free_residual is not None and traded.free_residual is not None
    np.testing.assert_allclose(split.free_residual, traded.free_residual, atol=1e-12)  # the unbounded solve is the same
    assert (split.qdd <= bounds.qdd_hi + 1e-9).all() and (split.qdd >= bounds.qdd_lo - 1e-9).all()
    # unlimited: the split changes nothing
    loose = type(bounds)()
    loose.qdd_lo, loose.qdd_hi = np.full(7, -1e9), np.full(7, 1e9)
    a, c = ref.solve(M, F, levels, bounds=loose), ref.solve(M, F, levels, bounds=loose, yields=[3, 0])
    assert not a.limited and np.array_equal(a.u, c.u)
    if not compiled_core.available():
        return
    core = compiled_core._core.GaussSolver(ref)
    got = core.solve(M, F, levels, None, bounds, [3, 0])
    assert got.limited
    scale = 1.0 + np.abs(split.u).max()
    assert np.abs(np.asarray(got.u) - split.u).max() / scale < 1e-9
    assert list(got.rank) == list(split.rank)


def test_on_limits_is_validated():
    text = """
skill: s
robot: panda
primitives:
  p: {frame: panda_hand, discrete: {goal: [0.5, 0, 0.4]}, on_limits: strech}
automaton:
  modes:
    p: {active: [p], final: true}
"""
    with pytest.raises(SkillError, match=r"on_limits 'strech' unknown.*did you mean 'stretch'") as exc:
        loads_skill(text, name="s.yaml")
    assert "s.yaml:5:" in str(exc.value)
    assert loads_skill(text.replace("strech", "keep_orientation")).primitives["p"].on_limits == "keep_orientation"


@pytest.mark.parametrize("core", CORES)
def test_a_goal_beyond_the_joint_range_is_not_waited_for(panda, core):
    """A joint goal of 3.3 rad against panda_joint1's 2.8973 rad: no amount of time reaches it, so
    the stretch is bounded by the reference's own motion (without that bound it took 14.7 s
    for its 1 s, waiting for a goal the limit never gives). The joint stays inside its range."""
    text = """
skill: far
robot: panda
primitives:
  far: {joints: [0], discrete: {goal: [3.3], duration: 1.0}}
automaton:
  modes:
    far: {active: [far], final: true}
"""
    rt, records, events = _run(panda, text, core, seconds=10.0)
    assert records[-1].done
    took = records[-1].t
    assert 1.0 < took < 4.0, took
    assert max(r.q[0] for r in records) <= rt.robot_limits.q_upper[0] + 1e-6
    assert [k for _, k, _ in events].count("time_scaled") == 1


def test_the_builder_takes_on_limits():
    from motorik.tasks import SkillBuilder

    b = SkillBuilder("b", robot="panda")
    b.primitive("p", frame="panda_hand", orientation=True, discrete={"goal": [0.5, 0, 0.4, 3.14, 0, 0]},
                on_limits="keep_orientation")
    b.mode("p", active=["p"], final=True)
    sk = b.build()
    assert sk.primitives["p"].on_limits == "keep_orientation"
    assert loads_skill(sk.source).primitives["p"].on_limits == "keep_orientation"  # it travels as YAML
