"""Generated command sequences for a running daemon (issue 24): tests/test_daemon_property.py, bench/abuse.py.

A sequence is 1-5 commands (``load`` of a small YAML skill carrying generated values, ``set``
of a goal, a duration or a learnable, ``start`` / ``stop`` / ``pause`` / ``resume`` / ``status``),
often after a valid ``load x, start`` so that a load of ``x`` is a hot swap. The values are
what the campaign sent: finite but absurd (1e300, 1e-300, the largest double, denormals),
non-finite, huge integers, and ordinary ones. `judge` says what is wrong with one reply.
"""
from __future__ import annotations

import math
import re

from hypothesis import strategies as st

from motorik.runtime.io import CommandError, call

ABSURD = [1e300, 1e-300, 5e-324, 1.7976931348623157e308, -1e300, 0.0, -1.0, 1e12, 1e-9, 1e6, 1e-3, 2**63 - 1, -(2**63)]
# what a JSON body can carry (the client's encoder takes 64-bit integers at most)
numbers = st.one_of(st.sampled_from(ABSURD), st.floats(allow_nan=True, allow_infinity=True),
                    st.floats(0.01, 5.0), st.integers(-10**6, 10**6))
# a YAML text can carry any integer: 10^30, and one of 5001 digits (over Python's 4300-digit limit)
yaml_numbers = numbers | st.sampled_from([10**30, -(10**30), 10**5000])
names = st.sampled_from(["x", "y"])


def yaml_number(v) -> str:
    """`v` as a YAML scalar, in the spellings a client might use (1.0e12 without a sign too)."""
    if isinstance(v, int):  # str() refuses integers over 4300 digits: spelled out instead
        return str(v) if abs(v) < 10**4000 else "1" + "0" * 5000
    if math.isnan(v):
        return ".nan"
    if math.isinf(v):
        return ".inf" if v > 0 else "-.inf"
    text = repr(v)
    return text.replace("e+", "e") if "e+" in text else text


def skill_yaml(name: str, duration, kp, weight, priority, goal, t_init, period) -> str:
    """A two-mode skill: ``p`` (a joint DMP with the generated duration, gains, weight,
    priority, goal), then ``r`` (a rhythmic one with the generated period) whose duration a
    reset sets from the learnable ``T``."""
    return f"""skill: {name}
robot: panda
learnable:
  T: {yaml_number(t_init)}
primitives:
  p:
    joints: [0]
    discrete: {{goal: [{yaml_number(goal)}], duration: {yaml_number(duration)}}}
    gains: {{kp: {yaml_number(kp)}}}
    weight: {yaml_number(weight)}
    priority: {yaml_number(priority)}
  r:
    joints: [1]
    rhythmic: {{period: {yaml_number(period)}, shape: sine, amplitude: 0.05}}
automaton:
  modes:
    a:
      active: [p]
      exits: [{{to: b, when: "done('p')", reset: {{r: {{tau: T}}}}}}]
    b: {{active: [r], final: true}}
"""


def valid_yaml(name: str = "x") -> str:
    return skill_yaml(name, 0.3, 100.0, 1.0, 0, 0.1, 0.2, 0.5)


sane = st.floats(0.05, 2.0)
loads = st.builds(lambda name, d, kp, w, pr, g, t, per, start: ("load", {"yaml": skill_yaml(name, d, kp, w, pr, g, t, per),
                                                                          "start": start}),
                  names, yaml_numbers | sane, yaml_numbers | st.just(100.0), yaml_numbers | st.just(1.0),
                  yaml_numbers | st.just(0), yaml_numbers | st.just(0.1), yaml_numbers | sane, yaml_numbers | sane,
                  st.booleans())
sets = st.one_of(
    st.builds(lambda p, v: ("set", {"primitive": p, "param": "tau", "value": v}), st.sampled_from(["p", "r"]), numbers),
    st.builds(lambda v: ("set", {"primitive": "p", "param": "g", "value": [v]}), numbers),
    st.builds(lambda v: ("set", {"name": "T", "value": v}), numbers),
)
plain = st.sampled_from([("start", {}), ("stop", {}), ("pause", {}), ("resume", {}), ("status", {}),
                         ("load", {"path": "reach.yaml"})])
commands = st.one_of(loads, sets, plain)
prefix = st.sampled_from([[], [("load", {"yaml": valid_yaml("x"), "start": True})]])
sequences = st.builds(lambda a, b: a + b, prefix, st.lists(commands, min_size=1, max_size=5))

# a located error names where: a skill's <cmd/load>:line:col (or a file's), a field of cmd/<verb>
_LOCATED = re.compile(r"<cmd/load>:\d+:\d+|\.yaml:\d+:\d+|cmd/\w+")


def judge(verb: str, exc: CommandError | None) -> str:
    """"" when a reply is a success or a located error; else what is wrong with it."""
    if exc is None:
        return ""
    if exc.code == "internal":
        return f"internal reply to {verb}: {exc}"
    if exc.code in ("busy", "timeout"):
        return ""  # a paced or saturated desk answers busy; the caller checks the daemon lives
    if not _LOCATED.search(str(exc)):
        return f"unlocated {exc.code} reply to {verb}: {exc}"
    return ""


def send(session, verb: str, body: dict, timeout: float = 30.0) -> tuple[object, CommandError | None]:
    """One command: ``(result, None)`` or ``(None, the error reply)``."""
    try:
        return call(session, "panda", verb, dict(body), timeout=timeout), None
    except CommandError as exc:
        return None, exc
