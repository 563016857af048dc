"""The campaign's hostile skills end as located errors naming the limit they hit (issue 17).

They are checked the way the daemon checks them: in the worker process under its memory
and time limits, so that a limit broken on purpose shows up as a failed assertion (the
worker reports "memory" or "time" instead of the named limit) and not as a swapping host.
"""
import os
import re
import signal
import threading

import pytest

from abuse_cases import (billion_laughs, big_basis, big_description, inlining_bomb, many_aliases, many_weights,
                         opposite_goals, recursive_alias, surrogate_name, toggles)
from motorik.runtime.io.errors import WireError
from motorik.runtime.service import skill_check
from motorik.runtime.service.skill_check import SkillChecker
from motorik.tasks import check
from motorik.tasks import input_limits as limits
from motorik.tasks.errors import SkillError
from motorik.tasks.yamlsrc import check_text

LOCATED = re.compile(r"^<cmd/load>:\d+:\d+: ")


@pytest.fixture(scope="module")
def checker(tmp_path_factory):
    c = SkillChecker([tmp_path_factory.mktemp("skills")])
    yield c
    c.close()


def refused(checker, text):
    with pytest.raises(SkillError) as info:
        checker.check(text, name="<cmd/load>", base_dir=checker.roots[0])
    return info.value


@pytest.mark.parametrize("make, limit, line", [
    (billion_laughs, "YAML_NODES", None),
    (many_aliases, "YAML_ALIASES", None),
    (inlining_bomb, "EXPR_NODES", None),
    (big_basis, "N_BASIS", 4),
    (many_weights, "PRIMITIVE_PARAMS", None),
    (lambda: big_description(20_000), "DESCRIPTION_CHARS", 3),
])
def test_hostile_skill_is_refused_naming_its_limit(checker, make, limit, line):
    exc = refused(checker, make())
    assert f"limit tasks.input_limits.{limit} = {getattr(limits, limit)}" in str(exc)
    assert LOCATED.match(str(exc)), str(exc)
    if line is not None:
        assert exc.loc.line == line


def test_billion_laughs_is_located_at_the_node_that_overflows(checker):
    exc = refused(checker, billion_laughs())
    # a4 expands to 10^5 + ... nodes: the first level past YAML_NODES = 10^5
    assert exc.loc.line == 5 and "through its aliases" in str(exc)


def test_recursive_alias_and_surrogate_are_located(checker):
    assert "recursive YAML alias" in str(refused(checker, recursive_alias()))
    exc = refused(checker, surrogate_name())
    assert "lone surrogate U+D800" in str(exc) and (exc.loc.line, exc.loc.col) == (1, 8)
    with pytest.raises(SkillError, match=r"<t>:2:3: lone surrogate U\+DC00 in the text"):
        check_text("a: 1\nb:\udc00\n", "<t>")  # a raw surrogate (from a Python caller): located too


def test_text_over_skill_chars_is_refused_before_parsing():
    with pytest.raises(SkillError, match=r"<cmd/load>:1:1: .*limit tasks.input_limits.SKILL_CHARS"):
        check_text(big_description(), "<cmd/load>")


def test_a_skill_just_inside_the_limits_loads(checker):
    # the same shapes, scaled to fit: the limits refuse sizes, not kinds of skill
    assert checker.check(big_basis(limits.N_BASIS), name="<cmd/load>", base_dir=checker.roots[0]) == []
    # 2^7 inlined copies: within EXPR_NODES (warnings only: p1..p7 are never active)
    warnings = checker.check(inlining_bomb(8), name="<cmd/load>", base_dir=checker.roots[0])
    assert warnings and all(w.severity == "warning" for w in warnings)
    text = billion_laughs(levels=4).replace("skill: *a3", "junk: *a3\nskill: laughs") + \
        "primitives:\n  p: {joints: [0], discrete: {goal: [0.0]}}\nautomaton:\n  modes:\n    m: {active: [p], final: true}\n"
    with pytest.raises(SkillError, match="unknown key 'a0'"):  # expanded (10^4 nodes) and checked, not refused by size
        checker.check(text, name="<cmd/load>", base_dir=checker.roots[0])


