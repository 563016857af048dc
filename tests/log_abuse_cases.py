"""The hostile MCAP files of issue 24 item 8, as generators (tests/test_log_abuse.py, bench/abuse.py).

Each ``make_<case>(path)`` writes a small file (at most a few MB on disk; the sparse one is a
hole) that cost the log tools minutes or gigabytes before `motorik.runtime.io.log.log_limits`:
decompression bombs (zstd and lz4, honest and lying about their size), a chunk of tens of
millions of empty messages, a megabyte of fake record headers, a sparse 10 GB file, and a
record claiming 2**63 bytes. `CASES` maps each case to its generator and to the words every
tool's message must contain (the limit it hit, or the damage it found).
"""
from __future__ import annotations

import os
import struct
import zlib
from pathlib import Path

MAGIC = b"\x89MCAP0\r\n"
_ZSTD_MAGIC = 0xFD2FB528
_ZSTD_BLOCK = 128 << 10  # the largest zstd block [B]


def _s(text: str) -> bytes:
    b = text.encode()
    return struct.pack("<I", len(b)) + b


def record(op: int, body: bytes) -> bytes:
    """One MCAP record: opcode (u8), body length (u64), body."""
    return struct.pack("<BQ", op, len(body)) + body


# what `motorik replay --resim` needs to get as far as the messages
_METADATA = {"skill_source": "skill: a\nrobot: panda\nprimitives:\n  p: {joints: [0], discrete: {goal: [0.0]}}\n"
                             "automaton:\n  modes:\n    m: {active: [p], final: true}\n",
             "robot": "panda", "config": "{}", "q0": "[0, 0, 0, 0, 0, 0, 0]"}


def head() -> bytes:
    """Magic, header, a ``motorik`` metadata record, one JSON schema and one channel (id 1) on
    ``motorik/panda/state``: a log's start."""
    header = record(0x01, _s("motorik") + _s("hostile"))
    meta = b"".join(_s(k) + _s(v) for k, v in _METADATA.items())
    metadata = record(0x0C, _s("motorik") + struct.pack("<I", len(meta)) + meta)
    schema = record(0x03, struct.pack("<H", 1) + _s("motorik.State") + _s("jsonschema") + struct.pack("<I", 2) + b"{}")
    channel = record(0x04, struct.pack("<HH", 1, 1) + _s("motorik/panda/state") + _s("json") + struct.pack("<I", 0))
    return MAGIC + header + metadata + schema + channel


def message(seq: int = 0, t: int = 0, data: bytes = b"") -> bytes:
    """A message record on channel 1 (31 B when `data` is empty)."""
    return record(0x05, struct.pack("<HIQQ", 1, seq, t, t) + data)


def chunk(compression: str, data: bytes, uncompressed_size: int, crc: int = 0, t0: int = 0, t1: int = 0) -> bytes:
    body = struct.pack("<QQQI", t0, t1, uncompressed_size, crc) + _s(compression) + struct.pack("<Q", len(data)) + data
    return record(0x06, body)


def zstd_rle_frame(n: int, byte: int = 0, content_size: bool = True) -> bytes:
    """A zstd frame of `n` copies of `byte`, written by hand as RLE blocks: 4 B per 128 KiB.

    With ``content_size`` the frame header says `n` (8 B field); without, a decoder learns
    the size only by decoding."""
    if content_size:
        out = struct.pack("<IB", _ZSTD_MAGIC, 0xE0) + struct.pack("<Q", n)  # single segment, 8-byte content size
    else:
        out = struct.pack("<IBB", _ZSTD_MAGIC, 0x00, 0x38)  # no content size; window descriptor: 2**17 B
    left = n
    while left > 0:
        size = min(left, _ZSTD_BLOCK)
        left -= size
        hdr = int(left == 0) | (1 << 1) | (size << 3)  # last block?, block type 1 = RLE, block size
        out += hdr.to_bytes(3, "little") + bytes([byte])
    return out


