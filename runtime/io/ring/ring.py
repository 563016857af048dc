"""A bounded single-producer single-consumer byte ring in shared memory: the tick -> the I/O process.

The tick pushes each record and event as one framed message and returns; it never waits,
never takes a lock and makes no system call. The I/O process drains the ring on its own
schedule. When the ring is full the push fails and the caller counts the loss.

Memory: one anonymous shared file (``os.memfd_create``), mapped by both processes. It has
no name, so nothing can collide with it or leak: the segment vanishes when the last process
closes its descriptor, and a SIGKILLed process leaves nothing behind. The consumer gets the
descriptor by inheritance (``subprocess.Popen(pass_fds=...)``).

Layout (byte offsets; each index on its own 64-byte cache line so the two processes never
write the same line)::

    0     magic "MTKRING1", capacity (u64)
    64    head       (u64) bytes ever pushed                      written by the producer only
    128   release    (u64) bytes the consumer is done with       written by the consumer only
    192   producer counters: dropped records, dropped events, pushed messages (u64 each)
    256   consumer status: published (u64, ring position up to which everything was
          published), heartbeat [ns, CLOCK_MONOTONIC], log state (0 none, 1 open, 2 stopped)
    4096  data: `capacity` bytes (a power of two)

A message is an 8-byte frame ``(u32 length, u8 kind, 3 pad)`` followed by its payload,
padded to 8 bytes. A message never wraps: when it does not fit before the end of the data
area the producer writes a ``WRAP`` frame and starts again at offset 0.

Ordering: the producer writes the payload, then stores ``head``; the consumer loads ``head``,
then reads the payload. Each store is one aligned 8-byte move (a ``memoryview`` cast to
``Q``), and on x86-64 (total store order) stores become visible in program order, so a
consumer that sees the new ``head`` sees the payload. A weakly ordered CPU (aarch64) would
need a barrier between the two stores that Python cannot express; this module refuses to run
there rather than risk torn records (see ``_ORDERED``).

The consumer may read ahead of what it releases: the I/O process releases a record only once
it is on disk, so a consumer that dies (SIGKILL) leaves every unwritten record in the ring
for the next one, which starts at ``release``.
"""
from __future__ import annotations

import mmap
import os
import platform
import struct

from ..errors import WireError

__all__ = ["Ring", "RingProducer", "RingConsumer", "WRAP", "FRAME", "DEFAULT_CAPACITY"]

_MAGIC = b"MTKRING1"
_HEADER = 4096
FRAME = 8
WRAP = 0xFF  # frame kind: skip to offset 0
DEFAULT_CAPACITY = 4 * 1024 * 1024  # [B] ~12 s of 1 kHz state records

# slot indices into the header viewed as u64 (offset // 8)
_CAPACITY = 1
_HEAD = 64 // 8
_RELEASE = 128 // 8
_DROPPED_RECORDS, _DROPPED_EVENTS, _PUSHED = 192 // 8, 192 // 8 + 1, 192 // 8 + 2
_PUBLISHED, _HEARTBEAT, _LOG_STATE = 256 // 8, 256 // 8 + 1, 256 // 8 + 2

_ORDERED = platform.machine().lower() in ("x86_64", "amd64", "i686", "i386")

_frame = struct.Struct("<IB3x")  # little-endian: the same bytes as the u64 n | kind << 32


def _size_segment(fd: int, size: int) -> None:
    """``ftruncate`` the memfd to `size` bytes. A file-size limit (``ulimit -f``, RLIMIT_FSIZE)
    counts a memfd as a file, though it is memory: the soft limit is raised to the hard one for
    this one call (a process may always do that) and put back."""
    import errno
    import resource

    try:
        os.ftruncate(fd, size)
        return
    except OSError as exc:
        if exc.errno != errno.EFBIG:
            raise
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    if hard != resource.RLIM_INFINITY and hard < size:
        raise WireError(f"ring: {size} B of shared memory exceed the hard file-size limit ({hard} B, ulimit -Hf); "
                        "raise it or give a smaller ring") from None
    resource.setrlimit(resource.RLIMIT_FSIZE, (hard, hard))
    try:
        os.ftruncate(fd, size)
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))


