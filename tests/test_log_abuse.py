"""Issue 24 item 8: tiny hostile MCAP files end every log tool bounded in time and memory, with a located message.

Each case's file is made in tmp_path by tests/log_abuse_cases.py (the 10 GiB one is a hole).
Every tool (`log info`, `log recover`, `replay`, `replay --resim`, `segment --topic`) runs as a subprocess under
an address-space limit of 1 GiB, killed only by a hang guard; it must end by itself, with a
peak RSS (``wait4``) under 512 MB, no traceback, a message that names the limit or the damage
it hit at the byte offset where it is, and the tool's exit status for damage (``log``: 1, a
refusal: 2). Before `log_limits` these files took > 60 s and 2-10 GB (issue 24). How long each
takes is bench/abuse.py's job (``--logs``), not a test's.

The in-process tests pin what the subprocess ones cannot see: a sparse file's hole is skipped,
not read; a resync's work is charged; a byte flipped outside the chunks is found by the data
section's CRC.
"""
from __future__ import annotations

import re
import struct

import pytest

from log_abuse_cases import CASES, chunk, head, make_many_chunks, make_sparse, message, run_tool, tools
from motorik.runtime.io import free_port
from motorik.runtime.io.log import log_limits
from motorik.runtime.io.errors import WireError
from motorik.runtime.io.log.mcap_scan import LogScan
from motorik.runtime.io.log.replay import read_log

RSS_MB = 512
ADDRESS_SPACE = 1 << 30  # [B] each tool's RLIMIT_AS: a tool gone wrong fails here, not in the machine's memory
HANG = 120.0  # [s] a guard against a hang, not a speed test
EXIT = {"info": 1, "recover": 1, "replay": 2, "resim": 2, "segment": 2}


def _offset(case: str, path) -> int:
    """Where each case's damage starts [B]."""
    start = len(head())
    if case == "sparse_10g":
        return start + len(message())
    if case == "many_chunks":  # chunks are read while the file's expansion budget holds
        per = len(chunk("zstd", b"", 0))  # the chunk record without its compressed bytes
        size = path.stat().st_size
        one = (size - start) // 400  # the 400 chunks are alike
        declared = ((1 << 20) // len(message())) * len(message())
        fits = (log_limits.MAX_EXPANSION * size + log_limits.EXPANSION_FLOOR) // declared
        assert one > per and fits < 400
        return start + fits * one
    return start


@pytest.mark.parametrize("case", sorted(CASES))
def test_every_log_tool_ends_bounded_with_a_located_message(case, tmp_path):
    make, words = CASES[case]
    path = tmp_path / f"{case}.mcap"
    make(path)
    at = _offset(case, path)
    for tool, args in tools(path, free_port()).items():
        r = run_tool(args, timeout=HANG, address_space=ADDRESS_SPACE)
        text = r["out"] + r["err"]
        assert not r["killed"], f"{tool} on {case} hung"
        assert "Traceback" not in text, (tool, text[-2000:])
        assert r["rss_mb"] < RSS_MB, (tool, r["rss_mb"])
        if tool == "segment" and "message 0 on motorik/panda/state: cannot decode it" in text:
            pass  # the cases' messages are empty, not JSON: segment stops at the first one, before the damage
        else:
            assert words in text, (tool, text[-2000:])
            assert re.search(rf"\bbytes? {at}\b", text), (tool, at, text[-2000:])
        assert r["rc"] == EXIT[tool], (tool, r["rc"], text[-2000:])


def test_a_sparse_file_is_skipped_not_read(tmp_path, monkeypatch):
    from motorik.runtime.io.log.mcap_scan import _File

    path = tmp_path / "sparse.mcap"
    make_sparse(path)
    read = []
    orig = _File.read
    monkeypatch.setattr(_File, "read", lambda self, pos, n: read.append(n) or orig(self, pos, n))
    scan = LogScan(path)
    assert [type(r).__name__ for r in scan.records()].count("Message") == 1
    assert scan.damage[0].offset == len(head()) + len(message()) and scan.damage[0].length == path.stat().st_size - \
        scan.damage[0].offset
    assert sum(read) < 4 << 20, sum(read)  # of 10 GiB: the hole is never read


def test_a_resync_is_charged_and_stops_at_its_limit(tmp_path, monkeypatch):
    from log_abuse_cases import make_fake_headers

    path = tmp_path / "fake.mcap"
    make_fake_headers(path)
    monkeypatch.setattr(log_limits, "RESYNC_BYTES", 8 << 20)
    scan = LogScan(path)
    list(scan.records())
    (d,) = scan.damage
    assert "RESYNC_BYTES = 8388608" in d.reason and d.offset == len(head()) and d.offset + d.length == scan.size
    # every candidate costs the rest of the file: the scan stopped within one candidate of the limit
    assert 8 << 20 < scan.resync_spent <= (8 << 20) + 2 * scan.size


def test_the_expansion_limit_scales_with_the_file(tmp_path, monkeypatch):
    path = tmp_path / "chunks.mcap"
    make_many_chunks(path, chunks=40)
    scan = LogScan(path)
    list(scan.records())
    budget = log_limits.MAX_EXPANSION * scan.size + log_limits.EXPANSION_FLOOR
    assert scan.inflated <= budget and scan.inflated + (1 << 20) > budget
    assert "MAX_EXPANSION" in scan.damage[0].reason
    monkeypatch.setattr(log_limits, "EXPANSION_FLOOR", 64 << 20)  # a budget above the 40 MiB: all is read
    scan = LogScan(path)
    list(scan.records())
    assert not scan.damage and scan.messages == 40 * ((1 << 20) // len(message()))


def test_a_byte_flipped_outside_the_chunks_is_named_by_the_data_section_crc(tmp_path):
    from mcap.writer import Writer

    path = tmp_path / "foreign.mcap"  # a data end with its CRC (the stock writer can; motorik writes 0)
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=1 << 10, enable_data_crcs=True)
        w.start(profile="", library="test")
        sid = w.register_schema("motorik.State", "jsonschema", b"{}")
        cid = w.register_channel("motorik/panda/state", "json", sid)
        for i in range(50):
            w.add_message(cid, log_time=i, data=b'{"t": %d}' % i, publish_time=i)
        w.finish()
    data = bytearray(path.read_bytes())
    pos, index_at = 8, None
    while pos < len(data):  # the first message index record: outside every chunk
        op, length = struct.unpack_from("<BQ", data, pos)
        if op == 0x07:
            index_at = pos
            break
        pos += 9 + length
    assert index_at is not None
    assert len(read_log(path).messages) == 50
    data[index_at + 9 + 2 + 4] ^= 0x01  # the first entry's log time (after channel id, array length): it parses
    path.write_bytes(bytes(data))
    with pytest.raises(WireError, match=r"damaged at byte \d+ of \d+ \(data section CRC mismatch"):
        read_log(path)
