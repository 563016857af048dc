"""The garbage collector kept off the tick's path (issue 24, item 9).

CPython's cyclic collector runs in whichever thread allocates past its threshold, and a
full (generation 2) collection walks every tracked object holding the GIL: in the daemon,
whose heap holds Pinocchio, DART, Zenoh and numpy (~70 000 objects), that is a pause of
30-100 ms on a busy 2-core host, and building a 3000-place Petri net on a command thread
triggered several. The tick waited for the GIL meanwhile (82-102 ms stalls per load).

Two moves keep the walks short:

* `settle()` once the daemon is up: one full collection, then ``gc.freeze()``: what exists
  now moves to the permanent generation, which no collection walks again.
* `building()` around building a skill on a command thread: automatic collection is off
  while it runs and what it built is frozen when it ends, so no collection walks the new
  skill either. A skill is acyclic (tasks.merge breaks the one cycle a build made), so
  when it is replaced its objects are freed by reference counting, frozen or not.

The young generations (hundreds of objects) are still collected as usual between builds:
they are the tick's own garbage and take microseconds.
"""
from __future__ import annotations

import gc
import threading
from contextlib import contextmanager

__all__ = ["settle", "building"]

_lock = threading.Lock()
_builds = 0  # builds in progress (a load and a start may overlap)
_was_enabled = True


def settle() -> None:
    """Collect once and freeze everything alive: later collections walk only newer objects."""
    gc.collect()
    gc.freeze()


@contextmanager
def building():
    """Automatic collection off while a skill is built (on any thread); what exists at the end
    is frozen (see the module docstring). Nested and concurrent uses are counted."""
    global _builds, _was_enabled
    with _lock:
        if _builds == 0:
            _was_enabled = gc.isenabled()
            gc.disable()
        _builds += 1
    try:
        yield
    finally:
        with _lock:
            _builds -= 1
            if _builds == 0:
                gc.freeze()
                if _was_enabled:
                    gc.enable()
