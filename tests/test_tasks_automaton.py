"""Hybrid automaton semantics: sequencing, superposition, resets, invariants, events."""
import numpy as np
import pytest

from motorik.primitives import DiscreteDMP
from motorik.tasks import InvariantViolation, SkillError, Snapshot, loads_skill

HEAD = """
skill: t
robot: panda
constants: {goal: [0.5, 0.0, 0.4], home: [0.4, 0.0, 0.5]}
"""

SEQ = HEAD + """
primitives:
  reach: {frame: panda_hand, discrete: {goal: goal, duration: 1.0}, done_when: {phase: 0.99}}
  hold: {frame: panda_hand, discrete: {duration: 0.5}, done_when: {timeout: 0.2}}
  posture: {joints: [0, 1, 2, 3, 4, 5, 6], discrete: {goal: [0, -0.785, 0, -2.356, 0, 1.571, 0.785]}, priority: 1}
automaton:
  modes:
    reach:
      active: [reach, posture]
      exits: [{to: hold, when: "phase('reach') >= learn(switch, 0.9, 0.5, 1.0)",
               reset: {hold: {g: "pos('panda_hand')"}}}]
    hold: {active: [hold, posture], final: true}
"""


def snap(t, phase=0.0, hand=(0.4, 0.0, 0.5), events=(), **kw):
    return Snapshot(t=t, q=np.zeros(7), qd=np.zeros(7), phase={"reach": phase, **kw.pop("phases", {})},
                    frames={"panda_hand": np.array(hand, dtype=float)}, events=frozenset(events), **kw)


def run(graph, phases, dt=0.01, **kw):
    graph.reset()
    return [graph.step(snap(i * dt, p, **kw)) for i, p in enumerate(phases)]


def test_first_step_starts_the_start_mode_without_evaluating_guards():
    g = loads_skill(SEQ).graph
    s = g.step(snap(0.0, phase=1.0))  # the guard is already true: it must wait one tick
    assert s.label == "reach" and s.started == ("reach", "posture") and not s.done
    s = g.step(snap(0.01, phase=1.0))
    assert s.label == "hold" and s.started == ("hold",) and s.stopped == ("reach",)


def test_sequencing_switches_in_the_tick_the_guard_becomes_true():
    g = loads_skill(SEQ).graph
    phases = np.linspace(0, 1, 101)
    steps = run(g, phases)
    switch = next(i for i, s in enumerate(steps) if s.label == "hold")
    assert switch == int(np.argmax(phases >= 0.9))
    assert all(s.label == "reach" and not s.done for s in steps[:switch])
    assert all(s.label == "hold" for s in steps[switch:])
    assert sum(bool(s.started) for s in steps) == 2  # the start and the switch


def test_a_final_mode_holds_until_its_primitives_are_done():
    # hold: done_when timeout 0.2 s; posture has no done_when: its DMP's own end flag
    g = loads_skill(SEQ).graph
    g.reset()
    steps, t = [], 0.0
    for i in range(200):
        t = i * 0.01
        posture_done = t >= 1.2
        steps.append(g.step(snap(t, min(1.0, t), done={"posture": posture_done})))
    entered = next(i for i, s in enumerate(steps) if s.label == "hold")
    first_done = next(i for i, s in enumerate(steps) if s.done)
    # hold entered at t = 0.90 s; its timeout at 1.10 s; posture's end at 1.20 s: the later wins
    assert entered == 90 and first_done == 120
    assert not any(s.done for s in steps[:first_done]) and all(s.done for s in steps[first_done:])
    assert g.done


def test_a_final_mode_without_primitives_completes_on_entry():
    sk = loads_skill(HEAD + """
primitives:
  reach: {frame: panda_hand, discrete: {goal: goal}}
automaton:
  modes:
    a: {active: [reach], exits: [{to: end, when: "phase('reach') > 0.5"}]}
    end: {final: true}
""")
    steps = run(sk.graph, [0.0, 0.6, 0.6])
    assert [s.done for s in steps] == [False, True, True]


