"""Broken skill files: one error type, a located message, the expected text; and fuzzing
the loader and the expression compiler finds no other exception type."""
import glob
import os
import re
import string

import numpy as np
import yaml
from hypothesis import HealthCheck, given, settings, strategies as st
import pytest

from motorik.tasks import Loc, SkillError, Snapshot, check, loads_skill, load_skill
from motorik.tasks.expr import Env, compile_expr
from motorik.tasks.schema import CRITERIA_KEYS, SECTIONS

HERE = os.path.dirname(os.path.abspath(__file__))
BROKEN = sorted(glob.glob(os.path.join(HERE, "skills_broken", "*.yaml")))
EXPECT = re.compile(r"# expect: (\d+):(\d+): (.+)")


def test_there_are_at_least_twenty_broken_files():
    assert len(BROKEN) >= 20


@pytest.mark.parametrize("path", BROKEN, ids=os.path.basename)
def test_broken_file_gives_its_located_message(path):
    with open(path, encoding="utf-8") as fh:
        m = EXPECT.match(fh.readline())
    assert m, f"{path}: first line must be '# expect: LINE:COL: MESSAGE'"
    line, col, message = int(m[1]), int(m[2]), m[3]
    with pytest.raises(SkillError) as info:
        load_skill(path)
    text = str(info.value)
    assert text.startswith(f"{path}:{line}:{col}: "), text
    assert message in text
    assert "\n" not in text  # one line at the CLI
    # check() reports the same first error (and never raises)
    errors = [p for p in check(path) if p.severity == "error"]
    assert any(p.loc == Loc(path, line, col) and message in p.message for p in errors)


# -- fuzzing ------------------------------------------------------------------------------
KEYS = sorted({k for spec in SECTIONS.values() for k in spec} | set(CRITERIA_KEYS)
              | {"reach", "hold", "m", "p", "panda_hand", "g", "tau"})
scalars = st.one_of(st.none(), st.booleans(), st.integers(-3, 12), st.floats(allow_nan=True),
                    st.sampled_from(["reach", "hold", "m", "p", "panda_hand", "phase('reach') > 0.5",
                                     "done('reach')", "t >", "q[3]", "[1, 2, 3]", ""]),
                    st.text(max_size=8))
yaml_values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(KEYS), inner, max_size=5)), max_leaves=25)

VALID = open(os.path.join(os.path.dirname(HERE), "skills", "reach.yaml"), encoding="utf-8").read()


def _load_only_skill_errors(text):
    try:
        loads_skill(text, name="fuzz.yaml")
    except SkillError as exc:
        assert str(exc).startswith("fuzz.yaml:"), str(exc)


@settings(max_examples=150, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(["skill", "robot", "constants", "learnable", "primitives", "automaton",
                                        "petri", "description", "extra"]), yaml_values, max_size=7))
def test_fuzz_structured_yaml_only_skill_errors(doc):
    _load_only_skill_errors(yaml.safe_dump(doc))


@settings(max_examples=150, derandomize=True, deadline=None)
@given(st.text(alphabet=string.printable + "\t\x00\x85é", max_size=120))
def test_fuzz_arbitrary_text_only_skill_errors(text):
    _load_only_skill_errors(text)


@settings(max_examples=100, derandomize=True, deadline=None)
@given(st.integers(0, len(VALID) - 1), st.integers(0, 12), st.text(max_size=6))
def test_fuzz_mutated_valid_skill_only_skill_errors(pos, cut, insert):
    _load_only_skill_errors(VALID[:pos] + insert + VALID[pos + cut:])


TOKENS = ["phase('reach')", "done('reach')", "dist('panda_hand', goal)", "pos('panda_hand')", "q", "qd", "q[2]",
          "t", "time_in_mode", "goal", "k", "1", "0.5", "-2", "1e308", "[1, 2, 3]", "(", ")", "[", "]", ",",
          "+", "-", "*", "/", "**", "%", "<", ">=", "==", " and ", " or ", "not ", " if ", " else ", "abs(",
          "min(", "max(", "norm(", "speed()", "event('go')", "learn(s, 0.5)", "error('reach')", "'x'", ".", "x",
          "lambda", "__import__", "[0]", "[-1]", ":", "=", "@", "~"]


@settings(max_examples=300, derandomize=True, deadline=None)
@given(st.lists(st.sampled_from(TOKENS), min_size=1, max_size=12))
def test_fuzz_expressions_compile_and_evaluate_with_only_skill_errors(tokens):
    env = Env(primitives={"reach": 3}, constants={"goal": np.array([0.5, 0.0, 0.4]), "k": 2.0})
    try:
        e = compile_expr("".join(tokens), Loc("f.yaml", 1, 1), env, want="any")
    except SkillError:
        return
    S = Snapshot(t=0.3, q=np.arange(7.0), qd=np.ones(7), phase={"reach": 0.5},
                 frames={"panda_hand": np.array([0.1, 0.2, 0.3])}, events=frozenset({"go"}))
    try:
        e(S)
    except SkillError:
        pass
