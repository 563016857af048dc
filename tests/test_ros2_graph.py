"""motorik's ROS 2 mirror seen from a ROS 2 graph (issue 25): a router configured as rmw_zenohd
ships it, a stand-in of a ROS 2 node behind it, for each supported distro's key form.

The stand-in is what rmw_zenoh does (sources of the released rmw_zenoh_cpp: Humble 0.1.9,
Jazzy 0.2.10, Kilted 0.6.7, Rolling 0.12.0): a peer session with gossip scouting connected to
the router (DEFAULT_RMW_ZENOH_SESSION_CONFIG), a graph built from liveliness tokens parsed as
``liveliness_utils.cpp`` parses them, subscriptions on the exact data key of the topic's type
and hash (an advanced subscriber with history for a transient-local topic), the publisher GID
of each sample matched against the graph (XXH3-128 of the token) and the CDR decoded with
rosbags' typestore of that distro. The router has rmw_zenohd's defaults (DEFAULT_RMW_ZENOH_
ROUTER_CONFIG: ``peers_failover_brokering: false``), listening on 127.0.0.1 instead of [::].
Everything stays on loopback; multicast scouting is off everywhere.
"""
from __future__ import annotations

import json
import re
import struct
import subprocess
import sys
import threading
import time

import pytest
import zenoh
import zenoh.ext as zext
from rosbags.typesys import Stores, get_typestore

from motorik.runtime.io import endpoint, free_port
from motorik.runtime.io.ros2 import messages as ros2

STORES = {"humble": Stores.ROS2_HUMBLE, "jazzy": Stores.ROS2_JAZZY, "kilted": Stores.ROS2_KILTED,
          "rolling": Stores.LATEST}
JS_CAPACITY = 50_000  # /joint_states samples a stand-in node holds
SECONDS = 2.0  # of real time at 1 kHz per distro


def motorik_run(seconds: float, *args: str) -> tuple[int, subprocess.CompletedProcess]:
    """``motorik run reach`` in real time in its own process (as a user runs it: the ROS node
    here shares no interpreter with it); its tick count and the finished process."""
    out = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", "run", "reach", "--duration", str(seconds),
                          "--no-log", "--no-plot", "--listen", endpoint(free_port()), *args],
                         capture_output=True, text=True, timeout=120)
    m = re.search(r"(\d+) ticks", out.stdout)
    assert out.returncode == 0 and m, out.stdout + out.stderr
    return int(m[1]), out


def router_subscriber(router: zenoh.Session, distro: str, domain: int):
    """What reaches the router itself on /joint_states (delivered in its process: no queue of its
    own to drop from), held in a channel."""
    return router.declare_subscriber(ros2.data_key("/joint_states", ros2.JOINT_STATE, domain, distro),
                                     zenoh.handlers.FifoChannel(JS_CAPACITY))


def drained(sub) -> int:
    """How many samples wait in `sub`'s channel (taken out)."""
    n = 0
    while sub.try_recv() is not None:
        n += 1
    return n


def _config(pairs: dict) -> zenoh.Config:
    cfg = zenoh.Config()
    for key, value in pairs.items():
        cfg.insert_json5(key, json.dumps(value))
    return cfg


def rmw_zenohd(port: int) -> zenoh.Session:
    """A router with rmw_zenohd's default configuration (listening on loopback)."""
    return zenoh.open(_config({
        "mode": "router", "listen/endpoints": [endpoint(port)], "connect/endpoints": [],
        "scouting/multicast/enabled": False,
        "scouting/gossip/enabled": True, "scouting/gossip/multihop": False,
        "scouting/gossip/target": {"router": ["router", "peer"], "peer": ["router"]},
        "scouting/gossip/autoconnect": {"router": [], "peer": ["router", "peer"]},
        "routing/router/peers_failover_brokering": False,
        "timestamping/enabled": {"router": True, "peer": True, "client": True},
    }))


def ros2_node_session(router_port: int) -> zenoh.Session:
    """A session as rmw_zenoh opens one for a ROS 2 context: a gossiping peer connected to the router."""
    return zenoh.open(_config({
        "mode": "peer", "connect/endpoints": [endpoint(router_port)], "listen/endpoints": ["tcp/127.0.0.1:0"],
        "scouting/multicast/enabled": False,
        "scouting/gossip/enabled": True, "scouting/gossip/multihop": False,
        "scouting/gossip/target": {"router": ["router", "peer"], "peer": ["router"]},
        "scouting/gossip/autoconnect": {"router": [], "peer": ["router", "peer"]},
        "timestamping/enabled": {"router": True, "peer": True, "client": True},
    }))


