"""`motorik log recover IN [OUT]` and `motorik log info FILE`: look after MCAP logs.

``recover`` rewrites a log whose writer was killed (no footer, the stock indexed reader
refuses it) into a complete one, by default ``<stem>.recovered.mcap`` beside it.
``info`` prints channels, message counts, time span, metadata and whether the file is complete.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="log_command", metavar="ACTION", required=True)
    r = sub.add_parser("recover", help="rewrite a killed (footerless) log as a complete one")
    r.add_argument("input", metavar="IN", help="MCAP log to recover")
    r.add_argument("output", metavar="OUT", nargs="?", default=None, help="output (default IN stem + .recovered.mcap)")
    i = sub.add_parser("info", help="channels, counts, span, metadata of a log")
    i.add_argument("input", metavar="FILE", help="MCAP log")
    i.add_argument("--json", action="store_true", help="print one JSON document")


def log_info(path: str | Path) -> dict:
    """Summary of a log: complete?, channels (topic, schema, encoding, count), span, metadata."""
    from mcap.reader import make_reader

    from motorik.runtime.io.mcap_log import TORN_END_ERRORS, is_complete
    from motorik.runtime.io.errors import WireError
    from motorik.runtime.io.metadata import read_all_metadata

    path = Path(path)
    if not path.is_file():
        raise WireError(f"{path}: no such log file")
    complete = is_complete(path)
    channels: dict[str, dict] = {}
    t_first = t_last = None
    with open(path, "rb") as f:
        if complete:
            reader = make_reader(f)
            summary = reader.get_summary()
            for cid, ch in summary.channels.items():
                schema = summary.schemas.get(ch.schema_id)
                channels[ch.topic] = {"schema": schema.name if schema else "", "encoding": ch.metadata.get("encoding", ch.message_encoding),
                                      "messages": summary.statistics.channel_message_counts.get(cid, 0)}
            t_first, t_last = summary.statistics.message_start_time, summary.statistics.message_end_time
        else:
            from mcap.records import Channel, Message, Schema
            from mcap.stream_reader import StreamReader

            schemas, by_id = {}, {}
            try:
                for rec in StreamReader(f).records:
                    if isinstance(rec, Schema):
                        schemas[rec.id] = rec.name
                    elif isinstance(rec, Channel):
                        by_id[rec.id] = rec.topic
                        channels.setdefault(rec.topic, {"schema": schemas.get(rec.schema_id, ""),
                                                        "encoding": rec.metadata.get("encoding", rec.message_encoding), "messages": 0})
                    elif isinstance(rec, Message):
                        channels[by_id[rec.channel_id]]["messages"] += 1
                        t_first = rec.log_time if t_first is None else min(t_first, rec.log_time)
                        t_last = rec.log_time if t_last is None else max(t_last, rec.log_time)
            except TORN_END_ERRORS:
                pass
    metadata = read_all_metadata(path)
    return {"file": str(path), "complete": complete, "bytes": path.stat().st_size,
            "messages": sum(c["messages"] for c in channels.values()),
            "start_ns": t_first, "end_ns": t_last,
            "duration_s": None if t_first is None else (t_last - t_first) / 1e9,
            "channels": channels, "metadata": metadata}


def run(args: argparse.Namespace) -> int:
    if args.log_command == "recover":
        from motorik.runtime.io.recover import recover

        report = recover(args.input, args.output)
        print(report.summary())
        return 0
    info = log_info(args.input)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    state = "complete" if info["complete"] else "NO FOOTER (killed writer): run `motorik log recover`"
    dur = "-" if info["duration_s"] is None else f"{info['duration_s']:.3f} s"
    print(f"{info['file']}: {state}; {info['bytes']} B, {info['messages']} messages, {dur}")
    for topic, c in sorted(info["channels"].items()):
        print(f"  {topic:40s} {c['messages']:8d}  {c['encoding']}")
    for name, meta in info["metadata"].items():
        print(f"  metadata {name}:")
        for k, v in meta.items():
            v = v if len(v) <= 100 else v[:97] + "..."
            print(f"    {k}: {v}")
    return 0
