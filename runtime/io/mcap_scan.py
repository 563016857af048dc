"""Read an MCAP file record by record, past damage: what ``log recover``, ``log info`` and killed logs need.

The stock readers stop at the first bad byte. :class:`LogScan` walks the file itself (opcode,
length, body) and, for every chunk, decompresses it and checks its CRC. A record that does
not parse, a chunk whose CRC or decompression fails, a length that runs past the next record:
each becomes a :class:`Damage` entry, and the scan resynchronises at the next offset where a
valid record starts (a known opcode, a length that fits, a body that parses, a chunk whose
CRC holds, and a known opcode or the end of the file right after it). The messages a damaged
chunk held are counted from the message-index records that follow it, so the loss is known
exactly when the index survived. An incomplete record at the very end is the torn write of a
killed writer (``torn_tail``), not damage.

Files that are not MCAP at all (wrong magic) or empty are named as such: there is nothing to
recover in them.
"""
from __future__ import annotations

import mmap
import os
import re
import struct
import zlib
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Iterator

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.records import (Attachment, AttachmentIndex, Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Message,
                          MessageIndex, Metadata, MetadataIndex, Schema, Statistics, SummaryOffset)
from mcap.writer import MCAP0_MAGIC

from .errors import WireError

# What reading the torn end of a killed log raises: EndOfFile at a record boundary, a short
# read inside a record (struct.error), a truncated compressed chunk (zstd), a bad length.
TORN_END_ERRORS = (EndOfFile, McapError, struct.error, zstandard.ZstdError, ValueError)

__all__ = ["Damage", "LogScan", "check_mcap_file"]

_READERS = {
    Opcode.HEADER: Header.read, Opcode.FOOTER: Footer.read, Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read,
    Opcode.CHUNK: Chunk.read, Opcode.MESSAGE_INDEX: MessageIndex.read, Opcode.CHUNK_INDEX: ChunkIndex.read,
    Opcode.ATTACHMENT: Attachment.read, Opcode.ATTACHMENT_INDEX: AttachmentIndex.read, Opcode.STATISTICS: Statistics.read,
    Opcode.METADATA: Metadata.read, Opcode.METADATA_INDEX: MetadataIndex.read, Opcode.SUMMARY_OFFSET: SummaryOffset.read,
    Opcode.DATA_END: DataEnd.read,
}
_OPCODES = frozenset(int(op) for op in _READERS) | {int(Opcode.MESSAGE)}
# a record start: a known opcode, then a u64 length below 4 GiB (its high four bytes zero)
_CANDIDATE = re.compile(rb"[\x01-\x0f][\x00-\xff]{4}\x00\x00\x00\x00", re.S)
_PARSE_ERRORS = (struct.error, McapError, ValueError, UnicodeDecodeError, IndexError, KeyError, OverflowError,
                 MemoryError, zstandard.ZstdError)
_HEAD = struct.Struct("<BQ")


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


