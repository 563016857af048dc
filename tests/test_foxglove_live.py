"""The live view: a real Foxglove WebSocket server on 127.0.0.1 and a real client speaking the protocol.

The client is a minimal RFC 6455 client on a standard-library socket (no websockets package),
so the test sees the exact frames a viewer gets: the handshake, the JSON ``serverInfo`` and
``advertise`` ops, a ``subscribe``, and binary ``messageData`` frames
(opcode 0x01, uint32 LE subscription id, uint64 LE log time [ns], payload).
Loopback only; every wait is bounded by a socket timeout or a deadline.
"""
from __future__ import annotations

import base64
import hashlib
import json
import os
import socket
import struct
import sys
import time

import numpy as np
import pytest

from motorik.runtime.io import free_port
from motorik.runtime.io.live import SUBPROTOCOL, FoxgloveLive, LiveViewError
from motorik.runtime.io.wire.schemas import EVENT, FRAME_TRANSFORMS, LOG, SCHEMAS, STATE, StateEncoder, WireError, schema_bytes
from motorik.errors import MotorikError

TIMEOUT = 5.0  # [s] longest wait for any one frame or condition
T0_NS = 1_700_000_000_000_000_000  # a fixed log-time origin, so expected stamps are exact
_WS_GUID = "258EAFA5-E914-47DA-95CA-C5AB0DC85B11"


@pytest.fixture
def fg():
    return pytest.importorskip("foxglove", reason="foxglove-sdk is not installed (pip install 'motorik[live]')")


class WsClient:
    """Just enough of a WebSocket client for the Foxglove protocol: text out, text/binary in."""

    def __init__(self, port: int, protocols=(SUBPROTOCOL, "foxglove.websocket.v1")):
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=TIMEOUT)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (
                f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                f"Sec-WebSocket-Protocol: {', '.join(protocols)}\r\n\r\n"
            ).encode()
        )
        self.buf = b""
        while b"\r\n\r\n" not in self.buf:
            self.buf += self._recv()
        head, _, self.buf = self.buf.partition(b"\r\n\r\n")
        lines = head.decode("latin-1").split("\r\n")
        self.status = lines[0]
        self.headers = {k.strip().lower(): v.strip() for k, _, v in (ln.partition(":") for ln in lines[1:])}
        self.expected_accept = base64.b64encode(hashlib.sha1((key + _WS_GUID).encode()).digest()).decode()

    def _recv(self) -> bytes:
        data = self.sock.recv(65536)
        if not data:
            raise EOFError("server closed the connection")
        return data

    def _exact(self, n: int) -> bytes:
        while len(self.buf) < n:
            self.buf += self._recv()
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def _send(self, opcode: int, data: bytes) -> None:
        # client frames must be masked (RFC 6455 5.3)
        mask = os.urandom(4)
        n = len(data)
        if n < 126:
            head = struct.pack(">BB", 0x80 | opcode, 0x80 | n)
        elif n < 65536:
            head = struct.pack(">BBH", 0x80 | opcode, 0x80 | 126, n)
        else:
            head = struct.pack(">BBQ", 0x80 | opcode, 0x80 | 127, n)
        masked = bytes(b ^ mask[i % 4] for i, b in enumerate(data))
        self.sock.sendall(head + mask + masked)

    def send_json(self, obj) -> None:
        self._send(0x1, json.dumps(obj).encode())

    def message(self) -> tuple[int, bytes]:
        """Next data message ``(opcode, payload)``: 1 text, 2 binary (pings answered, fragments joined)."""
        opcode, parts = None, []
        while True:
            b0, b1 = self._exact(2)
            op, n = b0 & 0x0F, b1 & 0x7F
            if n == 126:
                (n,) = struct.unpack(">H", self._exact(2))
            elif n == 127:
                (n,) = struct.unpack(">Q", self._exact(8))
            data = self._exact(n)  # server frames are unmasked
            if op == 0x9:
                self._send(0xA, data)
                continue
            if op == 0xA:
                continue
            if op == 0x8:
                raise EOFError(f"server sent close {data!r}")
            if op != 0x0:
                opcode = op
            parts.append(data)
            if b0 & 0x80:  # FIN
                return opcode, b"".join(parts)

    def text(self) -> dict:
        """Next text (JSON) op, skipping nothing: a binary frame here is a test failure."""
        op, data = self.message()
        assert op == 0x1, f"expected a JSON op, got a binary frame {data[:40]!r}"
        return json.loads(data)

    def advertised(self, topics: set[str]) -> dict[str, dict]:
        """Read ops until every topic in `topics` is advertised; ``{topic: channel}``."""
        channels: dict[str, dict] = {}
        deadline = time.monotonic() + TIMEOUT
        while not topics <= channels.keys():
            assert time.monotonic() < deadline, f"advertised only {sorted(channels)}"
            msg = self.text()
            if msg.get("op") == "advertise":
                channels.update({c["topic"]: c for c in msg["channels"]})
        return channels

    def data(self) -> tuple[int, int, bytes]:
        """Next ``messageData`` frame: ``(subscription id, log time [ns], payload)``."""
        op, data = self.message()
        while op == 0x1:  # e.g. a late advertise or status op: not data
            op, data = self.message()
        assert data[0] == 0x01, f"binary opcode {data[0]:#x}, expected messageData 0x01"
        sub, ts = struct.unpack_from("<IQ", data, 1)
        return sub, ts, data[13:]

    def close(self) -> None:
        self.sock.close()


