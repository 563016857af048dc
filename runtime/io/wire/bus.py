"""One robot's presence on Zenoh: state/event/tf publishers, liveliness, info, command queryables.

Keys (``keys.py``), under ``[<prefix>/]motorik/<robot>/``:

==============  ===========================  ==================================================
key             kind                         payload (declared encoding)
==============  ===========================  ==================================================
``state``       publication, DROP            ``application/json;motorik.State``, one per tick
``events``      publication, DROP            ``application/json;motorik.Event`` with ``seq``
``events/       queryable                    ``{first, last, events}``: the last
history``                                    `EVENT_HISTORY` events, ``?since=<seq>``
``tf``          publication, DROP            ``application/json;foxglove.FrameTransforms``
``cmd/<verb>``  queryable                    JSON object in, ``motorik.Reply`` or error
                                             ``motorik.Error`` ``{code, message}`` out
``info``        queryable                    ``motorik.Info``: keys and schemas
``alive``       liveliness token             (none) while the runtime runs
==============  ===========================  ==================================================

No subscriber can stall the publisher: every publication is congestion DROP, so a
subscriber that stops reading (SIGSTOP, a full socket) loses its own samples and nobody
else's (with BLOCK events, one stopped viewer froze the I/O process's drain for 5 s, Zenoh's
``wait_before_close``, and every other client's state and replies with it). Events are not
silently lost for that: each carries a sequence number ``seq`` (1, 2, ... per bus), so a
subscriber sees a gap, and the ``events/history`` queryable answers the last
`EVENT_HISTORY` of them after a given ``seq`` (:func:`event_history`).

Sessions come from ``session.open_session`` (safe by default). Callbacks of Zenoh
subscribers and queryables run on Zenoh's threads; :class:`Bus` offers either that
(``serve(handler)``) or polling from the caller's thread at a safe point
(``serve(handler, threaded=False)`` then ``poll()`` once per tick).
"""
from __future__ import annotations

import collections
import threading
from typing import Any, Callable, Iterable

import zenoh

from ..errors import WireError
from .keys import Keys
from .rpc import Handler, answer
from .schemas import ERROR, EVENT, FRAME_TRANSFORMS, INFO, REPLY, SCHEMAS, STATE, WRENCH, encode_event, encode_json, encoding_of
from .session import zenoh_encoding

__all__ = ["Bus", "state_publisher", "event_publisher", "event_history", "EVENT_HISTORY", "HISTORY_REPLY"]

EVENT_HISTORY = 1024  # events kept for ``events/history``
HISTORY_REPLY = 256  # events in one history reply at most (ask again from its ``last``)


def state_publisher(session: zenoh.Session, keys: Keys, *, express: bool = True) -> zenoh.Publisher:
    """Pre-declared state publisher: congestion DROP (a slow subscriber never stalls the
    tick), ``express`` (no batching delay: the loop publishes at most one sample per tick)."""
    return session.declare_publisher(
        keys.state,
        encoding=zenoh_encoding(STATE),
        congestion_control=zenoh.CongestionControl.DROP,
        express=express,
    )


def event_publisher(session: zenoh.Session, keys: Keys) -> zenoh.Publisher:
    """Pre-declared event publisher: reliable, congestion DROP (a subscriber that stops
    reading loses its own events, which it can fetch from ``events/history`` by their
    ``seq``, and never stalls the publisher or the other subscribers); ``express`` (sent at
    once, not batched: events are rare and a batch still queued when the session closes
    would be lost)."""
    return session.declare_publisher(
        keys.events,
        encoding=zenoh_encoding(EVENT),
        congestion_control=zenoh.CongestionControl.DROP,
        # its own transmission queue, ahead of the 1 kHz state stream (DATA): a healthy
        # subscriber on a loaded host does not lose events to the state flood
        priority=zenoh.Priority.DATA_HIGH,
        reliability=zenoh.Reliability.RELIABLE,
        express=True,
    )