def parse_token(key: str) -> dict:
    """A liveliness token as rmw_zenoh's ``Entity::make(keyexpr)`` reads it (liveliness_utils.cpp)."""
    parts = key.split("/")
    assert parts[0] == "@ros2_lv" and len(parts) in (9, 13), key
    demangle = lambda s: s.replace("%", "/")
    entity = {"domain": int(parts[1]), "zid": parts[2], "nid": parts[3], "id": parts[4], "kind": parts[5],
              "enclave": demangle(parts[6]), "namespace": demangle(parts[7]), "node": demangle(parts[8])}
    if len(parts) == 13:
        q = parts[12].split(":")
        assert len(q) == 6, parts[12]  # reliability:durability:history,depth:deadline:lifespan:liveliness
        history = q[2].split(",")
        entity.update(topic=demangle(parts[9]), type=parts[10], hash=parts[11], qos=parts[12],
                      reliable=q[0] in ("", "1"), transient_local=q[1] == "1",
                      depth=int(history[1]) if history[1] else ros2.RMW_ZENOH_DEFAULT_DEPTH)
        entity["gid"] = ros2.entity_gid(key)
    return entity


class StandInNode:
    """The ROS 2 node: a graph from tokens, subscriptions like rmw_zenoh's on the exact keys."""

    def __init__(self, session: zenoh.Session, distro: str, domain: int):
        self.session, self.distro, self.domain = session, distro, domain
        self.store = get_typestore(STORES[distro])
        self.tokens: dict[str, dict] = {}
        self.samples: dict[str, list] = {"/joint_states": [], "/robot_description": []}
        self.lock = threading.Lock()
        self._lv = session.liveliness().declare_subscriber(f"@ros2_lv/{domain}/**", self._on_token, history=True)
        js_key = ros2.data_key("/joint_states", ros2.JOINT_STATE, domain, distro)
        desc_key = ros2.data_key("/robot_description", ros2.STRING, domain, distro)
        # samples wait in a channel on the Rust side (a Python callback per sample would need the
        # interpreter lock on zenoh's receive thread: a busy test process then drops, not motorik)
        self._js = zext.declare_advanced_subscriber(session, js_key, zenoh.handlers.FifoChannel(JS_CAPACITY))
        self._subs = [
            self._js,
            # transient local, reliable, depth 1: history from late publishers, recovery on heartbeats
            zext.declare_advanced_subscriber(
                session, desc_key, lambda s: self._on_sample("/robot_description", s),
                history=zext.HistoryConfig(detect_late_publishers=True, max_samples=1),
                recovery=zext.RecoveryConfig(heartbeat=True), subscriber_detection=True),
        ]

    def _on_token(self, s) -> None:
        if s.kind == zenoh.SampleKind.PUT:
            with self.lock:
                self.tokens[str(s.key_expr)] = parse_token(str(s.key_expr))

    def _on_sample(self, topic: str, s) -> None:
        att = s.attachment.to_bytes() if s.attachment is not None else b""
        with self.lock:
            self.samples[topic].append((s.payload.to_bytes(), att))

    def joint_states(self) -> list:
        """Every /joint_states sample received so far: (CDR payload, attachment)."""
        while (s := self._js.try_recv()) is not None:
            self._on_sample("/joint_states", s)
        return list(self.samples["/joint_states"])

    def publishers(self) -> dict[str, dict]:
        with self.lock:
            return {e["topic"]: e for e in self.tokens.values() if e["kind"] == "MP"}

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self._lv.undeclare()


@pytest.fixture
def graph():
    port = free_port()
    router = rmw_zenohd(port)
    node_session = ros2_node_session(port)
    yield port, node_session, router
    node_session.close()
    router.close()


