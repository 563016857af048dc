"""Read an MCAP file record by record, past damage, in bounded time and memory: every log tool's reader.

The stock readers stop at the first bad byte, and trust the sizes a file declares. :class:`LogScan`
walks the file itself (opcode, length, body), checks every chunk's CRC and the data section's,
and checks the limits of :mod:`~motorik.runtime.io.log.log_limits` *before* it reads, allocates or
decompresses: a record over ``MAX_RECORD_BYTES``, a chunk that declares more than
``MAX_CHUNK_BYTES`` or inflates past what it declares (decompression is streamed with that
cap), a file whose chunks together inflate past ``MAX_EXPANSION`` times its size: each is
damage that names the limit.

A record that does not parse, a chunk whose CRC or decompression fails, a length that runs
past the next record: each becomes a :class:`Damage` entry, and the scan resynchronises at the
next offset where a valid record starts (a known opcode, a length that fits, a known opcode or
the end of the file right after it, and only then a body that parses and a chunk whose CRC
holds: the cheap tests first, so that a stretch of fake headers costs linear time; the
expensive ones are charged to ``RESYNC_BYTES``). The file is read by offset, never mapped or
read whole; holes of a sparse file are skipped (``SEEK_DATA``): no record starts in zeros.
The messages a damaged chunk held are counted from the message-index records that follow it,
so the loss is known exactly when the index survived. An incomplete record at the very end is
the torn write of a killed writer (``torn_tail``), not damage.

Files that are not MCAP at all (wrong magic) or empty are named as such: there is nothing to
recover in them.
"""
from __future__ import annotations

import os
import re
import struct
import zlib
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import Iterator

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.records import (Attachment, AttachmentIndex, Channel, ChunkIndex, DataEnd, Footer, Header, Message,
                          MessageIndex, Metadata, MetadataIndex, Schema, Statistics, SummaryOffset)
from mcap.writer import MCAP0_MAGIC

from . import log_limits as limits
from ..errors import WireError

# What reading the torn end of a killed log raises: EndOfFile at a record boundary, a short
# read inside a record (struct.error), a truncated compressed chunk (zstd), a bad length.
TORN_END_ERRORS = (EndOfFile, McapError, struct.error, zstandard.ZstdError, ValueError)

__all__ = ["Damage", "LogScan", "check_mcap_file"]

_READERS = {
    Opcode.HEADER: Header.read, Opcode.FOOTER: Footer.read, Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read,
    Opcode.MESSAGE_INDEX: MessageIndex.read, Opcode.CHUNK_INDEX: ChunkIndex.read,
    Opcode.ATTACHMENT: Attachment.read, Opcode.ATTACHMENT_INDEX: AttachmentIndex.read, Opcode.STATISTICS: Statistics.read,
    Opcode.METADATA: Metadata.read, Opcode.METADATA_INDEX: MetadataIndex.read, Opcode.SUMMARY_OFFSET: SummaryOffset.read,
    Opcode.DATA_END: DataEnd.read,
}
_OPCODES = frozenset(int(op) for op in _READERS) | {int(Opcode.MESSAGE), int(Opcode.CHUNK)}
# a record start: a known opcode, then a u64 length below 4 GiB (its high four bytes zero)
_CANDIDATE = re.compile(rb"[\x01-\x0f][\x00-\xff]{4}\x00\x00\x00\x00", re.S)
_PARSE_ERRORS = (struct.error, McapError, ValueError, UnicodeDecodeError, IndexError, KeyError, OverflowError,
                 MemoryError, zstandard.ZstdError)
_HEAD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time: 22 B before the data
_CHUNK = struct.Struct("<QQQII")  # start, end [ns], uncompressed size [B], its CRC, compression length
_COMPRESSIONS = ("", "zstd", "lz4")
# plain ints: comparing with the IntEnum costs an attribute lookup and an __eq__ per record
_OP_MESSAGE, _OP_SCHEMA, _OP_CHANNEL = int(Opcode.MESSAGE), int(Opcode.SCHEMA), int(Opcode.CHANNEL)
_OP_CHUNK, _OP_FOOTER, _OP_INDEX = int(Opcode.CHUNK), int(Opcode.FOOTER), int(Opcode.MESSAGE_INDEX)
_OP_HEADER, _OP_STATS, _OP_DATA_END = int(Opcode.HEADER), int(Opcode.STATISTICS), int(Opcode.DATA_END)
_WINDOW = 1 << 20  # [B] read at a time while looking for a record start
_SEEK_DATA = getattr(os, "SEEK_DATA", None)