def test_petri_net_over_the_marking_cap_reports_no_false_deadlock():
    probs = check(toggles(20))
    errors = [p for p in probs if p.severity == "error"]
    assert errors == []  # was: 14 719 "deadlock" errors from the unexplored frontier
    (capped,) = [p for p in probs if "stopped after expanding" in p.message]
    assert capped.severity == "warning" and "PETRI_MARKINGS" in capped.message
    assert "deadlocks were looked for only among the expanded markings" in capped.message


def test_petri_net_small_enough_is_analysed_whole():
    probs = check(toggles(6))  # 64 markings: complete, and truly deadlock-free
    assert not [p for p in probs if "deadlock" in p.message or "stopped" in p.message]


def test_a_real_deadlock_in_a_capped_net_is_still_found():
    # the toggles need the 'start' token (read arcs); 'trap' takes it for good: every marking
    # after 'trap' enables nothing. 2 x 2^15 markings: the exploration is capped.
    text = toggles(15)
    for i in range(15):
        text = text.replace(f"up{i}: {{in: off{i}, out: on{i}}}", f"up{i}: {{in: [off{i}, start], out: [on{i}, start]}}")
        text = text.replace(f"down{i}: {{in: on{i}, out: off{i}}}", f"down{i}: {{in: [on{i}, start], out: [off{i}, start]}}")
    text = text.replace("    start: {active: p}\n", "    start: {active: p}\n    trapped:\n")
    text = text.replace("  transitions:\n", "  transitions:\n    trap: {in: start, out: trapped}\n")
    probs = check(text)
    assert any("stopped after expanding" in p.message for p in probs)
    errors = [p.message for p in probs if p.severity == "error"]
    listed = [m for m in errors if m.startswith("deadlock: marking trapped+")]
    rest = [m for m in errors if re.match(r"\.\.\. and \d+ more deadlocked markings", m)]
    assert len(listed) == 10 and len(rest) == 1 and len(errors) == 11


def test_equal_priority_primitives_on_one_space_are_warned_about():
    (w,) = [p for p in check(opposite_goals()) if "superimposed" in p.message]
    assert w.severity == "warning" and "'left' and 'right'" in w.message and "frame 'panda_hand' position" in w.message
    assert w.loc.line == 5  # at the second primitive
    assert not [p for p in check(opposite_goals(priority_right=1)) if "superimposed" in p.message]


# -- the worker's own limits -------------------------------------------------------------------
def test_the_worker_runs_under_its_memory_limit_and_a_lower_priority(checker):
    with pytest.raises(SkillError):  # any check: the worker is up and past its imports
        checker.check("skill: x\n", name="<cmd/load>", base_dir=checker.roots[0])
    pid = checker._proc.pid
    limits_text = open(f"/proc/{pid}/limits").read()
    (line,) = [ln for ln in limits_text.splitlines() if ln.startswith("Max address space")]
    assert line.split()[3] == str(checker.memory_bytes)
    assert os.getpriority(os.PRIO_PROCESS, pid) - os.getpriority(os.PRIO_PROCESS, 0) == skill_check.NICE


def test_a_check_over_its_time_limit_is_refused_and_the_worker_replaced(tmp_path):
    c = SkillChecker([tmp_path], seconds=0.3)
    try:
        with pytest.raises(WireError) as info:  # a 2^20-marking net: about a second of analysis
            c.check(toggles(20), name="<cmd/load>", base_dir=str(tmp_path))
        assert info.value.code == "limit" and "CHECK_SECONDS" in str(info.value) and c.restarts == 1
        with pytest.raises(SkillError, match="unknown key"):  # the new worker answers
            c.check("skill: x\nrobot: panda\nbogus: 1\n", name="<cmd/load>", base_dir=str(tmp_path))
    finally:
        c.close()


def test_a_worker_that_dies_mid_check_is_reported_and_replaced(tmp_path):
    c = SkillChecker([tmp_path])
    try:
        with pytest.raises(SkillError):
            c.check("skill: x\n", name="<cmd/load>", base_dir=str(tmp_path))  # up and ready
        threading.Timer(0.2, lambda: os.kill(c._proc.pid, signal.SIGKILL)).start()
        with pytest.raises(WireError) as info:
            c.check(toggles(20), name="<cmd/load>", base_dir=str(tmp_path))
        assert info.value.code == "limit" and "died" in str(info.value)
        with pytest.raises(SkillError, match="unknown key"):
            c.check("skill: x\nrobot: panda\nbogus: 1\n", name="<cmd/load>", base_dir=str(tmp_path))
    finally:
        c.close()