def test_superposition_orders_by_priority_then_declaration():
    sk = loads_skill(HEAD + """
primitives:
  low: {joints: [0, 1], discrete: {goal: [0, 0]}, priority: 2}
  a: {frame: panda_hand, discrete: {goal: goal}, priority: 0}
  mid: {joints: [2], discrete: {goal: [0]}, priority: 1, weight: 0.5}
  b: {frame: panda_hand, discrete: {goal: home}, priority: 0, weight: 3}
automaton:
  modes: {m: {active: [low, mid, b, a], final: true}}
""")
    s = sk.graph.step(snap(0.0))
    assert s.active == ("a", "b", "mid", "low")
    assert [sk.primitives[n].priority for n in s.active] == [0, 0, 1, 2]
    assert sk.primitives["b"].weight == 3.0 and sk.primitives["mid"].weight == 0.5


def test_a_primitive_active_in_both_modes_continues_unless_restarted():
    g = loads_skill(SEQ).graph
    steps = run(g, [0, 0.95])
    assert "posture" in steps[1].active and "posture" not in steps[1].started
    sk = loads_skill(SEQ.replace("reset: {hold:", "restart: [posture], reset: {hold:"))
    steps = run(sk.graph, [0, 0.95])
    assert steps[1].started == ("hold", "posture")


def test_resets_are_evaluated_on_the_switch_tick_and_copied():
    g = loads_skill(SEQ).graph
    g.reset()
    g.step(snap(0.0, 0.0))
    hand = np.array([0.49, 0.01, 0.41])
    s0 = snap(0.01, 0.95)
    s0.frames["panda_hand"] = hand
    s = g.step(s0)
    np.testing.assert_array_equal(s.resets["hold"]["g"], [0.49, 0.01, 0.41])
    hand[:] = 0.0  # the runtime overwrites its arrays in place next tick
    np.testing.assert_array_equal(s.resets["hold"]["g"], [0.49, 0.01, 0.41])


def test_edge_reset_wins_over_the_targets_entry_reset():
    text = SEQ.replace("hold: {active: [hold, posture], final: true}",
                       "hold: {active: [hold, posture], final: true, reset: {hold: {g: home, tau: 2.0}}}")
    s = run(loads_skill(text).graph, [0, 0.95], hand=(0.3, 0.2, 0.1))[1]
    np.testing.assert_array_equal(s.resets["hold"]["g"], [0.3, 0.2, 0.1])  # the edge's
    assert s.resets["hold"]["tau"] == 2.0  # the entry reset's other parameter stays


def test_learnable_switch_phase_moves_the_switch():
    sk = loads_skill(SEQ)
    phases = np.linspace(0, 1, 101)
    first = lambda: next(i for i, s in enumerate(run(sk.graph, phases)) if s.label == "hold")
    assert sk.parameters == {"switch": 0.9}
    assert first() == 90
    sk.set_parameter("switch", 0.6)
    assert first() == 60
    with pytest.raises(SkillError, match=r"<string>:\d+:\d+: parameter 'switch' = 0.2 outside \[0.5, 1.0\]"):
        sk.set_parameter("switch", 0.2)
    with pytest.raises(SkillError, match="no learnable parameter 'swich' \\(did you mean 'switch'\\?\\)"):
        sk.set_parameter("swich", 0.7)
    assert sk.parameters == {"switch": 0.6}


def test_internal_done_event_fires_once_and_external_events_pass_through():
    text = SEQ.replace("phase('reach') >= learn(switch, 0.9, 0.5, 1.0)", "event('go') and done('reach')")
    g = loads_skill(text).graph
    g.reset()
    g.step(snap(0.0))
    evs = [g.step(snap(0.01 * i, p)).events for i, p in enumerate([0.5, 0.99, 0.995, 1.0], 1)]
    assert evs == [(), ("reach.done",), (), ()]
    s = g.step(snap(0.05, 1.0, events=("go", "beep")))
    assert s.label == "hold" and s.events == ("beep", "go")


