"""A lean MCAP writer: the records the ``mcap`` library's ``Writer`` writes, at a fraction of its CPU.

The stock Writer builds a ``Message`` dataclass per message, serializes it field by field into
a ``BytesIO`` (a seek back for each record's length) and appends ``(log_time, offset)`` tuples
to a per-channel index object: ~60 us per 7-DOF tick record in the I/O process (state, link
poses, wrenches), about half of that process's CPU (bench/io_record.py). Here a message is one
``struct.pack`` of its 31-byte header plus its bytes appended to the chunk's ``bytearray``, its
index entry one 16-byte pack appended to its channel's index buffer; a chunk is compressed
once (zstd) and written with its message indexes in one write.

What is written is the stock Writer's record sequence (mcap spec, version 0): the header;
schemas and channels registered after ``start`` inside the chunk in progress (as the stock
Writer, with chunking, puts them), metadata and attachments between chunks; per chunk the
``Chunk`` record (message start/end time, uncompressed size and CRC, ``zstd``) followed by one
``MessageIndex`` per channel in the order the chunk first holds them; at ``finish`` the
``DataEnd``, the summary (schemas, channels, statistics, chunk indexes, attachment and
metadata indexes, each a group with its ``SummaryOffset``), the footer (with the summary CRC)
and the closing magic. The rare records are serialized by ``mcap.records`` itself; only the
per-message path is ours. tests/test_mcap_writer_equal.py holds the two writers' files equal
to every reader.

Chunk indexes (one per chunk, ~125 B serialized) are kept in an unlinked temporary file beside
the log and read back by ``finish`` (``mcap_log._SpilledChunkIndexes``): a log flushed every
50 ms would otherwise grow the process by one index object per chunk without bound.
"""
from __future__ import annotations

import struct
import zlib
from typing import IO, Any

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Attachment, AttachmentIndex, Channel, ChunkIndex, DataEnd, Footer, Header, Metadata,
                          MetadataIndex, Schema, Statistics, SummaryOffset)
from mcap.writer import MCAP0_MAGIC

__all__ = ["ChunkWriter"]

# opcode, record length, channel id, sequence, log time, publish time (mcap spec: Message, 0x05)
_MESSAGE = struct.Struct("<BQHIQQ").pack
_MESSAGE_FIXED = 2 + 4 + 8 + 8  # the record's fields before its data [B]
_ENTRY = struct.Struct("<QQ").pack  # one message index entry: log time, offset in the chunk [ns, B]
_INDEX_HEAD = struct.Struct("<BQHI").pack  # MessageIndex: opcode, length, channel id, entries' byte length
_CHUNK_HEAD = struct.Struct("<BQQQQI").pack  # Chunk: opcode, length, start, end, uncompressed size, CRC
_ZSTD = b"zstd"
_CHUNK_TAIL = struct.Struct("<I4sQ").pack  # compression (prefixed string "zstd"), records' byte length


