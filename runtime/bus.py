"""The Zenoh bus: safe sessions, motorik's key expressions, publishers and command queryables.

Keys (DESIGN.md, "Wire and disk"), under ``[<prefix>/]motorik/<robot>/``:

==============  ===========================  ==================================================
key             kind                         payload (declared encoding)
==============  ===========================  ==================================================
``state``       publication, DROP            ``application/json;motorik.State``, one per tick
``events``      publication, BLOCK           ``application/json;motorik.Event``
``tf``          publication, DROP            ``application/json;foxglove.FrameTransforms``
``cmd/<verb>``  queryable                    JSON object in, ``motorik.Reply`` or error
                                             ``motorik.Error`` ``{code, message}`` out
``info``        queryable                    ``motorik.Info``: keys and schemas
``alive``       liveliness token             (none) while the runtime runs
==============  ===========================  ==================================================

Sessions are safe by default: peer mode, multicast and gossip scouting off, listening and
connecting only on ``tcp/127.0.0.1``, timestamping on. Anything else is opt-in: a json5 config
file (see ``runtime/config/README.md`` for TLS + user/password + access control) or
``allow_remote=True`` for a non-loopback endpoint given as a flag.

Callbacks of Zenoh subscribers and queryables run on Zenoh's threads; :class:`Bus` offers
either that (``serve(handler)``) or polling from the caller's thread at a safe point
(``serve(handler, threaded=False)`` then ``poll()`` once per tick).
"""
from __future__ import annotations

import itertools
import json
import os
import re
import socket
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

import zenoh

from motorik.errors import MotorikError

from motorik.runtime.schemas import (
    ERROR,
    EVENT,
    FRAME_TRANSFORMS,
    INFO,
    REPLY,
    SCHEMAS,
    STATE,
    WireError,
    decode_json,
    encode_event,
    encode_json,
    encoding_of,
)

__all__ = [
    "DEFAULT_PORT", "LOOPBACK", "REPLAY_PREFIX", "free_port", "endpoint", "check_endpoint",
    "session_config", "open_session", "Keys", "state_publisher", "event_publisher",
    "Bus", "CommandError", "answer", "call", "query_info", "zenoh_encoding",
]

LOOPBACK = "127.0.0.1"
DEFAULT_PORT = 7447
REPLAY_PREFIX = "replay"

