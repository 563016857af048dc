"""motorik.runtime.io.log.mcap_log / log_recover: self-describing logs, bounded loss on SIGKILL,
complete logs on SIGTERM, recovery readable by the stock indexed reader."""
from __future__ import annotations

import json
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from motorik.runtime.cli import main as cli
from motorik.runtime.io.log.recover import recover
from motorik.runtime.io.log.mcap_log import McapLogger, is_complete, read_messages
from motorik.runtime.io.wire.schemas import SCHEMAS, STATE, StateEncoder, WireError, encode_event, encode_frame_transforms


def _write_run(path: Path, n: int = 400, dt: float = 1e-3, **kw) -> list[bytes]:
    """A fake run: n state records at dt [s], an event every 100 ticks, link poses every 10."""
    enc, rng = StateEncoder(), np.random.default_rng(1)
    sent = []
    with McapLogger(path, robot="panda", metadata={"skill_source": "name: reach\n", "config": {"dt": dt}}, **kw) as lg:
        for i in range(n):
            q = rng.normal(size=7)
            p = enc.encode(i * dt, "reach", [("reach", 1 - i / n)], q, q, q, {"reach": 0.1}, 1e-4, 0, 0)
            lg.log_state(p, i * dt)
            sent.append(p)
            if i % 100 == 0:
                lg.log_event(encode_event(i * dt, "transition", f"tick {i}"), i * dt)
            if i % 10 == 0:
                lg.log_tf(encode_frame_transforms(lg.log_time(i * dt), "world", ["link1", "link2"],
                                                  rng.normal(size=(2, 3)), np.tile([0, 0, 0, 1.0], (2, 1))), i * dt)
    return sent


def test_log_is_self_describing(tmp_path):
    path = tmp_path / "run.mcap"
    sent = _write_run(path)
    assert is_complete(path)
    with open(path, "rb") as f:
        reader = make_reader(f)  # the stock indexed reader
        summary = reader.get_summary()
        topics = {ch.topic: summary.schemas[ch.schema_id] for ch in summary.channels.values()}
        assert {t: s.name for t, s in topics.items()} == {
            "motorik/panda/state": "motorik.State", "motorik/panda/events": "motorik.Event",
            "motorik/panda/tf": "foxglove.FrameTransforms", "motorik/panda/log": "foxglove.Log"}
        for s in topics.values():
            assert s.encoding == "jsonschema" and json.loads(s.data)["title"] == s.name
        assert {ch.message_encoding for ch in summary.channels.values()} == {"json"}
        assert all(ci.compression == "zstd" for ci in summary.chunk_indexes)
        # small chunks: 0.4 s of log time in 50 ms chunks
        assert len(summary.chunk_indexes) >= 8
        assert max(ci.message_end_time - ci.message_start_time for ci in summary.chunk_indexes) < 100_000_000
        (meta,) = list(reader.iter_metadata())
        assert meta.name == "motorik" and meta.metadata["robot"] == "panda"
        assert meta.metadata["skill_source"] == "name: reach\n" and json.loads(meta.metadata["config"]) == {"dt": 1e-3}
        assert "eclipse-zenoh" in json.loads(meta.metadata["versions"])
        states = [m.data for _, ch, m in reader.iter_messages(topics=["motorik/panda/state"])]
    assert states == sent  # byte for byte
    assert all(set(json.loads(p)) == set(SCHEMAS[STATE]["properties"]) for p in states[:5])
    logs = [json.loads(m.data) for m in read_messages(path, topics=["motorik/panda/log"])]
    assert [entry["message"] for entry in logs] == [f"[transition] tick {i}" for i in range(0, 400, 100)]
    tf = json.loads(next(read_messages(path, topics=["motorik/panda/tf"])).data)
    assert tf["transforms"][1]["child_frame_id"] == "link2" and tf["transforms"][0]["rotation"]["w"] == 1.0


