"""motorik's key expressions, named in one place for the bus, the MCAP log, the live view and replay.

Under ``[<prefix>/]motorik/<robot>/``: ``state``, ``events``, ``tf``, ``log`` (the log
channel mirrored as foxglove.Log in MCAP), ``cmd/<verb>``, ``info``, ``alive``. The keys are
also the MCAP topics of a run, so a replay republishes a log on the keys it was recorded
from (under ``replay/`` by default).
"""
from __future__ import annotations

import re
from dataclasses import dataclass

from ..errors import WireError
from .schemas import EVENT, FRAME_TRANSFORMS, LOG, STATE

__all__ = ["Keys", "LogClock", "LOOPBACK", "REPLAY_PREFIX", "is_key_chunk"]

REPLAY_PREFIX = "replay"
# the one host every motorik endpoint (Zenoh, the live view) uses unless off-host is opted into
LOOPBACK = "127.0.0.1"

_CHUNK = re.compile(r"^[A-Za-z0-9_.\-]+$")


def is_key_chunk(text) -> bool:
    """One key-expression chunk of letters, digits, ``_``, ``-``, ``.`` (no wildcards, no ``/``)."""
    return isinstance(text, str) and bool(_CHUNK.match(text))


@dataclass(frozen=True)
class Keys:
    """Key expressions of one robot, optionally under a prefix (``replay`` for replays).

    >>> Keys("panda").state
    'motorik/panda/state'
    >>> Keys("panda", prefix="replay").cmd("start")
    'replay/motorik/panda/cmd/start'
    """

    robot: str
    prefix: str = ""

    def __post_init__(self) -> None:
        if not is_key_chunk(self.robot):
            raise WireError(f"robot: {self.robot!r} is not a key chunk; expected letters, digits, '_', '-', '.'")
        if self.prefix and not all(is_key_chunk(c) for c in self.prefix.split("/")):
            raise WireError(f"prefix: {self.prefix!r}; expected '/'-separated chunks of letters, digits, '_', '-', '.'")

    @property
    def root(self) -> str:
        """``[<prefix>/]motorik/<robot>``."""
        base = f"motorik/{self.robot}"
        return f"{self.prefix}/{base}" if self.prefix else base

    @property
    def state(self) -> str:
        return f"{self.root}/state"

    @property
    def events(self) -> str:
        return f"{self.root}/events"

    @property
    def events_history(self) -> str:
        """Queryable: the last events published, ``?since=<seq>`` (``bus.event_history``)."""
        return f"{self.root}/events/history"

    @property
    def tf(self) -> str:
        return f"{self.root}/tf"

    @property
    def log(self) -> str:
        """The events mirrored as ``foxglove.Log`` lines (MCAP and live view only, never on Zenoh)."""
        return f"{self.root}/log"

    @property
    def info(self) -> str:
        return f"{self.root}/info"

    @property
    def alive(self) -> str:
        return f"{self.root}/alive"

    @property
    def cmd_all(self) -> str:
        return f"{self.root}/cmd/*"

    def cmd(self, verb: str) -> str:
        """``.../cmd/<verb>``."""
        if not is_key_chunk(verb):
            raise WireError(f"verb: {verb!r}; expected one key chunk such as 'start'")
        return f"{self.root}/cmd/{verb}"

    def wrench(self, sensor: str) -> str:
        """``.../wrench/<sensor>``: a force/torque sensor's measured wrench (``motorik.WrenchStamped``)."""
        if not is_key_chunk(sensor):
            raise WireError(f"sensor: {sensor!r}; expected one key chunk such as 'hand'")
        return f"{self.root}/wrench/{sensor}"

    def published(self) -> dict[str, tuple[str, str]]:
        """Published channels: name -> (key, schema)."""
        return {"state": (self.state, STATE), "events": (self.events, EVENT), "tf": (self.tf, FRAME_TRANSFORMS)}

    def channels(self) -> dict[str, tuple[str, str, bool]]:
        """The channels of a run's log and live view: name -> (topic, schema, published on Zenoh)."""
        return {**{n: (k, s, True) for n, (k, s) in self.published().items()}, "log": (self.log, LOG, False)}


class LogClock:
    """Simulation time -> MCAP/Foxglove log time: ``t0_ns + round(t · 1e9)`` [ns since the epoch].

    ``t0_ns`` is the wall clock when the run's log started, so a replay paces the motion in
    simulated time and a viewer shows wall-clock dates. The disk log and the live view share
    one clock so that their messages carry equal log times.
    """

    __slots__ = ("t0_ns",)

    def __init__(self, t0_ns: int):
        self.t0_ns = int(t0_ns)

    def __call__(self, t: float) -> int:
        return self.t0_ns + int(round(t * 1e9))
