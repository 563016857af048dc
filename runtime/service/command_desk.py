"""Commands from many clients: queued fairly, bounded, answered without blocking one another.

A transport hands each command to `CommandDesk.submit` together with a ``reply`` callback
and returns at once (a Zenoh callback thread must never wait for a skill check or for the
loop). The desk keeps two lanes:

* ``load``: skill checks (a worker process, up to `skill_check.CHECK_SECONDS`), one at a
  time, on their own thread, so a slow load never delays a ``status``. Building an accepted
  skill is Python in the tick's process (~7 ms for the example skills) and shares its GIL,
  so the lane paces itself: after a load that took c seconds of its thread's CPU it waits
  c (1/`LOAD_SHARE` - 1) before the next, i.e. loads never take more than `LOAD_SHARE` of the
  process's time however many clients send them (at 5 %: ~7 loads/s of the example skills);
* ``control``: every other verb, quick (each waits at most for the loop's next safe point).

Within a lane, each client has its own FIFO and the lane serves clients round-robin, one
command each, so a client that floods the daemon only delays itself. Both are bounded:
at most `PER_CLIENT` waiting commands per client and lane and `PER_LANE` in a lane;
beyond that the command is answered at once with code ``busy`` (never queued without
bound, never dropped without a reply). A client is whatever key the transport gives
(the Zenoh adapters, in this process and in the I/O process, use the request id's
prefix, ``<pid>`` for `call`: `io.rpc.client_of`). A body over `BODY_BYTES`
(`io.rpc.BODY_BYTES`) is refused with code ``too_large`` before it is decoded, by either.

Commands in different lanes are not ordered with each other: send ``start`` after the reply
to ``load`` (or ``load {"start": true}``).
"""
from __future__ import annotations

import threading
import time
from collections import OrderedDict, deque
from typing import Any, Callable

from ..io.errors import WireError
from ..io.wire.rpc import BODY_BYTES, SubmitQueries

__all__ = ["CommandDesk", "ZenohCommands", "PER_CLIENT", "PER_LANE", "BODY_BYTES"]

PER_CLIENT = 16  # waiting commands per client in one lane
PER_LANE = 256  # waiting commands in one lane, all clients
SWITCH_SECONDS = 1e-4  # the interpreter's thread switch interval while a desk exists (default 5 ms)
LOAD_SHARE = 0.05  # at most this share of the wall time goes to building skills in this process

Reply = Callable[[Any, BaseException | None], None]  # reply(result, None) or reply(None, error)


class _Lane:
    """One lane: per-client FIFOs served round-robin by one thread."""

    def __init__(self, name: str, execute: Callable[[str, dict], Any], share: float | None = None):
        self.name = name
        self.share = share  # pace the lane to this share of this thread's CPU (None: no pacing)
        self.execute = execute
        self.clients: OrderedDict[str, deque] = OrderedDict()
        self.waiting = 0
        self.cond = threading.Condition()
        self.closed = False
        self.served = 0
        self.refused = 0
        self.thread = threading.Thread(target=self._run, name=f"cmd-{name}", daemon=True)
        self.thread.start()

    def put(self, client: str, verb: str, body: dict, reply: Reply) -> bool:
        with self.cond:
            q = self.clients.get(client)
            if self.closed or self.waiting >= PER_LANE or (q is not None and len(q) >= PER_CLIENT):
                self.refused += 1
                return False
            if q is None:
                q = self.clients[client] = deque()
            q.append((verb, body, reply))
            self.waiting += 1
            self.cond.notify()
            return True

    def _take(self):
        with self.cond:
            while not self.waiting and not self.closed:
                self.cond.wait()
            if self.closed:
                return None
            client, q = next(iter(self.clients.items()))
            item = q.popleft()
            self.waiting -= 1
            del self.clients[client]
            if q:  # round-robin: this client goes to the back
                self.clients[client] = q
            return item

    def _run(self) -> None:
        while True:
            item = self._take()
            if item is None:
                return
            verb, body, reply = item
            cpu = time.thread_time()
            try:
                result = self.execute(verb, body)
            except BaseException as exc:  # noqa: BLE001 - every command gets exactly one reply
                reply(None, exc)
            else:
                reply(result, None)
            self.served += 1
            if self.share:
                pause = (time.thread_time() - cpu) * (1.0 / self.share - 1.0)
                with self.cond:
                    self.cond.wait_for(lambda: self.closed, timeout=pause)

    def close(self) -> list:
        with self.cond:
            self.closed = True
            left = [item for q in self.clients.values() for item in q]
            self.clients.clear()
            self.waiting = 0
            self.cond.notify_all()
        return left


class CommandDesk:
    """Fair, bounded command queues in front of ``execute(verb, body) -> result``.

    ``execute`` runs on the lane's thread (never on the transport's); it raises a
    `MotorikError` for a command that is refused.
    """

    def __init__(self, execute: Callable[[str, dict], Any]):
        import sys
        sys.setswitchinterval(SWITCH_SECONDS)
        self.lanes = {"load": _Lane("load", execute, share=LOAD_SHARE), "control": _Lane("control", execute)}

    def submit(self, client: str, verb: str, body: dict, reply: Reply) -> None:
        """Queue one command; `reply` is called exactly once (now when the lane is full)."""
        lane = self.lanes["load" if verb == "load" else "control"]
        if not lane.put(str(client), verb, body, reply):
            reply(None, WireError(f"cmd/{verb}: the daemon's {lane.name} queue is full ({PER_CLIENT} commands per "
                                  f"client, {PER_LANE} in all; limit runtime.service.command_desk.PER_CLIENT/PER_LANE): "
                                  "wait for the replies to earlier commands", code="busy"))

    def stats(self) -> dict:
        return {name: {"waiting": lane.waiting, "served": lane.served, "refused": lane.refused}
                for name, lane in self.lanes.items()}

    def close(self) -> None:
        """Stop the lanes; commands still waiting are answered ``unavailable``."""
        for lane in self.lanes.values():
            for verb, _, reply in lane.close():
                reply(None, WireError(f"cmd/{verb}: the daemon is shutting down", code="unavailable"))
        for lane in self.lanes.values():
            lane.thread.join(timeout=10.0)


class ZenohCommands(SubmitQueries):
    """The in-process transport: Zenoh ``cmd/<verb>`` queries -> a `CommandDesk`.

    The query callback (on Zenoh's one callback thread) only measures and decodes the
    body (`io.rpc.parse_command`, bounded by `BODY_BYTES`) and submits it under its
    client's key (`io.rpc.client_of`); the reply is sent from the lane when the command is
    done. The I/O process does the same across its pipe (``WriterProcess.serve(submit=)``).
    """

    def __init__(self, desk: CommandDesk, verbs):
        super().__init__(desk.submit, verbs)
        self.desk = desk
