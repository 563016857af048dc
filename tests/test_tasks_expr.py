"""The guard/reset expression language: values, static checks, the whitelist, locations."""
import math
import re

import numpy as np
import pytest

from motorik.tasks import Loc, SkillError, Snapshot
from motorik.tasks.expr import Env, Vec, compile_expr

LOC = Loc("skill.yaml", 7, 11)


def env():
    return Env(primitives={"reach": 3, "posture": 7},
               constants={"goal": np.array([0.5, 0.0, 0.4]), "k": 2.0})


def snap(**kw):
    base = dict(t=1.5, q=np.arange(7.0) / 10, qd=np.full(7, 0.1), phase={"reach": 0.97},
                done={"reach": False}, frames={"panda_hand": np.array([0.5, 0.0, 0.405]),
                                               "base": np.zeros(3)},
                errors={"reach": 0.004}, events=frozenset({"go"}))
    base.update(kw)
    return Snapshot(**base)


@pytest.mark.parametrize("text, expected", [
    ("phase('reach') > 0.95 and dist('panda_hand', goal) < 0.01", True),
    ("phase('reach') > 0.98 or dist('panda_hand', goal) > 0.01", False),
    ("dist('panda_hand', goal)", 0.005),
    ("dist('panda_hand', 'base')", math.sqrt(0.25 + 0.405 ** 2)),
    ("dist('panda_hand', [0.5, 0, 0.4]) * 1000", 5.0),
    ("norm(pos('panda_hand') - goal)", 0.005),
    ("q[3] + qd[6] * k", 0.3 + 0.2),
    ("speed()", math.sqrt(7) * 0.1),
    ("time_in_mode", 1.0),            # M = 0.5 below
    ("dt_mode > 0.99", True),
    ("t ** 2 % 2", 0.25),
    ("error('reach') < 0.01 and not done('reach')", True),
    ("event('go') and not event('stop')", True),
    ("max(1, 2, k) - min(pos('panda_hand'))", 2.0),
    ("abs(-3) if t > 1 else 0", 3.0),
    ("pos('panda_hand')[-1]", 0.405),
    ("phase('posture')", 0.0),         # a primitive without an entry reads phase 0
    ("error('posture') > 1e300", True),  # ... and error +inf
    ("1 < t < 2 != 3", True),
    ("pi > 3 and inf > 1e308", True),
])
def test_values_match_closed_form(text, expected):
    e = compile_expr(text, LOC, env(), want="any")
    val = e(snap(), 0.5, snap().events)
    assert val == pytest.approx(expected, abs=1e-12)


def test_vector_results_and_types():
    e = env()
    v = compile_expr("pos('panda_hand') + [0, 0, 0.1]", LOC, e, want="vec", vec_len=3)
    assert isinstance(v.kind, Vec) and v.kind.n == 3
    np.testing.assert_allclose(v(snap()), [0.5, 0.0, 0.505])
    assert compile_expr("q", LOC, e, want="vec", vec_len=7).kind == Vec(None)


def test_constant_expressions_are_folded_at_load():
    e = env()
    assert compile_expr(True, LOC, e).const is True
    assert compile_expr("1 > 2", LOC, e).const is False
    assert compile_expr("k * 2 > 3", LOC, e).const is True
    assert compile_expr("t > 1", LOC, e).const is None


def test_learn_registers_parameter_and_reads_live_value():
    e = env()
    g = compile_expr("phase('reach') >= learn(switch_1, 0.9, 0.5, 1.0)", LOC, e)
    assert e.params == {"switch_1": 0.9}
    assert e.param_info["switch_1"]["low"] == 0.5 and e.param_info["switch_1"]["high"] == 1.0
    assert g(snap()) is True
    e.params["switch_1"] = 0.99  # what Skill.set_parameter does
    assert g(snap()) is False
    assert g.uses_params == {"switch_1"}


def test_frames_joints_events_are_recorded_with_locations():
    e = env()
    compile_expr("q[2] > 0 and dist('panda_hand', goal) < 1 and event('grasped')", LOC, e)
    assert set(e.frames_used) == {"panda_hand"}
    assert e.frames_used["panda_hand"] == Loc("skill.yaml", 7, 11 + len("q[2] > 0 and dist("))
    assert [i for i, _ in e.joints_used] == [2]
    assert set(e.events_used) == {"grasped"}


