"""motorik.runtime.io.log.replay and `motorik replay`: byte-identical republication on loopback,
under the replay prefix, with the player flags."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from motorik.runtime.io import call, endpoint, free_port, open_session
from motorik.runtime.io.log.mcap_log import McapLogger, read_messages
from motorik.runtime.io.log.replay import ControlKeys, Replayer, load_log
from motorik.runtime.io.wire.schemas import StateEncoder, WireError, encode_event, encode_frame_transforms


def wait_for(pred, timeout=5.0, step=0.005):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(step)
    return pred()


@pytest.fixture(scope="module")
def log_path(tmp_path_factory):
    """0.3 s of a fake 1 kHz run: state every tick, tf every 10, events every 100."""
    path = tmp_path_factory.mktemp("replay") / "run.mcap"
    enc, rng = StateEncoder(), np.random.default_rng(3)
    with McapLogger(path, robot="panda", t0_ns=1_700_000_000_000_000_000) as lg:
        for i in range(300):
            t = i * 1e-3
            q = rng.normal(size=7)
            lg.log_state(enc.encode(t, "reach", [("reach", 1 - i / 300)], q, q, q, {"reach": float(q[0])}, 1e-4, 0, 0), t)
            if i % 10 == 0:
                lg.log_tf(encode_frame_transforms(lg.log_time(t), "world", ["l1"], q[None, :3], np.array([[0, 0, 0, 1.0]])), t)
            if i % 100 == 0:
                lg.log_event(encode_event(t, "transition", f"at {i}"), t)
    return path


@pytest.fixture
def sessions():
    port = free_port()
    player = open_session(listen=endpoint(port))
    viewer = open_session(connect=endpoint(port))
    assert wait_for(lambda: list(viewer.info.peers_zid()))
    yield player, viewer
    viewer.close()
    player.close()


def _collect(viewer, key="replay/**"):
    got: list[tuple[str, bytes, str]] = []
    lock = threading.Lock()

    def on(s):
        with lock:
            got.append((str(s.key_expr), s.payload.to_bytes(), str(s.encoding)))
    return got, viewer.declare_subscriber(key, on)


def _matched(rp):
    return all(p.matching_status.matching for p in rp._publishers.values())


def test_replay_is_byte_identical_under_the_prefix(log_path, sessions):
    player, viewer = sessions
    got, sub = _collect(viewer)
    live, live_sub = _collect(viewer, "motorik/**")
    with Replayer(log_path, player, rate=3.0, start_paused=True) as rp:
        assert wait_for(lambda: _matched(rp))
        t = threading.Thread(target=rp.run)
        t.start()
        assert rp.paused and rp.stats.published == 0
        rp.resume()
        t.join(20)
    assert wait_for(lambda: len(got) == rp.stats.published)
    logged = [m for m in read_messages(log_path) if m.schema != "foxglove.Log"]  # the Log mirror never was on the wire
    assert len(logged) == 300 + 30 + 3 == rp.stats.published
    by_key = {}
    for key, data, enc in got:
        by_key.setdefault(key, []).append((data, enc))
    for topic in ("motorik/panda/state", "motorik/panda/tf", "motorik/panda/events"):
        want = [(m.data, m.encoding) for m in logged if m.topic == topic]
        assert by_key[f"replay/{topic}"] == want, topic  # same bytes, same order, same declared encoding
    assert by_key["replay/motorik/panda/state"][0][1] == "application/json;motorik.State"
    assert live == []  # nothing was published on the live keys
    sub.undeclare()
    live_sub.undeclare()


def test_topics_offset_duration_and_loop(log_path, sessions):
    player, viewer = sessions
    msgs = load_log(log_path, topics="events$")
    assert [json.loads(m.data)["message"] for m in msgs] == ["at 0", "at 100", "at 200"]
    window = load_log(log_path, topics="/state$", start_offset=0.1, duration=0.05)
    assert [json.loads(m.data)["t"] for m in window] == pytest.approx([0.1 + i * 1e-3 for i in range(50)])
    with pytest.raises(WireError, match="--topics: '\\(' is not a regular expression"):
        load_log(log_path, topics="(")
    with pytest.raises(WireError, match="--start-offset: -1"):
        load_log(log_path, start_offset=-1)
    with pytest.raises(WireError, match=re.escape("--topics 'nothing-matches' matches none of the log's topics: "
                                                  "motorik/panda/events, motorik/panda/log, motorik/panda/state")):
        Replayer(log_path, player, topics="nothing-matches")
    with pytest.raises(WireError, match=re.escape("--start-offset 5 s is past the end: the selected messages span 0.299 s")):
        load_log(log_path, start_offset=5)
    with pytest.raises(WireError, match="--rate: 0"):
        Replayer(log_path, player, rate=0)
    # --loop: the window twice, in order, then stop from the callback
    got, sub = _collect(viewer)
    with Replayer(log_path, player, topics="/state$", start_offset=0.25, loop=True, rate=2.0, prefix="again") as rp:
        n = len(rp.messages)
        rp.on_publish = lambda key, m: rp.stop() if rp.stats.published >= 2 * n else None
        sub.undeclare()
        got, sub = _collect(viewer, "again/**")
        assert wait_for(lambda: _matched(rp))
        stats = rp.run()
    assert stats.published == 2 * n and stats.loops == 2 and stats.stopped
    assert wait_for(lambda: len(got) == 2 * n)
    assert [d for _, d, _ in got] == [m.data for m in rp.messages] * 2
    assert {k for k, _, _ in got} == {"again/motorik/panda/state"}
    sub.undeclare()


def test_cli_replay_start_paused_and_resumed_over_zenoh(log_path, tmp_path):
    port = free_port()
    ep = endpoint(port)
    proc = subprocess.Popen(
        [sys.executable, "-m", "motorik.runtime.cli", "replay", str(log_path), "--listen", ep, "--start-paused",
         "--rate", "4", "--topics", "state", "-q"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        first = proc.stdout.readline()
        assert first.startswith(f"replaying {log_path}") and ep in first, first
        with open_session(connect=ep) as viewer:
            got, sub = _collect(viewer, "replay/motorik/panda/state")
            control = ControlKeys()
            status = call(viewer, control, "status", timeout=10.0)
            assert status["paused"] is True and status["published"] == 0
            # resume once our subscription has reached the player
            assert wait_for(lambda: call(viewer, control, "status")["subscribed"] == ["replay/motorik/panda/state"])
            assert call(viewer, control, "resume")["paused"] is False
            out, err = proc.communicate(timeout=30)
            assert proc.returncode == 0, err
            assert "published 300 messages" in out
            assert wait_for(lambda: len(got) == 300)
            sub.undeclare()
        want = [m.data for m in read_messages(log_path, topics=["motorik/panda/state"])]
        assert [d for _, d, _ in got] == want
        assert {e for _, _, e in got} == {"application/json;motorik.State"}
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_cli_replay_rejects_bad_flags(log_path, capsys):
    from motorik.runtime.cli import main

    assert main(["replay", str(log_path), "--listen", "tcp/0.0.0.0:7447"]) == 2
    assert "motorik: listen: 'tcp/0.0.0.0:7447' leaves the loopback" in capsys.readouterr().err
    assert main(["replay", str(log_path), "--rate", "-1", "--listen", endpoint(free_port())]) == 2
    assert "--rate: -1.0; expected a speed factor > 0" in capsys.readouterr().err


def test_the_log_channel_is_replayed_as_events_unless_the_events_are(log_path, sessions):
    player, viewer = sessions
    got, sub = _collect(viewer, "replay/**")
    with Replayer(log_path, player, topics="/log$", rate=10.0) as rp:
        assert rp.skipped == {} and {m.topic for m in rp.messages} == {"motorik/panda/events"}
        assert wait_for(lambda: _matched(rp))
        rp.run()
    assert wait_for(lambda: len(got) == 3)
    events = [json.loads(d) for _, d, _ in got]
    assert [(e["kind"], e["message"]) for e in events] == [("transition", f"at {i}") for i in (0, 100, 200)]
    assert [e["t"] for e in events] == pytest.approx([0.0, 0.1, 0.2], abs=1e-9)  # sim time, from started_ns
    assert {k for k, _, _ in got} == {"replay/motorik/panda/events"}
    assert {e for _, _, e in got} == {"application/json;motorik.Event"}
    sub.undeclare()
    with Replayer(log_path, player, topics="events|log") as rp:  # both: the lines are the events' copies
        assert rp.skipped == {"motorik/panda/log": 3} and len(rp.messages) == 3
        assert all(m.topic == "motorik/panda/events" and m.schema == "motorik.Event" for m in rp.messages)


def test_nothing_is_published_before_the_subscribers_and_the_delay(log_path):
    """The issue's race: a player that publishes at once loses the start to a late subscriber."""
    port = free_port()
    from motorik.runtime.io import session_config
    from motorik.runtime.io.log.replay import enable_admin_space

    player = open_session(enable_admin_space(session_config(listen=endpoint(port))))
    viewers = [open_session(connect=endpoint(port)) for _ in range(2)]
    try:
        assert wait_for(lambda: len(list(player.info.peers_zid())) == 2)
        rp = Replayer(log_path, player, topics="/state$", rate=5.0, wait_for_subscribers=2, delay=0.2)
        first = {}
        rp.on_publish = lambda key, m: first.setdefault("t", time.monotonic())
        t = threading.Thread(target=rp.run)
        t.start()
        got0, sub0 = _collect(viewers[0], "replay/motorik/**")
        time.sleep(0.5)
        assert rp.stats.published == 0 and len(rp.subscribers()) == 1  # one of two: still waiting
        got1, sub1 = _collect(viewers[1], "replay/motorik/panda/state")
        t_second = time.monotonic()
        t.join(20)
        assert rp.stats.published == 300 and first["t"] - t_second >= 0.2  # the delay after the second one
        assert rp.stats.waited_time >= 0.7
        assert wait_for(lambda: len(got0) == 300 and len(got1) == 300)  # every message reached both
        rp.close()
        sub0.undeclare()
        sub1.undeclare()
        with pytest.raises(WireError, match="--wait-for-subscribers: -1"):
            Replayer(log_path, player, wait_for_subscribers=-1)
        with pytest.raises(WireError, match="--delay: -0.5"):
            Replayer(log_path, player, delay=-0.5)
        plain = open_session(listen=endpoint(free_port()))  # no admin space: a clear error, not a hang
        try:
            with Replayer(log_path, plain, topics="/state$") as rp2:
                with pytest.raises(WireError, match="needs the session's admin space"):
                    rp2.subscribers()
        finally:
            plain.close()
    finally:
        for v in viewers:
            v.close()
        player.close()


