"""The daemon's state machine is explicit, and what it replies is what the robot does (issue 17).

An in-process daemon in fast mode; the test thread is the loop's thread, so commands run
inline and ticks are driven by hand (``tick``: one `Runtime.tick` and the safe point).
Every tick record is kept: the state stream (``label``) is compared with the replies.
"""
from __future__ import annotations

import os
import shutil
import threading

import numpy as np
import orjson
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule, run_state_machine_as_test

from abuse_cases import short_reach, surrogate_name
from motorik.errors import MotorikError
from motorik.robots import load_robot
from motorik.runtime.io import endpoint, free_port, open_session
from motorik.runtime.io.errors import WireError
from motorik.runtime.loop.tick import RuntimeConfig
from motorik.runtime.service.daemon import VERBS, Daemon
from motorik.runtime.service.daemon_states import ACTIVE, TRANSITIONS, State, next_state
from motorik.tasks.errors import SkillError

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
FAULTY = short_reach("faulty").replace('when: "done(\'reach\')"', 'when: "1 / (t - t) > 0"')
MODES = {"short": {"reach", "hold"}, "other": {"reach", "hold"}, "faulty": {"reach"}, "reach": {"reach", "hold"}}


@pytest.fixture(scope="module")
def daemon(tmp_path_factory):
    skills = tmp_path_factory.mktemp("skills")
    (skills / "short.yaml").write_text(short_reach("short"))
    (skills / "other.yaml").write_text(short_reach("other", 0.08))
    (skills / "faulty.yaml").write_text(FAULTY)
    shutil.copy(os.path.join(ROOT, "skills", "reach.yaml"), skills)
    session = open_session(listen=endpoint(free_port()))
    d = Daemon(load_robot("panda"), session, skill_dirs=[skills], log_dir=str(tmp_path_factory.mktemp("logs")),
               config=RuntimeConfig(realtime=False))
    d.records, d.events = [], []
    sink = d.runtime.on_record
    d.runtime.on_record = lambda r: (sink(r), d.records.append((d.state, r)))
    ev = d.runtime.on_event
    d.runtime.on_event = lambda t, k, m: (ev(t, k, m), d.events.append(k))
    yield d
    d.close()
    session.close()


def tick(d, n=1):
    for _ in range(n):
        d.runtime.tick()
        d._between()


def from_client(d, verb, body):
    """Run a command the way a transport does: on another thread, applied at the safe point
    while this (the loop's) thread ticks."""
    box = {}
    t = threading.Thread(target=lambda: box.update(r=d.handle(verb, body)))
    t.start()
    while t.is_alive():
        tick(d)
    t.join()
    return box["r"]


def run_until(d, pred, limit=5000):
    for k in range(1, limit + 1):
        tick(d)
        if pred():
            return k
    raise AssertionError(f"not reached within {limit} ticks (state {d.state})")


def expected_labels(state: State, skill: str | None):
    if state is State.RUNNING:
        return MODES[skill]
    return {State.PAUSED: {"paused"}, State.HOLDING: {"holding"}, State.FAULT: {"safe_hold"}}.get(state, {"idle"})


# -- the table -------------------------------------------------------------------------------
def test_every_state_is_reachable_and_none_is_a_trap():
    reach = {State.IDLE}
    frontier = [State.IDLE]
    while frontier:
        s = frontier.pop()
        for (a, _), b in TRANSITIONS.items():
            if a is s and b not in reach:
                reach.add(b)
                frontier.append(b)
    assert reach == set(State)
    for s in State:  # every state can be left by a client (load always works)
        assert {v for (a, v) in TRANSITIONS if a is s} & {"load", "start", "stop", "resume"}


def test_a_verb_out_of_place_is_a_conflict_that_says_what_would_do():
    with pytest.raises(WireError) as info:
        next_state(State.DONE, "pause")
    assert info.value.code == "conflict" and "has finished" in str(info.value) and "start" in str(info.value)
    with pytest.raises(WireError, match="no skill is loaded"):
        next_state(State.IDLE, "start")


# -- the findings ------------------------------------------------------------------------------
def test_restart_after_completion_runs_the_skill_again(daemon):
    d = daemon
    d.handle("stop", {})
    r = d.handle("load", {"path": "short.yaml", "start": True})
    assert r["state"] == "running" and r["did"].endswith("and started it")
    run_until(d, lambda: d.state is State.DONE)
    first = d.handle("status", {})["run_ticks"]
    assert first > 100 and d.events[-1] == "done"
    r = d.handle("start", {})
    assert (r["previous"], r["state"], r["did"]) == ("done", "running", "started skill 'short' again")
    tick(d)
    assert d.state is State.RUNNING and d.records[-1][1].label == "reach"  # was: 'done' at once, 0 ticks
    run_until(d, lambda: d.state is State.DONE)
    second = d.handle("status", {})["run_ticks"]
    assert abs(second - first) <= 5  # the same skill from a nearby state: about as long
    # and from a client thread, applied at the safe point between two ticks
    r = from_client(d, "start", {})
    assert (r["previous"], r["state"]) == ("done", "running")
    run_until(d, lambda: d.state is State.DONE)
    assert abs(d.handle("status", {})["run_ticks"] - first) <= 5


