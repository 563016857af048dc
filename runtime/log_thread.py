"""MCAP writes off the tick thread.

`McapLogger` compresses a chunk (zstd) every 50 ms of log time; done inside a tick that
costs ~0.3 ms once every 50 ticks and sets the p99 of the tick (measured: p99 457 -> 734 us
with logging in the tick). `BackgroundLog` has the logger's write face but only enqueues
(~1 us); one writer thread drains the queue in order and does the writing and compressing
(python-zstandard releases the GIL, so it runs on the other core). The bytes written are the
same, in the same order; `close()` drains everything and closes the file complete.

What a SIGKILL can lose grows by what sits in the queue, which the writer empties
continuously (it is woken by every put): in practice well under a millisecond of records.
"""
from __future__ import annotations

import queue
import threading

_STATE, _TF, _EVENT = 0, 1, 2
_STOP = None


class BackgroundLog:
    """Wraps a `McapLogger`; ``log_state``/``log_tf``/``log_event`` return at once.

    Lives inside the tick: the three log methods only put a tuple on a queue. An exception in
    the writer thread (disk full, ...) is kept and re-raised by ``close()``; later writes are
    dropped rather than raised into the control loop.
    """

    def __init__(self, logger):
        self.logger = logger
        self.path = logger.path
        self.t0_ns = logger.t0_ns
        self.error: BaseException | None = None
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._closed = False
        self._thread = threading.Thread(target=self._drain, name="motorik-mcap-writer", daemon=True)
        self._thread.start()

    def log_time(self, t: float) -> int:
        """log_time [ns] of simulation time ``t`` [s] (the wrapped logger's axis)."""
        return self.logger.log_time(t)

    def log_state(self, payload: bytes, t: float) -> None:
        self._queue.put((_STATE, payload, t, None, None))

    def log_tf(self, payload: bytes, t: float) -> None:
        self._queue.put((_TF, payload, t, None, None))

    def log_event(self, payload: bytes, t: float, *, kind: str | None = None, message: str | None = None) -> None:
        self._queue.put((_EVENT, payload, t, kind, message))

    def _drain(self) -> None:
        logger = self.logger
        write = (logger.log_state, logger.log_tf)
        get = self._queue.get
        while True:
            item = get()
            if item is _STOP:
                return
            if self.error is not None:
                continue  # keep draining so close() never blocks; the first error is reported
            what, payload, t, kind, message = item
            try:
                if what == _EVENT:
                    logger.log_event(payload, t, kind=kind, message=message)
                else:
                    write[what](payload, t)
            except BaseException as exc:  # noqa: BLE001 - reported by close(), never raised into the tick
                self.error = exc

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        """Write everything queued, close the file complete (footer, summary). Idempotent."""
        if self._closed:
            return
        self._closed = True
        self._queue.put(_STOP)
        self._thread.join()
        self.logger.close()
        if self.error is not None:
            raise self.error

    def __enter__(self) -> "BackgroundLog":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