def zstd_repeat(unit: bytes, copies: int) -> bytes:
    """A zstd stream of `unit` repeated `copies` times (compressed piecewise: never all in memory)."""
    import zstandard

    c = zstandard.ZstdCompressor(level=1, write_content_size=False).compressobj()
    piece = unit * max(1, (1 << 20) // len(unit))
    per = len(piece) // len(unit)
    out = []
    left = copies
    while left >= per:
        out.append(c.compress(piece))
        left -= per
    out.append(c.compress(unit * left))
    out.append(c.flush())
    return b"".join(out)


# -- the cases ---------------------------------------------------------------------------------
def make_many_messages(path: Path, n: int = 39_000_000) -> None:
    """A ~147 KB zstd chunk holding `n` empty messages (31 B each: 1.2 GB), its size declared."""
    unit = message()
    path.write_bytes(head() + chunk("zstd", zstd_repeat(unit, n), n * len(unit)))


def make_zstd_zeros(path: Path, n: int = 2 << 30) -> None:
    """A 66 KB zstd chunk of 2 GiB of zeros (RLE blocks), its size declared."""
    path.write_bytes(head() + chunk("zstd", zstd_rle_frame(n), n))


def make_zstd_lying(path: Path, n: int = 2 << 30) -> None:
    """A chunk that declares 1 MiB but whose zstd frame (no content size, a 128 KiB window) inflates to 2 GiB."""
    path.write_bytes(head() + chunk("zstd", zstd_rle_frame(n, content_size=False), 1 << 20))


def make_lz4_zeros(path: Path, n: int = 1 << 30) -> None:
    """A ~4 MB lz4 chunk of 1 GiB of zeros that declares 31 B (the lz4 frame says nothing)."""
    import lz4.frame

    comp = lz4.frame.LZ4FrameCompressor()
    parts, piece = [comp.begin()], bytes(16 << 20)
    for _ in range(n // len(piece)):
        parts.append(comp.compress(piece))
    parts.append(comp.flush())
    path.write_bytes(head() + chunk("lz4", b"".join(parts), 31))


def make_fake_headers(path: Path, size: int = 1 << 20) -> None:
    """A megabyte of fake chunk headers after a valid start, one every 49 B: each one's length
    reaches the end of the file, its fields agree with that length, and its CRC is wrong, so
    every one passes the cheap tests of a resync and costs a CRC over the rest of the file. A
    zero byte before them is the damage that starts the resync."""
    out = bytearray(head() + b"\x00")
    unit = 9 + 40  # opcode, length; start, end, size, crc, compression "", records length
    count = (size - len(out)) // unit
    end = len(out) + count * unit
    for _ in range(count):
        length = end - len(out) - 9
        rlen = length - 40
        out += struct.pack("<BQ", 0x06, length) + struct.pack("<QQQII", 0, 0, rlen, 0xDEADBEEF, 0)
        out += struct.pack("<Q", rlen)
    path.write_bytes(bytes(out))


def make_sparse(path: Path, size: int = 10 << 30) -> None:
    """A valid start, then a hole: a 10 GiB file of zeros that occupies a few blocks of disk."""
    path.write_bytes(head() + message())
    os.truncate(path, size)


def make_huge_claim(path: Path) -> None:
    """A chunk record that claims 2**63 bytes, followed by a few of them."""
    path.write_bytes(head() + struct.pack("<BQ", 0x06, 1 << 63) + bytes(64))


def make_many_chunks(path: Path, chunks: int = 400, per_chunk: int = 1 << 20) -> None:
    """`chunks` honest zstd chunks of 1 MiB of empty messages each (~400 B apiece on disk): every
    chunk within the per-chunk limit, together 400 MiB: the limit on a file's total expansion."""
    unit = message()
    n = per_chunk // len(unit)
    frame = zstd_repeat(unit, n)
    c = chunk("zstd", frame, n * len(unit))
    path.write_bytes(head() + c * chunks)


def make_zstd_crc(path: Path) -> None:
    """A valid chunk of 1000 messages whose CRC is wrong: damage, named with its byte offset."""
    import zstandard

    data = b"".join(message(i, i) for i in range(1000))
    path.write_bytes(head() + chunk("zstd", zstandard.ZstdCompressor().compress(data), len(data),
                                    crc=zlib.crc32(data) ^ 1))


# case -> (generator, words every tool's message contains)
CASES = {
    "many_messages": (make_many_messages, "MAX_CHUNK_BYTES"),
    "zstd_zeros": (make_zstd_zeros, "MAX_CHUNK_BYTES"),
    "zstd_lying": (make_zstd_lying, "decompresses to more than the 1048576 B it declares"),
    "lz4_zeros": (make_lz4_zeros, "decompresses to more than the 31 B it declares"),
    "fake_headers": (make_fake_headers, "damaged"),
    "sparse_10g": (make_sparse, "unknown record opcode 0x00"),
    "huge_claim": (make_huge_claim, "9223372036854775808"),
    "many_chunks": (make_many_chunks, "MAX_EXPANSION"),
}


# runs the CLI and, at exit, writes its own peak resident set (VmHWM: of this program only, reset by
# exec; ru_maxrss would also count the parent's pages it was forked or vforked with)
_WRAP = r"""
import atexit, runpy, sys
def _hwm():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                sys.stderr.write("\n@vmhwm " + line.split()[1] + "\n")
                sys.stderr.flush()
atexit.register(_hwm)
sys.argv = ["motorik", *sys.argv[1:]]
runpy.run_module("motorik.runtime.cli", run_name="__main__", alter_sys=True)
"""


def run_tool(args: list[str], timeout: float = 60.0, address_space: int | None = None) -> dict:
    """Run ``python -m motorik.runtime.cli *args`` to its end (killed after `timeout` [s]).

    Returns ``{"rc", "out", "err", "seconds", "rss_mb", "killed"}``: ``rss_mb`` is the tool's peak
    resident set (VmHWM at its exit; ``ru_maxrss`` from ``wait4``, an upper bound that includes
    the caller's pages, when it was killed); `address_space` [B], when given, is its
    ``RLIMIT_AS``, so that a tool gone wrong fails there instead of taking the machine's memory."""
    import resource
    import subprocess
    import sys
    import tempfile
    import time

    def limit():
        if address_space is not None:
            resource.setrlimit(resource.RLIMIT_AS, (address_space, address_space))

    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        t0 = time.monotonic()
        proc = subprocess.Popen([sys.executable, "-c", _WRAP, *args], stdin=subprocess.DEVNULL,
                                stdout=out, stderr=err, preexec_fn=limit if address_space is not None else None,
                                env=env)
        killed = False
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() - t0 > timeout:
                proc.kill()
                killed = True
                pid, status, usage = os.wait4(proc.pid, 0)
                break
            time.sleep(0.02)
        seconds = time.monotonic() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)  # reaped here: Popen must not wait for it again
        out.seek(0)
        err.seek(0)
        text = err.read().decode(errors="replace")
        hwm = [line for line in text.splitlines() if line.startswith("@vmhwm ")]
        rss_mb = int(hwm[-1].split()[1]) / 1024 if hwm else usage.ru_maxrss / 1024
        text = "\n".join(line for line in text.splitlines() if not line.startswith("@vmhwm ")).strip("\n")
        return {"rc": proc.returncode, "out": out.read().decode(errors="replace"), "err": text,
                "seconds": seconds, "rss_mb": rss_mb, "killed": killed}


def tools(path: Path, port: int) -> dict[str, list[str]]:
    """The command line of each log tool on `path` (``replay`` listens on 127.0.0.1:`port` only)."""
    return {"info": ["log", "info", str(path)],
            "recover": ["log", "recover", str(path), str(path.with_name(path.stem + f".{port}.recovered.mcap"))],
            "replay": ["replay", str(path), "--listen", f"tcp/127.0.0.1:{port}", "-q", "--rate", "1000"],
            "resim": ["replay", str(path), "--resim"],
            # a demonstration from a foreign topic: decoded out of the same bounded scan
            "segment": ["segment", str(path), "--topic", "motorik/panda/state", "--field", "q",
                        "--library", str(path.with_name(f"lib{port}")), "--out", str(path.with_name(f"seg{port}.yaml"))]}
