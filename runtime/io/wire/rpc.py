"""Commands over Zenoh: a query with a JSON body, one reply ``{ok, request_id, result}`` or an
error reply ``{code, message, request_id}`` (plus ``problems``, every located problem as one
``file:line:col: error|warning: message`` line, when the error has several: a skill ``load``).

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

from .body_limits import body_bytes_limit, check_raw, check_structure
from ..errors import CommandError, WireError
from .keys import Keys
from .schemas import ERROR, REPLY, decode_json, encode_json, encoding_of

__all__ = ["Handler", "Submit", "BODY_BYTES", "answer", "call", "query_info", "parse_command", "client_of",
           "SubmitQueries", "error_of", "problems_of", "reply_ok", "reply_error"]

Handler = Callable[[str, dict], Any]
# submit(client, verb, body, reply): queue one command and return at once; reply(result, None)
# or reply(None, error) is called exactly once, later, from any thread
Submit = Callable[[str, str, dict, Callable[[Any, "BaseException | None"], None]], None]

BODY_BYTES = 4 << 20  # a command body over this is refused before it is decoded (code too_large)
MAX_PROBLEMS = 200  # lines of an error reply's problems; the rest is counted

_ENC_REPLY = zenoh.Encoding(encoding_of(REPLY))
_ENC_ERROR = zenoh.Encoding(encoding_of(ERROR))


def parse_command(query: zenoh.Query, verbs: Iterable[str] | None = None, *,
                  max_bytes: int = BODY_BYTES) -> tuple[str, dict, Any]:
    """The verb, JSON body (``request_id`` removed) and request id of a command query.

    Raises :class:`WireError` naming what is wrong (a body over its verb's byte limit,
    `max_bytes` for ``load``, `body_limits.CONTROL_BODY_BYTES` for the others: code
    ``too_large``, before it is decoded; a body over a structural limit of `body_limits`:
    code ``too_large``, before anything else looks at it; not JSON, not an object, a bad
    request id, an unknown verb); its ``request_id`` attribute holds the id when it was read."""
    key = str(query.key_expr)
    verb = key.rsplit("/", 1)[-1]
    size = len(query.payload) if query.payload is not None else 0
    limit = body_bytes_limit(verb, max_bytes)
    if size > limit:
        name = "wire.rpc.BODY_BYTES" if limit == max_bytes else "wire.body_limits.CONTROL_BODY_BYTES"
        raise WireError(f"{key}: body of {size} bytes is too large (limit motorik.runtime.io.{name} = "
                        f"{limit})", code="too_large")
    raw = query.payload.to_bytes() if size else b""
    check_raw(raw, key)
    body = decode_json(raw, what=f"{key}: body") if raw.strip() else {}
    if not isinstance(body, dict):
        raise WireError(f"{key}: body: expected a JSON object, got {type(body).__name__}")
    rid = body.pop("request_id", None)
    if rid is not None and not isinstance(rid, (str, int)):
        raise WireError(f"{key}: request_id: expected a string, got {type(rid).__name__}")
    try:
        check_structure(body, verb, key)
    except WireError as exc:
        exc.request_id = rid
        raise
    if verbs is not None and verb not in verbs:
        exc = WireError(f"{key}: unknown verb {verb!r}; expected one of {sorted(verbs)}", code="unknown_verb")
        exc.request_id = rid
        raise exc
    return verb, body, rid


def client_of(request_id: Any) -> str:
    """The client a command comes from, for fair queueing: the request id's prefix before its
    last ``-`` (``<pid>`` for :func:`call`'s ``<pid>-<n>``), ``anonymous`` without a string id."""
    return request_id.rsplit("-", 1)[0] if isinstance(request_id, str) else "anonymous"


class SubmitQueries:
    """``cmd/<verb>`` queries -> ``submit(client, verb, body, reply)`` (e.g. a fair command desk).

    The query callback (on a Zenoh thread) only sizes, decodes and submits the body; the
    reply (``{ok, request_id, result}`` / ``{code, message, request_id}``, as :func:`answer`)
    is sent when `submit`'s ``reply`` is called, and the query is finished then."""

    def __init__(self, submit: Submit, verbs: Iterable[str]):
        self.submit = submit
        self.verbs = frozenset(verbs)

    def __call__(self, query: zenoh.Query) -> None:
        key = str(query.key_expr)
        try:
            verb, body, rid = parse_command(query, self.verbs)
        except MotorikError as exc:
            reply_error(query, getattr(exc, "request_id", None), *error_of(exc, key))
            return
        self.submit(client_of(rid), verb, body, lambda result, exc: _reply(query, key, rid, result, exc))


def _reply(query: zenoh.Query, key: str, rid: Any, result: Any, exc: BaseException | None) -> None:
    if exc is None:
        reply_ok(query, rid, result)
    else:
        reply_error(query, rid, *error_of(exc, key), problems=problems_of(exc))


def problems_of(exc: BaseException) -> list[str] | None:
    """Every problem of an error that carries several (a `SkillError`'s ``problems``: each
    located, with its known names and nearest match), as lines; None for any other error."""
    problems = getattr(exc, "problems", None) if isinstance(exc, MotorikError) else None
    if not problems:
        return None
    lines = [str(p) for p in problems[:MAX_PROBLEMS]]
    if len(problems) > MAX_PROBLEMS:  # a reply stays small whatever a client sends
        lines.append(f"... and {len(problems) - MAX_PROBLEMS} more (`motorik check` lists all)")
    return lines


def error_of(exc: BaseException, key: str) -> tuple[str, str]:
    """``(code, message)`` of an error reply: a ``MotorikError``'s own code (default
    ``bad_request``) and message, ``internal`` with the exception's type for anything else."""
    if isinstance(exc, MotorikError):
        return getattr(exc, "code", "bad_request"), str(exc)
    return "internal", f"{key}: {type(exc).__name__}: {exc}"


def reply_ok(query: zenoh.Query, request_id: Any, result: Any) -> None:
    """Send ``{ok: true, request_id, result}`` and finish the query at once (an ``internal``
    error reply if the result is not JSON-able)."""
    try:
        payload = encode_json({"ok": True, "request_id": request_id, "result": result})
    except TypeError as exc:  # orjson.JSONEncodeError
        reply_error(query, request_id, "internal", f"{query.key_expr}: the result is not JSON: {exc}")
        return
    _finish(query, lambda: query.reply(query.key_expr, payload, encoding=_ENC_REPLY))


def reply_error(query: zenoh.Query, request_id: Any, code: str, message: str,
                problems: list[str] | None = None) -> None:
    """Send ``{code, message, request_id}`` (and ``problems``, when given) as an error reply and
    finish the query at once."""
    doc = {"code": code, "message": message, "request_id": request_id}
    if problems:
        doc["problems"] = problems
    _finish(query, lambda: query.reply_err(encode_json(doc), encoding=_ENC_ERROR))


def _finish(query: zenoh.Query, send: Callable[[], None]) -> None:
    try:
        send()
    except zenoh.ZError:
        pass  # the querier went away
    # The final "no more replies" goes out when the query is dropped. Left to the garbage
    # collector, a query still referenced (by a traceback kept in a cycle, say) stays open and
    # the client sees a second, "Timeout" reply when its own timeout ends: drop it now.
    try:
        query.drop()
    except zenoh.ZError:
        pass


def answer(query: zenoh.Query, handler: Handler, verbs: Iterable[str] | None = None) -> None:
    """Answer one command query: parse its JSON body, call ``handler(verb, body)``, reply.

    The verb is the last chunk of the query's key. Reply ``{ok: true, request_id, result}``
    (``motorik.Reply``), or an error reply ``{code, message, request_id}`` (``motorik.Error``):
    code from the raised ``MotorikError`` (``exc.code``, default ``bad_request``),
    ``unknown_verb`` when `verbs` is given and does not hold the verb, ``internal`` for any
    other exception. Never raises; the query is finished when this returns.
    """
    key = str(query.key_expr)
    request_id = None
    try:
        verb, body, request_id = parse_command(query, verbs)
        result = handler(verb, body)
        reply = encode_json({"ok": True, "request_id": request_id, "result": result})
    except Exception as exc:  # noqa: BLE001 - a client must never be able to kill the daemon
        code, message = error_of(exc, key)
        problems = problems_of(exc)
        request_id = getattr(exc, "request_id", request_id)
        del exc  # no traceback (and so no frame holding the query) outlives this function
        reply_error(query, request_id, code, message, problems)
        return
    _finish(query, lambda: query.reply(key, reply, encoding=_ENC_REPLY))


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
        With the error reply's ``code`` and ``message`` (and its ``problems`` lines, [] when
        it has none), or code ``timeout`` when nobody answered (no daemon, or the
        access-control list refused us).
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
    code, message, problems = _error_reply(reply.err, key, timeout)
    exc = CommandError(message, code=code)
    exc.problems = problems
    raise exc


def _error_reply(err: zenoh.ReplyError, key: str, timeout: float) -> tuple[str, str, list[str]]:
    """``(code, message, problems)`` of an error reply. A motorik error is a JSON ``{code,
    message[, problems]}``; Zenoh itself answers ``Timeout`` (plain text) for a queryable that
    never replied."""
    raw = err.payload.to_bytes()
    try:
        doc = decode_json(raw, what=f"{key}: error reply")
    except WireError:
        doc = None
    if isinstance(doc, dict) and isinstance(doc.get("message"), str):
        problems = doc.get("problems")
        problems = [str(p) for p in problems] if isinstance(problems, list) else []
        return str(doc.get("code", "error")), doc["message"], problems
    text = raw.decode("utf-8", errors="replace").strip()
    if text.lower() == "timeout":
        return "timeout", f"{key}: no reply within {timeout} s (the queryable is there but did not answer)", []
    return "error", f"{key}: error reply that is not a motorik error: {text[:200]!r}", []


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
