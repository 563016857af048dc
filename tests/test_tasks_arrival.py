"""Completion that means arrival: the guard terms goal('p'), goal_dist('p'), goal_angle('p'),
speed('p') and the ``reached`` criterion; what a bound primitive reports about itself; the
final hold; a broken expression or declaration reported once, without misleading hints."""
import math
import re

import numpy as np
import pytest

from motorik.robots import load_robot
from motorik.runtime import Runtime
from motorik.runtime.control.so3 import exp3, log3
from motorik.runtime.loop.config import RuntimeConfig
from motorik.tasks import Loc, SkillError, Snapshot, check, loads_skill
from motorik.tasks.criteria import REACHED_DEFAULTS, criteria_text
from motorik.tasks.expr import Env, Vec, compile_expr
from motorik.tasks.yamlsrc import parse_yaml

LOC = Loc("skill.yaml", 3, 5)
SPACES = {"reach": "position", "turn": "orientation", "pose": "pose", "posture": "joints"}


def env():
    return Env(primitives={"reach": 3, "turn": 3, "pose": 6, "posture": 7}, spaces=dict(SPACES),
               constants={"goal": np.array([0.5, 0.0, 0.4])})


def snap(**kw):
    base = dict(t=1.0, q=np.zeros(7), qd=np.zeros(7), frames={"panda_hand": np.array([0.5, 0.0, 0.4008])},
                goals={"reach": np.array([0.5, 0.0, 0.4])}, goal_dist={"reach": 0.0008, "pose": 0.0004},
                goal_angle={"pose": 0.004}, speeds={"reach": 0.002, "pose": 0.02})
    base.update(kw)
    return Snapshot(**base)


@pytest.mark.parametrize("text, expected", [
    ("goal_dist('reach')", 0.0008),
    ("goal_dist('posture') > 1e300", True),  # not reported (inactive): +inf, never "arrived"
    ("speed('reach')", 0.002),
    ("goal_angle('pose')", 0.004),
    ("dist('panda_hand', goal('reach'))", 0.0008),
    ("goal('reach')[2]", 0.4),
])
def test_arrival_terms_read_the_snapshot(text, expected):
    e = compile_expr(text, LOC, env(), want="any")
    assert e(snap()) == pytest.approx(expected, abs=1e-12)


def test_goal_is_a_vector_of_the_primitives_dimensions():
    assert compile_expr("goal('pose')", LOC, env(), want="vec").kind == Vec(6)
    with pytest.raises(SkillError, match=re.escape("dist() needs a 3-vector goal")):
        compile_expr("dist('panda_hand', goal('posture')) < 1", LOC, env())


@pytest.mark.parametrize("text, message", [
    ("goal_angle('reach') < 1", "goal_angle('reach'): 'reach' drives a frame position, not an orientation"),
    ("goal_angle('posture') < 1", "'posture' drives joints, not an orientation"),
    ("goal_dist('rech') < 1", "unknown primitive 'rech' (did you mean 'reach'?)"),
    ("speed('reach', 1) < 1", "speed() takes 0 to 1 argument, got 2"),
])
def test_bad_arrival_terms(text, message):
    with pytest.raises(SkillError, match=re.escape(message)):
        compile_expr(text, LOC, env())


@pytest.mark.parametrize("yaml_text, self_prim, text", [
    ("{reached: true}", "reach", "goal_dist('reach') < 0.001 and speed('reach') < 0.01"),
    ("{reached: true}", "pose", "goal_dist('pose') < 0.001 and goal_angle('pose') < 0.005 and speed('pose') < 0.01"),
    ("{reached: true}", "posture", "goal_dist('posture') < 0.005 and speed('posture') < 0.05"),
    ("{reached: {tol: 0.002}}", "reach", "goal_dist('reach') < 0.002 and speed('reach') < 0.01"),
    ("{reached: reach}", None, "goal_dist('reach') < 0.001 and speed('reach') < 0.01"),
    ("{reached: [reach, turn]}", None,
     "(goal_dist('reach') < 0.001 and speed('reach') < 0.01) and (goal_dist('turn') < 0.005 and speed('turn') < 0.05)"),
    ("{reached: {pose: {angle: 0.01, speed: \"learn(v, 0.02)\"}}}", None,
     "goal_dist('pose') < 0.001 and goal_angle('pose') < 0.01 and speed('pose') < learn(v, 0.02)"),
])
def test_reached_becomes_goal_distance_and_speed(yaml_text, self_prim, text):
    assert criteria_text(parse_yaml(yaml_text), self_prim, spaces=SPACES) == text


