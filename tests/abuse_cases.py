"""The hostile skills of the issue-17 campaign, as generators (tests/test_abuse_*.py, bench/abuse.py).

Each returns YAML text; none is large to send (the description bomb excepted), all of them
were accepted or took the daemon down before the limits of `motorik.tasks.input_limits`.
"""
from __future__ import annotations

_GRAPH = "automaton:\n  modes:\n    m: {active: [p], final: true}\n"
_PRIM = "primitives:\n  p: {joints: [0], discrete: {goal: [0.0], duration: 1.0}}\n"


def billion_laughs(levels: int = 10, width: int = 10) -> str:
    """Ten levels of ten aliases: ~600 bytes that expand to width**levels = 10^10 nodes."""
    lines = ["a0: &a0 [" + ", ".join(["lol"] * width) + "]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    lines += [f"skill: *a{levels - 1}", "robot: panda"]
    return "\n".join(lines) + "\n"


def many_aliases(n: int = 1001) -> str:
    """`n` aliases of one scalar: small when expanded, but over the alias count."""
    return "x: &x 1\nconstants:\n" + "".join(f"  c{i}: *x\n" for i in range(n)) + "skill: a\nrobot: panda\n" + _PRIM + _GRAPH


def recursive_alias() -> str:
    return "skill: &s [*s]\nrobot: panda\n" + _PRIM + _GRAPH


def inlining_bomb(n: int = 28) -> str:
    """`n` primitives whose done_when names the next one twice: 2^n inlined copies."""
    out = ["skill: bomb", "robot: panda", "primitives:"]
    for i in range(n):
        out += [f"  p{i}:", "    joints: [0]", "    discrete: {goal: [0.0], duration: 1.0}"]
        if i + 1 < n:
            out.append(f"    done_when: \"done('p{i + 1}') and done('p{i + 1}')\"")
    out += ["automaton:", "  modes:", "    m:", "      active: [p0]", "      final: true"]
    return "\n".join(out) + "\n"


def big_basis(n_basis: int = 10_000_000) -> str:
    return ("skill: big\nrobot: panda\nprimitives:\n"
            f"  p: {{joints: [0], discrete: {{goal: [0.0], duration: 1.0, n_basis: {n_basis}}}}}\n" + _GRAPH)


def many_weights(n_prims: int = 6, n_basis: int = 5000) -> str:
    """Each primitive within N_BASIS, all of them together over PRIMITIVE_PARAMS (7 joints each)."""
    prims = "".join(f"  p{i}: {{joints: [0, 1, 2, 3, 4, 5, 6], discrete: {{n_basis: {n_basis}}}}}\n" for i in range(n_prims))
    return ("skill: weights\nrobot: panda\nprimitives:\n" + prims
            + "automaton:\n  modes:\n    m: {active: [" + ", ".join(f"p{i}" for i in range(n_prims)) + "], final: true}\n")


def big_description(chars: int = 10 << 20) -> str:
    return "skill: desc\nrobot: panda\ndescription: " + "x" * chars + "\n" + _PRIM + _GRAPH


def toggles(n: int = 20) -> str:
    """A Petri net of `n` independent on/off toggles: 2^n markings, no deadlock at all."""
    out = ["skill: toggles", "robot: panda", "primitives:", "  p: {joints: [0], discrete: {goal: [0.0]}}",
           "petri:", "  places:", "    start: {active: p}"]
    for i in range(n):
        out += [f"    off{i}:", f"    on{i}:"]
    out.append("  marking: [start, " + ", ".join(f"off{i}" for i in range(n)) + "]")
    out.append("  transitions:")
    for i in range(n):
        out += [f"    up{i}: {{in: off{i}, out: on{i}}}", f"    down{i}: {{in: on{i}, out: off{i}}}"]
    out.append("  final: [[start, " + ", ".join(f"on{i}" for i in range(n)) + "]]")
    return "\n".join(out) + "\n"


def surrogate_name() -> str:
    return 'skill: "\\ud800"\nrobot: panda\n' + _PRIM + _GRAPH


def opposite_goals(priority_right: int = 0) -> str:
    """Two frame primitives pulling the hand to mirrored goals, at equal priority by default."""
    return ("skill: tug\nrobot: panda\nprimitives:\n"
            "  left: {frame: panda_hand, discrete: {goal: [0.5, 0.3, 0.4], duration: 1.0}}\n"
            f"  right: {{frame: panda_hand, discrete: {{goal: [0.5, -0.3, 0.4], duration: 1.0}}, priority: {priority_right}}}\n"
            "automaton:\n  modes:\n    pull: {active: [left, right], final: true}\n")


def naming_file(path: str) -> str:
    """A skill whose only primitive comes from ``file: <path>``."""
    return f"skill: f\nrobot: panda\nprimitives:\n  p:\n    joints: [0]\n    file: '{path}'\n" + _GRAPH


def naming_library(directory: str, name: str = "stroke") -> str:
    return (f"skill: l\nrobot: panda\nprimitives:\n  p:\n    joints: [0]\n    library: '{directory}'\n"
            f"    name: {name}\n" + _GRAPH)


def short_reach(name: str = "short", duration: float = 0.05) -> str:
    """A skill that finishes in ~0.1 s of simulated time (reach then a short hold)."""
    return f"""skill: {name}
robot: panda
primitives:
  reach: {{joints: [0], discrete: {{goal: [0.05], duration: {duration}}}, done_when: {{phase: 1.0}}}}
  hold: {{joints: [0], discrete: {{goal: [0.05], duration: {duration}}}, done_when: {{timeout: {duration}}}}}
automaton:
  modes:
    reach:
      active: [reach]
      exits: [{{to: hold, when: "done('reach')"}}]
    hold: {{active: [hold], final: true}}
"""


def fork_join(n: int = 3000, name: str = "forkjoin") -> str:
    """A Petri net that forks one token into `n` places and joins them again: `n` + 2 places,
    2 transitions (each with `n` arcs), 3 markings; ~24 bytes a place (3000 places: 72 KB)."""
    mids = [f"m{i}" for i in range(n)]
    out = [f"skill: {name}", "robot: panda", "primitives:",
           "  p: {joints: [0], discrete: {goal: [0.0], duration: 0.05}}", "petri:", "  places:",
           "    a: {active: p}", "    z: {active: p}"]
    out += [f"    {m}:" for m in mids]
    out += ["  marking: [a]", "  transitions:",
            "    fork: {in: a, out: [" + ", ".join(mids) + "], when: \"done('p')\"}",
            "    join: {in: [" + ", ".join(mids) + "], out: z}", "  final: [z]"]
    return "\n".join(out) + "\n"


def chain(n: int = 2000, name: str = "chain") -> str:
    """A Petri net of `n` places in a row, one token passed along: `n` markings."""
    out = [f"skill: {name}", "robot: panda", "primitives:", "  p: {joints: [0], discrete: {goal: [0.0], duration: 0.05}}",
           "petri:", "  places:", "    c0: {active: p}"]
    out += [f"    c{i}:" for i in range(1, n)]
    out += ["  marking: [c0]", "  transitions:"]
    out += [f"    t{i}: {{in: c{i}, out: c{i + 1}}}" for i in range(n - 1)]
    out.append(f"  final: [c{n - 1}]")
    return "\n".join(out) + "\n"


def many_tokens(k: int = 10**9, name: str = "tokens") -> str:
    """One place holding `k` tokens, drained one at a time into another."""
    return (f"skill: {name}\nrobot: panda\nprimitives:\n  p: {{joints: [0], discrete: {{goal: [0.0]}}}}\n"
            "petri:\n  places:\n    a: {active: p}\n    b:\n"
            f"  marking: {{a: {k}}}\n  transitions:\n    t: {{in: a, out: b}}\n  final: [{{b: {k}}}]\n")


# the hostile loads of bench/abuse.py, each with the limit its error reply must name over the wire
HOSTILE = {
    "billion_laughs": (billion_laughs, "YAML_NODES"),
    "inlining_bomb": (inlining_bomb, "EXPR_NODES"),
    "n_basis_1e7": (big_basis, "N_BASIS"),
    "description_10MB": (big_description, "BODY_BYTES"),  # refused by size before it is even decoded
    "description_512KB": (lambda: big_description(512 << 10), "DESCRIPTION_CHARS"),
}
