"""Command bodies bounded by structure as well as bytes, refused before the tick's process sees them (issue 24, item 2).

A 3.8 MB ``status`` body of 330 000 keys stalled the loop 370-608 ms per query: it was decoded,
pickled to the tick's process and walked there. Now a control verb's body is refused by bytes
before decoding, and a load's body by structure after decoding, in the I/O process: the
daemon's command printer (which prints every command the tick's process handles) never sees
them, and the loop's rate under them is measured by ``bench/abuse.py --phases body``.
"""
import json

import pytest

from motorik.runtime.io import Keys, call
from motorik.runtime.io.wire import body_limits as L
from motorik.runtime.io.errors import WireError
from test_daemon import LOAD_TIMEOUT, start_daemon, stop


@pytest.mark.parametrize("body, limit, where", [
    ({f"k{i}": 1 for i in range(L.MAX_ITEMS + 1)}, "MAX_ITEMS", "body"),
    ({"value": list(range(L.MAX_ITEMS + 1))}, "MAX_ITEMS", "field 'value'"),
    ({"a": [[[[1]]]]}, "MAX_DEPTH", "field 'a'[0][0][0]"),
    ({f"k{i}": list(range(200)) for i in range(6)}, "MAX_TOTAL_ITEMS", "field 'k"),
    ({"x" * (L.MAX_KEY_CHARS + 1): 1}, "MAX_KEY_CHARS", "body"),
    ({"name": "x" * (L.MAX_STRING_CHARS + 1)}, "MAX_STRING_CHARS", "field 'name'"),
    ({"value": [1, 2 ** 60]}, "MAX_INT", "field 'value'[1]"),
])
def test_a_body_over_a_structural_limit_names_the_field_and_the_limit(body, limit, where):
    with pytest.raises(WireError) as e:
        L.check_structure(body, "set", "motorik/panda/cmd/set")
    msg = str(e.value)
    assert e.value.code == "too_large" and f"motorik.runtime.io.wire.body_limits.{limit} = " in msg, msg
    assert msg.startswith(f"motorik/panda/cmd/set: {where}"), msg


def test_bodies_at_the_limits_pass_and_a_loads_text_is_bounded_by_bytes_only():
    L.check_structure({f"k{i}": 1 for i in range(L.MAX_ITEMS)}, "set", "k")
    L.check_structure({"a": [[[1]]]}, "set", "k")  # depth 4: body, list, list, list
    L.check_structure({"value": [-(2 ** 53), 2 ** 53, 1.5e308]}, "set", "k")
    L.check_structure({"yaml": "x" * (1 << 20), "start": True}, "load", "k")  # skill text: its byte limit
    with pytest.raises(WireError, match="MAX_STRING_CHARS"):
        L.check_structure({"path": "x" * (L.MAX_STRING_CHARS + 1)}, "load", "k")
    with pytest.raises(WireError, match="expected a finite number"):
        L.check_structure({"value": [float("inf")]}, "set", "k")


def test_the_quote_bound_never_refuses_what_the_structure_allows():
    import orjson

    ok = {"yaml": 'a: "b"\nc: [\'"\', "\\\\"]\n' * 2000, **{f"k{i}": f"v{i}\\" for i in range(200)}}
    L.check_raw(orjson.dumps(ok), "k")  # escaped quotes in the text, values ending in a backslash
    with pytest.raises(WireError, match="at least 2050 strings"):
        L.check_raw(orjson.dumps({f"k{i}": "v" for i in range(1025)}), "k")


def test_the_separator_bound_never_refuses_what_the_structure_allows():
    import orjson

    # at the limits, with strings full of separators, escaped quotes and trailing backslashes
    text = 'a: [1, 2, {b: "3"}]\\n, [{' * 20000
    for body in ({"yaml": text, "start": True},
                 {f"k{i}": [f"v{i}\\", "x,[{" * 10, 1] for i in range(256)},
                 {"a": [[[j for j in range(255)] for _ in range(3)], *range(252)], "b": "\\,[{" * 1000}):
        raw = orjson.dumps(body)
        assert raw.count(b",") + raw.count(b"[") + raw.count(b"{") > 2 * L.MAX_TOTAL_ITEMS + 1  # the slow path
        L.check_structure(orjson.loads(raw), "load", "k")  # within every structural limit
        L.check_raw(raw, "k")
    # just over: one more element than the structure allows, every separator outside strings
    over = orjson.dumps({"a": list(range(L.MAX_TOTAL_ITEMS + 2)), "b": ["," * 50000]})
    with pytest.raises(WireError, match="separators outside strings"):
        L.check_raw(b"[" + over + b"," + over + b"]", "k")
    # a nesting bomb is refused before decoding (json.loads would recurse)
    with pytest.raises(WireError, match="100001 separators"):
        L.check_raw(b'{"a":' + b"[" * 100_000 + b"]" * 100_000 + b"}", "k")


def _big_object(keys: int) -> bytes:
    return b"{" + b",".join(b'"k%06d":1' % i for i in range(keys)) + b"}"


@pytest.fixture(scope="module")
def daemon(tmp_path_factory):
    proc, session = start_daemon(tmp_path_factory.mktemp("logs"))
    yield proc, session
    session.close()
    stop(proc)


def _error(session, verb, payload):
    replies = list(session.get(Keys("panda").cmd(verb), payload=payload, timeout=LOAD_TIMEOUT))
    assert len(replies) == 1 and replies[0].err is not None
    return json.loads(replies[0].err.payload.to_bytes())


def test_the_campaigns_bodies_are_refused_in_the_io_process(daemon):
    proc, session = daemon
    big = _big_object(330_000)  # 3.8 MB: under the load byte limit, over every other verb's
    assert 3.5e6 < len(big) < 4 << 20
    err = _error(session, "status", big)
    assert err["code"] == "too_large" and "body_limits.CONTROL_BODY_BYTES = 65536" in err["message"], err
    err = _error(session, "load", big)  # a load may be this large: refused by its quotes, before decoding
    assert err["code"] == "too_large" and "body: at least 330000 strings" in err["message"], err
    assert "MAX_TOTAL_ITEMS" in err["message"], err
    escaped = b"{" + b",".join(b'"k%06d\\\\":1' % i for i in range(1000)) + b"}"  # keys ending in an escaped backslash
    err = _error(session, "load", escaped)  # under the quote bound: decoded, then refused by its shape
    assert err["code"] == "too_large" and "body: 1000 keys" in err["message"] and "MAX_ITEMS" in err["message"], err
    err = _error(session, "load", b'{"yaml": "x", "a": [' + b"0," * 1_900_000 + b"0]}")  # the 1.9 M-element list
    assert err["code"] == "too_large" and "body: 1900003 separators outside strings" in err["message"], err  # not decoded
    call(session, "panda", "status", timeout=LOAD_TIMEOUT)
    stop(proc)
    out = proc.stdout.read()
    # the daemon prints a line for every command its tick's process handled: the plain status
    # calls only (start_daemon's and ours), none of the bodies
    lines = [ln for ln in out.splitlines() if " -> " in ln]
    assert lines and all(" status {} -> ok" in ln for ln in lines), out