def test_reached_defaults_are_the_documented_ones():
    assert REACHED_DEFAULTS["position"] == {"tol": 1e-3, "speed": 1e-2}
    assert REACHED_DEFAULTS["pose"]["angle"] == 5e-3
    fmt = open(__import__("motorik.tasks", fromlist=["x"]).__path__[0] + "/FORMAT.md", encoding="utf-8").read()
    assert "goal_dist('p') < 0.001 and speed('p') < 0.01" in fmt


def test_reached_evaluates_on_arrival_only():
    e = env()
    ex = compile_expr(criteria_text(parse_yaml("{reached: true}"), "reach", spaces=SPACES), LOC, e)
    assert ex(snap()) is True
    assert ex(snap(goal_dist={"reach": 0.0012})) is False  # 1.2 mm short
    assert ex(snap(speeds={"reach": 0.05})) is False  # passing through the goal at 5 cm/s
    assert ex(snap(goal_dist={}, speeds={})) is False  # not reported: never arrived
    pose = compile_expr(criteria_text(parse_yaml("{reached: true}"), "pose", spaces=SPACES), LOC, e)
    assert pose(snap()) is False  # speed 0.02 > 0.01
    assert pose(snap(speeds={"pose": 0.001})) is True
    assert pose(snap(speeds={"pose": 0.001}, goal_angle={"pose": 0.006})) is False


@pytest.mark.parametrize("yaml_text, self_prim, message", [
    ("{reached: {tool: 0.1}}", "reach", "unknown tolerance 'tool' (did you mean 'tol'?)"),
    ("{reached: {angle: 0.1}}", "reach", "'angle' applies to a primitive driving a pose; 'reach' drives a frame position"),
    ("{reached: {tol: -1}}", "reach", "'tol' must be > 0, got -1"),
    ("{reached: {tol: [1]}}", "reach", "threshold must be a number or an expression"),
    ("{reached: 3}", "reach", "expected true or {tol, angle, speed}"),
    ("{reached: true}", None, "in a guard, 'reached' names its primitive"),
    ("{reached: {reach: 1}}", None, "for 'reach' expected true or {tol, angle, speed}"),
])
def test_bad_reached(yaml_text, self_prim, message):
    with pytest.raises(SkillError, match=re.escape(message)):
        criteria_text(parse_yaml(yaml_text, "c.yaml"), self_prim, spaces=SPACES)


# -- the runtime reports arrival; the skill ends there --------------------------------------
POSE_SKILL = """
skill: pose
robot: panda
constants:
  # [m] and a rotation vector [rad]: the rest orientation turned by 0.3 rad about z
  target: [0.45, 0.1, 0.45, {rx}, {ry}, {rz}]
primitives:
  pose:
    frame: panda_hand
    orientation: true
    discrete: {{goal: target, duration: 1.5}}
    gains: {{kp: 150}}
    done_when: {{reached: true}}
automaton:
  modes:
    go: {{active: [pose], final: true}}
"""


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def test_a_pose_primitive_ends_within_1_mm_and_5_mrad_of_its_goal(panda):
    model = panda.model
    q0 = np.asarray(model.q_rest, dtype=float)
    model.compute(q0, np.zeros(7))
    r = log3(exp3(np.array([0.0, 0.0, 0.3])) @ model.rotation("panda_hand"))
    sk = loads_skill(POSE_SKILL.format(rx=r[0], ry=r[1], rz=r[2]))
    rt = Runtime(sk, panda, config=RuntimeConfig(realtime=False))
    n = rt.run(10.0, until_done=True)
    assert rt.skill_done and not rt.fault and n < 10_000
    q, qd = rt.sim.state()
    model.compute(q, qd)
    g = sk.constants["target"]
    miss = np.linalg.norm(model.position("panda_hand") - g[:3])
    angle = np.linalg.norm(log3(exp3(g[3:]) @ model.rotation("panda_hand").T))
    assert miss < 1e-3 and angle < 5e-3, (miss, angle)
    # what the bound primitive reported about itself is the forward kinematics of the last tick
    S = rt._active._snapshot
    bp = rt._bound["pose"]
    assert S.goal_dist["pose"] == bp.goal_dist and S.goal_angle["pose"] == bp.goal_angle
    assert bp.goal_dist < 1e-3 and bp.goal_angle < 5e-3 and bp.speed < 1e-2
    np.testing.assert_array_equal(S.goals["pose"], g)