@dataclass
class Damage:
    """A damaged stretch of a log: where, how long, why, and what it cost.

    `messages` is the number of messages lost with it when the chunk's message index
    survived (0 for damage outside the data, None when unknown); `start_ns`/`end_ns` the log
    times the chunk covered, when its header was readable."""

    offset: int  # [B] from the start of the file
    length: int  # [B] skipped
    reason: str
    messages: int | None = None
    start_ns: int | None = None
    end_ns: int | None = None

    def line(self) -> str:
        lost = "messages lost: unknown" if self.messages is None else f"{self.messages} messages lost"
        span = "" if self.start_ns is None else f", log time {self.start_ns / 1e9:.3f}..{self.end_ns / 1e9:.3f} s"
        return f"bytes {self.offset}..{self.offset + self.length}: {self.reason}; {lost}{span}"


def check_mcap_file(path: str | os.PathLike) -> Path:
    """Raise :class:`WireError` unless `path` is a file that starts with the MCAP magic (says
    "empty" or "not an MCAP file" otherwise: there is nothing to recover in those)."""
    p = Path(path)
    if not p.is_file():
        raise WireError(f"{p}: no such log file", code="not_found")
    size = p.stat().st_size
    if size == 0:
        raise WireError(f"{p}: empty file (0 B): not a log, nothing to recover", code="empty")
    with open(p, "rb") as f:
        head = f.read(len(MCAP0_MAGIC))
    if head != MCAP0_MAGIC[: len(head)]:
        raise WireError(f"{p}: not an MCAP file (it starts with {head[:8]!r}, expected the MCAP magic); "
                        "nothing to recover", code="not_mcap")
    if size <= len(MCAP0_MAGIC):
        raise WireError(f"{p}: {size} B, only the MCAP magic (or part of it): an empty log, nothing to recover",
                        code="empty")
    return p


@dataclass
class _ChunkHead:
    """A chunk record's fields, its records still compressed (a view into the body)."""

    start_ns: int
    end_ns: int
    size: int  # [B] declared uncompressed
    crc: int
    compression: str
    data: memoryview


def _chunk_head(body, length: int | None = None) -> _ChunkHead:
    """Parse a chunk record's body (bytes) without copying its records; ValueError if it does not fit.

    With `length` (the record's length field), `body` may be just the head of the body: the
    fields are checked against `length` and ``data`` is empty (a resync's cheap test)."""
    if len(body) < _CHUNK.size:
        raise ValueError("chunk record shorter than its header")
    t0, t1, size, crc, clen = _CHUNK.unpack_from(body, 0)
    at = _CHUNK.size + clen
    if at + 8 > len(body):
        raise ValueError("chunk's compression name runs past its record")
    compression = bytes(body[_CHUNK.size:at]).decode("utf-8")
    (rlen,) = struct.unpack_from("<Q", body, at)
    total = len(body) if length is None else length
    if at + 8 + rlen != total:
        raise ValueError(f"chunk's records ({rlen} B) do not fill its record ({total - at - 8} B)")
    return _ChunkHead(t0, t1, size, crc, compression, memoryview(body)[at + 8:] if length is None else memoryview(b""))


_CHUNK_HEAD_MAX = _CHUNK.size + 64 + 8  # [B] a chunk's head with a compression name of up to 64 B


def _inflate(ch: _ChunkHead) -> bytes | bytearray:
    """The chunk's records, decompressed with its declared size as the cap; ValueError naming what is wrong.

    Never produces more than ``ch.size + 1`` bytes, whatever the compressed stream says."""
    if ch.size > limits.MAX_CHUNK_BYTES:
        raise ValueError(f"chunk declares {ch.size} B uncompressed, over {limits.named('MAX_CHUNK_BYTES')}")
    if ch.compression == "":
        data = bytes(ch.data)
    elif ch.compression == "zstd":
        # the window a frame asks for is allocated up front: at most what a chunk may hold (a
        # streaming writer's frame may ask for more than its own chunk, so not ch.size)
        dctx = zstandard.ZstdDecompressor(max_window_size=1 << (limits.MAX_CHUNK_BYTES - 1).bit_length())
        out = bytearray(ch.size + 1)
        view, got = memoryview(out), 0
        with dctx.stream_reader(ch.data, read_across_frames=True) as r:
            while got <= ch.size:
                k = r.readinto(view[got:])
                if not k:
                    break
                got += k
        del view
        data = bytes(out if got == len(out) else out[:got])  # slices of bytes are the messages' bytes
    elif ch.compression == "lz4":
        import lz4.frame  # only for foreign logs; motorik writes zstd

        d = lz4.frame.LZ4FrameDecompressor()
        data = d.decompress(ch.data, max_length=ch.size + 1)
        if len(data) <= ch.size and not d.eof:
            raise ValueError("chunk's lz4 frame ends before its end mark")
    else:
        raise ValueError(f"unknown chunk compression {ch.compression!r}; expected one of {_COMPRESSIONS}")
    if len(data) > ch.size:
        raise ValueError(f"chunk decompresses to more than the {ch.size} B it declares")
    if len(data) != ch.size:
        raise ValueError(f"chunk decompresses to {len(data)} B, its header says {ch.size} B")
    if ch.crc and zlib.crc32(data) != ch.crc:
        raise ValueError("chunk CRC mismatch")
    return data