class ChunkWriter:
    """Writes an MCAP file to `stream` (the subset of ``mcap.writer.Writer`` motorik's logger uses).

    Parameters
    ----------
    stream : binary file
        Written at its current position (``tell`` gives the offsets of the indexes).
    chunk_indexes : list-like, optional
        Where the chunk indexes are kept until ``finish`` (``append``, ``__iter__``; default a list).
    level : int
        zstd level. 1, not the stock Writer's 3: on a 79 kB chunk of ``wipe_table`` records it
        compresses as well (3.9x) in 0.64x the time (159 vs 249 us, this VM).

    Chunks close only in :meth:`flush` (and :meth:`finish`): the caller decides where they end
    (``McapLogger``'s record boundaries).
    """

    def __init__(self, stream: IO[bytes], *, chunk_indexes=None, level: int = 1):
        self._stream = stream
        self._zstd = zstandard.ZstdCompressor(level=level)
        self._chunk = bytearray()  # the chunk in progress: its records, uncompressed
        self._index: dict[int, bytearray] = {}  # channel id -> its message index entries in this chunk
        self._chunk_start = self._chunk_end = 0
        self._chunk_messages = 0
        self._chunk_indexes = [] if chunk_indexes is None else chunk_indexes
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = {}  # channel id -> messages, in the order of their first message
        self._messages = 0
        self._start_time = self._end_time = 0
        self._chunk_count = self._attachments = self._metadata = 0

    # -- records outside the hot path (serialized by mcap.records) ----------------------
    def _put(self, record) -> None:
        b = RecordBuilder()
        record.write(b)
        self._stream.write(b.end())

    def start(self, profile: str = "", library: str = "") -> None:
        self._stream.write(MCAP0_MAGIC)
        self._put(Header(profile, library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        schema = self._schemas[sid] = Schema(id=sid, data=data, encoding=encoding, name=name)
        self._chunk += _serialized(schema)  # inside the chunk in progress, as the stock Writer has it
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict | None = None) -> int:
        cid = len(self._channels) + 1
        channel = self._channels[cid] = Channel(id=cid, topic=topic, message_encoding=message_encoding,
                                                schema_id=schema_id, metadata=dict(metadata or {}))
        self._chunk += _serialized(channel)
        return cid

    def add_metadata(self, name: str, data: dict) -> None:
        offset = self._stream.tell()
        rec = _serialized(Metadata(name=name, metadata=data))
        self._stream.write(rec)
        self._metadata += 1
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=len(rec), name=name))

    def add_attachment(self, create_time: int, log_time: int, name: str, media_type: str, data: bytes) -> None:
        offset = self._stream.tell()
        rec = _serialized(Attachment(create_time=create_time, log_time=log_time, name=name, media_type=media_type,
                                     data=data))
        self._stream.write(rec)
        self._attachments += 1
        self._attachment_indexes.append(AttachmentIndex(offset=offset, length=len(rec), create_time=create_time,
                                                        log_time=log_time, data_size=len(data), name=name,
                                                        media_type=media_type))

    # -- the hot path -------------------------------------------------------------------
    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        """Append one message to the chunk in progress (its bytes are copied)."""
        chunk = self._chunk
        offset = len(chunk)
        chunk += _MESSAGE(Opcode.MESSAGE, _MESSAGE_FIXED + len(data), channel_id, sequence, log_time, publish_time)
        chunk += data
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = bytearray()
        index += _ENTRY(log_time, offset)
        counts = self._counts
        counts[channel_id] = counts.get(channel_id, 0) + 1
        if self._chunk_messages:
            if log_time < self._chunk_start:
                self._chunk_start = log_time
            if log_time > self._chunk_end:
                self._chunk_end = log_time
        else:
            self._chunk_start = self._chunk_end = log_time
        self._chunk_messages += 1

    # -- chunks -------------------------------------------------------------------------
    def _finalize_chunk(self) -> None:
        if not self._chunk_messages:
            return  # a chunk of schemas/channels only waits for its first message, as in the stock Writer
        data = self._chunk  # compressed and checksummed in place (the chunk is not kept after this)
        compressed = self._zstd.compress(data)
        start, end = self._chunk_start, self._chunk_end
        body = 8 + 8 + 8 + 4 + 4 + len(_ZSTD) + 8 + len(compressed)
        chunk_offset = self._stream.tell()
        out = [_CHUNK_HEAD(Opcode.CHUNK, body, start, end, len(data), zlib.crc32(data)),
               _CHUNK_TAIL(len(_ZSTD), _ZSTD, len(compressed)), compressed]
        chunk_length = 9 + body
        index_offsets = {}
        pos = chunk_offset + chunk_length
        index_start = pos
        for cid, entries in self._index.items():
            index_offsets[cid] = pos
            out.append(_INDEX_HEAD(Opcode.MESSAGE_INDEX, 2 + 4 + len(entries), cid, len(entries)))
            out.append(entries)
            pos += 9 + 2 + 4 + len(entries)
        self._stream.write(b"".join(out))
        if self._messages == 0:
            self._start_time, self._end_time = start, end
        else:
            self._start_time, self._end_time = min(self._start_time, start), max(self._end_time, end)
        self._messages += self._chunk_messages
        self._chunk_count += 1
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=start, message_end_time=end, chunk_start_offset=chunk_offset,
            chunk_length=chunk_length, message_index_offsets=index_offsets, message_index_length=pos - index_start,
            compression="zstd", compressed_size=len(compressed), uncompressed_size=len(data)))
        self._chunk = bytearray()
        self._index = {}
        self._chunk_messages = 0

    def flush(self) -> None:
        """Close the chunk in progress (if it has a message) and flush the stream to the OS."""
        self._finalize_chunk()
        self._stream.flush()

    def finish(self) -> None:
        """The last chunk, the data end, the summary, the footer and the magic (the stream stays open)."""
        self._finalize_chunk()
        self._put(DataEnd(0))
        summary_start = self._stream.tell()
        b = RecordBuilder()
        offsets = []

        def group(opcode, records) -> None:
            g0 = b.count
            for rec in records:
                rec.write(b)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + g0, group_length=b.count - g0))

        stats = Statistics(message_count=self._messages, schema_count=len(self._schemas),
                           channel_count=len(self._channels), attachment_count=self._attachments,
                           metadata_count=self._metadata, chunk_count=self._chunk_count,
                           message_start_time=self._start_time, message_end_time=self._end_time,
                           channel_message_counts=dict(self._counts))
        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + b.count
        for rec in offsets:
            rec.write(b)
        summary = b.end()
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start if summary else 0,
                                     summary_offset_start), zlib.crc32(summary))
        self._stream.write(summary)
        self._put(Footer(summary_start=summary_start if summary else 0, summary_offset_start=summary_offset_start,
                         summary_crc=crc))
        self._stream.write(MCAP0_MAGIC)


def _serialized(record: Any) -> bytes:
    b = RecordBuilder()
    record.write(b)
    return b.end()