def _wait(cond, what: str) -> None:
    deadline = time.monotonic() + TIMEOUT
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.002)


def _state_payloads(n: int) -> list[tuple[float, bytes]]:
    enc = StateEncoder()
    out = []
    for i in range(n):
        q = np.linspace(-1.0, 1.0, 7) + 0.1 * i
        t = round(0.001 * (i + 1), 9)
        out.append((t, enc.encode(t, "reach", [{"name": "reach", "phase": 1.0 - 0.1 * i}], q, -q, 2 * q,
                                  {"pose": 0.01 * i}, 1e-4, i % 2, 0)))
    return out


def test_viewer_gets_the_channels_and_byte_identical_state(fg):
    with FoxgloveLive("panda", port=free_port(), t0_ns=T0_NS) as live:
        client = WsClient(live.port)
        try:
            assert client.status.split()[1] == "101", client.status
            assert client.headers["sec-websocket-accept"] == client.expected_accept
            assert client.headers["sec-websocket-protocol"] == SUBPROTOCOL
            info = client.text()
            assert info["op"] == "serverInfo" and info["name"] == "motorik panda"

            # same topics, schema names and schema bytes as the MCAP log's channels
            expected = {"motorik/panda/state": STATE, "motorik/panda/tf": FRAME_TRANSFORMS,
                        "motorik/panda/events": EVENT, "motorik/panda/log": LOG}
            assert live.topics == {"state": "motorik/panda/state", "tf": "motorik/panda/tf",
                                   "events": "motorik/panda/events", "log": "motorik/panda/log"}
            channels = client.advertised(set(expected))
            for topic, schema in expected.items():
                ch = channels[topic]
                assert (ch["encoding"], ch["schemaEncoding"], ch["schemaName"]) == ("json", "jsonschema", schema)
                assert ch["schema"] == schema_bytes(schema).decode()
                assert json.loads(ch["schema"]) == SCHEMAS[schema]
            assert len({c["id"] for c in channels.values()}) == 4

            assert not live.subscribed("state")
            client.send_json({"op": "subscribe", "subscriptions": [{"id": 17, "channelId": channels["motorik/panda/state"]["id"]}]})
            _wait(lambda: live.subscribed("state"), "the state subscription")
            assert not live.subscribed("tf")

            sent = _state_payloads(5)
            for t, payload in sent:
                # unsubscribed channels in between: they must not reach this client
                live.tf(b'{"transforms":[]}', t)
                live.event(b'{"t":0.0,"kind":"transition","message":"x"}', t, "transition", "x")
                live.state(payload, t)
            got = [client.data() for _ in sent]
            assert [g[0] for g in got] == [17] * 5
            assert [g[1] for g in got] == [T0_NS + round(t * 1e9) for t, _ in sent]
            assert [g[2] for g in got] == [p for _, p in sent]  # byte-identical, in order
        finally:
            client.close()


