"""Petri net semantics: fork/join, final markings, one hop per tick, conflicts, capacity,
and equivalence with the automaton on a sequential skill."""
import numpy as np
from hypothesis import given, settings, strategies as st

from motorik.tasks import Snapshot, load_skill, loads_skill

HEAD = """
skill: t
robot: panda
constants: {goal: [0.5, 0.0, 0.4]}
primitives:
  a: {frame: panda_hand, discrete: {goal: goal}, done_when: {phase: 0.99}}
  b: {joints: [0, 1], discrete: {goal: [0.1, 0.2]}, priority: 1, done_when: {phase: 0.99}}
  c: {frame: panda_hand, discrete: {goal: goal}, done_when: {timeout: 0.05}}
"""


def snap(t, **phase):
    return Snapshot(t=t, q=np.zeros(7), qd=np.zeros(7), phase=phase,
                    frames={"panda_hand": np.array([0.5, 0.0, 0.4])})


def test_fork_starts_both_in_one_tick_and_join_waits_for_both():
    sk = load_skill("skills/fork_join.yaml")
    g = sk.graph
    g.reset()
    s = g.step(snap(0.0))
    assert s.label == "ready" and s.active == () and not s.done
    s = g.step(snap(0.001))
    assert s.label == "reaching+posing" and s.started == ("reach", "posture")
    target = sk.constants["target"]
    # reach arrived (within 1 mm of its goal, slow) long before the posture: no join yet
    S = snap(0.002, reach=0.9, posture=0.5)
    S.goals, S.goal_dist, S.speeds = {"reach": target}, {"reach": 0.0005}, {"reach": 0.001}
    s = g.step(S)
    assert s.label == "reaching+posing" and s.events == ("reach.done",)
    S = snap(0.003, reach=0.9, posture=0.995)
    S.goals, S.goal_dist, S.speeds = {"reach": target}, {"reach": 0.0005}, {"reach": 0.001}
    s = g.step(S)
    assert s.label == "holding" and s.events == ("posture.done",)
    assert s.started == ("hold",) and s.stopped == ("reach",)  # posture continues through the join
    np.testing.assert_array_equal(s.resets["hold"]["g"], target)  # the hold keeps the reach's goal
    assert [tr[1:4] for tr in s.transitions] == [("join", "reaching+posing", "holding")]
    assert not s.done
    S.t = 1.2  # hold: timeout 1.0 s since it started at t = 0.003; posture done: the final hold ends
    s = g.step(S)
    assert s.label == "holding" and s.done and s.active == ("hold", "posture")


def test_tokens_move_one_hop_per_tick_and_conflicts_go_to_the_first_transition():
    sk = loads_skill(HEAD + """
petri:
  places: {p0: {active: a}, p1: {active: b}, p2: {active: c}, p3: null}
  marking: [p0]
  transitions:
    t01: {in: p0, out: p1}
    t12: {in: p1, out: p2}
    t23: {in: p2, out: p3}
    steal: {in: p1, out: p3}     # shares p1 with t12, declared later: never wins
  final: [p3]
""")
    g = sk.graph
    g.reset()
    labels = [g.step(snap(i * 1e-3)).label for i in range(5)]
    assert labels == ["p0", "p1", "p2", "p3", "p3"]


def test_multiple_tokens_capacity_and_label():
    sk = loads_skill(HEAD + """
petri:
  places: {src: null, buf: {active: a, capacity: 2}, out: null}
  marking: {src: 3}
  transitions:
    feed: {in: src, out: buf}
    drain: {in: {buf: 2}, out: out, when: "t > 0.0105"}
  final: [{out: 1, buf: 1}]
""")
    g = sk.graph
    g.reset()
    labels = [g.step(snap(i * 0.01)).label for i in range(5)]
    # feed moves one token per tick until buf is full (capacity 2), drain needs 2 tokens
    assert labels == ["src*3", "src*2+buf", "src+buf*2", "src+out", "buf+out"]
    assert g.marking == {"buf": 1, "out": 1} and not g.done  # final, but buf's primitive a still runs
    assert g.step(snap(0.05, a=1.0)).done and g.done