def test_no_prefix_is_refused_while_the_robot_is_live(log_path, sessions):
    player, viewer = sessions
    token = viewer.liveliness().declare_token("motorik/panda/alive")
    try:
        assert wait_for(lambda: any(r.ok for r in player.liveliness().get("motorik/panda/alive", timeout=0.5)))
        with pytest.raises(WireError, match=re.escape("--no-prefix: robot 'panda' is live (motorik/panda/alive answers)")):
            Replayer(log_path, player, prefix="", topics="/state$")
    finally:
        token.undeclare()
    assert wait_for(lambda: not any(r.ok for r in player.liveliness().get("motorik/panda/alive", timeout=0.3)))
    got, sub = _collect(viewer, "motorik/panda/state")
    with Replayer(log_path, player, prefix="", topics="/state$", rate=10.0, live_check_timeout=0.3) as rp:
        assert wait_for(lambda: _matched(rp))
        rp.run()
    assert wait_for(lambda: len(got) == 300) and {k for k, _, _ in got} == {"motorik/panda/state"}
    sub.undeclare()


def _killed_copy(tmp_path, name="killed.mcap"):
    """A log as a SIGKILL leaves it: chunks flushed, no summary, no footer."""
    enc = StateEncoder()
    path = tmp_path / "open.mcap"
    lg = McapLogger(path, robot="panda", flush_period=0.02)
    for i in range(400):
        t = i * 1e-3
        lg.log_state(enc.encode(t, "m", [], np.zeros(7), np.zeros(7), np.zeros(7), {}, 0.0, 0, 0), t)
    lg.flush()
    out = tmp_path / name
    shutil.copy(path, out)
    lg.close()
    return out


