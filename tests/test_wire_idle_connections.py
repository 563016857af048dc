"""Idle TCP connections cannot lock out new clients (issue 24, item 6).

With >= 100 connections that never speak, a new client waited ~12 s: Zenoh handshakes at
most ``accept_pending`` (100) connections at once, each for up to ``accept_timeout`` (10 s).
The session now bounds a handshake in time and has room for more of them
(`session.ACCEPT_TIMEOUT_MS`, `session.ACCEPT_PENDING`). The loop's rate and status latency
under 150 idle connections renewed every 5 s are measured by ``bench/abuse.py --phases idleconn``.
"""
import json
import socket

from motorik.runtime.io import Bus, endpoint, free_port, open_session, query_info
from motorik.runtime.io.wire.session import ACCEPT_PENDING, ACCEPT_TIMEOUT_MS, session_config


def test_the_handshake_is_bounded_and_has_room():
    cfg = session_config(listen="tcp/127.0.0.1:7601")
    assert json.loads(cfg.get_json("transport/unicast/accept_timeout")) == ACCEPT_TIMEOUT_MS <= 2000
    assert json.loads(cfg.get_json("transport/unicast/accept_pending")) == ACCEPT_PENDING >= 1000


def test_a_new_client_is_answered_beside_150_idle_connections():
    port = free_port()
    robot = open_session(listen=endpoint(port))
    bus = Bus(robot, "panda")
    idle = []
    try:
        for _ in range(150):  # connected, never a byte of handshake
            idle.append(socket.create_connection(("127.0.0.1", port), timeout=5.0))
        with open_session(connect=endpoint(port)) as client:
            # before the fix the session waited for a handshake slot, ~10 s, and this timed out
            assert query_info(client, "panda", timeout=5.0)["robot"] == "panda"
    finally:
        for s in idle:
            s.close()
        bus.close()
        robot.close()
