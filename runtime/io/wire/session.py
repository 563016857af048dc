"""Safe Zenoh sessions: peer mode, multicast and gossip scouting off, loopback endpoints only.

Anything else is opt-in: a json5 config file (see ``runtime/config/README.md`` for TLS +
user/password + access control) or ``allow_remote=True`` for a non-loopback endpoint given
as a flag.

Remote means authenticated, both ways: a session that *listens* on a non-loopback address
must do so over TLS (``tls``/``quic`` with a listen certificate) with user/password
authentication, and one that *connects* to a non-loopback address (a router, another peer)
must do so over TLS that verifies the other end (a root CA certificate) with a user and a
password, or it is refused: an outbound link carries the same commands as an inbound one
(a third party at a plain-TCP router could load and start a skill). ``insecure=True``
(``--insecure``) accepts such an endpoint without them, as an explicit choice:
:func:`insecure_listeners` and :func:`insecure_connectors` name them so the caller can warn at
start and say so in ``info``.
"""
from __future__ import annotations

import json
import os
import re
import socket
from pathlib import Path
from typing import Iterable

import zenoh

from ..errors import WireError
from . import accept_guard
from .keys import LOOPBACK
from .schemas import encoding_of

__all__ = ["DEFAULT_PORT", "LOOPBACK", "free_port", "endpoint", "check_endpoint", "session_config", "open_session",
           "zenoh_encoding", "insecure_listeners", "insecure_connectors", "insecure_endpoints", "listen_endpoints",
           "connect_endpoints", "INSECURE_WARNING"]

DEFAULT_PORT = 7447
ACCEPT_TIMEOUT_MS = 1000  # [ms] a connection gets to finish its Zenoh handshake (Zenoh's default: 10 000)
ACCEPT_PENDING = 1024  # connections in their handshake at once (Zenoh's default: 100); the rest wait in the kernel