def test_a_killed_log_plays_to_its_torn_end_and_a_damaged_one_is_refused(tmp_path, sessions):
    from motorik.runtime.io.log.replay import read_log

    player, _ = sessions
    killed = _killed_copy(tmp_path)
    whole = read_log(killed)
    assert len(whole.messages) == 400 and not whole.complete and whole.torn_bytes == 0
    # torn: the writer died inside its last chunk
    data = killed.read_bytes()
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(data[: int(len(data) * 0.85)])  # inside one of the ~20 chunks (one per 20 ms of log time)
    c = read_log(torn)
    assert 250 < len(c.messages) < 400 and c.torn_bytes > 0
    with Replayer(torn, player, rate=50.0) as rp:
        assert len(rp.messages) == len(c.messages)
    # damaged at 30 %: 16 bytes flipped inside a chunk in the middle of the file
    bad = bytearray(data)
    at = int(len(data) * 0.3)
    bad[at:at + 16] = bytes(b ^ 0xFF for b in bad[at:at + 16])
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(bad))
    with pytest.raises(WireError, match=r"damaged at byte \d+ of \d+ .*: \d+ messages are readable before it, \d+ bytes "
                                        r"from there on are not; .*motorik log recover"):
        Replayer(damaged, player)
    # a corrupted length field of a chunk in the middle: it claims to run past the end of the file like
    # a torn record, but whole chunks follow it: damage, not a torn end
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    starts = []
    with open(killed, "rb") as f:
        rd = StreamReader(f, emit_chunks=True).records
        while True:
            pos = f.tell()
            try:
                rec = next(rd)
            except (StopIteration, Exception):  # noqa: BLE001 - the killed log's end
                break
            if isinstance(rec, Chunk):
                starts.append(pos)
    assert len(starts) >= 10
    bad = bytearray(data)
    mid = starts[len(starts) // 2]
    bad[mid + 1:mid + 9] = (10 ** 9).to_bytes(8, "little")
    (tmp_path / "bad_length.mcap").write_bytes(bytes(bad))
    with pytest.raises(WireError, match=f"damaged at byte {mid} of {len(data)}"):
        read_log(tmp_path / "bad_length.mcap")
    # the same damage in a complete log (footer and indexes present) is refused too
    complete = bytearray((tmp_path / "open.mcap").read_bytes())
    complete[at:at + 16] = bytes(b ^ 0xFF for b in complete[at:at + 16])
    (tmp_path / "complete_bad.mcap").write_bytes(bytes(complete))
    with pytest.raises(WireError, match="damaged at byte"):
        read_log(tmp_path / "complete_bad.mcap")


def test_cli_replay_resumes_on_enter_from_a_pipe_and_reports_damage(log_path, tmp_path):
    ep = endpoint(free_port())
    proc = subprocess.run(
        [sys.executable, "-m", "motorik.runtime.cli", "replay", str(log_path), "--listen", ep, "--start-paused",
         "--rate", "20", "--topics", "state"],
        input="\n", capture_output=True, text=True, timeout=60, env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    assert proc.returncode == 0, proc.stderr
    assert "paused: query replay/control/resume or press Enter" in proc.stdout
    last = proc.stdout.strip().splitlines()[-1]
    m = re.match(r"published 300 messages in ([\d.]+) s \(1 loops(, paused ([\d.]+) s)?\)", last)
    assert m and float(m[1]) < 5.0, last  # Enter resumed it (it did not wait for a query)
    assert "resumed" in proc.stderr
    data = bytearray(log_path.read_bytes())
    at = int(len(data) * 0.3)
    data[at:at + 16] = bytes(b ^ 0xFF for b in data[at:at + 16])
    (tmp_path / "bad.mcap").write_bytes(bytes(data))
    proc = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", "replay", str(tmp_path / "bad.mcap"),
                           "--listen", endpoint(free_port())], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "damaged at byte" in proc.stderr and proc.stdout == "", (proc.stdout, proc.stderr)
