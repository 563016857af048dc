"""Recover a killed MCAP log: copy every intact record into a new, complete (indexed) file.

A run killed with SIGKILL leaves a log without summary and footer; the stock indexed reader
(``make_reader(f).iter_messages()`` on a seekable file) refuses it. :func:`recover` streams the
file record by record (the non-seeking reader), stops at the truncated end, and rewrites
schemas, channels, metadata, attachments and messages, byte for byte and in file order, with
the same compression, into a file that ends with a proper summary and footer.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Attachment, Channel, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from .mcap_log import TORN_END_ERRORS, check_magic, is_complete
from .errors import WireError

__all__ = ["RecoverReport", "recover", "default_output"]


@dataclass
class RecoverReport:
    """What :func:`recover` found and wrote."""

    input: Path
    output: Path
    was_complete: bool  # the input already had a footer
    messages: int = 0
    channels: int = 0
    metadata: int = 0
    attachments: int = 0
    first_log_time: int | None = None  # [ns]
    last_log_time: int | None = None  # [ns]
    dropped_bytes: int = 0  # unreadable tail of the input [B]
    per_topic: dict[str, int] = field(default_factory=dict)

    def summary(self) -> str:
        """One line for the CLI."""
        span = 0.0 if self.first_log_time is None else (self.last_log_time - self.first_log_time) / 1e9
        state = "already complete" if self.was_complete else f"{self.dropped_bytes} B unreadable tail dropped"
        return (f"{self.input} -> {self.output}: {self.messages} messages on {self.channels} channels, "
                f"{span:.3f} s, {self.metadata} metadata; {state}")


def default_output(path: str | os.PathLike) -> Path:
    """``run.mcap`` -> ``run.recovered.mcap`` (never overwrite the evidence)."""
    p = Path(path)
    return p.with_name(p.stem + ".recovered" + (p.suffix or ".mcap"))


def recover(path: str | os.PathLike, out: str | os.PathLike | None = None, *, chunk_size: int = 1024 * 1024) -> RecoverReport:
    """Rewrite the readable part of the MCAP file `path` as a complete file `out`.

    Parameters
    ----------
    path : path of the (possibly footerless) input log.
    out : output path; default :func:`default_output` (``<stem>.recovered.mcap``).
    chunk_size : chunk size of the output [B] (the output is not written live, so larger
        chunks compress better).

    Returns
    -------
    RecoverReport

    Raises
    ------
    WireError
        If the input is missing, is not an MCAP file, or `out` is the input.
    """
    src = Path(path)
    dst = Path(out) if out is not None else default_output(src)
    check_magic(src)
    if dst.resolve() == src.resolve():
        raise WireError(f"{dst}: the output must differ from the input (recover never overwrites a log)")
    report = RecoverReport(input=src, output=dst, was_complete=is_complete(src))
    size = src.stat().st_size
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    topics: dict[int, str] = {}
    tmp = dst.with_name(dst.name + ".part")
    with open(src, "rb") as fin, open(tmp, "wb") as fout:
        reader = StreamReader(fin)
        writer: Writer | None = None
        good = 0
        try:
            for record in reader.records:
                if isinstance(record, Header):
                    writer = Writer(fout, chunk_size=chunk_size, compression=CompressionType.ZSTD)
                    writer.start(profile=record.profile, library=f"{record.library} (recovered by motorik log recover)")
                elif writer is None:
                    raise WireError(f"{src}: expected an MCAP header first, found {type(record).__name__}")
                elif isinstance(record, Schema):
                    if record.id not in schema_ids:
                        schema_ids[record.id] = writer.register_schema(record.name, record.encoding, record.data)
                elif isinstance(record, Channel):
                    if record.id not in channel_ids:
                        if record.schema_id == 0 or record.schema_id in schema_ids:
                            channel_ids[record.id] = writer.register_channel(
                                record.topic, record.message_encoding, schema_ids.get(record.schema_id, 0), dict(record.metadata)
                            )
                            topics[record.id] = record.topic
                            report.channels += 1
                elif isinstance(record, Message):
                    cid = channel_ids.get(record.channel_id)
                    if cid is None:
                        continue  # a channel whose record was lost cannot be described: skip
                    writer.add_message(cid, log_time=record.log_time, data=record.data,
                                       publish_time=record.publish_time, sequence=record.sequence)
                    report.messages += 1
                    t = topics[record.channel_id]
                    report.per_topic[t] = report.per_topic.get(t, 0) + 1
                    if report.first_log_time is None or record.log_time < report.first_log_time:
                        report.first_log_time = record.log_time
                    if report.last_log_time is None or record.log_time > report.last_log_time:
                        report.last_log_time = record.log_time
                elif isinstance(record, Metadata):
                    # a complete input repeats nothing in its summary, so each record is copied once
                    writer.add_metadata(record.name, dict(record.metadata))
                    report.metadata += 1
                elif isinstance(record, Attachment):
                    writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type, record.data)
                    report.attachments += 1
                elif isinstance(record, Footer):
                    break
                good = fin.tell()
        except TORN_END_ERRORS as exc:
            # anything past the last intact record is the torn write of the kill
            if writer is None:
                raise WireError(f"{src}: ends inside its header ({type(exc).__name__}): nothing to recover") from None
        if writer is None:
            raise WireError(f"{src}: holds no header record: nothing to recover")
        writer.finish()
        report.dropped_bytes = 0 if report.was_complete else max(0, size - good)
    os.replace(tmp, dst)
    return report