_DEFAULTS = zenoh.Config()
_ENDPOINT = re.compile(r"^(?P<proto>tcp|tls|quic|udp)/(?P<host>\[[0-9a-fA-F:]+\]|[^:/\s]+):(?P<port>\d{1,5})(?P<rest>[#?].*)?$")
_CHUNK = re.compile(r"^[A-Za-z0-9_.\-]+$")


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (bind to port 0, read, close).

    Tests use it so parallel runs (``pytest -n 2``) never collide on a fixed port.
    """
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((LOOPBACK, 0))
        return s.getsockname()[1]


def endpoint(port: int, host: str = LOOPBACK, proto: str = "tcp") -> str:
    """``"<proto>/<host>:<port>"``, e.g. ``endpoint(7447) == "tcp/127.0.0.1:7447"``."""
    return f"{proto}/{host}:{int(port)}"


def check_endpoint(ep: str, *, allow_remote: bool = False, field: str = "endpoint") -> str:
    """Validate a Zenoh endpoint given as a flag; return it unchanged.

    Only ``tcp``/``tls`` on 127.0.0.1 are accepted unless `allow_remote` (opt-in for going
    off-host); UDP and QUIC are refused without it too, since they are never needed locally.

    Raises
    ------
    WireError
        Naming `field`, the endpoint and what was expected.
    """
    m = _ENDPOINT.match(str(ep))
    if not m:
        raise WireError(f"{field}: {ep!r} is not a Zenoh endpoint; expected e.g. 'tcp/127.0.0.1:{DEFAULT_PORT}'")
    port = int(m["port"])
    if port > 65535:
        raise WireError(f"{field}: port {port} in {ep!r} is out of range 0..65535")
    if not allow_remote and (m["host"] != LOOPBACK or m["proto"] not in ("tcp", "tls")):
        raise WireError(
            f"{field}: {ep!r} leaves the loopback; expected tcp/{LOOPBACK}:<port> "
            "(going off-host is opt-in: pass a config file, or --allow-remote)"
        )
    return ep


def _as_list(x: str | Iterable[str] | None) -> list[str] | None:
    if x is None:
        return None
    return [x] if isinstance(x, str) else list(x)


def _unset(cfg: zenoh.Config, key: str) -> bool:
    value = cfg.get_json(key)
    return value == "null" or value == _DEFAULTS.get_json(key)


def session_config(
    config: str | os.PathLike | zenoh.Config | None = None,
    *,
    listen: str | Iterable[str] | None = None,
    connect: str | Iterable[str] | None = None,
    mode: str = "peer",
    allow_remote: bool = False,
) -> zenoh.Config:
    """Build the Zenoh config of a motorik session.

    Parameters
    ----------
    config : path to a json5 file, a ``zenoh.Config``, or None
        Explicit configuration (opt-in: its values are honoured as written). Whatever it
        leaves unset gets the safe default below.
    listen, connect : endpoint or list of endpoints, optional
        Override the file's endpoints. Each must be ``tcp|tls/127.0.0.1:<port>`` unless
        `allow_remote`. With neither a file nor `listen`, the session does not listen at all
        (a pure client of some listening peer).
    mode : {"peer", "client", "router"}
        Used when the file does not set one.
    allow_remote : bool
        Accept non-loopback endpoints in `listen`/`connect`.

    Safe defaults: multicast and gossip scouting off, timestamping on, no listener on any
    interface but the ones given.
    """
    if config is None:
        cfg = zenoh.Config()
    elif isinstance(config, zenoh.Config):
        cfg = config
    else:
        path = Path(config)
        if not path.is_file():
            raise WireError(f"config: {path}: no such file; expected a Zenoh json5 configuration")
        try:
            cfg = zenoh.Config.from_file(str(path))
        except zenoh.ZError as exc:
            first = str(exc).split(" at /", 1)[0].strip()
            raise WireError(f"config: {path}: {first}") from None
    if mode not in ("peer", "client", "router"):
        raise WireError(f"mode: {mode!r}; expected 'peer', 'client' or 'router'")
    if cfg.get_json("mode") == "null":
        cfg.insert_json5("mode", json.dumps(mode))
    # multicast would announce us on the LAN; gossip forwards our locators: both off
    for key in ("scouting/multicast/enabled", "scouting/gossip/enabled"):
        if _unset(cfg, key):
            cfg.insert_json5(key, "false")
    if _unset(cfg, "timestamping/enabled"):
        cfg.insert_json5("timestamping/enabled", "true")
    listen_l, connect_l = _as_list(listen), _as_list(connect)
    if listen_l is not None:
        for ep in listen_l:
            check_endpoint(ep, allow_remote=allow_remote, field="listen")
        cfg.insert_json5("listen/endpoints", json.dumps(listen_l))
    elif _unset(cfg, "listen/endpoints"):
        # Zenoh's own default listens on tcp/[::]:0, i.e. every interface: never that
        cfg.insert_json5("listen/endpoints", "[]")
    if connect_l is not None:
        for ep in connect_l:
            check_endpoint(ep, allow_remote=allow_remote, field="connect")
        cfg.insert_json5("connect/endpoints", json.dumps(connect_l))
    return cfg


def open_session(
    config: str | os.PathLike | zenoh.Config | None = None,
    *,
    listen: str | Iterable[str] | None = None,
    connect: str | Iterable[str] | None = None,
    mode: str = "peer",
    allow_remote: bool = False,
) -> zenoh.Session:
    """Open a Zenoh session with :func:`session_config` (same parameters).

    A listener that cannot bind (port in use) raises :class:`WireError` naming the endpoint.
    Close the session with ``session.close()`` (or use it as a context manager).
    """
    cfg = session_config(config, listen=listen, connect=connect, mode=mode, allow_remote=allow_remote)
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        first = str(exc).split(" at /", 1)[0].strip()
        raise WireError(f"listen: cannot open the Zenoh session ({first}); endpoints {cfg.get_json('listen/endpoints')}", code="unavailable") from None


def zenoh_encoding(schema: str) -> zenoh.Encoding:
    """The ``zenoh.Encoding`` ``application/json;<schema>``."""
    return zenoh.Encoding(encoding_of(schema))


@dataclass(frozen=True)
class Keys:
    """Key expressions of one robot, optionally under a prefix (``replay`` for replays).

    >>> Keys("panda").state
    'motorik/panda/state'
    >>> Keys("panda", prefix="replay").cmd("start")
    'replay/motorik/panda/cmd/start'
    """

    robot: str
    prefix: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.robot, str) or not _CHUNK.match(self.robot):
            raise WireError(f"robot: {self.robot!r} is not a key chunk; expected letters, digits, '_', '-', '.'")
        if self.prefix and not all(_CHUNK.match(c) for c in self.prefix.split("/")):
            raise WireError(f"prefix: {self.prefix!r}; expected '/'-separated chunks of letters, digits, '_', '-', '.'")

    @property
    def root(self) -> str:
        """``[<prefix>/]motorik/<robot>``."""
        base = f"motorik/{self.robot}"
        return f"{self.prefix}/{base}" if self.prefix else base

    @property
    def state(self) -> str:
        return f"{self.root}/state"

    @property
    def events(self) -> str:
        return f"{self.root}/events"

    @property
    def tf(self) -> str:
        return f"{self.root}/tf"

    @property
    def info(self) -> str:
        return f"{self.root}/info"

    @property
    def alive(self) -> str:
        return f"{self.root}/alive"

    @property
    def cmd_all(self) -> str:
        return f"{self.root}/cmd/*"

    def cmd(self, verb: str) -> str:
        """``.../cmd/<verb>``."""
        if not isinstance(verb, str) or not _CHUNK.match(verb):
            raise WireError(f"verb: {verb!r}; expected one key chunk such as 'start'")
        return f"{self.root}/cmd/{verb}"

    def published(self) -> dict[str, tuple[str, str]]:
        """Published channels: name -> (key, schema). Also the MCAP channels of a run."""
        return {"state": (self.state, STATE), "events": (self.events, EVENT), "tf": (self.tf, FRAME_TRANSFORMS)}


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
    """Pre-declared event publisher: congestion BLOCK and reliable, so no event is lost."""
    return session.declare_publisher(
        keys.events,
        encoding=zenoh_encoding(EVENT),
        congestion_control=zenoh.CongestionControl.BLOCK,
        reliability=zenoh.Reliability.RELIABLE,
    )


_ENC_REPLY = zenoh.Encoding(encoding_of(REPLY))
_ENC_ERROR = zenoh.Encoding(encoding_of(ERROR))


class CommandError(WireError):
    """A command got an error reply ``{code, message}`` (or no reply: code ``timeout``)."""


Handler = Callable[[str, dict], Any]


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
        self._info_q = session.declare_queryable(self.keys.info, self._on_info)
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
        """Publish one ``motorik.Event`` (BLOCK) and return its bytes (for the logger)."""
        payload = encode_event(t, kind, message, **fields)
        self._event_pub.put(payload)
        return payload

    # -- info ------------------------------------------------------------------------
    def info(self) -> dict[str, Any]:
        """The ``info`` document: robot, keys with kind and encoding, the schemas."""
        k = self.keys
        keys = {
            "state": {"key": k.state, "kind": "publication", "encoding": encoding_of(STATE), "congestion": "drop"},
            "events": {"key": k.events, "kind": "publication", "encoding": encoding_of(EVENT), "congestion": "block"},
            "tf": {"key": k.tf, "kind": "publication", "encoding": encoding_of(FRAME_TRANSFORMS), "congestion": "drop"},
            "cmd": {"key": k.cmd_all, "kind": "queryable", "encoding": "application/json",
                    "reply": encoding_of(REPLY), "error": encoding_of(ERROR),
                    "verbs": sorted(self._verbs) if self._verbs is not None else None},
            "info": {"key": k.info, "kind": "queryable", "encoding": encoding_of(INFO)},
            "alive": {"key": k.alive, "kind": "liveliness"},
        }
        return {"robot": k.robot, "keys": keys, "schemas": {n: SCHEMAS[n] for n in (STATE, EVENT, FRAME_TRANSFORMS, REPLY, ERROR)},
                **self._info_extra}

    def _on_info(self, query: zenoh.Query) -> None:
        query.reply(self.keys.info, encode_json(self.info()), encoding=zenoh_encoding(INFO))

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
        for entity in (self._token, self._cmd_q, self._info_q, self._tf_pub, self._event_pub, self._state_pub):
            if entity is not None:
                try:
                    entity.undeclare()
                except zenoh.ZError:
                    pass  # session already closed

    def __enter__(self) -> "Bus":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def answer(query: zenoh.Query, handler: Handler, verbs: Iterable[str] | None = None) -> None:
    """Answer one command query: parse its JSON body, call ``handler(verb, body)``, reply.

    The verb is the last chunk of the query's key. Reply ``{ok: true, request_id, result}``
    (``motorik.Reply``), or an error reply ``{code, message, request_id}`` (``motorik.Error``):
    code from the raised ``MotorikError`` (``exc.code``, default ``bad_request``),
    ``unknown_verb`` when `verbs` is given and does not hold the verb, ``internal`` for any
    other exception. Never raises.
    """
    key = str(query.key_expr)
    verb = key.rsplit("/", 1)[-1]
    request_id = None
    try:
        raw = query.payload.to_bytes() if query.payload is not None else b""
        body = decode_json(raw, what=f"{key}: body") if raw.strip() else {}
        if not isinstance(body, dict):
            raise WireError(f"{key}: body: expected a JSON object, got {type(body).__name__}")
        rid = body.pop("request_id", None)
        if rid is not None and not isinstance(rid, (str, int)):
            raise WireError(f"{key}: request_id: expected a string, got {type(rid).__name__}")
        request_id = rid
        if verbs is not None and verb not in verbs:
            raise WireError(f"{key}: unknown verb {verb!r}; expected one of {sorted(verbs)}", code="unknown_verb")
        result = handler(verb, body)
        reply = encode_json({"ok": True, "request_id": request_id, "result": result})
    except Exception as exc:  # noqa: BLE001 - a client must never be able to kill the daemon
        if isinstance(exc, MotorikError):
            code, message = getattr(exc, "code", "bad_request"), str(exc)
        else:
            code, message = "internal", f"{key}: {type(exc).__name__}: {exc}"
        try:
            query.reply_err(encode_json({"code": code, "message": message, "request_id": request_id}),
                            encoding=_ENC_ERROR)
        except zenoh.ZError:
            pass  # the querier went away
        return
    try:
        query.reply(key, reply, encoding=_ENC_REPLY)
    except zenoh.ZError:
        pass


_request_ids = itertools.count(1)
_request_lock = threading.Lock()


def _next_request_id() -> str:
    with _request_lock:
        return f"{os.getpid()}-{next(_request_ids)}"


def call(
    session: zenoh.Session,
    keys: Keys | str,
    verb: str,
    body: dict | None = None,
    *,
    timeout: float = 2.0,
    request_id: str | None = None,
) -> Any:
    """Send one command and return its ``result``.

    Parameters
    ----------
    keys : Keys or robot name
        (or any object whose ``cmd(verb)`` returns the key, e.g. a replay's control keys)
    verb : str
        e.g. ``"status"``.
    body : dict, optional
        JSON object; ``request_id`` is added (generated unless given).
    timeout : float
        Seconds to wait for a matching queryable to be known, then again for its reply.

    Raises
    ------
    CommandError
        With the error reply's ``code`` and ``message``, or code ``timeout`` when nobody
        answered (no daemon, or the access-control list refused us).
    """
    k = Keys(keys) if isinstance(keys, str) else keys  # anything with .cmd(verb) -> key
    key = k.cmd(verb)
    rid = request_id or _next_request_id()
    payload = encode_json({**(body or {}), "request_id": rid})
    reply = _query_once(session, key, payload, timeout)
    if reply is None:
        raise CommandError(f"{key}: no reply within {timeout} s (no daemon listening, or not allowed)", code="timeout")
    if reply.ok is not None:
        return decode_json(reply.ok.payload.to_bytes(), what=f"{key}: reply").get("result")
    err = decode_json(reply.err.payload.to_bytes(), what=f"{key}: error reply")
    raise CommandError(err.get("message", "error"), code=err.get("code", "error"))


def _query_once(session: zenoh.Session, key: str, payload: bytes | None, timeout: float) -> zenoh.Reply | None:
    """Send one query to `key` and return its first reply (None if nobody answered in time)."""
    deadline = time.monotonic() + timeout
    querier = session.declare_querier(key, timeout=timeout)
    try:
        # a queryable declared a moment ago may not have reached us yet: wait until one
        # matches. The query itself is sent once, never retried (commands have side effects).
        while not querier.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.005)
        if not querier.matching_status.matching:
            return None
        for reply in querier.get(payload=payload, encoding=zenoh.Encoding.APPLICATION_JSON):
            return reply
        return None
    finally:
        querier.undeclare()


def query_info(session: zenoh.Session, keys: Keys | str, *, timeout: float = 2.0) -> dict:
    """The ``info`` document of a running robot (raises :class:`CommandError` on timeout)."""
    k = keys if isinstance(keys, Keys) else Keys(keys)
    reply = _query_once(session, k.info, None, timeout)
    if reply is None or reply.ok is None:
        raise CommandError(f"{k.info}: no reply within {timeout} s", code="timeout")
    return decode_json(reply.ok.payload.to_bytes(), what=f"{k.info}: reply")
