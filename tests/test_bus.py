"""motorik.runtime.io (session, keys, bus, rpc): safe sessions, keys, publishers, commands, info and liveliness on loopback."""
from __future__ import annotations

import json
import math
import threading
import time

import numpy as np
import pytest
import zenoh

from motorik.runtime.io import (
    Bus,
    CommandError,
    Keys,
    call,
    check_endpoint,
    endpoint,
    free_port,
    open_session,
    query_info,
    session_config,
)
from motorik.runtime.io.wire.schemas import (
    SCHEMAS,
    STATE,
    StateEncoder,
    WireError,
    decode_json,
    encode_json,
    schema_name_of_encoding,
)


def wait_for(pred, timeout=5.0, step=0.01):
    """Poll `pred` until true (readiness of a connection, not a speed assertion)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(step)
    return pred()


@pytest.fixture
def pair():
    """A listening session (the robot) and a connected one (a client) on a free port."""
    port = free_port()
    robot = open_session(listen=endpoint(port))
    client = open_session(connect=endpoint(port))
    assert wait_for(lambda: list(client.info.peers_zid())), "client never connected over loopback"
    yield robot, client
    client.close()
    robot.close()


def test_default_config_is_safe():
    cfg = session_config()
    assert json.loads(cfg.get_json("mode")) == "peer"
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
    assert json.loads(cfg.get_json("scouting/gossip/enabled")) is False
    assert json.loads(cfg.get_json("timestamping/enabled")) is True
    # zenoh's own default listens on tcp/[::]:0 (every interface); ours listens nowhere
    assert json.loads(cfg.get_json("listen/endpoints")) == []
    cfg = session_config(listen="tcp/127.0.0.1:7001", connect=["tcp/127.0.0.1:7002"])
    assert json.loads(cfg.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7001"]
    assert json.loads(cfg.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7002"]


@pytest.mark.parametrize("ep", ["tcp/0.0.0.0:7447", "tcp/192.168.1.2:7447", "udp/127.0.0.1:7447", "tcp/[::]:0"])
def test_off_host_endpoints_are_refused_without_opt_in(ep):
    with pytest.raises(WireError, match="leaves the loopback"):
        check_endpoint(ep, field="listen")
    with pytest.raises(WireError, match="connect: .*leaves the loopback"):
        session_config(connect=ep)
    assert check_endpoint(ep, allow_remote=True) == ep


@pytest.mark.parametrize("ep", ["127.0.0.1:7447", "tcp/127.0.0.1", "tcp/127.0.0.1:99999", "serial/dev"])
def test_malformed_endpoints_name_the_field(ep):
    with pytest.raises(WireError, match="^listen: "):
        check_endpoint(ep, field="listen")


def test_config_file_is_honoured_and_completed(tmp_path):
    f = tmp_path / "z.json5"
    f.write_text('{ // a client of some router\n mode: "client", connect: { endpoints: ["tcp/127.0.0.1:7999"] },\n'
                 ' scouting: { gossip: { enabled: true } } }')
    cfg = session_config(f)
    assert json.loads(cfg.get_json("mode")) == "client"
    assert json.loads(cfg.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7999"]
    assert json.loads(cfg.get_json("scouting/gossip/enabled")) is True  # explicit opt-in kept
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False  # unset -> safe default
    assert json.loads(cfg.get_json("listen/endpoints")) == []
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: peer, }")
    with pytest.raises(WireError, match=r"config: .*bad\.json5"):
        session_config(bad)
    with pytest.raises(WireError, match="no such file"):
        session_config(tmp_path / "missing.json5")


def test_busy_port_is_reported():
    port = free_port()
    with open_session(listen=endpoint(port)):
        with pytest.raises(WireError, match="cannot open the Zenoh session"):
            open_session(listen=endpoint(port))


def test_keys():
    k = Keys("panda")
    assert (k.state, k.events, k.info, k.alive, k.cmd("start")) == (
        "motorik/panda/state", "motorik/panda/events", "motorik/panda/info", "motorik/panda/alive", "motorik/panda/cmd/start")
    assert Keys("panda", "replay").state == "replay/motorik/panda/state"
    for bad in ("pan/da", "a*", "", "x y"):
        with pytest.raises(WireError, match="robot: "):
            Keys(bad)
    with pytest.raises(WireError, match="verb: "):
        k.cmd("**")


def _record(enc, i, q):
    return enc.encode(i * 1e-3, "reach", [{"name": "reach", "phase": 1.0 - i / 10}], q, -q, 2 * q,
                      {"reach": 0.5 / (i + 1)}, 1e-4, 0, i)


def test_state_encoder_round_trip_is_exact():
    rng = np.random.default_rng(0)
    q = rng.normal(size=7)
    doc = json.loads(_record(StateEncoder(), 3, q))
    assert set(SCHEMAS[STATE]["required"]) <= set(doc) == set(SCHEMAS[STATE]["properties"])
    assert doc["stamp_ns"] is None and doc["poses"] == {}  # given by the sink (a tick's wall clock, its frames)
    assert doc["q"] == q.tolist() and doc["qd"] == (-q).tolist() and doc["u"] == (2 * q).tolist()  # exact repr
    assert doc["active"] == [{"name": "reach", "phase": 0.7}] and doc["overruns"] == 3
    # pairs are accepted for `active`, NaN becomes null (JSON has no NaN)
    q[2] = math.nan
    doc = json.loads(StateEncoder().encode(0.0, None, [("hold", None)], q, q, q, {"e": math.inf}, None, 1, 0))
    assert doc["q"][2] is None and doc["errors"]["e"] is None and doc["active"] == [{"name": "hold", "phase": None}]
    assert doc["q"][0] == q[0]


def test_state_and_events_arrive_with_declared_encoding_and_qos(pair):
    robot, client = pair
    got: list[zenoh.Sample] = []
    k = Keys("panda")
    subs = [client.declare_subscriber(key, got.append) for key in (k.state, k.events)]
    bus = Bus(robot, "panda")
    enc = StateEncoder()
    q = np.linspace(0.0, 0.6, 7)
    sent = [_record(enc, i, q) for i in range(20)]
    assert wait_for(lambda: bus._state_pub.matching_status.matching), "subscriber never matched"
    for p in sent:
        bus.publish_state(p)
        time.sleep(1e-3)  # the loop's pace: 1 kHz
    ev = bus.publish_event(0.02, "transition", "reach -> hold", source="reach", target="hold")
    assert wait_for(lambda: any(str(s.key_expr) == k.events for s in got))
    time.sleep(0.2)  # let any state still in flight arrive
    states = [s for s in got if str(s.key_expr) == k.state]
    payloads = [s.payload.to_bytes() for s in states]
    # DROP may shed samples when the machine is saturated (that is its job: the tick never
    # waits); what arrives is byte-identical and in order. On an idle loopback all 20 arrive;
    # tolerance: at least 10 of 20 under CPU contention from a parallel test run.
    assert len(payloads) >= 10
    it = iter(sent)
    assert all(p in it for p in payloads)  # an in-order subsequence of what was sent
    assert str(states[0].encoding) == "application/json;motorik.State"
    assert schema_name_of_encoding(str(states[0].encoding)) == STATE
    assert states[0].congestion_control == zenoh.CongestionControl.DROP  # never stalls the tick
    assert states[0].timestamp is not None  # timestamping on
    (event,) = [s for s in got if str(s.key_expr) == k.events]
    assert event.payload.to_bytes() == ev
    assert event.congestion_control == zenoh.CongestionControl.DROP  # a stopped subscriber stalls nobody
    assert str(event.encoding) == "application/json;motorik.Event"
    assert json.loads(ev) == {"t": 0.02, "kind": "transition", "message": "reach -> hold", "source": "reach",
                              "target": "hold", "seq": 1}
    for s in subs:
        s.undeclare()
    bus.close()


def _handler(calls):
    def handle(verb, body):
        calls.append((verb, body))
        if verb == "status":
            return {"running": False, "calls": len(calls)}
        if verb == "set":
            if "name" not in body:
                raise WireError("cmd/set: body.name: missing; expected the parameter name")
            return {body["name"]: body.get("value")}
        if verb == "crash":
            raise ZeroDivisionError("boom")
        return None
    return handle


@pytest.mark.parametrize("threaded", [True, False])
def test_commands_reply_and_survive_bad_payloads(pair, threaded):
    robot, client = pair
    bus = Bus(robot, "panda")
    calls: list = []
    bus.serve(_handler(calls), verbs=["status", "set", "start", "crash"], threaded=threaded)
    stop = threading.Event()
    if not threaded:  # the tick's safe point, polled from "our" thread
        poller = threading.Thread(target=lambda: [bus.poll() or stop.wait(0.002) for _ in iter(stop.is_set, True)])
        poller.start()
    try:
        assert call(client, "panda", "status", timeout=5.0) == {"running": False, "calls": 1}
        assert call(client, "panda", "set", {"name": "goal", "value": [0.1, 0.2]}) == {"goal": [0.1, 0.2]}
        assert calls[-1] == ("set", {"name": "goal", "value": [0.1, 0.2]})  # request_id is stripped
        with pytest.raises(CommandError, match=r"body\.name: missing") as e:
            call(client, "panda", "set", {"value": 1})
        assert e.value.code == "bad_request"
        with pytest.raises(CommandError, match="unknown verb 'fly'") as e:
            call(client, "panda", "fly")
        assert e.value.code == "unknown_verb"
        with pytest.raises(CommandError, match="ZeroDivisionError: boom") as e:
            call(client, "panda", "crash")
        assert e.value.code == "internal"
        # raw malformed payloads: error replies naming what is wrong, with the request id echoed
        for payload, pattern in [(b'{"name": ', "line 1 column 10"), (b"[1, 2]", "expected a JSON object, got list"),
                                 (b"\xff\xfe", "not UTF-8"), (b'{"request_id": [1]}', "request_id: expected a string")]:
            (reply,) = list(client.get(Keys("panda").cmd("set"), payload=payload, timeout=5.0))
            assert reply.ok is None
            err = decode_json(reply.err.payload.to_bytes())
            assert err["code"] == "bad_request" and pattern in err["message"], err
            assert str(reply.err.encoding) == "application/json;motorik.Error"
        (reply,) = list(client.get(Keys("panda").cmd("status"), payload=encode_json({"request_id": "abc"}), timeout=5.0))
        doc = decode_json(reply.ok.payload.to_bytes())
        assert doc["ok"] is True and doc["request_id"] == "abc" and str(reply.ok.encoding) == "application/json;motorik.Reply"
        # ... and the robot still answers
        assert call(client, "panda", "status")["running"] is False
    finally:
        stop.set()
        if not threaded:
            poller.join()
        bus.close()


def test_call_without_robot_times_out(pair):
    _, client = pair
    with pytest.raises(CommandError, match="no reply within 0.3 s") as e:
        call(client, "nobody", "status", timeout=0.3)
    assert e.value.code == "timeout"


def test_info_and_liveliness(pair):
    robot, client = pair
    bus = Bus(robot, "panda", info={"dof": 7, "joints": [f"j{i}" for i in range(7)]})
    bus.serve(lambda verb, body: None, verbs=["status"])
    info = query_info(client, "panda", timeout=5.0)
    assert info["robot"] == "panda" and info["dof"] == 7
    assert info["keys"]["state"] == {"key": "motorik/panda/state", "kind": "publication",
                                     "encoding": "application/json;motorik.State", "congestion": "drop"}
    assert info["keys"]["cmd"]["verbs"] == ["status"]
    assert info["schemas"][STATE]["required"] == SCHEMAS[STATE]["required"]
    alive = lambda: [str(r.ok.key_expr) for r in client.liveliness().get("motorik/*/alive", timeout=2.0) if r.ok]  # noqa: E731
    assert wait_for(lambda: alive() == ["motorik/panda/alive"])
    bus.close()
    assert wait_for(lambda: alive() == [])  # the token goes with the bus


def test_echo_prints_samples(tmp_path):
    """`motorik echo KEY --count N --connect EP` in another process prints N payloads, one per line."""
    import subprocess
    import sys

    port = free_port()
    with open_session(listen=endpoint(port)) as robot, Bus(robot, "panda") as bus:
        proc = subprocess.Popen([sys.executable, "-m", "motorik.runtime.cli", "echo", "motorik/panda/state",
                                 "--count", "3", "--connect", endpoint(port)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        enc, q = StateEncoder(), np.arange(7.0)
        sent = []
        i = 0
        while proc.poll() is None and i < 20000:  # publish until echo has had its three
            if bus._state_pub.matching_status.matching:
                sent.append(_record(enc, i, q))
                bus.publish_state(sent[-1])
                i += 1
            time.sleep(0.002)
        out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    lines = out.splitlines()
    assert len(lines) == 3
    # byte-identical samples, in order (state is DROP: under load one may be shed in between)
    idx = [sent.index(ln.encode()) for ln in lines]
    assert idx == sorted(idx) and len(set(idx)) == 3


def test_call_to_a_queryable_that_never_replies_is_a_timeout(pair):
    robot, client = pair
    held = []  # the queryable keeps its queries and never answers
    q = robot.declare_queryable(Keys("panda").cmd("status"), held.append)
    try:
        with pytest.raises(CommandError, match="did not answer") as e:
            call(client, "panda", "status", timeout=0.5)
        assert e.value.code == "timeout"  # not a JSON decode error of zenoh's own "Timeout" reply
    finally:
        held.clear()
        q.undeclare()


def test_an_error_raised_through_a_safe_point_is_answered_at_once(pair):
    """A handler that hands the command to another thread and re-raises its error there (as the
    daemon's safe point does) keeps the exception in a reference cycle with its frame; the
    query must still be finished at once, not when the client's timeout ends."""
    robot, client = pair
    bus = Bus(robot, "panda")

    def at_safe_point(verb, body):
        box = {}

        def action():
            try:
                raise WireError("cmd/start: no skill loaded", code="conflict")
            except WireError as exc:
                box["error"] = exc

        t = threading.Thread(target=action)
        t.start()
        t.join()
        raise box["error"]  # box -> exception -> traceback -> this frame -> box: a cycle

    bus.serve(at_safe_point, verbs=["start"])
    import gc

    gc.disable()  # the cycle must not be what finishes the query
    try:
        assert wait_for(lambda: bool(list(client.get(Keys("panda").cmd("start"), timeout=2.0))))
        t0 = time.monotonic()
        replies = list(client.get(Keys("panda").cmd("start"), payload=b"{}", timeout=10.0))
        elapsed = time.monotonic() - t0
    finally:
        gc.enable()
        bus.close()
    assert len(replies) == 1 and replies[0].err is not None  # no second, "Timeout" reply
    assert decode_json(replies[0].err.payload.to_bytes())["code"] == "conflict"
    assert elapsed < 5.0, elapsed  # answered at once, not after the 10 s timeout


def test_a_remote_listener_needs_tls_and_a_password_or_insecure(tmp_path):
    from motorik.runtime.io.wire.session import insecure_listeners

    for kw in ({"listen": "tcp/0.0.0.0:7601", "allow_remote": True}, {"listen": "tls/0.0.0.0:7601", "allow_remote": True}):
        with pytest.raises(WireError, match="accepts other machines without TLS and user/password authentication") as e:
            session_config(**kw)
        assert e.value.code == "insecure" and "--insecure" in str(e.value)
    cfg = session_config(listen="tcp/0.0.0.0:7601", insecure=True)  # explicit: accepted, and named as insecure
    assert insecure_listeners(cfg) == ["tcp/0.0.0.0:7601"]
    plain = tmp_path / "plain.json5"
    plain.write_text('{ listen: { endpoints: ["tcp/0.0.0.0:7601"] } }')
    with pytest.raises(WireError, match="tcp/0.0.0.0:7601 accepts other machines"):
        session_config(plain)  # a config file does not bypass it
    secure = tmp_path / "secure.json5"
    secure.write_text('{ listen: { endpoints: ["tls/0.0.0.0:7601"] }, transport: { link: { tls: { '
                      'listen_certificate: "/x/robot.pem", listen_private_key: "/x/robot.key" } }, '
                      'auth: { usrpwd: { dictionary_file: "/x/users.txt" } } } }')
    assert insecure_listeners(session_config(secure)) == []
    assert insecure_listeners(session_config(listen="tcp/127.0.0.1:7601")) == []
