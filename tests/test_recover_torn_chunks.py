"""`recover` of a log torn inside a chunk (a SIGKILLed writer) keeps every message of every
chunk that was complete on disk: exactly what the stock `mcap` NonSeekingReader (a second,
independent reader) reads up to the torn end, byte for byte; nothing more is lost than the
torn chunk itself.

Issue 10's audit: a scan that dropped the last complete chunk before a torn tail (one more
50 ms chunk lost) left test_mcap_log green: its SIGKILL test allows 100 ms of loss and its
truncation test compares `recover` with motorik's own fallback reader, which shares the scan.
"""
from __future__ import annotations

from mcap.reader import NonSeekingReader, make_reader

from motorik.runtime.io.log.mcap_log import TORN_END_ERRORS, is_complete
from motorik.runtime.io.log.recover import recover
from test_mcap_log import _chunks, _write_run


def _stock_prefix(path):
    """(topic, data) in file order as the stock non-seeking reader gives them, up to a torn end."""
    out = []
    with open(path, "rb") as f:
        try:
            for _, ch, m in NonSeekingReader(f).iter_messages(log_time_order=False):
                out.append((ch.topic, bytes(m.data)))
        except TORN_END_ERRORS:
            pass
    return out


def test_a_cut_inside_a_chunk_loses_only_that_chunk(tmp_path):
    path = tmp_path / "full.mcap"
    _write_run(path, n=1000)  # 1000 states in 50 ms chunks: ~20 chunks
    data = path.read_bytes()
    chunks = _chunks(path)
    assert len(chunks) > 10
    for i in (1, len(chunks) // 2, len(chunks) - 1):
        offset, length, msgs = chunks[i]
        torn = tmp_path / f"torn{i}.mcap"
        torn.write_bytes(data[:offset + length // 2])  # killed while writing chunk i
        expected = _stock_prefix(torn)
        # the stock reader got every message of chunks 0 .. i-1
        assert len(expected) >= sum(len(c[2]) for c in chunks[:i]), i
        report = recover(torn, tmp_path / f"rec{i}.mcap")
        assert is_complete(report.output) and not report.damage and report.dropped_bytes > 0
        with open(report.output, "rb") as f:
            got = [(ch.topic, bytes(m.data)) for _, ch, m in make_reader(f).iter_messages(log_time_order=False)]
        assert got == expected, (i, len(got), len(expected))
