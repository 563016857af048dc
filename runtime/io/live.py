"""Live view of a run: the MCAP channels served on a Foxglove WebSocket on 127.0.0.1.

``motorik run --foxglove`` / ``motorik daemon --foxglove`` start a :class:`FoxgloveLive`; a
viewer (Foxglove, Lichtblick) opens ``ws://127.0.0.1:8765`` and sees the run as it happens,
with the same topics, schemas and bytes as the run's MCAP log (``runtime/mcap_log.py``):

===========================  ==============================  ==================================
topic                        schema (``jsonschema``)         payload
===========================  ==============================  ==================================
``motorik/<robot>/state``    ``motorik.State``               the tick's record, as published
``motorik/<robot>/tf``       ``foxglove.FrameTransforms``    link poses every ``tf_every`` ticks
``motorik/<robot>/events``   ``motorik.Event``               each event, as published
``motorik/<robot>/log``      ``foxglove.Log``                each event mirrored for a Log panel
===========================  ==============================  ==================================

The payloads are the bytes :class:`~motorik.runtime.io.sinks.RecordSink` already encoded for Zenoh
and MCAP: nothing is re-encoded here (only the ``foxglove.Log`` mirror is made, as the logger
makes it). Log times are ``t0_ns + t * 1e9`` [ns] like the MCAP log's; pass the logger's
``t0_ns`` so the live view and the file share one time axis.

Server: the ``foxglove-sdk`` package (optional extra ``motorik[live]``, imported only when a
live view is started). It speaks the Foxglove WebSocket protocol under the subprotocol name
``foxglove.sdk.v1`` (foxglove-sdk >= 0.30 refuses the older name ``foxglove.websocket.v1``
with HTTP 400; the messages are the same). A write costs under 1 us when nobody watches and never
block the tick: each client has a bounded queue (``message_backlog_size``) whose oldest
data message is dropped when a slow viewer falls behind.

Safety: the server binds 127.0.0.1 only; any other host is refused unless ``allow_remote=True``
(the protocol has no authentication, so off-host is an explicit opt-in, as for the Zenoh bus).
"""
from __future__ import annotations

import time
from typing import Any

from motorik.errors import MotorikError

from .errors import WireError
from .wire.keys import LOOPBACK, Keys, LogClock
from .wire.schemas import encode_log, encoding_of, schema_bytes

__all__ = ["FoxgloveLive", "LiveViewError", "LOOPBACK", "DEFAULT_PORT", "SUBPROTOCOL", "EXTRA"]

DEFAULT_PORT = 8765  # the Foxglove app's default connection string
SUBPROTOCOL = "foxglove.sdk.v1"  # what foxglove-sdk 0.30 negotiates
EXTRA = "live"  # pip install 'motorik[live]'


class LiveViewError(MotorikError):
    """The live view cannot start: foxglove-sdk is missing, or the port cannot be bound.
    """

    def __init__(self, message: str, *, code: str = "live_view"):
        super().__init__(message)
        self.code = code


def _foxglove() -> Any:
    """Import foxglove-sdk lazily: it is an optional extra and loads a 20 MB native module."""
    try:
        import foxglove
    except ImportError as exc:
        raise LiveViewError(
            f"--foxglove: the live view needs the foxglove-sdk package ({exc}); "
            f"install it with: pip install 'motorik[{EXTRA}]'  (or: pip install 'foxglove-sdk>=0.30')"
        ) from exc
    return foxglove