def test_time_in_mode_and_timeout_criteria():
    sk = loads_skill(HEAD + """
primitives:
  a: {frame: panda_hand, discrete: {goal: goal}}
  b: {frame: panda_hand, discrete: {goal: home}, done_when: {timeout: 0.3}}
automaton:
  modes:
    a: {active: a, exits: [{to: b, when: {timeout: 0.5}}]}
    b: {active: b, exits: [{to: c, when: {done: b}}]}
    c: {final: true}
""")
    g = sk.graph
    g.reset()
    labels = [g.step(snap(round(0.1 * i, 10))).label for i in range(12)]
    # start at t=0; a -> b when time_in_mode >= 0.5 (t=0.5); b done at time_active >= 0.3 (t=0.8)
    assert labels == ["a"] * 5 + ["b"] * 3 + ["c"] * 4


def test_invariant_violation_takes_the_fallback_edge():
    text = SEQ.replace("active: [reach, posture]\n",
                       "active: [reach, posture]\n      invariant: \"pos('panda_hand')[2] > 0.2\"\n"
                       "      on_violation: safe\n") + "    safe: {active: [posture], final: true}\n"
    g = loads_skill(text).graph
    steps = run(g, [0.1, 0.2, 0.3], hand=(0.4, 0.0, 0.1))
    assert steps[1].label == "safe" and steps[1].events == ("reach.violated",)
    assert steps[1].stopped == ("reach",) and steps[1].started == ()


def test_invariant_violation_without_fallback_raises_located():
    text = SEQ.replace("active: [reach, posture]\n",
                       "active: [reach, posture]\n      invariant: \"pos('panda_hand')[2] > 0.2\"\n")
    g = loads_skill(text, name="seq.yaml").graph
    with pytest.raises(InvariantViolation, match=r"seq.yaml:14:19: invariant .* of mode 'reach' violated at t=0.0100"):
        run(g, [0.1, 0.2], hand=(0.4, 0.0, 0.1))


def test_missing_snapshot_entry_is_a_located_error():
    g = loads_skill(SEQ, name="seq.yaml").graph
    g.reset()
    g.step(snap(0.0, 0.0))
    bad = Snapshot(t=0.01, phase={"reach": 0.95})  # no frames: the reset needs pos('panda_hand')
    with pytest.raises(SkillError, match=r"seq.yaml:\d+:\d+: evaluating \"pos\('panda_hand'\)\""):
        g.step(bad)


def test_continuous_start_with_real_dmps():
    """The runtime's recipe: a started primitive restarts from the current state, then its
    resets apply. With a kinematic 'robot' that follows the active DMP exactly, the hand
    path must stay continuous across the switch (no jump) and end at the hold goal."""
    sk = loads_skill(SEQ)
    dmps = {n: sk.primitives[n].dmp.copy() for n in ("reach", "hold")}
    g = sk.graph
    g.reset()
    y = np.array([0.3, -0.1, 0.6])
    dt = 1e-3
    jumps = []
    switch_y = None
    for k in range(2000):
        S = Snapshot(t=k * dt, q=np.zeros(7), qd=np.zeros(7),
                     phase={n: d.phase for n, d in dmps.items()}, frames={"panda_hand": y.copy()})
        step = g.step(S)
        for n in step.started:
            if n in dmps:
                dmps[n].reset(y0=y)  # continuous start from the current hand position
        for n, params in step.resets.items():
            for p, v in params.items():
                setattr(dmps[n], p, v)
        if "hold" in step.started:
            switch_y = y.copy()
        hand = next(n for n in step.active if n in dmps)
        y_new = dmps[hand].step(dt)[0]
        jumps.append(np.linalg.norm(y_new - y))
        y = np.array(y_new)
    assert switch_y is not None
    # a 0.33 m move in 1 s: at most ~1 mm per 1 ms tick; a restart from the YAML's y0
    # (zeros) would jump by ~0.5 m
    assert max(jumps) < 2e-3
    np.testing.assert_allclose(y, switch_y, atol=1e-3)  # hold's goal = hand at the switch


def test_dmp_instances_are_real_primitives():
    sk = loads_skill(SEQ)
    d = sk.primitives["reach"].dmp
    assert isinstance(d, DiscreteDMP) and d.n_dims == 3
    np.testing.assert_array_equal(d.g, [0.5, 0.0, 0.4])
    assert sk.primitives["posture"].space.indices == tuple(range(7))
    assert sk.primitives["reach"].gains.kd == pytest.approx(20.0)  # 2 sqrt(100)
