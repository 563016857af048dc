"""motorik.runtime.io: everything that leaves or enters the tick's process.

Rooms of this package, one job each: ``keys`` (key expressions), ``schemas`` (payloads and
encodings), ``session`` (safe Zenoh sessions), ``rpc`` (commands: ``answer``/``call``),
``bus`` (one robot's publishers and queryables), ``sinks`` (a tick record -> bus/log),
``ring`` (the tick's shared-memory ring), ``record_codec`` (records across it), ``handoff``
(what crosses it), ``writer`` (the tick's side of the I/O process), ``writer_main`` (the I/O
process), ``local`` (the same in the tick's process: fast mode), ``storage`` (log names, free
space, a log that stops on a disk fault), ``mcap_log`` (the disk log), ``mcap_scan`` (reading
past damage, bounded by ``log_limits``), ``metadata`` (what a run log records about itself), ``recover``, ``replay``,
``live`` (Foxglove live view), ``demo_mcap`` (demonstrations read from logs). It never
imports the loop: records arrive as plain objects.

The names below are imported on first use (Zenoh and MCAP are not loaded for a schema).
"""
from __future__ import annotations

import importlib

_LAZY = {
    "WireError": "errors", "CommandError": "errors",
    "Keys": "keys", "REPLAY_PREFIX": "keys",
    "DEFAULT_PORT": "session", "LOOPBACK": "session", "free_port": "session", "endpoint": "session",
    "check_endpoint": "session", "session_config": "session", "open_session": "session", "zenoh_encoding": "session",
    "Handler": "rpc", "answer": "rpc", "call": "rpc", "query_info": "rpc",
    "Bus": "bus", "state_publisher": "bus", "event_publisher": "bus",
    "RecordSink": "sinks", "WriterProcess": "writer", "LocalIO": "local",
    "GuardedLog": "storage", "unique_log_path": "storage", "check_free_space": "storage", "LogScan": "mcap_scan",
    "McapLogger": "mcap_log", "read_messages": "mcap_log", "is_complete": "mcap_log",
    "read_metadata": "metadata", "run_metadata": "metadata",
    "recover": "recover", "Replayer": "replay", "FoxgloveLive": "live",
    "read_mcap_demonstration": "demo_mcap",
}

__all__ = sorted(_LAZY)


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'motorik.runtime.io' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{module}", __name__), name)
