"""Safe Zenoh sessions: peer mode, multicast and gossip scouting off, loopback endpoints only.

Anything else is opt-in: a json5 config file (see ``runtime/config/README.md`` for TLS +
user/password + access control) or ``allow_remote=True`` for a non-loopback endpoint given
as a flag.
"""
from __future__ import annotations

import json
import os
import re
import socket
from pathlib import Path
from typing import Iterable

import zenoh

from .errors import WireError
from .keys import LOOPBACK
from .schemas import encoding_of

__all__ = ["DEFAULT_PORT", "LOOPBACK", "free_port", "endpoint", "check_endpoint", "session_config", "open_session",
           "zenoh_encoding"]

DEFAULT_PORT = 7447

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

    Safe defaults: multicast and gossip scouting off, timestamping on, no listener on any
    interface but the ones given.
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
    return cfg


def open_session(
    config: str | os.PathLike | zenoh.Config | None = None,
    *,
    listen: str | Iterable[str] | None = None,
    connect: str | Iterable[str] | None = None,
    mode: str = "peer",
    allow_remote: bool = False,
) -> zenoh.Session:
    """Open a Zenoh session with :func:`session_config` (same parameters).

    A listener that cannot bind (port in use) raises :class:`WireError` naming the endpoint.
    Close the session with ``session.close()`` (or use it as a context manager).
    """
    cfg = session_config(config, listen=listen, connect=connect, mode=mode, allow_remote=allow_remote)
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        first = str(exc).split(" at /", 1)[0].strip()
        raise WireError(f"listen: cannot open the Zenoh session ({first}); endpoints {cfg.get_json('listen/endpoints')}", code="unavailable") from None


def zenoh_encoding(schema: str) -> zenoh.Encoding:
    """The ``zenoh.Encoding`` ``application/json;<schema>``."""
    return zenoh.Encoding(encoding_of(schema))