def test_record_sink_sends_what_it_logs(fg, tmp_path):
    """Through RecordSink and a real Runtime: every live message equals the logged one,
    bytes and log time, on all four channels."""
    from motorik.robots import load_robot
    from motorik.runtime.io.log.mcap_log import McapLogger, read_messages
    from motorik.runtime.loop.tick import Runtime
    from motorik.runtime.io.sinks import RecordSink
    from motorik.tasks import load_skill

    robot = load_robot("panda")
    skill = load_skill(os.path.join(os.path.dirname(__file__), "..", "skills", "reach.yaml"))
    path = tmp_path / "run.mcap"
    ticks, tf_every = 10, 5
    with McapLogger(path, robot="panda") as logger, FoxgloveLive("panda", port=free_port(), t0_ns=logger.t0_ns) as live:
        client = WsClient(live.port)
        try:
            channels = client.advertised(set(live.topics.values()))
            subs = {i + 1: topic for i, topic in enumerate(sorted(live.topics.values()))}
            client.send_json({"op": "subscribe", "subscriptions": [
                {"id": i, "channelId": channels[topic]["id"]} for i, topic in subs.items()]})
            _wait(lambda: all(live.subscribed(k) for k in live.topics), "all four subscriptions")

            sink = RecordSink(robot.model, logger=logger, live=live, tf_every=tf_every)
            rt = Runtime(skill, robot, on_record=sink)
            for _ in range(ticks):
                rt.tick()
            sink.event(0.0105, "transition", "reach -> done")
            n = ticks + ticks // tf_every + 2  # states, link poses, the event and its Log mirror
            live_msgs = sorted((subs[s], ts, p) for s, ts, p in (client.data() for _ in range(n)))
        finally:
            client.close()
    logged = sorted((m.topic, m.log_time, m.data) for m in read_messages(path))
    assert len(logged) == n
    assert live_msgs == logged
    states = [json.loads(p) for topic, _, p in live_msgs if topic.endswith("/state")]
    assert [s["t"] for s in states] == pytest.approx(np.arange(ticks) * 1e-3)


def test_refuses_hosts_off_the_loopback(fg):
    port = free_port()
    for host in ("0.0.0.0", "localhost", "192.168.1.10", "::"):
        with pytest.raises(WireError, match="loopback"):
            FoxgloveLive("panda", host=host, port=port)
    # nothing was bound: had 0.0.0.0 been, this bind would fail with EADDRINUSE
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", port))
    for bad in (-1, 65536, "8765", True):
        with pytest.raises(WireError, match="port"):
            FoxgloveLive("panda", port=bad)
    with pytest.raises(WireError, match="robot"):
        FoxgloveLive("no/slash", port=port)


def test_busy_port_is_a_located_error_and_close_stops_serving(fg):
    live = FoxgloveLive("panda", port=free_port())
    port = live.port
    with pytest.raises(LiveViewError, match=f"127.0.0.1:{port}") as exc:
        FoxgloveLive("panda", port=port)
    assert isinstance(exc.value, MotorikError)
    client = WsClient(port)
    client.close()
    live.close()
    live.close()  # idempotent
    assert live.closed and not live.subscribed("state")
    live.state(b"{}", 0.0)  # a write after close is a no-op (a racing tick must not raise)
    live.event(b"{}", 0.0, "stopped", "")
    # the SDK stops its listener asynchronously: within a bounded time, connections are refused
    deadline = time.monotonic() + 5.0
    refused = False
    while not refused and time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=TIMEOUT).close()
            time.sleep(0.05)
        except OSError:
            refused = True
    assert refused, f"127.0.0.1:{port} still accepts connections 5 s after close()"
    # the port is free again for the next run
    FoxgloveLive("panda", port=port).close()


def test_missing_sdk_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "foxglove", None)  # `import foxglove` now raises ImportError
    with pytest.raises(LiveViewError, match=r"pip install 'motorik\[live\]'") as exc:
        FoxgloveLive("panda", port=free_port())
    assert isinstance(exc.value, MotorikError) and isinstance(exc.value.__cause__, ImportError)