class LogScan:
    """One pass over an MCAP file that survives damage.

    Iterate :meth:`records` to get its intact records in file order (messages out of their
    chunks, with ``channel_id``); afterwards the attributes say what was found:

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
        Messages yielded.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = check_mcap_file(path)
        self.size = self.path.stat().st_size
        self.damage: list[Damage] = []
        self.torn_tail = 0
        self.complete = False
        self.claimed_messages: int | None = None
        self.messages = 0
        self.header: Header | None = None
        self.empty = self.size <= len(MCAP0_MAGIC)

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
        if op == Opcode.MESSAGE:
            return Message.read(stream, len(body))
        rec = _READERS[op](stream)
        if stream.count > len(body):
            raise ValueError("record longer than its length field")
        return rec

    @staticmethod
    def _unchunk(chunk: Chunk) -> list:
        if chunk.compression == "zstd":
            data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        elif chunk.compression == "":
            data = chunk.data
        elif chunk.compression == "lz4":
            import lz4.frame  # only for foreign logs; motorik writes zstd

            data = lz4.frame.decompress(chunk.data)
        else:
            raise ValueError(f"unknown chunk compression {chunk.compression!r}")
        if len(data) != chunk.uncompressed_size:
            raise ValueError(f"chunk decompresses to {len(data)} B, its header says {chunk.uncompressed_size} B")
        if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
            raise ValueError("chunk CRC mismatch")
        out, pos, n = [], 0, len(data)
        while pos < n:
            if n - pos < 9:
                raise ValueError("chunk ends inside a record header")
            op, length = _HEAD.unpack_from(data, pos)
            end = pos + 9 + length
            if end > n:
                raise ValueError("a record inside the chunk runs past its end")
            if op in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
                out.append(LogScan._parse(op, data[pos + 9:end]))
            pos = end
        return out

    def _record_at(self, data, pos: int, n: int):
        """``(opcode, end, record)`` of a valid record at `pos`, or None (a chunk must pass its CRC)."""
        if n - pos < 9:
            return None
        op, length = _HEAD.unpack_from(data, pos)
        end = pos + 9 + length
        if op not in _OPCODES or end > n:
            return None
        try:
            rec = self._parse(op, data[pos + 9:end])
            if op == Opcode.CHUNK:
                self._unchunk(rec)
        except _PARSE_ERRORS:
            return None
        if op == Opcode.FOOTER:
            return (op, end, rec) if data[end:end + 8] == MCAP0_MAGIC else None
        if end != n and not (end < n and data[end] in _OPCODES):
            return None  # what follows is no record either: a coincidence in the bytes
        return op, end, rec

    def _resync(self, data, start: int, n: int) -> int | None:
        """The next offset at or after `start` where a valid record starts (None: none)."""
        pos = start
        while True:
            m = _CANDIDATE.search(data, pos)
            if m is None:
                return None
            q = m.start()
            if self._record_at(data, q, n) is not None:
                return q
            pos = q + 1

    # -- the walk -----------------------------------------------------------------------
    def records(self) -> Iterator[object]:
        """Intact records in file order: Header, Schema, Channel, Message (out of chunks),
        Metadata, Attachment, Statistics, DataEnd, Footer..."""
        if self.empty:
            return
        with open(self.path, "rb") as f:
            data = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
            try:
                yield from self._walk(data, len(data))
            finally:
                data.close()

    def _walk(self, data, n: int):
        pos = len(MCAP0_MAGIC)
        in_summary = False
        lost_chunk: Damage | None = None  # the message indexes after a damaged chunk count its messages
        while pos < n:
            if n - pos < 9:
                self.torn_tail = n - pos
                return
            op, length = _HEAD.unpack_from(data, pos)
            end = pos + 9 + length
            reason = None
            rec = None
            if op not in _OPCODES:
                reason = f"unknown record opcode 0x{op:02x}"
            elif end > n:
                nxt = self._resync(data, pos + 1, n)
                if nxt is None:  # nothing valid after it: the torn write of a killed writer
                    self.torn_tail = n - pos
                    return
                reason = f"record length {length} B runs past the next record"
            else:
                try:
                    rec = self._parse(op, data[pos + 9:end])
                except _PARSE_ERRORS as exc:
                    reason = f"{Opcode(op).name.lower()} record does not parse ({type(exc).__name__})"
            if reason is not None:
                nxt = self._resync(data, pos + 1, n)
                stop = n if nxt is None else nxt
                d = Damage(pos, stop - pos, reason, messages=0 if in_summary else None)
                self.damage.append(d)
                lost_chunk = d if not in_summary else None
                if nxt is None:
                    return
                pos = nxt
                continue
            if op == Opcode.MESSAGE_INDEX:
                if lost_chunk is not None:
                    lost_chunk.messages = (lost_chunk.messages or 0) + len(rec.records)
                pos = end
                continue
            lost_chunk = None
            if op == Opcode.CHUNK:
                try:
                    inner = self._unchunk(rec)
                except _PARSE_ERRORS as exc:
                    why = str(exc) if isinstance(exc, ValueError) and "chunk" in str(exc) else \
                        f"chunk does not decompress ({type(exc).__name__}: {exc})"
                    lost_chunk = Damage(pos, end - pos, why, messages=None, start_ns=rec.message_start_time,
                                        end_ns=rec.message_end_time)
                    self.damage.append(lost_chunk)
                    pos = end
                    continue
                for r in inner:
                    if isinstance(r, Message):
                        self.messages += 1
                    yield r
            elif op == Opcode.MESSAGE:
                self.messages += 1
                yield rec
            elif op == Opcode.HEADER:
                if self.header is None:
                    self.header = rec
                yield rec
            elif op == Opcode.STATISTICS:
                self.claimed_messages = rec.message_count
                yield rec
            elif op == Opcode.DATA_END:
                in_summary = True
                yield rec
            elif op == Opcode.FOOTER:
                self.complete = data[end:end + 8] == MCAP0_MAGIC
                yield rec
                return
            else:
                yield rec
            pos = end