_DEFAULTS = zenoh.Config()
_ENDPOINT = re.compile(r"^(?P<proto>tcp|tls|quic|udp)/(?P<host>\[[0-9a-fA-F:]+\]|[^:/\s]+):(?P<port>\d{1,5})(?P<rest>[#?].*)?$")


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (bind to port 0, read, close).

    Tests use it so parallel runs (``pytest -n 2``) never collide on a fixed port.
    """
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((LOOPBACK, 0))
        return s.getsockname()[1]


def endpoint(port: int, host: str = LOOPBACK, proto: str = "tcp") -> str:
    """``"<proto>/<host>:<port>"``, e.g. ``endpoint(7447) == "tcp/127.0.0.1:7447"``."""
    return f"{proto}/{host}:{int(port)}"


def check_endpoint(ep: str, *, allow_remote: bool = False, field: str = "endpoint") -> str:
    """Validate a Zenoh endpoint given as a flag; return it unchanged.

    Only ``tcp``/``tls`` on 127.0.0.1 are accepted unless `allow_remote` (opt-in for going
    off-host); UDP and QUIC are refused without it too, since they are never needed locally.

    Raises
    ------
    WireError
        Naming `field`, the endpoint and what was expected.
    """
    m = _ENDPOINT.match(str(ep))
    if not m:
        raise WireError(f"{field}: {ep!r} is not a Zenoh endpoint; expected e.g. 'tcp/127.0.0.1:{DEFAULT_PORT}'")
    port = int(m["port"])
    if port > 65535:
        raise WireError(f"{field}: port {port} in {ep!r} is out of range 0..65535")
    if not allow_remote and (m["host"] != LOOPBACK or m["proto"] not in ("tcp", "tls")):
        raise WireError(
            f"{field}: {ep!r} leaves the loopback; expected tcp/{LOOPBACK}:<port> "
            "(going off-host is opt-in: pass a config file, or --allow-remote)"
        )
    return ep


_LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "[::1]")
INSECURE_WARNING = ("INSECURE: listening on or connecting to {eps} without TLS and user/password authentication; "
                    "anyone who reaches these addresses can command the robot (--insecure)")


def _is_loopback(host: str) -> bool:
    return host in _LOOPBACK_HOSTS or host.startswith("127.")


def _endpoints(cfg: zenoh.Config, key: str) -> list[str]:
    value = json.loads(cfg.get_json(key))
    if isinstance(value, dict):
        mode = json.loads(cfg.get_json("mode")) or "peer"
        value = value.get(mode) or []
    return [str(e) for e in value or []]


def listen_endpoints(cfg: zenoh.Config) -> list[str]:
    """Every listen endpoint of `cfg` (a list, or per mode ``{router: [...], peer: [...]}``: the
    session's own mode's)."""
    return _endpoints(cfg, "listen/endpoints")


def connect_endpoints(cfg: zenoh.Config) -> list[str]:
    """Every connect endpoint of `cfg` (a list, or per mode: the session's own mode's)."""
    return _endpoints(cfg, "connect/endpoints")


def _set(cfg: zenoh.Config, key: str) -> bool:
    return json.loads(cfg.get_json(key)) not in (None, "", [])


def _auth(cfg: zenoh.Config, *, listening: bool) -> bool:
    """User/password configured: a listener checks a dictionary (or one user), a connector
    presents a user and a password."""
    pair = _set(cfg, "transport/auth/usrpwd/user") and _set(cfg, "transport/auth/usrpwd/password")
    return pair or (listening and _set(cfg, "transport/auth/usrpwd/dictionary_file"))


def _remote(ep: str, secure_tls: bool, auth: bool) -> bool:
    """`ep` reaches other machines without TLS + user/password."""
    m = _ENDPOINT.match(ep)
    if m is not None and _is_loopback(m["host"]):
        return False
    return not (m is not None and m["proto"] in ("tls", "quic") and secure_tls and auth)


def insecure_listeners(cfg: zenoh.Config) -> list[str]:
    """The listen endpoints of `cfg` that accept other machines without TLS + user/password.

    A listener is secure when it is on the loopback, or when it is ``tls``/``quic`` with a
    listen certificate and key, and user/password authentication is configured (a
    dictionary file, or a user and a password)."""
    tls = _set(cfg, "transport/link/tls/listen_certificate") and _set(cfg, "transport/link/tls/listen_private_key")
    auth = _auth(cfg, listening=True)
    return [ep for ep in listen_endpoints(cfg) if _remote(ep, tls, auth)]


def insecure_connectors(cfg: zenoh.Config) -> list[str]:
    """The connect endpoints of `cfg` that reach other machines without TLS + user/password.

    A connector is secure when it is on the loopback, or when it is ``tls``/``quic`` with a
    root CA certificate to verify the other end by, and a user and a password to present."""
    tls = _set(cfg, "transport/link/tls/root_ca_certificate")
    auth = _auth(cfg, listening=False)
    return [ep for ep in connect_endpoints(cfg) if _remote(ep, tls, auth)]


def insecure_endpoints(cfg: zenoh.Config) -> list[str]:
    """:func:`insecure_listeners` then :func:`insecure_connectors` (what ``info.insecure`` names)."""
    return insecure_listeners(cfg) + insecure_connectors(cfg)


def _as_list(x: str | Iterable[str] | None) -> list[str] | None:
    if x is None:
        return None
    return [x] if isinstance(x, str) else list(x)


def _unset(cfg: zenoh.Config, key: str) -> bool:
    value = cfg.get_json(key)
    return value == "null" or value == _DEFAULTS.get_json(key)


def session_config(
    config: str | os.PathLike | zenoh.Config | None = None,
    *,
    listen: str | Iterable[str] | None = None,
    connect: str | Iterable[str] | None = None,
    mode: str = "peer",
    allow_remote: bool = False,
    insecure: bool = False,
) -> zenoh.Config:
    """Build the Zenoh config of a motorik session.

    Parameters
    ----------
    config : path to a json5 file, a ``zenoh.Config``, or None
        Explicit configuration (opt-in: its values are honoured as written). Whatever it
        leaves unset gets the safe default below.
    listen, connect : endpoint or list of endpoints, optional
        Override the file's endpoints. Each must be ``tcp|tls/127.0.0.1:<port>`` unless
        `allow_remote`. With neither a file nor `listen`, the session does not listen at all
        (a pure client of some listening peer).
    mode : {"peer", "client", "router"}
        Used when the file does not set one.
    allow_remote : bool
        Accept non-loopback endpoints in `listen`/`connect`.
    insecure : bool
        Accept a non-loopback listener or connector without TLS + user/password (implies
        `allow_remote`); without it such an endpoint, from a flag or a file, is refused.

    Safe defaults: multicast and gossip scouting off, timestamping on, no listener on any
    interface but the ones given, a handshake bounded in time (`ACCEPT_TIMEOUT_MS`) with
    room for `ACCEPT_PENDING` at once (idle connections cannot lock out new clients).
    """
    if config is None:
        cfg = zenoh.Config()
    elif isinstance(config, zenoh.Config):
        cfg = config
    else:
        path = Path(config)
        if not path.is_file():
            raise WireError(f"config: {path}: no such file; expected a Zenoh json5 configuration")
        try:
            cfg = zenoh.Config.from_file(str(path))
        except zenoh.ZError as exc:
            first = str(exc).split(" at /", 1)[0].strip()
            raise WireError(f"config: {path}: {first}") from None
    if mode not in ("peer", "client", "router"):
        raise WireError(f"mode: {mode!r}; expected 'peer', 'client' or 'router'")
    if cfg.get_json("mode") == "null":
        cfg.insert_json5("mode", json.dumps(mode))
    # multicast would announce us on the LAN; gossip forwards our locators: both off
    for key in ("scouting/multicast/enabled", "scouting/gossip/enabled"):
        if _unset(cfg, key):
            cfg.insert_json5(key, "false")
    if _unset(cfg, "timestamping/enabled"):
        cfg.insert_json5("timestamping/enabled", "true")
    # idle connections must not lock out new clients: Zenoh keeps at most `accept_pending`
    # connections in their handshake, each for up to `accept_timeout`; at its defaults (100,
    # 10 s) 100 idle TCP connections made a new client wait ~12 s. A handshake on a LAN takes
    # milliseconds, so give it ACCEPT_TIMEOUT_MS, and room for ACCEPT_PENDING of them.
    for key, value in (("transport/unicast/accept_timeout", ACCEPT_TIMEOUT_MS),
                       ("transport/unicast/accept_pending", ACCEPT_PENDING)):
        if _unset(cfg, key):
            cfg.insert_json5(key, str(value))
    allow_remote = allow_remote or insecure
    listen_l, connect_l = _as_list(listen), _as_list(connect)
    if listen_l is not None:
        for ep in listen_l:
            check_endpoint(ep, allow_remote=allow_remote, field="listen")
        cfg.insert_json5("listen/endpoints", json.dumps(listen_l))
    elif _unset(cfg, "listen/endpoints"):
        # Zenoh's own default listens on tcp/[::]:0, i.e. every interface: never that
        cfg.insert_json5("listen/endpoints", "[]")
    if connect_l is not None:
        for ep in connect_l:
            check_endpoint(ep, allow_remote=allow_remote, field="connect")
        cfg.insert_json5("connect/endpoints", json.dumps(connect_l))
    exposed = insecure_listeners(cfg)
    if exposed and not insecure:
        raise WireError(
            f"listen: {', '.join(exposed)} accepts other machines without TLS and user/password authentication; "
            "give a --zenoh-config with both (see runtime/config/robot.json5), or pass --insecure to accept "
            "unauthenticated remote commands", code="insecure", field="listen")
    outbound = insecure_connectors(cfg)
    if outbound and not insecure:
        raise WireError(
            f"connect: {', '.join(outbound)} reaches other machines without TLS and user/password authentication "
            "(whoever else is at that address can command the robot through it); give a config with tls/ endpoints, "
            "transport/link/tls/root_ca_certificate and transport/auth/usrpwd user and password (see "
            "runtime/config/operator.json5), or pass --insecure", code="insecure", field="connect")
    return cfg


def open_session(
    config: str | os.PathLike | zenoh.Config | None = None,
    *,
    listen: str | Iterable[str] | None = None,
    connect: str | Iterable[str] | None = None,
    mode: str = "peer",
    allow_remote: bool = False,
    insecure: bool = False,
) -> zenoh.Session:
    """Open a Zenoh session with :func:`session_config` (same parameters).

    A listener that cannot bind (port in use) raises :class:`WireError` naming the endpoint.
    Close the session with ``session.close()`` (or use it as a context manager).
    """
    cfg = session_config(config, listen=listen, connect=connect, mode=mode, allow_remote=allow_remote, insecure=insecure)
    tcp_listener = any(str(ep).startswith(("tcp/", "tls/")) for ep in listen_endpoints(cfg))
    before = accept_guard.listening_inodes() if tcp_listener else set()
    try:
        session = zenoh.open(cfg)
    except zenoh.ZError as exc:
        first = str(exc).split(" at /", 1)[0].strip()
        err = WireError(f"listen: cannot open the Zenoh session ({first}); endpoints {cfg.get_json('listen/endpoints')}",
                        code="unavailable")
        err.address_in_use = "Address already in use" in first  # a caller with a default port says what to do
        raise err from None
    if tcp_listener:  # connections that never speak stay in the kernel (accept_guard's docstring)
        accept_guard.defer_accepts(before)
    return session


def zenoh_encoding(schema: str) -> zenoh.Encoding:
    """The ``zenoh.Encoding`` ``application/json;<schema>``."""
    return zenoh.Encoding(encoding_of(schema))