def test_a_failed_start_leaves_the_robot_still(daemon, tmp_path):
    d = daemon
    d.handle("stop", {})
    d.handle("load", {"path": "reach.yaml"})
    blocker = tmp_path / "file"
    blocker.write_text("")
    saved, d.log_dir = d.log_dir, blocker / "logs"  # cannot be created: a file is in the way
    try:
        q, qd = (x.copy() for x in d.runtime.sim.state())
        tick(d, 300)  # the twin: what the idle robot does from here without the start
        untouched = d.runtime.sim.state()[0].copy()
        d.runtime.sim.set_state(q, qd)
        with pytest.raises(WireError) as info:
            d.handle("start", {})
        assert info.value.code == "storage" and "nothing started" in str(info.value)
        assert d.handle("status", {})["state"] == "loaded"
        n = len(d.records)
        tick(d, 300)
        assert {r.label for _, r in d.records[n:]} == {"idle"}
        # was: an error reply, status 'idle', and the arm moving under the skill
        np.testing.assert_array_equal(d.runtime.sim.state()[0], untouched)
    finally:
        d.log_dir = saved


def test_a_lone_surrogate_is_refused_at_load_and_replies_stay_json(daemon):
    d = daemon
    with pytest.raises(SkillError) as info:
        d.handle("load", {"yaml": surrogate_name()})
    assert str(info.value).startswith("<cmd/load>:1:8: lone surrogate U+D800")
    orjson.dumps(d.handle("status", {}))  # was: 'internal TypeError' on every reply


def test_a_fault_is_a_state_and_start_clears_it(daemon):
    d = daemon
    d.handle("load", {"path": "faulty.yaml", "start": True})
    run_until(d, lambda: d.state is State.FAULT)
    s = d.handle("status", {})
    assert s["state"] == "fault" and "ZeroDivisionError" in s["fault"] and s["label"] == "safe_hold"
    with pytest.raises(WireError, match="safe hold after a fault"):
        d.handle("pause", {})
    r = d.handle("stop", {})
    assert (r["previous"], r["state"], r["fault"]) == ("fault", "loaded", "")


# -- the property: replies and the state stream agree over any command sequence -------------------
class Commands(RuleBasedStateMachine):
    d: Daemon = None

    @initialize()
    def start_clean(self):
        # the same start for every example (the robot at rest in its initial posture), so
        # that hypothesis can replay and shrink a failing sequence
        self.d.handle("stop", {})
        self.d.loaded, self.d.state = None, State.IDLE  # no verb unloads: reset by hand, for the test
        self.d.runtime.reset()
        self.d.records.clear()

    def command(self, verb, body):
        d = self.d
        before, loaded = d.state, getattr(d.loaded, "name", None)
        try:
            r = d.handle(verb, body)
        except MotorikError as exc:
            # refused: nothing changed (a load may refuse after... nothing: it checks before it installs)
            assert d.state is before, f"{verb} {body} refused ({exc}) but the state went {before} -> {d.state}"
            if getattr(exc, "code", "") == "conflict" and verb not in ("event", "set"):
                assert (before, verb) not in TRANSITIONS or verb == "start" and loaded is None
            return
        assert r["state"] == str(d.state) and r["previous"] == str(before) and r["did"]
        if verb == "load" and r["reloaded"]:
            assert before in ACTIVE and d.state is before and r["skill"] == loaded
        elif verb in ("status", "set", "event"):
            assert d.state is before
        else:
            want = next_state(before, verb)
            if verb == "load" and body.get("start"):
                want = State.RUNNING
            assert d.state is want, f"{verb} in {before}: {d.state}, table says {want}"

    @rule(name=st.sampled_from(["short", "other", "faulty"]), start=st.booleans())
    def load(self, name, start):
        self.command("load", {"path": f"{name}.yaml", "start": start})

    @rule(verb=st.sampled_from([v for v in VERBS if v not in ("load", "set", "event")]))
    def simple(self, verb):
        self.command(verb, {})

    @rule()
    def event(self):
        self.command("event", {"name": "poke"})

    @rule()
    def hold(self):
        before = self.d.state
        self.d.hold("test")
        assert self.d.state is (State.HOLDING if before in ACTIVE else before)

    @rule(n=st.integers(1, 250))
    def ticks(self, n):
        d = self.d
        for _ in range(n):
            before = d.state
            d.runtime.tick()
            state_in_tick, record = d.records[-1]
            d._between()
            # the state stream: what the tick did is what the state said before it (or the
            # fault the tick itself ran into: the next safe point makes it the state)
            # (a hold is the safe hold with its reason in `fault` and its own label; a fault of
            # the tick during a hold replaces it)
            if record.fault and state_in_tick in ACTIVE:
                want = {"holding", "safe_hold"} if state_in_tick is State.HOLDING else {"safe_hold"}
            else:
                want = expected_labels(state_in_tick, getattr(d.loaded, "name", None))
            assert record.label in want, (state_in_tick, record.label)
            # done and fault come from the tick, and only from it
            if d.state is not before:
                assert (before, d.state) in ((State.RUNNING, State.DONE), (State.RUNNING, State.FAULT),
                                             (State.PAUSED, State.FAULT), (State.HOLDING, State.FAULT))
                assert record.done or record.fault
            elif before is State.RUNNING and record.done and d._run_ticks > 1:
                raise AssertionError("the skill reported done but the daemon still says running")

    @invariant()
    def status_is_the_state(self):
        assert self.d.status()["state"] == str(self.d.state)


def test_replies_and_the_state_stream_agree(daemon):
    Commands.d = daemon
    run_state_machine_as_test(Commands, settings=settings(
        max_examples=25, stateful_step_count=20, deadline=None, derandomize=True,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]))