def test_goal_distance_follows_a_goal_moved_while_running(panda):
    sk = loads_skill("""
skill: moved
robot: panda
constants: {a: [0.5, 0.0, 0.4]}
primitives:
  reach: {frame: panda_hand, discrete: {goal: a, duration: 1.0}, gains: {kp: 150}, done_when: {reached: true}}
automaton:
  modes:
    go: {active: [reach], final: true}
""")
    rt = Runtime(sk, panda, config=RuntimeConfig(realtime=False))
    rt.run(0.5, until_done=False)
    moved = np.array([0.45, 0.15, 0.5])
    sk.primitives["reach"].dmp.g = moved  # what the daemon's `set` does
    rt.run(8.0, until_done=True)
    assert rt.skill_done
    q, _ = rt.sim.state()
    hand = panda.model.frame_position(q, "panda_hand")
    assert np.linalg.norm(hand - moved) < 1e-3 and np.linalg.norm(hand - sk.constants["a"]) > 0.1
    np.testing.assert_array_equal(rt._active._snapshot.goals["reach"], moved)


def test_the_compiled_core_reports_the_same_arrival_as_the_reference_path(panda):
    from motorik.runtime.control import compiled

    if not compiled.available():
        pytest.skip(f"compiled core not built: {compiled.import_error()}")
    path = __import__("os").path.join(__import__("os").path.dirname(__file__), "..", "skills", "fork_join.yaml")
    from motorik.tasks import load_skill

    runs = {}
    for core in ("reference", "compiled"):
        rt = Runtime(load_skill(path), panda, config=RuntimeConfig(realtime=False, core=core, limits=False))
        trace = []
        for _ in range(3800):  # the join comes at t = 3.59 s
            rt.tick()
            S = rt._active._snapshot
            trace.append((S.goal_dist.get("reach", math.inf), S.speeds.get("reach", math.inf), rt._active.label))
        assert (rt._active.compiled is not None) == (core == "compiled")
        runs[core] = trace
    ref, comp = runs["reference"], runs["compiled"]
    assert [t[2] for t in ref] == [t[2] for t in comp]  # the same switches in the same ticks
    d_ref = np.array([t[:2] for t in ref if math.isfinite(t[0])])
    d_comp = np.array([t[:2] for t in comp if math.isfinite(t[0])])
    assert len(d_ref) > 1000 and d_ref.shape == d_comp.shape
    np.testing.assert_allclose(d_comp, d_ref, rtol=1e-8, atol=1e-12)
    assert "holding" in {t[2] for t in comp}  # reach arrived (reached) on the compiled path too


def test_joint_primitive_reports_goal_distance_and_speed_in_closed_form(panda):
    from motorik.runtime.control.binding import BoundPrimitive

    sk = loads_skill("""
skill: j
robot: panda
primitives:
  posture: {joints: [1, 3], discrete: {goal: [-0.5, -2.0]}}
automaton:
  modes:
    go: {active: [posture], final: true}
""")
    bp = BoundPrimitive(sk.primitives["posture"], panda.model)
    q, qd = np.asarray(panda.model.q_rest, dtype=float), np.linspace(0.1, 0.7, 7)
    panda.model.compute(q, qd)
    bp.start(panda.model, q, qd, None)
    bp.advance(1e-3, panda.model, q, qd)
    assert bp.goal_dist == pytest.approx(math.hypot(-0.5 - q[1], -2.0 - q[3]), abs=1e-15)
    assert bp.speed == pytest.approx(math.hypot(qd[1], qd[3]), abs=1e-15)
    assert bp.goal_angle == math.inf


# -- one report per problem ----------------------------------------------------------------
HEAD = """skill: b
robot: panda
"""


def errors_of(text):
    return [p for p in check(HEAD + text) if p.severity == "error"]


