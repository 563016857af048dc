"""The command desk: bounded, fair per client, a slow load never delays a status (issue 17)."""
import threading
import time

import pytest

from motorik.runtime.io.errors import WireError
from motorik.runtime.service import command_desk
from motorik.runtime.service.command_desk import CommandDesk


class Gate:
    """An execute() whose 'load' blocks until released; records the order of execution."""

    def __init__(self):
        self.open = threading.Event()
        self.order = []
        self.lock = threading.Lock()

    def __call__(self, verb, body):
        with self.lock:
            self.order.append((body.get("client"), verb, body.get("n")))
        if verb == "load" and body.get("block"):
            assert self.open.wait(10.0)
        return {"verb": verb, **body}


def collect():
    replies, done = [], threading.Semaphore(0)

    def reply_for(tag):
        def reply(result, exc):
            replies.append((tag, result, exc))
            done.release()
        return reply
    return replies, done, reply_for


def wait(done, n):
    for _ in range(n):
        assert done.acquire(timeout=10.0)


def test_a_blocked_load_does_not_delay_control_commands():
    gate = Gate()
    desk = CommandDesk(gate)
    replies, done, reply_for = collect()
    try:
        desk.submit("a", "load", {"client": "a", "block": True}, reply_for("load"))
        desk.submit("b", "status", {"client": "b"}, reply_for("status"))
        wait(done, 1)
        assert [r[0] for r in replies] == ["status"]  # answered while the load is still in progress
        gate.open.set()
        wait(done, 1)
        assert [r[0] for r in replies] == ["status", "load"]
    finally:
        gate.open.set()
        desk.close()


def test_queues_are_bounded_per_client_and_refusals_are_replies(monkeypatch):
    monkeypatch.setattr(command_desk, "PER_CLIENT", 3)
    gate = Gate()
    desk = CommandDesk(gate)
    replies, done, reply_for = collect()
    try:
        desk.submit("a", "load", {"client": "a", "block": True, "n": 0}, reply_for(0))  # in progress
        wait_until(lambda: gate.order)
        for n in range(1, 6):  # 3 wait, 2 are refused at once
            desk.submit("a", "load", {"client": "a", "n": n}, reply_for(n))
        wait(done, 2)
        busy = [(tag, exc) for tag, _, exc in replies]
        assert [t for t, _ in busy] == [4, 5]
        assert all(isinstance(e, WireError) and e.code == "busy" and "PER_CLIENT" in str(e) for _, e in busy)
        gate.open.set()
        wait(done, 4)
        assert sorted(t for t, r, e in replies if e is None) == [0, 1, 2, 3]
    finally:
        gate.open.set()
        desk.close()


def test_clients_are_served_round_robin():
    gate = Gate()
    desk = CommandDesk(gate)
    replies, done, reply_for = collect()
    try:
        desk.submit("x", "load", {"client": "x", "block": True, "n": -1}, reply_for(-1))
        wait_until(lambda: gate.order)
        for n in range(6):  # a flood from 'a', then one load each from 'b' and 'c'
            desk.submit("a", "load", {"client": "a", "n": n}, reply_for(("a", n)))
        desk.submit("b", "load", {"client": "b", "n": 0}, reply_for(("b", 0)))
        desk.submit("c", "load", {"client": "c", "n": 0}, reply_for(("c", 0)))
        gate.open.set()
        wait(done, 9)
        served = [c for c, verb, n in gate.order[1:]]
        # b and c wait for one command of a each, not for a's whole flood
        assert served[:3] == ["a", "b", "c"] and served[3:] == ["a"] * 5
    finally:
        gate.open.set()
        desk.close()


def test_close_answers_what_still_waits():
    gate = Gate()
    desk = CommandDesk(gate)
    replies, done, reply_for = collect()
    desk.submit("a", "load", {"client": "a", "block": True}, reply_for("first"))
    wait_until(lambda: gate.order)
    desk.submit("a", "load", {"client": "a"}, reply_for("queued"))
    threading.Timer(0.2, gate.open.set).start()
    desk.close()
    wait(done, 2)
    (queued,) = [e for t, _, e in replies if t == "queued"]
    assert isinstance(queued, WireError) and queued.code == "unavailable"


def wait_until(pred, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline
        time.sleep(0.005)