def test_open_log_is_readable_up_to_the_last_flush(tmp_path):
    """While the writer runs, everything older than one flush period is already in the file."""
    path = tmp_path / "live.mcap"
    enc, q = StateEncoder(), np.zeros(3)
    lg = McapLogger(path, robot="r", flush_period=0.05)
    n = 500  # 0.5 s of log time at 1 kHz, written faster than real time
    for i in range(n):
        lg.log_state(enc.encode(i * 1e-3, None, [], q, q, q, {}, None, 0, i), i * 1e-3)
    on_disk = [json.loads(m.data)["overruns"] for m in read_messages(path)]
    assert not is_complete(path)
    assert on_disk == list(range(len(on_disk)))
    assert len(on_disk) >= n - 50 - 1  # at most one 50 ms chunk (in log time) still open
    lg.close()
    assert is_complete(path) and len(list(read_messages(path))) == n


def test_every_truncation_reads_a_prefix_and_recovers(tmp_path):
    """Cut a complete log at many offsets: the fallback reader returns a byte-identical prefix
    and `recover` turns it into a complete file holding exactly that prefix."""
    path = tmp_path / "full.mcap"
    _write_run(path, n=300)
    full = [(m.topic, m.data) for m in read_messages(path)]
    by_file_order = [(m.topic, m.data) for m in _file_order(path)]
    data = path.read_bytes()
    rng = np.random.default_rng(7)
    cuts = sorted(set(rng.integers(9, len(data) - 1, size=40).tolist()) | {9, 200, len(data) - 1})
    lengths = []
    for cut in cuts:
        torn = tmp_path / "torn.mcap"
        torn.write_bytes(data[:cut])
        got = [(m.topic, m.data) for m in read_messages(torn)]
        assert got == by_file_order[: len(got)], cut
        try:
            report = recover(torn, tmp_path / f"rec-{cut}.mcap")
        except WireError as exc:  # cut inside the header record
            assert "nothing to recover" in str(exc) and got == [] and cut < 64, (cut, exc)
            continue
        assert is_complete(report.output) and report.messages == len(got)
        with open(report.output, "rb") as f:
            again = [(ch.topic, m.data) for _, ch, m in make_reader(f).iter_messages(log_time_order=False)]
        assert again == got, cut
        lengths.append(len(got))
    assert lengths == sorted(lengths) and lengths[-1] > 0.9 * len(full)


def _file_order(path):
    from mcap.reader import NonSeekingReader

    with open(path, "rb") as f:
        for schema, ch, m in NonSeekingReader(f).iter_messages(log_time_order=False):
            yield type("M", (), {"topic": ch.topic, "data": bytes(m.data)})


def test_bad_files_are_named(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"this is not an mcap file at all")
    with pytest.raises(WireError, match="junk.mcap: not an MCAP file"):
        list(read_messages(junk))
    with pytest.raises(WireError, match="junk.mcap: not an MCAP file"):
        recover(junk)
    with pytest.raises(WireError, match="no such log file"):
        list(read_messages(tmp_path / "missing.mcap"))
    good = tmp_path / "g.mcap"
    _write_run(good, n=10)
    with pytest.raises(WireError, match="must differ from the input"):
        recover(good, good)


# A writer in another process: ticks in real time at 1 kHz and, after every write, stores its
# last (sequence, log_time) in a shared page: the kill's ground truth (a page of a mapped
# file survives SIGKILL; the logger's own buffers do not).
WRITER = r"""
import mmap, struct, sys, time
import numpy as np
from motorik.runtime.io.log.mcap_log import McapLogger, graceful_termination
from motorik.runtime.io.wire.schemas import StateEncoder, encode_event
path, mark = sys.argv[1], sys.argv[2]
with open(mark, "r+b") as f:
    page = mmap.mmap(f.fileno(), 16)
enc, q = StateEncoder(), np.zeros(7)
with graceful_termination(), McapLogger(path, robot="panda", metadata={"skill_source": "x"}) as lg:
    start = time.monotonic()
    i = 0
    while True:
        t = time.monotonic() - start
        lg.log_state(enc.encode(t, "run", [], q, q, q, {}, 0.0, 0, i), t)
        i += 1
        struct.pack_into("<qq", page, 0, i, lg.log_time(t))
        if i == 1:
            print("ready", flush=True)
        if i % 250 == 0:
            lg.log_event(encode_event(t, "tick", str(i)), t)
        time.sleep(max(0.0, start + i * 1e-3 - time.monotonic()))
"""