@pytest.mark.parametrize("text, message, col", [
    ("phase('rech') > 0.9", "unknown primitive 'rech' (did you mean 'reach'?)", 7),
    ("phse('reach') > 0.9", "unknown function 'phse' (did you mean 'phase'?)", 1),
    ("gaol", "unknown name 'gaol' (did you mean 'goal'?)", 1),
    ("phase > 1", "'phase' is a function", 1),
    ("phase('reach') >", "bad expression", None),
    ("__import__('os').system('true')", "attribute access not allowed", 1),
    ("__import__('os')", "unknown function '__import__'", 1),
    ("pos('panda_hand').tolist()", "attribute access not allowed", 1),
    ("open('x')", "unknown function 'open'", 1),
    ("(lambda: 1)()", "only the functions", 1),
    ("[x for x in q]", "comprehensions not allowed", 1),
    ("goal > 0.1", "a comparison needs a number, got a vector", 1),
    ("pos('panda_hand')", "is a vector, expected a condition", None),
    ("goal * goal", "vectors can only be added or subtracted", 1),
    ("[1, 2] + goal", "vector lengths differ (2 and 3)", 1),
    ("q[i]", "an index must be a literal integer", 3),
    ("goal[3]", "index 3 out of range for a vector of length 3", 6),
    ("q[-1] > 0", "joint indices must be >= 0", 3),
    ("phase(reach) > 0", "phase() expects a primitive name as a quoted name", 7),
    ("dist('panda_hand') < 1", "dist() takes 2 arguments, got 1", 1),
    ("phase('reach', 2) > 0", "phase() takes 1 argument, got 2", 1),
    ("'reach'", "a string ('reach') can only name", 1),
    ("1 / 0 > 1", "cannot be evaluated: ZeroDivisionError", None),
    ("10 ** 10 ** 10 > 1", "cannot be evaluated: OverflowError", None),
    ("phase('reach') is None", "only < <= > >= == != comparisons", 1),
    ("learn(s, 2, 0, 1) > 0", "initial value 2.0 of 's' outside [0.0, 1.0]", 1),
    ("x := 1", "bad expression", 3),
    ("q @ q", "only + - * / ** % are allowed", 1),
    ("", "empty expression", None),
])
def test_bad_expressions_are_located_errors(text, message, col):
    with pytest.raises(SkillError) as info:
        compile_expr(text, LOC, env())
    err = info.value
    assert message in str(err)
    assert str(err).startswith("skill.yaml:7:")
    if col is not None:
        assert err.loc == Loc("skill.yaml", 7, 11 + col - 1), str(err)


def test_evaluation_errors_are_located_skill_errors():
    e = compile_expr("dist('left_hand', goal) < 0.1", LOC, env())
    with pytest.raises(SkillError, match=r"skill.yaml:7:11: evaluating .* no entry 'left_hand'"):
        e(snap())


def test_no_builtins_reachable_from_compiled_code():
    e = compile_expr("t > 0", LOC, env())
    assert e.fn.__globals__["__builtins"+"__"] == {}
    names = set(e.fn.__code__.co_names)
    assert names <= {"t", "S"}, names


# -- composable criteria -------------------------------------------------------------------
from motorik.tasks.criteria import criteria_text  # noqa: E402
from motorik.tasks.yamlsrc import parse_yaml  # noqa: E402


@pytest.mark.parametrize("yaml_text, self_prim, text", [
    ("{phase: 0.99}", "reach", "phase('reach') >= 0.99"),
    ("{error: 0.01}", "reach", "error('reach') < 0.01"),
    ("{speed: 0.05}", None, "speed() < 0.05"),
    ("{timeout: 2}", "reach", "time_active('reach') >= 2.0"),
    ("{timeout: 2}", None, "time_in_mode >= 2.0"),
    ("{event: grasped}", None, "event('grasped')"),
    ("{done: [reach, posture]}", None, "done('reach') and done('posture')"),
    ("{phase: {reach: switch_1}}", None, "phase('reach') >= switch_1"),
    ("{all: [{phase: 0.99}, {error: 0.01}]}", "reach", "(phase('reach') >= 0.99) and (error('reach') < 0.01)"),
    ("{any: [{event: stop}, {not: {phase: 0.5}}]}", "reach", "event('stop') or (not (phase('reach') >= 0.5))"),
    ("{expr: \"q[0] > 1\"}", None, "q[0] > 1"),
    ("{phase: \"learn(s, 0.8)\"}", "reach", "phase('reach') >= learn(s, 0.8)"),
])
def test_criteria_become_expressions(yaml_text, self_prim, text):
    assert criteria_text(parse_yaml(yaml_text), self_prim) == text


def test_criteria_evaluate_as_their_expressions():
    e = env()
    e.params["switch_1"] = 0.9
    e.param_info["switch_1"] = {"init": 0.9, "low": 0, "high": 1, "loc": LOC}
    S = snap()
    for yaml_text, expected in [("{all: [{phase: 0.95}, {error: 0.01}]}", True), ("{all: [{phase: 0.99}, {error: 0.01}]}", False),
                                ("{any: [{event: stop}, {speed: 0.3}]}", True), ("{not: {event: go}}", False)]:
        ex = compile_expr(criteria_text(parse_yaml(yaml_text), "reach"), LOC, e)
        assert ex(S) is expected, yaml_text
    ex = compile_expr(criteria_text(parse_yaml("{phase: {reach: switch_1}}"), None), LOC, e)
    assert ex(S) is True
    e.params["switch_1"] = 0.98
    assert ex(S) is False


@pytest.mark.parametrize("yaml_text, message", [
    ("{phase: 0.9, error: 0.1}", "exactly one key"),
    ("{phse: 0.9}", "unknown criterion 'phse' (did you mean 'phase'?)"),
    ("{all: []}", "'all' needs a non-empty list"),
    ("{phase: 0.9}", "in a guard, 'phase' names its primitive"),
    ("{timeout: [1]}", "'timeout' threshold must be a number or an expression"),
    ("[1, 2]", "a criterion must be an expression or a mapping"),
])
def test_bad_criteria(yaml_text, message):
    with pytest.raises(SkillError, match=re.escape(message)):
        criteria_text(parse_yaml(yaml_text, "c.yaml"), None)
