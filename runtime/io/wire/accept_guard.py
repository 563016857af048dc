"""Idle TCP connections kept in the kernel: ``TCP_DEFER_ACCEPT`` on a session's listeners.

Why: a connection that never speaks costs Zenoh a handshake slot until its ``accept_timeout``,
and then a close that blocks. Zenoh sets ``SO_LINGER`` (10 s) on every TCP link, so closing one
waits for the peer's acknowledgement of our FIN: ~4 ms (one kernel timer tick) on a 2-core VM.
Zenoh drops the timed-out links one after another on its acceptor thread, and while it does a
query on an established session waits too (measured with plain Zenoh 1.10, no motorik code: 150
idle connections left a querier without replies for 220-300 ms, 1 s after they were opened;
30 of them, 36-79 ms). Renewed every 5 s they put a status of the daemon 100-400 ms late.

``TCP_DEFER_ACCEPT`` is the kernel's answer (nginx's ``deferred``, Apache's ``AcceptFilter``): a
connection reaches ``accept()`` only once it has sent data, or when the deferral ends. A Zenoh
client (TCP or TLS) speaks first, right after connecting, so it is accepted at its first bytes;
one that never speaks is kept in the kernel's SYN queue for about `DEFER_ACCEPT_S` (the kernel
counts it in SYN-ACK retransmissions) and only then handed to Zenoh, which drops it after its
``accept_timeout``. Its client sees a connected socket that nobody answers. Measured here: 150
connections renewed every 5 s never reach Zenoh (the daemon's status under them: max 6-17 ms
against 360-390 ms without); 150 held idle reached it after 64 s with a 60 s deferral, and after
451 s with this module's 600 s.
While the SYN queue is full the kernel answers new clients with SYN cookies, so they still connect.

Zenoh opens its listening sockets itself and offers no socket options for them, so the option
is set on the listening sockets that appeared in this process while the session opened (found
by their inodes in ``/proc``). Linux only; elsewhere, or if ``/proc`` cannot be read, nothing is
changed and Zenoh's own ``accept_timeout``/``accept_pending`` remain the bound.
"""
from __future__ import annotations

import os
import socket

__all__ = ["DEFER_ACCEPT_S", "listening_inodes", "defer_accepts"]

# [s] a connection that has sent nothing waits this long in the kernel before Zenoh sees it: an
# attacker who holds idle connections gets one burst of lingering closes per 10 minutes, not one
# per accept_timeout
DEFER_ACCEPT_S = 600

_LISTEN = "0A"  # TCP_LISTEN in /proc/net/tcp's st column


def listening_inodes() -> set[int]:
    """Inodes of the TCP sockets in LISTEN state on this host (IPv4 and IPv6); empty off Linux."""
    out: set[int] = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            with open(table) as f:
                next(f, None)  # header
                for line in f:
                    cols = line.split()
                    if len(cols) > 9 and cols[3] == _LISTEN:
                        out.add(int(cols[9]))
        except OSError:
            continue
    return out


def _own_socket_fds() -> dict[int, int]:
    """``{inode: fd}`` of this process's sockets."""
    out: dict[int, int] = {}
    try:
        names = os.listdir("/proc/self/fd")
    except OSError:
        return out
    for name in names:
        try:
            target = os.readlink(f"/proc/self/fd/{name}")
        except OSError:
            continue  # closed meanwhile
        if target.startswith("socket:["):
            out[int(target[8:-1])] = int(name)
    return out


def defer_accepts(before: set[int], seconds: int = DEFER_ACCEPT_S) -> int:
    """Set ``TCP_DEFER_ACCEPT`` (`seconds`) on this process's listening TCP sockets that are not
    in `before` (:func:`listening_inodes` taken before the session opened); returns how many."""
    if not hasattr(socket, "TCP_DEFER_ACCEPT"):
        return 0
    new = listening_inodes() - before
    if not new:
        return 0
    done = 0
    for inode, fd in _own_socket_fds().items():
        if inode not in new:
            continue
        try:
            dup = socket.socket(fileno=os.dup(fd))  # a second descriptor: closing it leaves Zenoh's open
        except OSError:
            continue
        try:
            dup.setsockopt(socket.IPPROTO_TCP, socket.TCP_DEFER_ACCEPT, int(seconds))
            done += 1
        except OSError:
            pass  # not a TCP socket after all: leave it as it is
        finally:
            dup.close()
    return done
