"""The I/O process (runtime/io/ring/writer*.py): a stalled or killed writer and a failing disk never stop the loop;
every loss is counted and reported as an event; what was written stays readable."""
from __future__ import annotations

import json
import os
import re
import signal
import threading
import time

import pytest

from motorik.robots import load_robot
from motorik.runtime.io import Keys, endpoint, free_port, open_session
from motorik.runtime.io.log.mcap_log import is_complete, read_messages
from motorik.runtime.io.log.recover import recover
from motorik.runtime.io.ring.writer import WriterProcess
from motorik.runtime.loop.tick import Runtime, RuntimeConfig
from motorik.tasks import load_skill

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
REACH = os.path.join(ROOT, "skills", "reach.yaml")


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _states(path):
    return [json.loads(m.data)["t"] for m in read_messages(path) if m.topic.endswith("/state")]


def _events(path, kind=None):
    evs = [json.loads(m.data) for m in read_messages(path) if m.topic.endswith("/events")]
    return [e for e in evs if kind is None or e["kind"] == kind]


def _gap_span(message):
    """(records, t_first, t_last) of a log_gap event's text."""
    m = re.match(r"(\d+) records(?: and \d+ events)? from t=([0-9.]+) s to t=([0-9.]+) s .*ring full", message)
    assert m, message
    return int(m[1]), float(m[2]), float(m[3])


def _run(panda, tmp_path, seconds, hook, *, capacity=4 * 2**20, zenoh=None, started=None, **kw):
    """Real-time reach through a WriterProcess; ``hook(k, io, rt)`` runs at the safe point after tick k;
    ``started(io)`` once the I/O process is up, before the first tick."""
    notices = []
    io = WriterProcess("panda", urdf_xml=panda.source.xml, zenoh=zenoh, capacity=capacity,
                       on_notice=lambda *n: notices.append(n), **kw)
    if started is not None:
        started(io)
    log = str(tmp_path / "run.mcap")
    io.open_log(log, {"skill_source": "x"})
    rt = Runtime(load_skill(REACH), panda, config=RuntimeConfig(realtime=True), on_record=io.record, on_event=io.event)
    k = [0]

    def between():
        k[0] += 1
        hook(k[0], io, rt)
        io.supervise()

    ticks = rt.run(seconds, until_done=False, between_ticks=between)
    result = io.close_log()
    io.check()
    stats = io.close()
    return ticks, result, stats, notices, log


def test_a_stalled_writer_costs_counted_records_and_a_log_gap_event(panda, tmp_path):
    pid = []

    def stall(k, io, rt):
        if k == 300:
            pid.append(io.proc.pid)
            os.kill(io.proc.pid, signal.SIGSTOP)  # the writer stops draining; the ring (64 KiB) fills
        elif k == 1800:  # 1.5 s: well past the 1 s of silence after which the tick says so
            os.kill(pid[0], signal.SIGCONT)

    ticks, result, stats, notices, log = _run(panda, tmp_path, 2.5, stall, capacity=64 * 1024)
    assert ticks == 2500  # the loop never waited for the writer
    dropped = stats["dropped_records"]
    assert 1000 < dropped < 1500, stats  # ~1.5 s stalled, minus what the ring held
    states = _states(log)
    assert len(states) == ticks - dropped and states == sorted(states)
    gaps = [_gap_span(e["message"]) for e in _events(log, "log_gap")]
    # one gap for the whole stall (not one per record), from the ring filling to the writer catching up
    # (on a loaded machine a writer slower than the tick after it resumed may add a later gap: counted too)
    (n0, t0, t1), later = gaps[0], gaps[1:]
    # it starts once the ring is full (0.3 s + what 64 KiB holds: 0.46-0.51 s seen) and ends when the
    # writer drains again, after the resume at tick 1800 (its last loss ~1.8 s): over 1 s of the stall
    assert 0.3 <= t0 < t1 - 1.0 and t1 > 1.7 and len(later) <= 2, gaps
    assert sum(n for n, _, _ in gaps) == dropped
    # the ~1 s of silence was reported, then the gap and the end of the silence
    kinds = [n[1] for n in notices]
    assert kinds[:1] == ["io_silent"] and kinds.count("io_back") == 1 and kinds.count("log_gap") == len(gaps), notices
    assert is_complete(log) and result["records"] == len(states)