def _check_inner(data) -> int:
    """Walk a decompressed chunk's records once, ValueError on the first that does not fit; its message count."""
    pos, n, messages = 0, len(data), 0
    unpack_head = _HEAD.unpack_from
    while pos < n:
        if n - pos < 9:
            raise ValueError("chunk ends inside a record header")
        op, length = unpack_head(data, pos)
        end = pos + 9 + length
        if end > n:
            raise ValueError("a record inside the chunk runs past its end")
        if op == _OP_MESSAGE:
            if length < _MESSAGE.size:
                raise ValueError(f"a message inside the chunk is {length} B, shorter than its {_MESSAGE.size} B header")
            messages += 1
        elif op == _OP_SCHEMA or op == _OP_CHANNEL:
            LogScan._parse(op, bytes(data[pos + 9:end]))
        pos = end
    return messages


def _inner(data) -> Iterator[object]:
    """Schema, Channel and Message records of a chunk `_check_inner` accepted."""
    pos, n = 0, len(data)
    unpack_head, unpack_msg, at = _HEAD.unpack_from, _MESSAGE.unpack_from, 9 + _MESSAGE.size
    while pos < n:
        op, length = unpack_head(data, pos)
        end = pos + 9 + length
        if op == _OP_MESSAGE:
            cid, seq, t_log, t_pub = unpack_msg(data, pos + 9)
            yield Message(channel_id=cid, log_time=t_log, data=data[pos + at:end], publish_time=t_pub, sequence=seq)
        elif op == _OP_SCHEMA or op == _OP_CHANNEL:
            yield LogScan._parse(op, bytes(data[pos + 9:end]))
        pos = end


class _Stop(Exception):
    """A limit on the whole scan was hit: the rest of the file is one damaged stretch."""


class _File:
    """A file read by offset (``pread``): never mapped or read whole; holes found with ``SEEK_DATA``."""

    def __init__(self, path: Path):
        self.fd = os.open(path, os.O_RDONLY)
        self.size = os.fstat(self.fd).st_size

    def close(self) -> None:
        os.close(self.fd)

    def read(self, pos: int, n: int) -> bytes:
        """`n` bytes at `pos` (fewer at the end of the file); callers bound `n` by a limit."""
        return os.pread(self.fd, max(0, min(n, self.size - pos)), pos)

    def byte(self, pos: int) -> int | None:
        b = self.read(pos, 1)
        return b[0] if b else None

    def next_data(self, pos: int) -> int | None:
        """The first offset >= `pos` that is not in a hole (None: only holes up to the end)."""
        if _SEEK_DATA is None:
            return pos
        try:
            return os.lseek(self.fd, pos, _SEEK_DATA)
        except OSError as exc:
            return None if exc.errno == 6 else pos  # ENXIO: no data after pos; EINVAL: no holes known here

    def find(self, pattern: re.Pattern, pos: int, width: int) -> int | None:
        """The first offset >= `pos` where `pattern` (matching `width` bytes) matches, or None."""
        while pos < self.size:
            at = self.next_data(pos)
            if at is None:
                return None
            pos = at
            buf = self.read(pos, _WINDOW + width - 1)
            m = pattern.search(buf)
            if m is not None and m.start() < _WINDOW:
                return pos + m.start()
            pos += _WINDOW
        return None


