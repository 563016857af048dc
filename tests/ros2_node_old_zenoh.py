"""The ROS 2 side of tests/test_ros2_zenoh_compat.py, run by the Python of an older eclipse-zenoh
(a venv of its own, made by the Makefile: nothing of motorik is importable here).

It is what a ROS 2 machine runs on the zenoh of its rmw_zenoh release: ``rmw_zenohd``'s router
(rmw_zenohd is built on zenoh-c, which bundles the Rust zenoh of the same version the Python
binding is built on) and a node's session behind it (a gossiping peer, as rmw_zenoh opens one),
a liveliness subscriber with history on the domain's graph and advanced subscribers on the exact
data keys (the transient-local one with history, late-publisher detection and recovery), as
tests/test_ros2_graph.py's stand-in does with motorik's own zenoh.

    python ros2_node_old_zenoh.py ROUTER_PORT DOMAIN JOINT_STATES_KEY ROBOT_DESCRIPTION_KEY

prints ``ready <eclipse-zenoh version>`` once everything is declared, waits for a line on
stdin (the run is over), then prints one JSON line: the liveliness keys seen, every sample as
base64 ``[payload, attachment]`` per topic, and how many /joint_states samples reached the
router itself. Loopback only; multicast scouting off.
"""
import base64
import importlib.metadata
import json
import os
import sys
import threading
import time

import zenoh
import zenoh.ext as zext

CAPACITY = 50_000
GOSSIP = {"scouting/multicast/enabled": False, "scouting/gossip/enabled": True, "scouting/gossip/multihop": False,
          "scouting/gossip/target": {"router": ["router", "peer"], "peer": ["router"]},
          "scouting/gossip/autoconnect": {"router": [], "peer": ["router", "peer"]},
          "timestamping/enabled": {"router": True, "peer": True, "client": True}}


def config(pairs: dict) -> zenoh.Config:
    cfg = zenoh.Config()
    for key, value in pairs.items():
        cfg.insert_json5(key, json.dumps(value))
    return cfg


def b64(z) -> str:
    return base64.b64encode(z.to_bytes() if z is not None else b"").decode()


def main() -> int:
    port, domain, js_key, desc_key = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]
    ep = f"tcp/127.0.0.1:{port}"
    # rmw_zenohd's defaults (DEFAULT_RMW_ZENOH_ROUTER_CONFIG), listening on loopback
    router = zenoh.open(config({"mode": "router", "listen/endpoints": [ep], "connect/endpoints": [],
                                "routing/router/peers_failover_brokering": False, **GOSSIP}))
    node = zenoh.open(config({"mode": "peer", "connect/endpoints": [ep], "listen/endpoints": ["tcp/127.0.0.1:0"],
                              **GOSSIP}))
    tokens, desc, lock = [], [], threading.Lock()

    def on_token(s):
        if s.kind == zenoh.SampleKind.PUT:
            with lock:
                tokens.append(str(s.key_expr))

    def on_desc(s):
        with lock:
            desc.append([b64(s.payload), b64(s.attachment)])

    lv = node.liveliness().declare_subscriber(f"@ros2_lv/{domain}/**", on_token, history=True)
    advanced = hasattr(zext, "declare_advanced_subscriber")
    if advanced:
        js = zext.declare_advanced_subscriber(node, js_key, zenoh.handlers.FifoChannel(CAPACITY))
        latched = zext.declare_advanced_subscriber(
            node, desc_key, on_desc, history=zext.HistoryConfig(detect_late_publishers=True, max_samples=1),
            recovery=zext.RecoveryConfig(heartbeat=True), subscriber_detection=True)
    else:  # the binding before 1.5 has no advanced subscriber (zenoh-c had it): plain ones, declared before the run
        js = node.declare_subscriber(js_key, zenoh.handlers.FifoChannel(CAPACITY))
        latched = node.declare_subscriber(desc_key, on_desc)
    at_router = router.declare_subscriber(js_key, zenoh.handlers.FifoChannel(CAPACITY))
    print("ready", importlib.metadata.version("eclipse-zenoh"), flush=True)
    sys.stdin.readline()
    time.sleep(0.5)  # the last samples in flight
    samples = []
    while (s := js.try_recv()) is not None:
        samples.append([b64(s.payload), b64(s.attachment)])
    routed = 0
    while at_router.try_recv() is not None:
        routed += 1
    with lock:
        out = {"tokens": list(tokens), "joint_states": samples, "robot_description": list(desc), "routed": routed,
               "advanced": advanced}
    print(json.dumps(out), flush=True)
    for x in (at_router, latched, js, lv):
        x.undeclare()
    node.close()
    router.close()
    return 0


if __name__ == "__main__":
    try:
        code = main()
    except BaseException as exc:  # zenoh's threads would keep a failed interpreter alive: say why, then end
        print(f"ros2_node_old_zenoh: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
        code = 1
    sys.stdout.flush()
    os._exit(code)
