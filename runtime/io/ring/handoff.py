"""What crosses from the tick's process to the I/O process, and back.

Through the ring (tick -> I/O, one framed message each, in tick order):

===============  =======================================================================
kind             payload
===============  =======================================================================
``RECORD``       a tick record, ``marshal`` of its fields (``record_codec``)
``RECORD_PKL``   the same, pickled (a record marshal could not write)
``EVENT``        ``marshal((t, kind, message))``
``LAYOUT``       JSON: the record layout, once before the first record
``OPEN_LOG``     JSON ``{token}``: later records go to the log whose spec ``{path, metadata,
                 t0_ns, min_free[, scene]}`` came over the socket as ``("log_spec", token, spec)``
                 (``scene``: the records' world from here on, ``scene_view.scene_config``
                 or null for the robot alone; absent: the I/O process keeps its own)
``CLOSE_LOG``    JSON ``{token}``: finish the log; the I/O process acknowledges with ``token``
``LOSS``         ``marshal((records, events, t_first, t_last))``: what the tick could not push
``STOP``         empty: drain, close, exit
===============  =======================================================================

Through the control socket (pickled tuples, both ways):

- I/O -> tick: ``("ready", info)``, ``("fatal", error_class, code, message)`` at start;
  ``("cmd", id, verb, body)`` for each command query; ``("log_closed", token, result)``;
  ``("notice", t, kind, message)`` for what the I/O process itself reports
  (``log_stopped``); ``("bye", stats)`` when it exits.
- tick -> I/O: ``("reply", id, ok, result_or_(code, message), ring_position)``: the query is
  answered once the I/O process has drained the ring up to ``ring_position``, so the events
  a command caused are published before its reply (``UNORDERED`` for a verb that changes
  nothing, `UNORDERED_VERBS`: answered as it arrives, so a status never waits behind a
  backlog of records the I/O process has not drained); ``("log_spec", token, spec)`` before the
  ``OPEN_LOG`` that names it (a skill's source can be larger than the ring).
"""
from __future__ import annotations

__all__ = ["RECORD", "RECORD_PKL", "EVENT", "LAYOUT", "OPEN_LOG", "CLOSE_LOG", "LOSS", "STOP", "LOG_NONE", "LOG_OPEN",
           "LOG_STOPPED", "MAX_EVENT_TEXT", "UNORDERED", "UNORDERED_VERBS", "gap_message"]

RECORD, RECORD_PKL, EVENT, LAYOUT, OPEN_LOG, CLOSE_LOG, LOSS, STOP = range(8)

# log state the I/O process shows in the ring's header
LOG_NONE, LOG_OPEN, LOG_STOPPED = 0, 1, 2

UNORDERED = -1  # the ring position of a reply that waits for nothing
UNORDERED_VERBS = frozenset({"status"})  # verbs that change nothing, so cause no event to publish first
MAX_EVENT_TEXT = 16 * 1024  # [characters] of an event message; longer ones are cut (and say so)


def gap_message(records: int, events: int, t_first: float, t_last: float) -> str:
    """The text of a ``log_gap`` event (one wording on both sides of the ring)."""
    what = f"{records} records" + (f" and {events} events" if events else "")
    return (f"{what} from t={t_first:.3f} s to t={t_last:.3f} s were not logged or published: the I/O process "
            "fell behind (ring full); the loop went on")
