"""Commands through the I/O process reach the service's fair queue (issue 17): each with its client's key,
answered whenever the service replies, bounded per client so one flooding client cannot refuse the others."""
from __future__ import annotations

import os
import threading
import time

import pytest

from motorik.runtime.io import CommandError, Keys, call, endpoint, free_port, open_session
from motorik.runtime.io.errors import WireError
from motorik.runtime.io.ring.writer import WriterProcess
from motorik.runtime.io.ring.writer_main import MAX_PENDING_PER_CLIENT


@pytest.fixture(scope="module")
def io_process():
    port = free_port()
    io = WriterProcess("bot", zenoh={"listen": endpoint(port)}, verbs=["status", "hang"])
    got, held = [], []

    def submit(client, verb, body, reply):  # the reader thread: must not block
        got.append((client, verb, body))
        if verb == "hang":
            held.append(reply)  # answered later (or never)
            return
        threading.Thread(target=lambda: reply({"client": client, "n": body.get("n")}) if body.get("n") != -1 else
                         reply(None, WireError("refused here", code="conflict"))).start()

    io.serve(submit=submit)
    session = open_session(connect=endpoint(port))
    yield io, session, got, held
    session.close()
    for reply in held:
        reply(None, WireError("closing", code="unavailable"))
    io.close()


def test_each_command_carries_its_clients_key_and_its_reply_comes_back(io_process):
    io, session, got, _ = io_process
    assert call(session, "bot", "status", {"n": 1}, request_id="alice-1", timeout=10) == {"client": "alice", "n": 1}
    assert call(session, "bot", "status", {"n": 2}, request_id="a-b-7", timeout=10) == {"client": "a-b", "n": 2}
    assert call(session, "bot", "status", {"n": 3}, timeout=10)["client"] == str(os.getpid())  # call's <pid>-<n>
    with pytest.raises(CommandError) as info:
        call(session, "bot", "status", {"n": -1}, request_id="carol-3", timeout=10)
    assert info.value.code == "conflict" and "refused here" in str(info.value)
    assert [c for c, _, _ in got[-4:]] == ["alice", "a-b", str(os.getpid()), "carol"]
    assert all("request_id" not in body for _, _, body in got)


def test_a_body_over_the_limit_is_refused_in_the_io_process(io_process):
    io, session, got, _ = io_process
    n = len(got)
    replies = list(session.get(Keys("bot").cmd("status"), payload=b" " * ((4 << 20) + 1), timeout=10))
    assert len(replies) == 1 and replies[0].err is not None and b"too_large" in replies[0].err.payload.to_bytes()
    assert len(got) == n  # never handed to the service


def test_a_flooding_client_is_refused_beyond_its_bound_and_the_others_still_pass(io_process):
    io, session, got, held = io_process
    key = Keys("bot").cmd("hang")
    n = MAX_PENDING_PER_CLIENT + 3
    flood = [session.get(key, payload=b'{"request_id": "flood-%d"}' % i, timeout=20) for i in range(n)]
    deadline = time.monotonic() + 10
    while len(held) < MAX_PENDING_PER_CLIENT and time.monotonic() < deadline:
        time.sleep(0.01)
    assert len(held) == MAX_PENDING_PER_CLIENT  # the rest waits for nothing: refused at once
    # another client is not refused while the flood waits
    assert call(session, "bot", "status", {"n": 9}, request_id="calm-1", timeout=10) == {"client": "calm", "n": 9}
    for reply in held[:]:
        reply({"late": True})
    held.clear()
    replies = [list(rx) for rx in flood]
    assert all(len(r) == 1 for r in replies)  # one reply each, no trailing timeout
    ok = [r[0] for r in replies if r[0].ok is not None]
    busy = [r[0] for r in replies if r[0].err is not None and b'"busy"' in r[0].err.payload.to_bytes()]
    assert (len(ok), len(busy)) == (MAX_PENDING_PER_CLIENT, 3)


def test_a_status_is_answered_at_once_while_the_drain_is_behind():
    # A reply waits until the I/O process has drained the ring to where the tick's process
    # stood when it answered, so the events a command caused are published first. A status
    # changes nothing: it must not wait behind a backlog (under a flood of hostile bodies the
    # drain fell 0.5-12 s behind and a status timed out). Here the drain is held for 10 s by
    # an OPEN_LOG whose spec never comes (it waits that long for it).
    from motorik.runtime.io.ring import handoff as H

    port = free_port()
    io = WriterProcess("bot", zenoh={"listen": endpoint(port)}, verbs=["status", "set"])
    io.serve(submit=lambda client, verb, body, reply: reply({"verb": verb}))
    session = open_session(connect=endpoint(port))
    try:
        assert call(session, "bot", "status", timeout=20) == {"verb": "status"}  # up and answering
        assert io.producer.push(H.OPEN_LOG, b'{"token": 987654}')
        time.sleep(0.3)  # the drain reaches the OPEN_LOG and waits in it
        assert io.ring.published < io.ring.head  # held
        t0 = time.monotonic()
        assert call(session, "bot", "status", timeout=8) == {"verb": "status"}
        assert time.monotonic() - t0 < 8
        with pytest.raises(CommandError) as info:  # an ordered verb's reply waits for the drain
            call(session, "bot", "set", timeout=1.0)
        assert info.value.code == "timeout", info.value
    finally:
        session.close()
        io.close()