class Bus:
    """One robot's presence on Zenoh: state/event publishers, liveliness, info, commands.

    Parameters
    ----------
    session : zenoh.Session
        From :func:`open_session`; not closed by :meth:`close` (the caller owns it).
    robot : str
        Robot name, the ``<robot>`` chunk of every key.
    prefix : str
        Key prefix (``""`` live).
    info : dict, optional
        Extra fields for the ``info`` reply (skill name, dof, joint names, versions...).

    Lifecycle: construct when the runtime starts (declares the publishers, the ``info``
    queryable and the ``alive`` token), :meth:`publish_state` once per tick,
    :meth:`publish_event` as things happen, :meth:`close` when it stops.
    """

    def __init__(self, session: zenoh.Session, robot: str, *, prefix: str = "", info: dict | None = None):
        self.session = session
        self.keys = Keys(robot, prefix)
        self._info_extra = dict(info or {})
        self._state_pub = state_publisher(session, self.keys)
        self._event_pub = event_publisher(session, self.keys)
        self._tf_pub = session.declare_publisher(
            self.keys.tf, encoding=zenoh_encoding(FRAME_TRANSFORMS), congestion_control=zenoh.CongestionControl.DROP
        )
        self._wrench_pubs: dict[str, zenoh.Publisher] = {}  # sensor -> publisher, declared at its first wrench
        self._info_q = session.declare_queryable(self.keys.info, self._on_info)
        self._seq = 0
        self._history: collections.deque = collections.deque(maxlen=EVENT_HISTORY)  # (seq, payload)
        self._history_lock = threading.Lock()
        self._history_q = session.declare_queryable(self.keys.events_history, self._on_history)
        self._cmd_q: zenoh.Queryable | None = None
        self._handler: Handler | None = None
        self._verbs: frozenset[str] | None = None
        self._fifo = False
        self._token = session.liveliness().declare_token(self.keys.alive)
        self._closed = False
        # bound once: the tick calls publish_state without attribute lookups on zenoh objects
        self.publish_state: Callable[[bytes], None] = self._state_pub.put
        self.publish_tf: Callable[[bytes], None] = self._tf_pub.put

    # -- publications ----------------------------------------------------------------
    def publish_event(self, t: float, kind: str, message: str, **fields: Any) -> bytes:
        """Publish one ``motorik.Event`` (DROP) with the next ``seq``, keep it for
        ``events/history``, and return its bytes (for the logger)."""
        with self._history_lock:
            self._seq += 1
            payload = encode_event(t, kind, message, **fields, seq=self._seq)
            self._history.append((self._seq, payload))
        self._event_pub.put(payload)
        return payload

    def publish_wrench(self, sensor: str, payload: bytes) -> None:
        """Publish one ``motorik.WrenchStamped`` of `sensor` on ``wrench/<sensor>`` (congestion
        DROP, like the state: a slow subscriber never stalls the I/O); its publisher is declared
        at the sensor's first wrench."""
        pub = self._wrench_pubs.get(sensor)
        if pub is None:
            pub = self._wrench_pubs[sensor] = self.session.declare_publisher(
                self.keys.wrench(sensor), encoding=zenoh_encoding(WRENCH), congestion_control=zenoh.CongestionControl.DROP)
        pub.put(payload)

    def publish_event_bytes(self, payload: bytes) -> None:
        """Publish one already encoded ``motorik.Event`` (DROP) as it is: no ``seq``, no history
        (a replay republishes a log's events with the ``seq`` they had)."""
        self._event_pub.put(payload)

    def _on_history(self, query: zenoh.Query) -> None:
        """``events/history[?since=<seq>]``: ``{first, last, events}``, the kept events after
        `since` (at most `HISTORY_REPLY`; ``first``/``last`` are the oldest and newest ``seq``
        kept, so a client knows what is gone for good)."""
        try:
            raw = query.parameters.get("since") if query.parameters is not None else None
            try:
                since = int(raw) if raw not in (None, "") else 0
            except ValueError:
                query.reply_err(encode_json({"code": "bad_request", "message": f"{self.keys.events_history}: since="
                                             f"{str(raw)[:40]!r}; expected an integer sequence number"}))
                return
            with self._history_lock:
                kept = list(self._history)
                last = self._seq
            first = kept[0][0] if kept else last + 1
            after = [p for n, p in kept if n > since][:HISTORY_REPLY]
            body = b'{"first":%d,"last":%d,"events":[%s]}' % (first, last, b",".join(after))
            query.reply(self.keys.events_history, body, encoding=zenoh.Encoding.APPLICATION_JSON)
        except zenoh.ZError:
            pass  # the querier went away
        finally:
            query.drop()

    # -- info ------------------------------------------------------------------------
    def info(self) -> dict[str, Any]:
        """The ``info`` document: robot, keys with kind and encoding, the schemas."""
        k = self.keys
        keys = {
            "state": {"key": k.state, "kind": "publication", "encoding": encoding_of(STATE), "congestion": "drop"},
            "events": {"key": k.events, "kind": "publication", "encoding": encoding_of(EVENT), "congestion": "drop",
                       "history": k.events_history},
            "events_history": {"key": k.events_history, "kind": "queryable", "encoding": "application/json",
                               "parameters": "since=<seq>", "keeps": EVENT_HISTORY, "per_reply": HISTORY_REPLY},
            "tf": {"key": k.tf, "kind": "publication", "encoding": encoding_of(FRAME_TRANSFORMS), "congestion": "drop"},
            "wrench": {"key": f"{k.root}/wrench/*", "kind": "publication", "encoding": encoding_of(WRENCH),
                       "congestion": "drop", "note": "one key per force/torque sensor of the running skill's world"},
            "cmd": {"key": k.cmd_all, "kind": "queryable", "encoding": "application/json",
                    "reply": encoding_of(REPLY), "error": encoding_of(ERROR),
                    "verbs": sorted(self._verbs) if self._verbs is not None else None},
            "info": {"key": k.info, "kind": "queryable", "encoding": encoding_of(INFO)},
            "alive": {"key": k.alive, "kind": "liveliness"},
        }
        return {"robot": k.robot, "keys": keys, "schemas": {n: SCHEMAS[n] for n in (STATE, EVENT, FRAME_TRANSFORMS, REPLY, ERROR)},
                **self._info_extra}

    def _on_info(self, query: zenoh.Query) -> None:
        try:
            query.reply(self.keys.info, encode_json(self.info()), encoding=zenoh_encoding(INFO))
        finally:
            query.drop()  # finish the query now, not when the garbage collector gets to it

    def serve_queries(self, on_query: Callable[[zenoh.Query], None], *, verbs: Iterable[str]) -> None:
        """Hand every ``cmd/<verb>`` query to ``on_query`` (on a Zenoh thread), which must
        answer it (``rpc.reply_ok`` / ``rpc.reply_error``): the I/O process forwards commands
        to the tick's process and answers when the reply comes back. `verbs` go into ``info``."""
        if self._cmd_q is not None:
            raise WireError("serve: commands are already being served on this bus")
        self._verbs = frozenset(verbs)
        self._cmd_q = self.session.declare_queryable(self.keys.cmd_all, on_query)

    # -- commands --------------------------------------------------------------------
    def serve(self, handler: Handler, *, verbs: Iterable[str] | None = None, threaded: bool = True, capacity: int = 64) -> None:
        """Answer ``cmd/<verb>`` queries with ``handler(verb, body) -> result``.

        `body` is the query's JSON object (``{}`` when empty) without ``request_id``. The
        result (JSON-able) is sent as ``{ok: true, request_id, result}``. A handler that
        raises a ``MotorikError`` (e.g. :class:`WireError`, ``SkillError``) sends
        ``{code, message}`` with ``code = exc.code`` or ``"bad_request"``; any other exception
        sends code ``"internal"``. Nothing a client sends can raise out of here.

        With ``threaded=True`` the handler runs on a Zenoh thread as queries arrive (make it
        thread-safe). With ``threaded=False`` queries wait in a FIFO of `capacity` and the
        handler runs inside :meth:`poll`, in the caller's thread (the tick's safe point).
        (To answer later from another thread, e.g. through a command queue: :meth:`serve_queries`
        with ``rpc.SubmitQueries``.)
        """
        if self._cmd_q is not None:
            raise WireError("serve: commands are already being served on this bus")
        self._handler = handler
        self._verbs = None if verbs is None else frozenset(verbs)
        if threaded:
            self._cmd_q = self.session.declare_queryable(self.keys.cmd_all, self._answer)
        else:
            self._cmd_q = self.session.declare_queryable(self.keys.cmd_all, zenoh.handlers.FifoChannel(capacity))
            self._fifo = True

    def poll(self, max_queries: int = 8) -> int:
        """Answer up to `max_queries` waiting commands (``threaded=False`` mode); return how many.

        Called once per tick at a safe point; never blocks."""
        q = self._cmd_q if self._fifo else None
        n = 0
        while q is not None and n < max_queries:
            query = q.try_recv()
            if query is None:
                break
            self._answer(query)
            n += 1
        return n

    def _answer(self, query: zenoh.Query) -> None:
        assert self._handler is not None
        answer(query, self._handler, self._verbs)

    # -- lifecycle -------------------------------------------------------------------
    def close(self) -> None:
        """Undeclare everything (the ``alive`` token goes away first). Idempotent."""
        if self._closed:
            return
        self._closed = True
        for entity in (self._token, self._cmd_q, self._info_q, self._history_q, self._tf_pub, self._event_pub,
                       self._state_pub, *self._wrench_pubs.values()):
            if entity is not None:
                try:
                    entity.undeclare()
                except zenoh.ZError:
                    pass  # session already closed

    def __enter__(self) -> "Bus":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def event_history(session: zenoh.Session, keys: Keys | str, since: int = 0, *, timeout: float = 2.0) -> dict:
    """The events a robot's bus published after sequence number `since` and still keeps:
    ``{first, last, events}`` (events as dicts, oldest first, at most `HISTORY_REPLY`; ask
    again with ``since=events[-1]["seq"]`` while it is below ``last``). A subscriber that
    sees a gap in ``seq`` (it was too slow, or joined late) fills it from here.

    Raises `WireError` (code ``timeout``) when nobody answered."""
    from .schemas import decode_json

    k = keys if isinstance(keys, Keys) else Keys(keys)
    for reply in session.get(f"{k.events_history}?since={int(since)}", timeout=timeout):
        if reply.ok is not None:
            return decode_json(reply.ok.payload.to_bytes(), what=f"{k.events_history}: reply")
        raise WireError(f"{k.events_history}: error reply {reply.err.payload.to_bytes()[:200]!r}")
    raise WireError(f"{k.events_history}: no reply within {timeout} s", code="timeout")
