"""Idle TCP connections cannot lock out new clients (issue 24, item 6).

With >= 100 connections that never speak, a new client waited ~12 s: Zenoh handshakes at
most ``accept_pending`` (100) connections at once, each for up to ``accept_timeout`` (10 s).
The session now bounds a handshake in time and has room for more of them
(`session.ACCEPT_TIMEOUT_MS`, `session.ACCEPT_PENDING`). The loop's rate and status latency
under 150 idle connections renewed every 5 s are measured by ``bench/abuse.py --phases idleconn``.
A connection that never speaks does not even reach Zenoh (`accept_guard`: TCP_DEFER_ACCEPT).
"""
import contextlib
import json
import os
import socket
import sys
import time

import pytest

from motorik.runtime.io import Bus, endpoint, free_port, open_session, query_info
from motorik.runtime.io.wire.session import ACCEPT_PENDING, ACCEPT_TIMEOUT_MS, session_config


def test_the_handshake_is_bounded_and_has_room():
    cfg = session_config(listen="tcp/127.0.0.1:7601")
    assert json.loads(cfg.get_json("transport/unicast/accept_timeout")) == ACCEPT_TIMEOUT_MS <= 2000
    assert json.loads(cfg.get_json("transport/unicast/accept_pending")) == ACCEPT_PENDING >= 1000


@contextlib.contextmanager
def _robot_beside_idle(port: int, n: int, cfg=None):
    """A robot's session and bus on `port` (`cfg`: its config) with `n` connections that never send
    a byte of handshake; yields the list of those sockets."""
    robot = open_session(cfg) if cfg is not None else open_session(listen=endpoint(port))
    bus = Bus(robot, "panda")
    idle = []
    try:
        for _ in range(n):
            idle.append(socket.create_connection(("127.0.0.1", port), timeout=5.0))
        yield idle
    finally:
        for s in idle:
            s.close()
        bus.close()
        robot.close()


def test_a_new_client_is_answered_beside_150_idle_connections():
    port = free_port()
    with _robot_beside_idle(port, 150), open_session(connect=endpoint(port)) as client:
        # before the fix the session waited for a handshake slot, ~10 s, and this timed out
        assert query_info(client, "panda", timeout=5.0)["robot"] == "panda"


def _listener_defer(port: int) -> int:
    """TCP_DEFER_ACCEPT of this process's listening socket on `port` (-1: none found)."""
    from motorik.runtime.io.wire.accept_guard import _own_socket_fds, listening_inodes

    listening = listening_inodes()
    for inode, fd in _own_socket_fds().items():
        if inode in listening:
            s = socket.socket(fileno=os.dup(fd))
            try:
                if s.getsockname()[1] == port:
                    return s.getsockopt(socket.IPPROTO_TCP, socket.TCP_DEFER_ACCEPT)
            finally:
                s.close()
    return -1


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="TCP_DEFER_ACCEPT and /proc are Linux's")
def test_connections_that_never_speak_never_reach_zenoh():
    # Zenoh handshakes at most accept_pending connections at once and closes the rest at once; with
    # 4 slots, 12 silent connections would take them all and the client below would be turned away
    # (and each silent one, dropped at accept_timeout, costs a lingering close: accept_guard's docstring)
    from motorik.runtime.io.wire.accept_guard import DEFER_ACCEPT_S

    port = free_port()
    cfg = session_config(listen=endpoint(port))
    cfg.insert_json5("transport/unicast/accept_pending", "4")
    cfg.insert_json5("transport/unicast/accept_timeout", "20000")
    with _robot_beside_idle(port, 12, cfg):
        assert _listener_defer(port) >= DEFER_ACCEPT_S - 1  # the kernel rounds it to its retry schedule
        time.sleep(0.3)  # what the kernel hands over, Zenoh has taken by now
        with open_session(connect=endpoint(port)) as client:
            assert query_info(client, "panda", timeout=5.0)["robot"] == "panda"
