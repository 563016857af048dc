"""No subscriber can stall the publisher (issue 24, item 3): events are DROP, numbered, and kept.

A subscriber of state/events/tf that stopped reading (SIGSTOP) while events flowed held the
I/O process's drain on its full link (events were BLOCK) and every other client's state
stream had a 5.0 s gap. Every publication is DROP now (``test_bus``: the QoS each sample
arrives with), so a slow or stopped subscriber can only lose its own samples; it sees which
events by their ``seq`` and fetches them from ``events/history``. The loop's rate and status
latency with a stopped subscriber are measured by ``bench/abuse.py --phases stopped``.
"""
import json
import time

import pytest
import zenoh

from motorik.runtime.io import Bus, Keys, WireError, endpoint, free_port, open_session
from motorik.runtime.io.wire.bus import EVENT_HISTORY, HISTORY_REPLY, event_history


@pytest.fixture
def pair():
    port = free_port()
    robot = open_session(listen=endpoint(port))
    client = open_session(connect=endpoint(port))
    bus = Bus(robot, "panda")
    deadline = time.monotonic() + 10
    while True:  # the history queryable is known to the client
        try:
            event_history(client, "panda", timeout=0.5)
            break
        except WireError:
            assert time.monotonic() < deadline
    yield bus, client
    bus.close()
    client.close()
    robot.close()


def test_a_subscriber_that_missed_events_fills_the_gap_from_the_history(pair):
    bus, client = pair
    heard = []
    sub = client.declare_subscriber(Keys("panda").events, lambda s: heard.append(json.loads(s.payload.to_bytes())))
    # DROP means no waiting for a route either: warm up until the subscription has reached the
    # publisher (events sent before that are lost to this subscriber, as they should be)
    warm, deadline = 0, time.monotonic() + 10
    while not heard:
        assert time.monotonic() < deadline, "the subscription never reached the publisher"
        bus.publish_event(0.0, "warmup", "")
        warm += 1
        time.sleep(0.05)
    sent = [json.loads(bus.publish_event(0.001 * i, "probe", f"p{i}")) for i in range(30)]
    assert [e["seq"] for e in sent] == list(range(warm + 1, warm + 31))
    deadline = time.monotonic() + 5
    probes = []
    while len(probes) < 30 and time.monotonic() < deadline:
        time.sleep(0.01)
        probes = [e for e in heard if e["kind"] == "probe"]
    sub.undeclare()
    # what it heard is in order, each with its seq (a burst published DROP may lose some on a
    # loaded machine: that is what the history is for) ...
    by_seq = {e["seq"]: e for e in sent}
    assert probes and [e["seq"] for e in probes] == sorted({e["seq"] for e in probes})
    assert all(by_seq[e["seq"]] == e for e in probes)
    # ... and the history has every one: what it missed is there, in order
    assert event_history(client, "panda", since=warm)["events"] == sent
    got = event_history(client, "panda", since=warm + 10)  # as one that saw the 10th probe and then nothing
    assert (got["first"], got["last"]) == (1, warm + 30) and got["events"] == sent[10:]
    assert event_history(client, "panda", since=warm + 30)["events"] == []


def test_the_history_is_bounded_and_says_what_is_gone(pair):
    bus, client = pair
    n = EVENT_HISTORY + 100
    for i in range(n):
        bus.publish_event(0.0, "probe", f"p{i}")
    got = event_history(client, "panda", since=0)
    assert (got["first"], got["last"]) == (101, n)  # the first 100 are gone for good, and it says so
    assert [e["seq"] for e in got["events"]] == list(range(101, 101 + HISTORY_REPLY))  # one reply's worth
    replies = list(client.get(f"{Keys('panda').events_history}?since=abc", timeout=2.0))
    assert replies[0].err is not None and "expected an integer" in json.loads(replies[0].err.payload.to_bytes())["message"]


def test_events_are_published_drop_so_a_stopped_link_never_blocks_the_publisher(pair):
    bus, _ = pair
    assert bus._event_pub.congestion_control == zenoh.CongestionControl.DROP
    assert bus._state_pub.congestion_control == zenoh.CongestionControl.DROP
    assert bus._tf_pub.congestion_control == zenoh.CongestionControl.DROP
    assert bus.info()["keys"]["events"]["congestion"] == "drop"
