"""Recover a log: copy every intact record into a new, complete (indexed) file, past damage, saying what was lost.

A run killed with SIGKILL leaves a log without summary and footer; a disk can flip bytes
anywhere. :func:`recover` walks the input with :class:`~motorik.runtime.io.log.mcap_scan.LogScan`
(chunk CRCs checked, resync at the next valid record after damage) and rewrites schemas,
channels, metadata, attachments and every message of every undamaged chunk, byte for byte and
in file order, into a file that ends with a proper summary and footer. The report says exactly
what it kept and what it lost (per damaged stretch, from the chunks' message indexes), and the
CLI exits non-zero whenever messages were lost to damage.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

from ..errors import WireError
from .mcap_scan import Damage, LogScan, check_mcap_file

__all__ = ["RecoverReport", "recover", "default_output"]


@dataclass
class RecoverReport:
    """What :func:`recover` found and wrote."""

    input: Path
    output: Path
    was_complete: bool  # the input ended with a footer
    messages: int = 0  # messages written to the output
    channels: int = 0
    metadata: int = 0
    attachments: int = 0
    first_log_time: int | None = None  # [ns]
    last_log_time: int | None = None  # [ns]
    dropped_bytes: int = 0  # torn tail of a killed writer [B]
    per_topic: dict[str, int] = field(default_factory=dict)
    damage: list[Damage] = field(default_factory=list)
    claimed_messages: int | None = None  # what the input's own statistics said it held
    orphans: int = 0  # messages whose channel record was lost (cannot be described, not copied)

    @property
    def lost_messages(self) -> int | None:
        """Messages of the input that are not in the output: known exactly from the input's
        statistics or the damaged chunks' indexes; None when some damage hides its count."""
        if self.claimed_messages is not None:
            return max(0, self.claimed_messages - self.messages)
        if any(d.messages is None for d in self.damage):
            return None
        return sum(d.messages or 0 for d in self.damage) + self.orphans

    @property
    def lossless(self) -> bool:
        """Everything the input held is in the output (a killed writer's torn tail aside)."""
        return not self.damage and not self.orphans and self.lost_messages in (0, None)

    def summary(self) -> str:
        """What was kept and lost, one line per damaged stretch after the first."""
        span = 0.0 if self.first_log_time is None else (self.last_log_time - self.first_log_time) / 1e9
        head = (f"{self.input} -> {self.output}: {self.messages} messages on {self.channels} channels, {span:.3f} s, "
                f"{self.metadata} metadata")
        if self.lossless:
            state = ("the input was complete: nothing lost" if self.was_complete else
                     f"a killed writer's log: {self.dropped_bytes} B torn tail dropped (its last, unfinished chunk)")
            return f"{head}; {state}"
        lost = self.lost_messages
        total = "" if self.claimed_messages is None else f" of {self.claimed_messages}"
        what = "an unknown number of" if lost is None else str(lost)
        lines = [f"{head}; DAMAGED: kept {self.messages}{total} messages, {what} lost in {len(self.damage)} damaged "
                 f"stretch(es)" + (f", {self.orphans} whose channel was lost" if self.orphans else "")
                 + (f"; {self.dropped_bytes} B torn tail dropped" if self.dropped_bytes else "")]
        lines += ["  " + d.line() for d in self.damage]
        return "\n".join(lines)


def default_output(path: str | os.PathLike) -> Path:
    """``run.mcap`` -> ``run.recovered.mcap`` (never overwrite the evidence)."""
    p = Path(path)
    return p.with_name(p.stem + ".recovered" + (p.suffix or ".mcap"))


def recover(path: str | os.PathLike, out: str | os.PathLike | None = None, *, chunk_size: int = 1024 * 1024) -> RecoverReport:
    """Rewrite the readable part of the MCAP file `path` as a complete file `out`.

    Parameters
    ----------
    path : path of the (possibly footerless or damaged) input log.
    out : output path; default :func:`default_output` (``<stem>.recovered.mcap``); never
        the input, never an existing file.
    chunk_size : chunk size of the output [B] (the output is not written live, so larger
        chunks compress better).

    Returns
    -------
    RecoverReport
        ``lossless`` False (and ``damage`` listed) when messages were lost.

    Raises
    ------
    WireError
        If the input is missing, empty, not an MCAP file, or holds no header; if `out` is the
        input or exists.
    """
    src = check_mcap_file(path)
    dst = Path(out) if out is not None else default_output(src)
    if dst.resolve() == src.resolve():
        raise WireError(f"{dst}: the output must differ from the input (recover never overwrites a log)")
    if dst.exists():
        raise WireError(f"{dst}: exists; recover never overwrites a file (give another OUT)", code="exists")
    scan = LogScan(src)
    report = RecoverReport(input=src, output=dst, was_complete=False)
    tmp = dst.with_name(dst.name + ".part")
    try:
        _copy(scan, src, tmp, report, chunk_size)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    report.was_complete = scan.complete
    report.damage = scan.damage
    report.dropped_bytes = scan.torn_tail
    report.claimed_messages = scan.claimed_messages
    os.replace(tmp, dst)
    return report


def _copy(scan: LogScan, src: Path, tmp: Path, report: RecoverReport, chunk_size: int) -> None:
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    topics: dict[int, str] = {}
    writer: Writer | None = None
    with open(tmp, "wb") as fout:
        for record in scan.records():
            if isinstance(record, Header):
                if writer is None:
                    writer = Writer(fout, chunk_size=chunk_size, compression=CompressionType.ZSTD)
                    writer.start(profile=record.profile, library=f"{record.library} (recovered by motorik log recover)")
                continue
            if writer is None:
                raise WireError(f"{src}: no readable MCAP header before its first {type(record).__name__} record: "
                                "nothing to recover")
            if isinstance(record, Schema):
                if record.id not in schema_ids:
                    schema_ids[record.id] = writer.register_schema(record.name, record.encoding, record.data)
            elif isinstance(record, Channel):
                if record.id not in channel_ids and (record.schema_id == 0 or record.schema_id in schema_ids):
                    channel_ids[record.id] = writer.register_channel(
                        record.topic, record.message_encoding, schema_ids.get(record.schema_id, 0), dict(record.metadata))
                    topics[record.id] = record.topic
                    report.channels += 1
            elif isinstance(record, Message):
                cid = channel_ids.get(record.channel_id)
                if cid is None:
                    report.orphans += 1  # its channel record was lost: it cannot be described
                    continue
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
                writer.add_metadata(record.name, dict(record.metadata))  # the data section holds each once
                report.metadata += 1
            elif isinstance(record, Attachment):
                writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type, record.data)
                report.attachments += 1
        if writer is None:
            raise WireError(f"{src}: holds no readable MCAP header: nothing to recover")
        writer.finish()