def _start_writer(tmp_path):
    mark = tmp_path / "mark.bin"
    mark.write_bytes(bytes(16))
    path = tmp_path / "run.mcap"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path), str(mark)], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)  # no KeyboardInterrupt traceback in the output
    assert proc.stdout.readline().strip() == "ready"
    return proc, path, mark


def _mark(mark):
    with open(mark, "rb") as f:
        return struct.unpack("<qq", f.read(16))


def _wait_ticks(mark, n, timeout=20.0):
    end = time.monotonic() + timeout
    while _mark(mark)[0] < n and time.monotonic() < end:
        time.sleep(0.02)
    assert _mark(mark)[0] >= n, "writer made no progress"


def test_sigkill_loses_at_most_100ms_and_recovers(tmp_path, capsys):
    proc, path, mark = _start_writer(tmp_path)
    _wait_ticks(mark, 600)
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    last_seq, last_log_time = _mark(mark)
    assert not is_complete(path)
    with open(path, "rb") as f, pytest.raises(Exception):
        list(make_reader(f).iter_messages())  # the stock indexed reader refuses the killed file
    # the non-seeking fallback reads it as is
    seqs = [json.loads(m.data)["overruns"] for m in read_messages(path, topics=["motorik/panda/state"])]
    assert seqs == list(range(len(seqs)))
    # `motorik log recover IN OUT` rewrites it complete
    out = tmp_path / "recovered.mcap"
    assert cli(["log", "recover", str(path), str(out)]) == 0
    assert "messages on 4 channels" in capsys.readouterr().out
    assert is_complete(out)
    with open(out, "rb") as f:
        reader = make_reader(f)
        state = [m for _, _, m in reader.iter_messages(topics=["motorik/panda/state"])]
        assert reader.get_summary().statistics.channel_message_counts
        assert [m.name for m in reader.iter_metadata()] == ["motorik"]
    assert [json.loads(m.data)["overruns"] for m in state] == seqs
    # bounded loss: every record older than 100 ms before the writer's last tick is there
    assert state[-1].log_time >= last_log_time - 100_000_000, (last_log_time - state[-1].log_time) / 1e6
    assert len(state) <= last_seq
    assert cli(["log", "info", str(out)]) == 0
    assert "complete" in capsys.readouterr().out


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sigterm_and_sigint_close_the_log_complete(tmp_path, sig):
    proc, path, mark = _start_writer(tmp_path)
    _wait_ticks(mark, 200)
    proc.send_signal(sig)
    # SystemExit(143) for SIGTERM; an uncaught KeyboardInterrupt ends Python by SIGINT (-2)
    assert proc.wait(10) == (128 + sig if sig == signal.SIGTERM else -sig)
    last_seq, _ = _mark(mark)
    assert is_complete(path)
    with open(path, "rb") as f:
        reader = make_reader(f)
        seqs = [json.loads(m.data)["overruns"] for _, _, m in reader.iter_messages(topics=["motorik/panda/state"])]
    # nothing lost at all (one more than the mark if the signal landed between write and mark)
    assert seqs == list(range(len(seqs))) and len(seqs) in (last_seq, last_seq + 1)


