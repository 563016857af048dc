"""motorik.runtime.io: everything that leaves or enters the tick's process.

Sub-rooms, by what leaves the tick (each module one job):

- ``wire/``: the network face. ``keys`` (key expressions), ``schemas`` (payloads and
  encodings), ``session`` (safe Zenoh sessions), ``rpc`` (commands: ``answer``/``call``),
  ``body_limits`` (command bodies bounded by structure), ``bus`` (one robot's publishers and
  queryables).
- ``ring/``: the tick's records to the I/O process. ``ring`` (shared-memory ring),
  ``record_codec`` (records across it), ``handoff`` (what crosses it), ``writer`` (the tick's
  side of the I/O process), ``writer_main`` (the I/O process).
- ``log/``: the disk. ``mcap_log`` (the MCAP log), ``mcap_scan`` (reading past damage, bounded
  by ``log_limits``), ``metadata`` (what a run log records about itself), ``storage`` (log
  names, free space, a log that stops on a disk fault), ``recover``, ``replay``,
  ``demo_mcap`` (demonstrations read from logs).
- ``ros2/``: ROS 2's face. ``messages`` (CDR messages, type hashes, rmw_zenoh keys),
  ``mirror`` (the live rmw_zenoh mirror), ``tf`` (the URDF's tf tree).
- here: ``errors``, ``sinks`` (a tick record -> bus/log, one encoding), ``scene_view`` (the
  world's objects and wrenches), ``local`` (the I/O in the tick's process: fast mode),
  ``live`` (Foxglove live view).

The package never imports the loop: records arrive as plain objects. The names below are
imported on first use (Zenoh and MCAP are not loaded for a schema).
"""
from __future__ import annotations

import importlib

_LAZY = {
    "WireError": "errors", "CommandError": "errors",
    "Keys": "wire.keys", "REPLAY_PREFIX": "wire.keys",
    "DEFAULT_PORT": "wire.session", "LOOPBACK": "wire.session", "free_port": "wire.session", "endpoint": "wire.session",
    "check_endpoint": "wire.session", "session_config": "wire.session", "open_session": "wire.session", "zenoh_encoding": "wire.session",
    "Handler": "wire.rpc", "answer": "wire.rpc", "call": "wire.rpc", "query_info": "wire.rpc",
    "Bus": "wire.bus", "state_publisher": "wire.bus", "event_publisher": "wire.bus",
    "RecordSink": "sinks", "WriterProcess": "ring.writer", "LocalIO": "local",
    "GuardedLog": "log.storage", "unique_log_path": "log.storage", "check_free_space": "log.storage", "LogScan": "log.mcap_scan",
    "McapLogger": "log.mcap_log", "read_messages": "log.mcap_log", "is_complete": "log.mcap_log",
    "read_metadata": "log.metadata", "run_metadata": "log.metadata",
    "recover": "log.recover", "Replayer": "log.replay", "FoxgloveLive": "live",
    "read_mcap_demonstration": "log.demo_mcap",
}

__all__ = sorted(_LAZY)


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'motorik.runtime.io' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{module}", __name__), name)
