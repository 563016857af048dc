"""Large Petri nets cost their size to check and to load, not its square or cube (issue 24, item 9).

The campaign: a 2000-place chain was refused by the checker's 10 s budget (`motorik check`:
23 s) because every new marking was compared place by place with each of its ancestors
(N^3); one place with 10^9 tokens took 13.9 s for the same reason; a 3000-place fork/join
left the whole YAML tree of each load (18 000 objects) to the cyclic collector, whose full
collections stalled the tick. Work is counted here, never timed.
"""
import gc

from abuse_cases import chain, fork_join, many_tokens
from motorik.tasks import input_limits as limits
from motorik.tasks.analysis import analyse, path, reachability
from motorik.tasks.loader import loads_with_problems


def loads_skill(text, name, analyse=False):
    skill, P = loads_with_problems(text, name, ".", analyse=analyse)
    P.raise_if_errors()
    return skill


def test_a_1000_place_chain_is_explored_whole_in_linear_work():
    net = loads_skill(chain(1000), "<chain>", analyse=False).graph
    G, unbounded, complete = reachability(net, work=3 * 1000)  # on main: 999 transitions tested per marking
    assert complete and not unbounded and len(G) == 1000
    last = max(G.nodes, key=lambda m: m.index(1))
    assert path(G, last) == tuple(f"t{i}" for i in range(999))


def test_a_billion_tokens_reach_the_marking_limit_not_the_work_limit():
    net = loads_skill(many_tokens(10**9), "<tokens>", analyse=False).graph
    G, unbounded, complete = reachability(net)
    # each marking was walked back through all its ancestors (2 M comparisons after 2000
    # markings on main); none holds fewer tokens, so none is compared now
    assert not complete and not unbounded and len(G) == limits.PETRI_MARKINGS


def test_a_pumpable_marking_is_still_found_unbounded():
    text = ("skill: pump\nrobot: panda\nprimitives:\n  p: {joints: [0], discrete: {goal: [0.0]}}\n"
            "petri:\n  places:\n    a: {active: p}\n    pile:\n    z:\n  marking: [a]\n"
            "  transitions:\n    grow: {in: a, out: [a, pile]}\n    end: {in: a, out: z}\n  final: [z]\n")
    net = loads_skill(text, "<pump>", analyse=False).graph
    _, unbounded, _ = reachability(net)
    assert unbounded == {net.places["pile"]._i}


def test_a_1000_place_fork_join_checks_clean_and_leaves_no_cyclic_garbage():
    text = fork_join(1000)
    gc.collect()
    was = gc.isenabled()
    gc.disable()
    try:
        skill = loads_skill(text, "<fj>", analyse=False)
        found = gc.collect()  # what only the cyclic collector could free
    finally:
        if was:
            gc.enable()
    # the recursive closure of tasks.merge.resolve_bases held the YAML tree: 6 000 objects on main (18 097 at 3000 places)
    assert found < 100, found
    problems = analyse(skill)
    assert not [p for p in problems if p.severity == "error"], problems
    G, _, complete = reachability(skill.graph)
    assert complete and len(G) == 3
