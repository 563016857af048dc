"""Commands over Zenoh: a query with a JSON body, one reply ``{ok, request_id, result}`` or an
error reply ``{code, message, request_id}``.

`answer` is the server side (never raises: nothing a client sends can kill the daemon),
`call` and `query_info` the client side.
"""
from __future__ import annotations

import itertools
import os
import threading
import time
from typing import Any, Callable, Iterable

import zenoh

from motorik.errors import MotorikError

from .errors import CommandError, WireError
from .keys import Keys
from .schemas import ERROR, REPLY, decode_json, encode_json, encoding_of

__all__ = ["Handler", "answer", "call", "query_info"]

Handler = Callable[[str, dict], Any]

_ENC_REPLY = zenoh.Encoding(encoding_of(REPLY))
_ENC_ERROR = zenoh.Encoding(encoding_of(ERROR))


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