class FoxgloveLive:
    """A Foxglove WebSocket server that mirrors one robot's MCAP channels live.

    Parameters
    ----------
    robot : str
        Robot name: topics are ``[prefix/]motorik/<robot>/{state,tf,events,log}``.
    host : str
        Address to bind; only ``127.0.0.1`` unless `allow_remote`.
    port : int
        TCP port, 0..65535 (0: any free port; read the bound one from :attr:`port`).
    allow_remote : bool
        Opt-in to bind any other host (the protocol has no authentication).
    prefix : str
        Topic prefix, as for :class:`~motorik.runtime.io.log.mcap_log.McapLogger` (``""`` live).
    t0_ns : int, optional
        Log-time origin [ns since the Unix epoch]; default now. Pass ``logger.t0_ns`` when a
        run is also logged so both carry the same log times.
    name : str, optional
        Server name shown by the viewer; default ``"motorik <robot>"``.
    message_backlog_size : int, optional
        Per-client queue length [messages] (SDK default 1024); the oldest data message is
        dropped when it is full, so a slow viewer never stalls the tick.

    Raises
    ------
    WireError
        A host other than 127.0.0.1 without `allow_remote`, or a port out of range.
    LiveViewError
        foxglove-sdk is not installed (names the extra), or the port cannot be bound.

    The write methods are called from the tick (state, tf) and from command threads (events);
    the SDK's channels are thread-safe, so no lock is taken here.
    """

    def __init__(
        self,
        robot: str,
        *,
        host: str = LOOPBACK,
        port: int = DEFAULT_PORT,
        allow_remote: bool = False,
        prefix: str = "",
        t0_ns: int | None = None,
        name: str | None = None,
        message_backlog_size: int | None = None,
    ):
        if not isinstance(host, str) or not host:
            raise WireError(f"foxglove host: expected an address such as {LOOPBACK!r}, got {host!r}")
        if host != LOOPBACK and not allow_remote:
            raise WireError(
                f"foxglove host: {host!r} leaves the loopback; expected {LOOPBACK} "
                "(the Foxglove WebSocket has no authentication: serving off-host is opt-in, allow_remote=True)"
            )
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise WireError(f"foxglove port: expected an integer in 0..65535, got {port!r}")
        self.keys = Keys(robot, prefix)  # validates robot and prefix before anything is bound
        self.t0_ns = time.time_ns() if t0_ns is None else int(t0_ns)
        self.log_time = LogClock(self.t0_ns)  # [ns] of simulation time t [s]
        self.host = host
        self.closed = False
        fg = _foxglove()
        # A private context: channels of this server are not shared with the SDK's global one
        # (so two live views, or a test next to a run, never collide on a topic).
        self._ctx = fg.Context()
        try:
            self._server = fg.start_server(
                name=name or f"motorik {robot}",
                host=host,
                port=port,
                context=self._ctx,
                message_backlog_size=message_backlog_size,
            )
        except RuntimeError as exc:  # FoxgloveError: bind failed (in use, unknown host, ...)
            raise LiveViewError(
                f"--foxglove: cannot serve on {host}:{port} ({exc}); pass another --foxglove-port"
            ) from None
        self._channels = {name: self._channel(fg, topic, schema, published=pub)
                          for name, (topic, schema, pub) in self.keys.channels().items()}
        # The SDK's native channel objects: Channel.log adds ~2 us of Python checks per call
        # (encoding property, isinstance), ~20x the native call; the tick uses the native one.
        self._state = self._channels["state"].base
        self._events = self._channels["events"].base
        self._tf = self._channels["tf"].base
        self._log = self._channels["log"].base

    def _channel(self, fg: Any, topic: str, schema: str, *, published: bool) -> Any:
        # Same schema name and bytes as the MCAP Schema record, same channel metadata as the
        # MCAP channel, so a viewer layout made on a log works live and vice versa.
        return fg.Channel(
            topic,
            schema=fg.Schema(name=schema, encoding="jsonschema", data=schema_bytes(schema)),
            message_encoding="json",
            context=self._ctx,
            metadata={"encoding": encoding_of(schema), "published": str(published).lower()},
        )

    # -- properties -----------------------------------------------------------------
    @property
    def port(self) -> int:
        """The TCP port the server listens on (the chosen one when constructed with 0)."""
        return self._server.port

    @property
    def url(self) -> str:
        """``ws://<host>:<port>``, the connection string to give the viewer."""
        return f"ws://{self.host}:{self.port}"

    @property
    def topics(self) -> dict[str, str]:
        """``{"state" | "tf" | "events" | "log": topic}``."""
        return {key: ch.topic() for key, ch in self._channels.items()}

    def subscribed(self, which: str = "state") -> bool:
        """Whether a viewer is subscribed to channel `which` (``state``, ``tf``, ``events``, ``log``).

        Lets a caller skip work nobody watches; tests wait on it before publishing, since the
        server drops messages of a channel that no client has subscribed to yet."""
        if which not in self._channels:
            raise WireError(f"foxglove channel: {which!r}; expected one of {sorted(self._channels)}")
        return not self.closed and self._channels[which].has_sinks()

    # -- writing (bytes exactly as RecordSink encoded them) --------------------------
    def state(self, payload: bytes, t: float) -> None:
        """Send one ``motorik.State`` record of simulation time `t` [s]."""
        if not self.closed:
            self._state.log(payload, self.log_time(t))

    def tf(self, payload: bytes, t: float) -> None:
        """Send one ``foxglove.FrameTransforms`` message of simulation time `t` [s]."""
        if not self.closed:
            self._tf.log(payload, self.log_time(t))

    def event(self, payload: bytes, t: float, kind: str, message: str) -> None:
        """Send one ``motorik.Event`` (`payload`) of time `t` [s] and its ``foxglove.Log`` mirror
        (level from `kind`, text ``[kind] message``, as in the MCAP log)."""
        if self.closed:
            return
        ns = self.log_time(t)
        self._events.log(payload, ns)
        self._log.log(encode_log(ns, kind, message, self.keys.root), ns)

    # -- lifetime ---------------------------------------------------------------------
    def close(self) -> None:
        """Unadvertise the channels and stop the server (connected viewers are dropped). Idempotent."""
        if self.closed:
            return
        # set first: a write racing with close becomes a no-op instead of an SDK warning
        self.closed = True
        try:
            for ch in self._channels.values():
                ch.close()
        finally:
            self._server.stop()

    def __enter__(self) -> "FoxgloveLive":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self.closed else self.url
        return f"FoxgloveLive({self.keys.robot!r}, {state})"
