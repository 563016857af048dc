"""motorik.runtime.io.replay and `motorik replay`: byte-identical republication on loopback,
under the replay prefix, with the player flags."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from motorik.runtime.io import call, endpoint, free_port, open_session
from motorik.runtime.io.mcap_log import McapLogger, read_messages
from motorik.runtime.io.replay import ControlKeys, Replayer, load_log
from motorik.runtime.io.schemas import StateEncoder, WireError, encode_event, encode_frame_transforms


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
    with pytest.raises(WireError, match="no message left to replay"):
        Replayer(log_path, player, topics="nothing-matches")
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
