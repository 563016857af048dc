"""`motorik log recover IN [OUT]` and `motorik log info FILE`: look after MCAP logs.

``recover`` rewrites a log whose writer was killed (no footer) or whose bytes were damaged
into a complete one, by default ``<stem>.recovered.mcap`` beside it, keeping every intact
chunk and saying exactly what it lost; it exits 1 when messages were lost to damage.
``info`` prints channels, message counts, time span, metadata, whether the file is complete,
and every damaged stretch (exit 1 when there is one). An empty file or one that is not MCAP
is named as such (exit 2): there is nothing to recover in it.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="log_command", metavar="ACTION", required=True)
    r = sub.add_parser("recover", help="rewrite a killed or damaged log as a complete one (exit 1 if messages were lost)")
    r.add_argument("input", metavar="IN", help="MCAP log to recover")
    r.add_argument("output", metavar="OUT", nargs="?", default=None, help="output (default IN stem + .recovered.mcap)")
    i = sub.add_parser("info", help="channels, counts, span, metadata and damage of a log (exit 1 if damaged)")
    i.add_argument("input", metavar="FILE", help="MCAP log")
    i.add_argument("--json", action="store_true", help="print one JSON document")


def log_info(path: str | Path) -> dict:
    """Summary of a log: complete?, channels (topic, schema, encoding, count), span, metadata,
    damage (every damaged stretch), torn tail (a killed writer's last write) [B].

    One bounded pass (`LogScan`: the limits of `motorik.runtime.io.log.log_limits`), whatever the
    file holds: a file over a limit is reported as damage naming it."""
    from mcap.records import Channel, Message, Metadata, Schema

    from motorik.runtime.io.log.mcap_scan import LogScan, check_mcap_file

    path = check_mcap_file(path)
    scan = LogScan(path)
    channels: dict[str, dict] = {}
    schemas, by_id = {}, {}
    metadata: dict[str, dict[str, str]] = {}
    t_first = t_last = None
    for rec in scan.records():
        if isinstance(rec, Message):
            topic = by_id.get(rec.channel_id)
            if topic is not None:
                channels[topic]["messages"] += 1
            t_first = rec.log_time if t_first is None else min(t_first, rec.log_time)
            t_last = rec.log_time if t_last is None else max(t_last, rec.log_time)
        elif isinstance(rec, Schema):
            schemas[rec.id] = rec.name
        elif isinstance(rec, Channel):
            by_id[rec.id] = rec.topic
            channels.setdefault(rec.topic, {"schema": schemas.get(rec.schema_id, ""),
                                            "encoding": rec.metadata.get("encoding", rec.message_encoding), "messages": 0})
        elif isinstance(rec, Metadata):
            metadata[rec.name] = dict(rec.metadata)
    return {"file": str(path), "complete": scan.complete, "bytes": path.stat().st_size,
            "messages": sum(c["messages"] for c in channels.values()), "claimed_messages": scan.claimed_messages,
            "start_ns": t_first, "end_ns": t_last,
            "duration_s": None if t_first is None else (t_last - t_first) / 1e9,
            "channels": channels, "metadata": metadata, "torn_tail": scan.torn_tail,
            "damage": [{"offset": d.offset, "length": d.length, "reason": d.reason, "messages_lost": d.messages,
                        "text": d.line()} for d in scan.damage]}


def _state(info: dict) -> str:
    if info["complete"] and not info["damage"]:
        return "complete"
    parts = ["complete" if info["complete"] else "NO FOOTER (a killed writer)"]
    if info["damage"]:
        lost = [d["messages_lost"] for d in info["damage"]]
        n = "an unknown number of" if None in lost else str(sum(lost))
        parts.append(f"DAMAGED: {len(info['damage'])} damaged stretch(es), {n} messages lost")
    if info["torn_tail"]:
        parts.append(f"{info['torn_tail']} B torn tail")
    return "; ".join(parts) + f": `motorik log recover {info['file']}` keeps every intact chunk"


def run(args: argparse.Namespace) -> int:
    if args.log_command == "recover":
        from motorik.runtime.io.log.recover import recover

        report = recover(args.input, args.output)
        print(report.summary())
        return 0 if report.lossless else 1
    info = log_info(args.input)
    if args.json:
        print(json.dumps(info, indent=2))
        return 1 if info["damage"] else 0
    dur = "-" if info["duration_s"] is None else f"{info['duration_s']:.3f} s"
    print(f"{info['file']}: {_state(info)}; {info['bytes']} B, {info['messages']} messages, {dur}")
    for d in info["damage"]:
        print(f"  damage: {d['text']}")
    for topic, c in sorted(info["channels"].items()):
        print(f"  {topic:40s} {c['messages']:8d}  {c['encoding']}")
    for name, meta in info["metadata"].items():
        print(f"  metadata {name}:")
        for k, v in meta.items():
            v = v if len(v) <= 100 else v[:97] + "..."
            print(f"    {k}: {v}")
    return 1 if info["damage"] else 0