def test_a_killed_writer_is_replaced_and_nothing_is_lost(panda, tmp_path):
    port = free_port()
    heard = []  # the client's state stream: it resumes from the replacement (state is JSON, t first)
    clients = []

    def connect(io):
        # the client connects once the I/O process listens (a client opened before that retries
        # on a backoff that can outlast this 4 s run), and the run starts when it is connected
        client = open_session(connect=endpoint(port))
        clients.append(client)
        client.declare_subscriber(Keys("panda").state, lambda s: heard.append(json.loads(s.payload.to_bytes())["t"]))
        deadline = time.monotonic() + 10.0
        while not list(client.info.peers_zid()) and not list(client.info.routers_zid()):
            assert time.monotonic() < deadline, "the client did not connect to the I/O process within 10 s"
            time.sleep(0.01)

    killed = []

    def kill(k, io, rt):
        if k == 800:
            killed.append(io.proc.pid)
            os.kill(io.proc.pid, signal.SIGKILL)

    try:
        ticks, result, stats, notices, log = _run(panda, tmp_path, 4.0, kill, zenoh={"listen": endpoint(port)},
                                                  started=connect)
    finally:
        for client in clients:
            client.close()
    assert ticks == 4000 and stats["writer_restarts"] == 1 and stats["dropped_records"] == 0
    (kind, message), = [(n[1], n[2]) for n in notices]
    assert kind == "log_stopped" and f"pid {killed[0]}" in message and "killed by SIGKILL" in message
    # the dead writer's log is readable as it is, and recover completes it
    assert not is_complete(log)
    before = _states(log)
    report = recover(log, tmp_path / "run.recovered.mcap")
    assert report.per_topic["motorik/panda/state"] == len(before) and not report.damage
    # the replacement logged the rest, from the first record that was not yet on disk
    cont = result["path"]
    assert cont == str(tmp_path / "run.cont1.mcap") and is_complete(cont)
    after = _states(cont)
    ticks_seen = {round(t, 6) for t in before + after}
    assert len(ticks_seen) == ticks  # every tick is in one of the two files ...
    assert len(before) + len(after) == ticks  # ... and in only one: a chunk on disk ends where its release does
    (ev,) = _events(cont, "log_stopped")
    assert "killed by SIGKILL" in ev["message"] and str(log) in ev["message"]
    # publishing resumed: the client (which reconnects by itself, ~1 s) hears the replacement
    assert heard and heard[0] < 0.8 and heard[-1] > 2.5


def test_events_from_other_threads_reach_the_log_in_order(panda, tmp_path):
    def poke(k, io, rt):
        if k == 100:
            workers = [threading.Thread(target=lambda i=i: io.event(rt.sim.t, "probe", f"thread {i}")) for i in range(5)]
            for w in workers:
                w.start()
                w.join()
        if k % 50 == 0:
            io.event(rt.sim.t, "probe", f"loop {k}")

    ticks, result, stats, notices, log = _run(panda, tmp_path, 0.5, poke)
    probes = [e["message"] for e in _events(log, "probe")]
    # posted from other threads before the loop's own `loop 100`: they come before it, in their order
    assert probes[:7] == ["loop 50"] + [f"thread {i}" for i in range(5)] + ["loop 100"]
    assert len(probes) == 15 and len(_states(log)) == ticks == 500


def test_a_skill_source_or_an_event_larger_than_the_ring_never_blocks_it(panda, tmp_path):
    from motorik.runtime.io.log.metadata import read_metadata

    big = "# " + "x" * 300_000 + "\n"  # a 300 kB skill source through a 64 KiB ring

    def shout(k, io, rt):
        if k == 10:
            io.event(rt.sim.t, "probe", "y" * 200_000)

    notices = []
    io = WriterProcess("panda", capacity=64 * 1024, on_notice=lambda *n: notices.append(n))
    log = str(tmp_path / "big.mcap")
    io.open_log(log, {"skill_source": big})
    rt = Runtime(load_skill(REACH), panda, config=RuntimeConfig(realtime=True), on_record=io.record, on_event=io.event)
    k = [0]

    def between():
        k[0] += 1
        shout(k[0], io, rt)
        io.supervise()

    ticks = rt.run(0.3, until_done=False, between_ticks=between)
    io.close_log()
    io.check()
    stats = io.close()
    assert stats["dropped_records"] == 0 and not notices
    assert read_metadata(log)["skill_source"] == big
    (ev,) = _events(log, "probe")
    assert ev["message"].endswith("... (cut: 200000 characters)") and len(ev["message"]) < 20_000
    assert len(_states(log)) == ticks == 300


def test_a_message_json_cannot_encode_is_cleaned_not_fatal(panda, tmp_path):
    """A lone surrogate in a mode name or an event: JSON has no encoding for it. Were it fatal,
    every replacement writer would meet it again and die too."""
    import numpy as np

    from motorik.runtime.loop.record import TickRecord

    io = WriterProcess("panda")
    log = str(tmp_path / "odd.mcap")
    io.open_log(log)
    q = np.zeros(7)
    for i in range(50):
        io.record(TickRecord(i * 1e-3, "mode\ud800" if i == 20 else "mode", (("p\udfff", 0.5),), q, q, q,
                             {"p\udfff": 0.1}, 0.0, 0, 0))
    io.event(0.05, "start", "skill 'x\ud800' started")
    result = io.close_log()
    stats = io.close()
    assert stats["writer"]["bad"] == 0 and stats["writer_restarts"] == 0 and result["records"] == 50
    states = [json.loads(m.data) for m in read_messages(log) if m.topic.endswith("/state")]
    assert len(states) == 50 and states[20]["mode"] == "mode\\ud800" and states[0]["active"][0]["name"] == "p\\udfff"
    assert _events(log, "start")[0]["message"] == "skill 'x\\ud800' started"


def test_a_writer_that_keeps_dying_is_given_up_and_the_loss_counted(panda, tmp_path):
    killed = []

    def keep_killing(k, io, rt):
        if k >= 100 and not io._dead and io._ready.is_set() and io.proc.pid not in killed and len(killed) < 2:
            killed.append(io.proc.pid)
            os.kill(io.proc.pid, signal.SIGKILL)

    ticks, result, stats, notices, log = _run(panda, tmp_path, 4.0, keep_killing, max_restarts=1)
    assert ticks == 4000 and len(killed) == 2 and stats["writer_restarts"] == 1
    stopped = [m for _, kind, m in notices if kind == "log_stopped"]
    assert len(stopped) == 2 and "2 deaths within 60 s: no more publishing or logging" in stopped[-1]
    assert stats["dropped_records"] > 0  # everything after the last death, counted
    assert result["complete"] is False  # nobody left to close the last continuation