class Ring:
    """The shared memory of one ring (either side). Create with :meth:`create`, attach with :meth:`attach`.

    Attributes
    ----------
    fd : int
        The memfd; pass it to the consumer process (``pass_fds``).
    capacity : int
        Bytes of the data area (a power of two).
    """

    def __init__(self, fd: int, *, create_capacity: int | None = None):
        if not _ORDERED:
            raise WireError(f"ring: this CPU ({platform.machine()}) does not order stores; the lock-free "
                            "ring needs x86-64 (use the in-process I/O, fast mode)")
        self.fd = fd
        if create_capacity is not None:
            _size_segment(fd, _HEADER + create_capacity)
        size = os.fstat(fd).st_size
        # MAP_POPULATE: every page is mapped now, so no push in the tick takes a page fault
        self._map = mmap.mmap(fd, size, mmap.MAP_SHARED | getattr(mmap, "MAP_POPULATE", 0), mmap.PROT_READ | mmap.PROT_WRITE)
        self.buf = memoryview(self._map)
        self.slots = self.buf[:_HEADER].cast("Q")
        if create_capacity is not None:
            self.buf[:8] = _MAGIC
            self.slots[_CAPACITY] = create_capacity
        elif bytes(self.buf[:8]) != _MAGIC:
            raise WireError(f"ring: descriptor {fd} does not hold a motorik ring")
        self.capacity = int(self.slots[_CAPACITY])
        if self.capacity & (self.capacity - 1) or _HEADER + self.capacity != size:
            raise WireError(f"ring: capacity {self.capacity} B does not match the segment of {size} B")
        self.data = self.buf[_HEADER:]
        self.words = self.data.cast("Q")  # the data area as u64, for frames

    @classmethod
    def create(cls, capacity: int = DEFAULT_CAPACITY) -> "Ring":
        """A new ring of `capacity` bytes (rounded up to a power of two, at least 4 KiB)."""
        cap = 1 << max(12, (int(capacity) - 1).bit_length())
        fd = os.memfd_create("motorik-ring")  # close-on-exec: a child gets it only through pass_fds
        return cls(fd, create_capacity=cap)

    @classmethod
    def attach(cls, fd: int) -> "Ring":
        return cls(fd)

    # -- shared counters (plain reads; each written by one side only) ---------------
    @property
    def head(self) -> int:
        return int(self.slots[_HEAD])

    @property
    def release_pos(self) -> int:
        return int(self.slots[_RELEASE])

    @property
    def published(self) -> int:
        return int(self.slots[_PUBLISHED])

    @property
    def dropped_records(self) -> int:
        return int(self.slots[_DROPPED_RECORDS])

    @property
    def dropped_events(self) -> int:
        return int(self.slots[_DROPPED_EVENTS])

    @property
    def heartbeat_ns(self) -> int:
        return int(self.slots[_HEARTBEAT])

    @property
    def log_state(self) -> int:
        return int(self.slots[_LOG_STATE])

    def used(self) -> int:
        """Bytes pushed and not yet released."""
        return self.head - self.release_pos

    def close(self) -> None:
        """Unmap and close the descriptor (idempotent). Views handed out must be gone."""
        if self._map is None:
            return
        self.words.release()
        self.data.release()
        self.slots.release()
        self.buf.release()
        self._map.close()
        self._map = None
        os.close(self.fd)


class RingProducer:
    """The tick's end: :meth:`push` one message, never blocking.

    Lives inside the tick: one push is a frame pack, one slice copy and one index store
    (~0.3 us beside the record's packing, see ``bench/bus.py``).
    """

    __slots__ = ("ring", "_data", "_words", "_slots", "_cap", "_mask", "_head")

    def __init__(self, ring: Ring):
        self.ring = ring
        self._data = ring.data
        self._slots = ring.slots
        self._cap = ring.capacity
        self._mask = ring.capacity - 1
        self._words = ring.words
        self._head = int(ring.slots[_HEAD])

    def push(self, kind: int, payload: bytes) -> bool:
        """Append one message; False (nothing written) when it does not fit now."""
        n = len(payload)
        size = FRAME + ((n + 7) & ~7)
        head = self._head
        pos = head & self._mask
        if pos + size > self._cap or size > self._cap - (head - self._slots[_RELEASE]):
            return self._push_wrapped(kind, payload, size)
        self._words[pos >> 3] = n | (kind << 32)  # the frame as one u64: (u32 length, u8 kind)
        self._data[pos + FRAME:pos + FRAME + n] = payload
        self._head = head = head + size
        self._slots[_HEAD] = head  # publish: after the payload (x86-64 store order)
        return True

    def _push_wrapped(self, kind: int, payload: bytes, size: int) -> bool:
        head = self._head
        free = self._cap - (head - self._slots[_RELEASE])
        pos = head & self._mask
        room = self._cap - pos
        if size <= room:
            return False  # it fits before the end, but not in the free space
        if room + size > free:
            return False
        self._words[pos >> 3] = WRAP << 32
        head += room
        n = len(payload)
        self._words[0] = n | (kind << 32)
        self._data[FRAME:FRAME + n] = payload
        self._head = head = head + size
        self._slots[_HEAD] = head
        return True

    def count_dropped(self, records: int = 0, events: int = 0) -> None:
        s = self._slots
        if records:
            s[_DROPPED_RECORDS] += records
        if events:
            s[_DROPPED_EVENTS] += events

    @property
    def max_payload(self) -> int:
        """The largest payload that can ever fit (half the ring, for the wrap)."""
        return self._cap // 2 - 2 * FRAME


class RingConsumer:
    """The I/O process's end: :meth:`read` messages from a position, :meth:`release` them later.

    It starts at the ring's ``release`` position, so a consumer that replaces a dead one
    re-reads everything its predecessor had not released.
    """

    def __init__(self, ring: Ring):
        self.ring = ring
        self._data = ring.data
        self._slots = ring.slots
        self._mask = ring.capacity - 1
        self._cap = ring.capacity
        self.pos = int(ring.slots[_RELEASE])  # next message to read

    def read(self, limit: int = 256):
        """Up to `limit` messages available now, as ``(kind, payload, end)`` with payload a
        ``memoryview`` into the ring (valid until released) and `end` the ring position after it."""
        out = []
        head = int(self._slots[_HEAD])
        pos = self.pos
        data, unpack = self._data, _frame.unpack_from
        while pos < head and len(out) < limit:
            off = pos & self._mask
            n, kind = unpack(data, off)
            if kind == WRAP:
                pos += self._cap - off
                continue
            if n > self._cap:
                raise WireError(f"ring: frame at {pos} claims {n} B; the ring is corrupt")
            end = pos + FRAME + ((n + 7) & ~7)
            out.append((kind, data[off + FRAME:off + FRAME + n], end))
            pos = end
        self.pos = pos
        return out

    def release(self, pos: int) -> None:
        """Give the bytes before ring position `pos` back to the producer."""
        if pos > self._slots[_RELEASE]:
            self._slots[_RELEASE] = pos

    def set_published(self, pos: int) -> None:
        self._slots[_PUBLISHED] = pos

    def beat(self, now_ns: int) -> None:
        self._slots[_HEARTBEAT] = now_ns

    def set_log_state(self, state: int) -> None:
        self._slots[_LOG_STATE] = state