class LogScan:
    """One pass over an MCAP file that survives damage, bounded by `log_limits`.

    Iterate :meth:`records` to get its intact records in file order (messages out of their
    chunks, with ``channel_id``); afterwards the attributes say what was found:

    Parameters
    ----------
    path : the MCAP file.
    chunks : bool
        False: do not decompress chunks (their records are not yielded and their contents
        not checked): reading metadata or the summary costs no decompression.

    Attributes
    ----------
    damage : list of Damage
    torn_tail : int
        [B] an incomplete last record (a killed writer's last write).
    complete : bool
        The file ends with a footer and the closing magic.
    claimed_messages : int or None
        The message count of the file's own statistics record, when it has an intact one.
    messages : int
        Messages in the chunks and records read so far (all of them yielded once iterated to the end).
    inflated : int
        [B] chunk bytes decompressed so far (at most ``MAX_EXPANSION * size + EXPANSION_FLOOR``).
    """

    def __init__(self, path: str | os.PathLike, *, chunks: bool = True):
        self.path = check_mcap_file(path)
        self.size = self.path.stat().st_size
        self.chunks = chunks
        self.damage: list[Damage] = []
        self.torn_tail = 0
        self.complete = False
        self.claimed_messages: int | None = None
        self.messages = 0
        self.header: Header | None = None
        self.empty = self.size <= len(MCAP0_MAGIC)
        self.inflated = 0
        self.expansion_budget = limits.MAX_EXPANSION * self.size + limits.EXPANSION_FLOOR
        self.resync_spent = 0  # [B] of candidate records checked in resyncs (bounded by RESYNC_BYTES)

    @property
    def known_lost(self) -> int:
        """Messages known to be lost in damaged chunks (from their message indexes)."""
        return sum(d.messages or 0 for d in self.damage)

    @property
    def unknown_loss(self) -> bool:
        return any(d.messages is None for d in self.damage)

    # -- parsing ------------------------------------------------------------------------
    @staticmethod
    def _parse(op: int, body) -> object:
        stream = ReadDataStream(BytesIO(body))
        if op == _OP_MESSAGE:
            return Message.read(stream, len(body))
        rec = _READERS[op](stream)
        if stream.count > len(body):
            raise ValueError("record longer than its length field")
        return rec

    def _unchunk(self, ch: _ChunkHead, *, trial: bool = False):
        """Decompress and check a chunk; the decompressed records. `trial`: a resync's candidate,
        charged to RESYNC_BYTES (not to the file's expansion, which counts the chunks it reads)."""
        if ch.size > limits.MAX_CHUNK_BYTES:  # before the budget: a lone oversized chunk is its own damage
            raise ValueError(f"chunk declares {ch.size} B uncompressed, over {limits.named('MAX_CHUNK_BYTES')}")
        if not trial and self.inflated + ch.size > self.expansion_budget:
            raise _Stop(f"its {ch.size} B would bring the file's chunks to {self.inflated + ch.size} B "
                        f"uncompressed, over {limits.named('MAX_EXPANSION')} times the file's {self.size} B "
                        f"+ EXPANSION_FLOOR")
        data = _inflate(ch)
        if not trial:
            self.inflated += len(data)
        return data, _check_inner(data)

    def _charge(self, n: int) -> None:
        self.resync_spent += n
        if self.resync_spent > limits.RESYNC_BYTES:
            raise _Stop(f"looking for the next valid record checked {self.resync_spent} B of candidates, over "
                        f"{limits.named('RESYNC_BYTES')}; the rest of the file is not read")

    def _record_at(self, f: _File, pos: int) -> bool:
        """Whether a valid record starts at `pos`: cheap tests first (a few bytes read), then the
        body parsed and a chunk decompressed and CRC-checked, charged to RESYNC_BYTES."""
        head = f.read(pos, 9)
        if len(head) < 9:
            return False
        op, length = _HEAD.unpack(head)
        end = pos + 9 + length
        if op not in _OPCODES or end > f.size or length > limits.MAX_RECORD_BYTES:
            return False
        if op == _OP_FOOTER:
            if f.read(end, 8) != MCAP0_MAGIC:
                return False
        elif end != f.size and f.byte(end) not in _OPCODES:
            return False  # what follows is no record either: a coincidence in the bytes
        declared = 0
        if op == _OP_CHUNK:
            try:
                ch = _chunk_head(f.read(pos + 9, min(length, _CHUNK_HEAD_MAX)), length)
            except (ValueError, UnicodeDecodeError, struct.error):
                return False
            if ch.compression not in _COMPRESSIONS or ch.size > limits.MAX_CHUNK_BYTES:
                return False
            declared = ch.size
        self._charge(length + declared)
        body = f.read(pos + 9, length)
        try:
            if op == _OP_CHUNK:
                self._unchunk(_chunk_head(body), trial=True)
            else:
                self._parse(op, body)
        except _PARSE_ERRORS:
            return False
        return True

    def _resync(self, f: _File, start: int) -> int | None:
        """The next offset at or after `start` where a valid record starts (None: none)."""
        pos = start
        while True:
            q = f.find(_CANDIDATE, pos, 9)
            if q is None:
                return None
            if self._record_at(f, q):
                return q
            pos = q + 1

    # -- the walk -----------------------------------------------------------------------
    def records(self) -> Iterator[object]:
        """Intact records in file order: Header, Schema, Channel, Message (out of chunks),
        Metadata, Attachment, Statistics, DataEnd, Footer..."""
        if self.empty:
            return
        f = _File(self.path)
        try:
            yield from self._walk(f)
        finally:
            f.close()

    def _walk(self, f: _File):
        n = f.size
        pos = len(MCAP0_MAGIC)
        crc = zlib.crc32(MCAP0_MAGIC)  # of the data section, while it is read contiguously (None after damage)
        in_summary = False
        lost_chunk: Damage | None = None  # the message indexes after a damaged chunk count its messages
        try:
            while pos < n:
                head = f.read(pos, 9)
                if len(head) < 9:
                    self.torn_tail = n - pos
                    return
                op, length = _HEAD.unpack(head)
                end = pos + 9 + length
                reason = None
                rec = body = None
                nxt = -1  # not looked for yet
                if op not in _OPCODES:
                    reason = f"unknown record opcode 0x{op:02x}"
                elif length > limits.MAX_RECORD_BYTES:
                    reason = (f"{Opcode(op).name.lower()} record claims {length} B, over "
                              f"{limits.named('MAX_RECORD_BYTES')}")
                elif end > n:
                    nxt = self._resync(f, pos + 1)
                    if nxt is None:  # nothing valid after it: the torn write of a killed writer
                        self.torn_tail = n - pos
                        return
                    reason = f"record length {length} B runs past the next record"
                else:
                    try:
                        if op == _OP_CHUNK and not self.chunks:  # its head only: nothing to decompress
                            rec = _chunk_head(f.read(pos + 9, min(length, _CHUNK_HEAD_MAX)), length)
                            crc = None
                        else:
                            body = f.read(pos + 9, length)
                            rec = _chunk_head(body) if op == _OP_CHUNK else self._parse(op, body)
                    except _PARSE_ERRORS as exc:
                        reason = f"{Opcode(op).name.lower()} record does not parse ({type(exc).__name__})"
                if reason is not None:
                    if nxt == -1:
                        nxt = self._resync(f, pos + 1)
                    stop = n if nxt is None else nxt
                    d = Damage(pos, stop - pos, reason, messages=0 if in_summary else None)
                    self.damage.append(d)
                    lost_chunk = d if not in_summary else None
                    crc = None
                    if nxt is None:
                        return
                    pos = nxt
                    continue
                if crc is not None and not in_summary:
                    crc = zlib.crc32(body, zlib.crc32(head, crc)) if op != _OP_DATA_END else crc
                if op == _OP_INDEX:
                    if lost_chunk is not None:
                        lost_chunk.messages = (lost_chunk.messages or 0) + len(rec.records)
                    pos = end
                    continue
                lost_chunk = None
                if op == _OP_CHUNK:
                    if self.chunks:
                        try:
                            inner, count = self._unchunk(rec)
                        except _Stop as stop:
                            self.damage.append(Damage(pos, n - pos, f"chunk not read: {stop}", messages=None,
                                                      start_ns=rec.start_ns, end_ns=rec.end_ns))
                            return
                        except _PARSE_ERRORS as exc:
                            why = str(exc) if isinstance(exc, ValueError) and "chunk" in str(exc) else \
                                f"chunk does not decompress ({type(exc).__name__}: {exc})"
                            lost_chunk = Damage(pos, end - pos, why, messages=None, start_ns=rec.start_ns,
                                                end_ns=rec.end_ns)
                            self.damage.append(lost_chunk)
                            pos = end
                            continue
                        del body, rec
                        self.messages += count
                        yield from _inner(inner)
                        del inner
                elif op == _OP_MESSAGE:
                    self.messages += 1
                    yield rec
                elif op == _OP_HEADER:
                    if self.header is None:
                        self.header = rec
                    yield rec
                elif op == _OP_STATS:
                    self.claimed_messages = rec.message_count
                    yield rec
                elif op == _OP_DATA_END:
                    in_summary = True
                    if crc is not None and rec.data_section_crc and rec.data_section_crc != crc:
                        self.damage.append(Damage(pos, 0, "data section CRC mismatch: a byte outside the chunks "
                                                          "differs from what was written", messages=0))
                    yield rec
                elif op == _OP_FOOTER:
                    self.complete = f.read(end, 8) == MCAP0_MAGIC
                    yield rec
                    return
                else:
                    yield rec
                pos = end
        except _Stop as stop:  # a resync over its budget
            self.damage.append(Damage(pos, n - pos, str(stop), messages=0 if in_summary else None))