def test_a_bad_done_when_expression_is_reported_once_at_its_leaf():
    errs = errors_of("""primitives:
  reach:
    frame: panda_hand
    discrete: {goal: [0.5, 0, 0.4]}
    done_when: {all: [{phase: 0.99}, {expr: "eror('reach') < 0.01"}]}
automaton:
  modes:
    a: {active: [reach], exits: [{to: b, when: {done: reach}}]}
    b: {final: true}
""")
    assert len(errs) == 1, errs
    assert errs[0].loc.line == 7 and "unknown function 'eror'" in errs[0].message
    assert "in expression \"eror('reach') < 0.01\"" in errs[0].message  # the leaf, not the combined text
    errs = errors_of("""primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0, 0.4]}, done_when: "eror('reach') < 0.01"}
automaton:
  modes:
    a: {active: [reach], exits: [{to: b, when: "done('reach')"}]}
    b: {active: [reach], exits: [{to: c, when: {done: reach}}]}
    c: {final: true}
""")
    assert len(errs) == 1, errs


def test_uses_of_a_broken_declaration_are_not_errors_again_and_hints_say_it_is_broken():
    errs = errors_of("""constants:
  target: [0.5, 0, "x"]
  target2: [0.5, 0, 0.3]
learnable:
  switch_ab: {init: 2, low: 0, high: 1}
  switch_bc: 0.9
primitives:
  reach: {frame: panda_hand, discrete: {goal: target}}
  hold: {frame: panda_hand, discrete: {goal: target2, duraton: 1}}
automaton:
  modes:
    a: {active: [reach], exits: [{to: b, when: {phase: {reach: switch_ab}}}]}
    b: {active: [reach], exits: [{to: c, when: "dist('panda_hand', targt) < switch_bc"}]}
    c: {active: [hld], final: true}
""")
    messages = [f"{p.loc.line}: {p.message}" for p in errs]
    assert len(errs) == 5, messages
    assert messages[0].startswith("4: constant 'target' must be")
    assert messages[1].startswith("7: learnable 'switch_ab': init 2.0 outside")
    assert "unknown key 'duraton'" in messages[2]
    assert any(m.startswith("16: mode 'c': unknown primitive 'hld' (did you mean 'hold'? it has its own error at "
                            "<string>:11:3)") for m in messages), messages
    assert any(m.startswith("15: unknown name 'targt' (did you mean 'target'? it has its own error at <string>:4:11)")
               for m in messages), messages
    assert not any("switch_bc" in m.split("expression")[0] or "'target2'" in m for m in messages)


def test_frame_primitive_reports_goal_distance_angle_and_speed_in_closed_form(panda):
    from motorik.runtime.control.binding import BoundPrimitive

    model = panda.model
    q, qd = np.asarray(model.q_rest, dtype=float), np.linspace(-0.3, 0.4, 7)
    model.compute(q, qd)
    R, p = model.rotation("panda_hand").copy(), model.position("panda_hand").copy()
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    goal_r = log3(exp3(0.3 * axis) @ R)  # the goal orientation: 0.3 rad about `axis` from the current one
    goal_p = p + np.array([0.03, -0.04, 0.0])  # 5 cm away
    sk = loads_skill(f"""
skill: f
robot: panda
primitives:
  pose: {{frame: panda_hand, orientation: true, discrete: {{goal: {[*goal_p.tolist(), *goal_r.tolist()]}}}}}
  turn: {{frame: panda_hand, position: false, orientation: true, discrete: {{goal: {goal_r.tolist()}}}}}
automaton:
  modes:
    go: {{active: [pose, turn], final: true}}
""")
    v = model.jacobian("panda_hand") @ qd
    for name in ("pose", "turn"):
        bp = BoundPrimitive(sk.primitives[name], model)
        bp.arrival(model, q, qd)
        assert bp.goal_angle == pytest.approx(0.3, abs=1e-12)
        if name == "pose":
            assert bp.goal_dist == pytest.approx(0.05, abs=1e-12) and bp.speed == pytest.approx(np.linalg.norm(v[:3]), abs=1e-12)
        else:  # orientation only: the distance is the angle, the speed the angular one
            assert bp.goal_dist == bp.goal_angle and bp.speed == pytest.approx(np.linalg.norm(v[3:]), abs=1e-12)