def test_final_marking_sets_done_and_a_primitive_in_two_places_is_active_once():
    sk = loads_skill(HEAD + """
petri:
  places: {x: {active: [a, b]}, y: {active: [a]}, z: {active: [a]}}
  marking: [x, y]
  transitions:
    go: {in: [x, y], out: z, when: {done: b}}
  final: [z]
""")
    g = sk.graph
    g.reset()
    s = g.step(snap(0.0))
    assert s.active == ("a", "b") and s.started == ("a", "b")
    s = g.step(snap(0.001, a=1.0, b=1.0))  # a stays active across the switch, already done
    assert s.label == "z" and s.done and s.stopped == ("b",) and s.started == ()


SEQ_AUT = HEAD + """
learnable: {s1: {init: 0.8, low: 0.5, high: 1.0}}
automaton:
  modes:
    A: {active: [a, b], exits: [{to: B, when: {phase: {a: s1}}, reset: {c: {g: "pos('panda_hand')"}}}]}
    B: {active: [b, c], exits: [{to: C, when: {any: [{done: c}, {event: skip}]}}]}
    C: {active: [b], exits: [{to: D, when: "done('b') and t > 0.02"}]}
    D: {final: true}
"""
SEQ_NET = HEAD + """
learnable: {s1: {init: 0.8, low: 0.5, high: 1.0}}
petri:
  places: {A: {active: [a, b]}, B: {active: [b, c]}, C: {active: [b]}, D: null}
  marking: [A]
  transitions:
    ab: {in: A, out: B, when: {phase: {a: s1}}, reset: {c: {g: "pos('panda_hand')"}}}
    bc: {in: B, out: C, when: {any: [{done: c}, {event: skip}]}}
    cd: {in: C, out: D, when: "done('b') and t > 0.02"}
  final: [D]
"""


@settings(max_examples=60, derandomize=True, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1), st.booleans()), min_size=1, max_size=60),
       st.floats(0.5, 1.0))
def test_automaton_and_petri_net_of_the_same_sequential_skill_agree(trace, s1):
    aut, net = loads_skill(SEQ_AUT), loads_skill(SEQ_NET)
    aut.set_parameter("s1", s1)
    net.set_parameter("s1", s1)
    aut.graph.reset()
    net.graph.reset()
    for i, (pa, pb, skip) in enumerate(trace):
        S = Snapshot(t=i * 1e-3, phase={"a": pa, "b": pb}, frames={"panda_hand": np.array([0.1, 0.2, 0.3 + pa])},
                     events=frozenset({"skip"} if skip else ()))
        x, y = aut.graph.step(S), net.graph.step(S)
        assert (x.active, x.started, x.stopped, x.events, x.done, x.label) == \
               (y.active, y.started, y.stopped, y.events, y.done, y.label)
        assert x.resets.keys() == y.resets.keys()
        for k in x.resets:
            np.testing.assert_array_equal(x.resets[k]["g"], y.resets[k]["g"])


def test_place_invariant_moves_tokens_to_the_fallback_place():
    sk = loads_skill(HEAD + """
petri:
  places:
    p: {active: [a, b], invariant: "q[0] < 1", on_violation: safe}
    safe: {active: b}
  marking: [p]
  transitions: {never: {in: p, out: safe, when: false}}
  final: [safe]
""")
    g = sk.graph
    g.reset()
    g.step(snap(0.0))
    S = snap(0.001)
    S.q = np.full(7, 2.0)
    s = g.step(S)
    assert s.label == "safe" and s.events == ("p.violated",) and s.stopped == ("a",) and not s.done
    assert s.transitions[0][1:5] == ("p.violated", "p", "safe", "not (q[0] < 1)")
    S = snap(0.002, b=1.0)
    S.q = np.full(7, 2.0)
    assert g.step(S).done  # the final place's primitive b is done
