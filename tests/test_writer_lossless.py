"""Nothing lost through the I/O process (issue 11): a 20 s real-time run logs every tick's record, and its
events reach the log and a Zenoh subscriber complete and in tick order (DROP, numbered: what a starved subscriber
missed it fetches from events/history), beside a DROP state stream."""
from __future__ import annotations

import json
import os
import time

import zenoh

from motorik.robots import load_robot
from motorik.runtime.io import Keys, endpoint, free_port, open_session
from motorik.runtime.io.wire.bus import event_history
from motorik.runtime.io.log.mcap_log import is_complete, read_messages
from motorik.runtime.io.ring.writer import WriterProcess
from motorik.runtime.loop.tick import Runtime, RuntimeConfig
from motorik.tasks import load_skill

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))


def test_a_20_s_real_time_run_loses_nothing(tmp_path):
    robot = load_robot("panda")
    port = free_port()
    client = open_session(connect=endpoint(port))
    heard, states = [], [0]
    keys = Keys("panda")
    subs = [client.declare_subscriber(keys.events, lambda s: heard.append((json.loads(s.payload.to_bytes()),
                                                                            s.congestion_control))),
            client.declare_subscriber(keys.state, lambda s: states.__setitem__(0, states[0] + 1))]
    io = WriterProcess("panda", urdf_xml=robot.source.xml, zenoh={"listen": endpoint(port)})
    end = time.monotonic() + 20  # until our subscription is known to the I/O process (pub/sub has no history)
    while not heard and time.monotonic() < end:
        io.event(0.0, "hello", "are you there?")
        time.sleep(0.2)
    assert heard, "the client never heard the I/O process"
    heard.clear()
    log = str(tmp_path / "run.mcap")
    io.open_log(log, {"skill_source": "x"})
    rt = Runtime(load_skill(os.path.join(ROOT, "skills", "travelling_salesman.yaml")), robot,
                 config=RuntimeConfig(realtime=True), on_record=io.record, on_event=io.event)
    sent = []
    k = [0]

    def between():  # an event every 50 ticks beside the skill's own: 400+ events in tick order
        k[0] += 1
        if k[0] % 50 == 0:
            sent.append(f"probe {k[0]}")
            io.event(rt.sim.t, "probe", sent[-1])
        io.supervise()

    try:
        ticks = rt.run(20.0, until_done=False, between_ticks=between)
        result = io.close_log()
        n_logged = sum(1 for m in read_messages(log, topics=[keys.events]))
        end = time.monotonic() + 5  # the last events may still be on their way to us
        while len(heard) < n_logged and time.monotonic() < end:
            time.sleep(0.01)
        # events are DROP: a subscriber starved of CPU may miss some, and sees the gap in seq;
        # it fills the gap from events/history while the I/O process is up
        first = min(json.loads(m.data)["seq"] for m in read_messages(log, topics=[keys.events]))
        got = {e["seq"]: e for e, _ in heard}
        missed = sorted(set(range(first, first + n_logged)) - set(got))
        if missed:
            for e in event_history(client, keys, since=missed[0] - 1, timeout=5.0)["events"]:
                got.setdefault(e["seq"], e)
        stats = io.close()
    finally:
        for s in subs:
            s.undeclare()
        client.close()
    assert ticks == 20000 and stats["dropped_records"] == stats["dropped_events"] == 0
    assert is_complete(log) and result["records"] == ticks
    logged = [json.loads(m.data) for m in read_messages(log, topics=[keys.state])]
    assert len(logged) == ticks and [round(r["t"] * 1000) for r in logged] == list(range(ticks))  # every tick, once
    events = [json.loads(m.data) for m in read_messages(log, topics=[keys.events])]
    assert [e["message"] for e in events if e["kind"] == "probe"] == sent and len(sent) == 400
    assert [e["t"] for e in events] == sorted(e["t"] for e in events)  # tick order, the skill's events among them
    # on Zenoh: every event (DROP, reliable, numbered) in the same order, once the gaps a starved subscriber
    # saw are filled from the history; state (DROP) at most one sample per tick
    assert [got[n] for n in sorted(got) if n >= first] == events, f"{len(missed)} missed"
    assert [e["seq"] for e, _ in heard] == sorted(e["seq"] for e, _ in heard)
    assert all(cc == zenoh.CongestionControl.DROP for _, cc in heard)
    assert 0.5 * ticks < states[0] <= ticks