@pytest.mark.parametrize("distro", ros2.DISTROS)
def test_a_ros2_node_behind_rmw_zenohd_receives_the_mirror(graph, distro):
    port, session, router = graph
    node = StandInNode(session, distro, domain=3)
    at_router = router_subscriber(router, distro, 3)
    try:
        ticks, _ = motorik_run(SECONDS, "--ros2", "--ros2-domain", "3", "--ros2-distro", distro,
                               "--ros2-router", endpoint(port))
        time.sleep(0.5)  # the last samples in flight
        pubs = node.publishers()
        got = node.joint_states()
        desc = list(node.samples["/robot_description"])
        routed = drained(at_router)
    finally:
        node.close()
        at_router.undeclare()
    # the graph: motorik's node and its five publishers, with this distro's types, hashes and QoS
    nodes = [e for e in node.tokens.values() if e["kind"] == "NN"]
    assert [e["node"] for e in nodes] == ["motorik_panda"]
    assert set(pubs) == {"/joint_states", "/tf", "/tf_static", "/clock", "/robot_description"}, pubs
    assert pubs["/tf_static"]["transient_local"] and not pubs["/clock"]["reliable"]
    js = pubs["/joint_states"]
    assert js["type"] == "sensor_msgs::msg::dds_::JointState_"
    assert js["hash"] == ("TypeHashNotSupported" if distro == "humble" else ros2.TYPE_HASHES[ros2.JOINT_STATE])
    assert js["reliable"] and not js["transient_local"] and js["depth"] == 10
    rd = pubs["/robot_description"]
    assert rd["transient_local"] and rd["depth"] == 1
    # the state records reach the router and the node behind it, each decodable by this distro's
    # message definitions, each from the publisher the graph knows (its GID), in order. Every hop
    # forwards with the samples' own congestion control (DROP, as rmw_zenoh's keep-last publishers
    # do): at load 7 on 2 cores 0.1-14 % were dropped on the way, so the test asks half (the finding
    # was 0, as without the router option below); the 99.9 % is a figure for a quiet machine.
    assert 0.5 * ticks <= routed <= ticks, (routed, ticks)
    assert 0.5 * ticks <= len(got) <= ticks, (len(got), ticks)
    seqs = []
    for payload, att in got:
        msg = node.store.deserialize_cdr(payload, ros2.JOINT_STATE)
        assert len(msg.name) == len(msg.position) == 9  # the arm's seven joints and the two locked fingers
        seq, _stamp, n = struct.unpack_from("<qqB", att)
        assert n == 16 and att[17:] == js["gid"]
        seqs.append(seq)
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    # the URDF, latched: the node subscribed before the run and got it once
    (payload, att), = desc
    text = node.store.deserialize_cdr(payload, ros2.STRING).data
    assert text.lstrip().startswith("<") and "panda_joint1" in text and att[17:] == rd["gid"]


def test_a_late_ros2_node_still_gets_the_robot_description(graph):
    """Transient local: a node that joins after the URDF was published gets it from the cache."""
    port, session, _ = graph
    proc = subprocess.Popen([sys.executable, "-m", "motorik.runtime.cli", "run", "reach", "--duration", "4",
                             "--no-log", "--no-plot", "--listen", endpoint(free_port()), "--ros2", "--ros2-domain", "4",
                             "--ros2-router", endpoint(port)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    node = None
    try:
        # the mirror is up once its node's token reaches the graph; the URDF went out with it
        watcher = StandInNode(session, "jazzy", domain=4)
        deadline = time.monotonic() + 60
        while "/joint_states" not in watcher.publishers():
            assert time.monotonic() < deadline and proc.poll() is None, "the mirror never joined the graph"
            time.sleep(0.05)
        watcher.close()
        time.sleep(0.5)
        node = StandInNode(session, "jazzy", domain=4)  # the late joiner
        deadline = time.monotonic() + 2.0
        while not node.samples["/robot_description"] and time.monotonic() < deadline:
            time.sleep(0.05)
        late = list(node.samples["/robot_description"])
    finally:
        if node is not None:
            node.close()
        out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, out + err
    assert len(late) == 1 and "panda_joint1" in node.store.deserialize_cdr(late[0][0], ros2.STRING).data


def test_without_the_router_option_a_default_ros2_node_hears_nothing(graph):
    """The issue's finding, kept as the control: the mirror on the run's own peer session,
    connected to the router, reaches no peer behind rmw_zenohd's defaults."""
    port, session, _ = graph
    node = StandInNode(session, "jazzy", domain=5)
    try:
        ticks, _ = motorik_run(1.0, "--ros2", "--ros2-domain", "5", "--connect", endpoint(port))
        time.sleep(0.5)
        got = len(node.joint_states())
    finally:
        node.close()
    assert ticks > 900 and got == 0, got