def _chunks(path):
    """(offset, length, messages) of every chunk of a complete log, in file order."""
    from io import BytesIO

    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk

    data = Path(path).read_bytes()
    with open(path, "rb") as f:
        indexes = make_reader(f).get_summary().chunk_indexes
    out = []
    for ci in indexes:
        body = data[ci.chunk_start_offset + 9: ci.chunk_start_offset + ci.chunk_length]
        chunk = Chunk.read(ReadDataStream(BytesIO(body)))
        msgs = [(m.channel_id, bytes(m.data)) for m in breakup_chunk(chunk) if isinstance(m, Message)]
        out.append((ci.chunk_start_offset, ci.chunk_length, msgs))
    return out


def _flip(path, offset, n=16):
    data = bytearray(Path(path).read_bytes())
    for i in range(offset, offset + n):
        data[i] ^= 0xFF
    Path(path).write_bytes(bytes(data))


def _by_file_order(path):
    """Messages in file order with the stock non-seeking reader, up to a torn end."""
    from motorik.runtime.io.log.mcap_log import TORN_END_ERRORS

    out = []
    try:
        for m in _file_order(path):
            out.append((m.topic, m.data))
    except TORN_END_ERRORS:
        pass
    return out


def test_recover_keeps_every_undamaged_chunk_of_a_flipped_log(tmp_path, capsys):
    path = tmp_path / "full.mcap"
    _write_run(path, n=3000)  # 3000 states, 30 events (+ 30 log lines), 300 link poses: 3360 messages
    original = _by_file_order(path)
    chunks = _chunks(path)
    offset, length, lost = chunks[len(chunks) // 2]
    assert len(chunks) > 20 and len(lost) > 50
    _flip(path, offset + length // 2)  # 16 bytes inside one chunk's compressed data
    out = tmp_path / "rec.mcap"
    report = recover(path, out)
    assert report.was_complete and not report.lossless
    (d,) = report.damage
    assert d.offset == offset and d.length == length and d.messages == len(lost)
    assert report.claimed_messages == len(original) == 3360 and report.lost_messages == len(lost)
    kept = _by_file_order(out)
    lost_set = {data for _, data in lost}
    assert kept == [m for m in original if m[1] not in lost_set]  # every other chunk, byte for byte
    assert "DAMAGED: kept %d of 3360 messages, %d lost" % (len(kept), len(lost)) in report.summary()
    # the CLI says so and does not exit 0
    assert cli(["log", "recover", str(path), str(tmp_path / "rec2.mcap")]) == 1
    assert "DAMAGED" in capsys.readouterr().out
    assert cli(["log", "info", str(path)]) == 1
    text = capsys.readouterr().out
    assert "DAMAGED: 1 damaged stretch(es), %d messages lost" % len(lost) in text and "chunk CRC mismatch" in text \
        or "does not decompress" in text
    # read_messages names the damage instead of returning wrong or missing data
    with pytest.raises(WireError, match="damaged log"):
        list(read_messages(path))


def test_a_killed_and_damaged_log_resyncs_past_the_damage(tmp_path):
    path = tmp_path / "full.mcap"
    _write_run(path, n=2000)
    chunks = _chunks(path)
    data = path.read_bytes()
    killed = tmp_path / "killed.mcap"
    killed.write_bytes(data[: chunks[-1][0] + chunks[-1][1] // 2])  # cut in the last chunk: no footer, a torn tail
    original = _by_file_order(killed)
    k = int(len(chunks) * 0.3)
    offset, length, lost = chunks[k]
    _flip(killed, offset + 1)  # the chunk's length field: the scan must find the next record by itself
    with pytest.raises(WireError, match=r"damaged log: bytes %d\.\." % offset):
        list(read_messages(killed))
    seen = []
    got = [(m.topic, m.data) for m in read_messages(killed, on_damage=seen.append)]
    lost_set = {d for _, d in lost}
    assert got == [m for m in original if m[1] not in lost_set] and len(seen) == 1
    report = recover(killed, tmp_path / "rec.mcap")
    (d,) = report.damage
    assert d.offset == offset and d.messages == len(lost) and report.lost_messages == len(lost)
    assert report.dropped_bytes > 0 and not report.was_complete
    assert report.messages == len(got) > 0.6 * len(original)  # everything after the damage too


def test_log_info_names_empty_and_foreign_files(tmp_path, capsys):
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    assert cli(["log", "info", str(empty)]) == 2
    err = capsys.readouterr().err
    assert "empty file (0 B)" in err and "nothing to recover" in err and "recover`" not in err
    magic = tmp_path / "magic.mcap"
    magic.write_bytes(b"\x89MCAP0\r\n")
    assert cli(["log", "info", str(magic)]) == 2
    assert "an empty log, nothing to recover" in capsys.readouterr().err
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"PK\x03\x04 a zip file")
    assert cli(["log", "info", str(junk)]) == 2
    err = capsys.readouterr().err
    assert "not an MCAP file" in err and "killed" not in err
    assert cli(["log", "recover", str(junk)]) == 2
    good = tmp_path / "good.mcap"
    _write_run(good, n=50)
    assert cli(["log", "info", str(good)]) == 0
    assert capsys.readouterr().out.splitlines()[0].endswith(": complete; %d B, 57 messages, 0.049 s" % good.stat().st_size)


@pytest.mark.parametrize("writer", ["lean", "mcap"])
def test_chunk_indexes_spilled_to_disk_describe_the_chunks(tmp_path, writer):
    """The summary's chunk indexes (kept in a temporary file while writing, not in memory) point
    at the chunks as written: offset, length and time span of each, in order."""
    from io import BytesIO

    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk

    from motorik.runtime.io.log.mcap_log import _SpilledChunkIndexes

    path = tmp_path / "run.mcap"
    with McapLogger(path, robot="panda", writer=writer) as lg:
        kept = lg._writer._chunk_indexes if writer == "lean" else lg._writer._Writer__chunk_indices
        assert isinstance(kept, _SpilledChunkIndexes)
        enc, q = StateEncoder(), np.zeros(7)
        for i in range(3000):
            lg.log_state(enc.encode(i * 1e-3, "m", [], q, q, q, {}, 0.0, 0, i), i * 1e-3)
    data = path.read_bytes()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert len(summary.chunk_indexes) >= 50
    for ci in summary.chunk_indexes:
        assert data[ci.chunk_start_offset] == 0x06  # a chunk record starts there
        chunk = Chunk.read(ReadDataStream(BytesIO(data[ci.chunk_start_offset + 9: ci.chunk_start_offset + ci.chunk_length])))
        assert (chunk.message_start_time, chunk.message_end_time) == (ci.message_start_time, ci.message_end_time)
    assert [m for m in read_messages(path)][-1].sequence == 3000
    assert not list(tmp_path.glob(".mcap-index-*"))  # the index file never shows in the folder


def test_with_record_boundaries_a_chunk_ends_only_where_the_writer_says_a_record_ends(tmp_path):
    # the I/O process releases ring records by `flushes`: a chunk closed inside a record (by
    # size or time) would put half of it on disk unreleased, and its replacement would log it twice
    log = McapLogger(tmp_path / "b.mcap", robot="panda", chunk_size=1000, flush_period=0.001, record_boundaries=True)
    for k in range(50):
        log.log_state(b'{"t": %d, "pad": "%s"}' % (k, b"x" * 200), k * 1e-3)  # a record: state + tf
        log.log_tf(b"{}", k * 1e-3)
        assert log.flushes == k  # never inside the record's writes, though over size and time
        time.sleep(0.002)
        assert log.end_record() and log.flushes == k + 1  # over size and time: the chunk ends here
    assert not log.end_record()  # nothing in progress
    log.close()
    assert [m.log_time for m in read_messages(tmp_path / "b.mcap") if m.topic.endswith("state")] == \
        [round(k * 1e6) + log.t0_ns for k in range(50)]
