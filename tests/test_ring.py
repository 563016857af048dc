"""motorik.runtime.io.ring.ring / record_codec: the tick's shared-memory ring and the record packing across it."""
from __future__ import annotations

import dataclasses
import fractions
import os
import subprocess
import sys
import time
import zlib

import numpy as np
import pytest

from motorik.runtime.io.errors import WireError
from motorik.runtime.io.ring.record_codec import RecordPacker, RecordUnpacker
from motorik.runtime.io.ring.ring import FRAME, Ring, RingConsumer, RingProducer
from motorik.runtime.loop.record import TickRecord


def _payload(i: int, rng) -> bytes:
    body = rng.bytes(int(rng.integers(0, 700)))
    return i.to_bytes(8, "little") + zlib.crc32(body).to_bytes(4, "little") + body


def test_messages_cross_every_wrap_in_order_and_intact():
    rng = np.random.default_rng(3)
    ring = Ring.create(8192)
    p, c = RingProducer(ring), RingConsumer(ring)
    sent, got = [], []
    i = 0
    while i < 20000:
        msg = _payload(i, rng)
        if p.push(i % 7, msg):
            sent.append((i % 7, msg))
            i += 1
        else:  # full: nothing was written; the consumer catches up by a random amount
            for kind, data, end in c.read(int(rng.integers(1, 12))):
                got.append((kind, bytes(data)))
                data.release()
            c.release(c.pos)
    for kind, data, end in c.read(10**6):
        got.append((kind, bytes(data)))
        data.release()
    assert got == sent
    assert ring.head > 20 * ring.capacity  # the test wrapped the ring many times
    ring.close()


def test_a_full_ring_refuses_and_counts_nothing_itself():
    ring = Ring.create(4096)
    p, c = RingProducer(ring), RingConsumer(ring)
    n = 0
    while p.push(1, b"x" * 100):
        n += 1
    assert n == 4096 // (FRAME + 104)  # 36 frames of 112 B; 64 B left at the end
    head = ring.head
    assert not p.push(1, b"y" * 100) and ring.head == head  # a refused push writes nothing
    batch = c.read(1)
    assert bytes(batch[0][1]) == b"x" * 100
    batch[0][1].release()
    assert not p.push(1, b"z" * 100)  # read but not released: still full
    c.release(c.pos)
    assert p.push(1, b"z" * 100)  # wraps: a WRAP frame in the 64 B at the end, the message at 0
    assert ring.head == head + 64 + 112
    kinds = [(k, bytes(d[:1])) for k, d, _ in c.read(100)]
    assert kinds[-1] == (1, b"z") and len(kinds) == 36
    ring.close()
    fd = os.memfd_create("not-a-ring")
    os.ftruncate(fd, 4096 + 8192)
    with pytest.raises(WireError, match="does not hold a motorik ring"):
        Ring.attach(fd)
    os.close(fd)


# the consumer in another process, as the I/O process: checks sequence and checksum of every message
CONSUMER = r"""
import sys, time, zlib
from motorik.runtime.io.ring.ring import Ring, RingConsumer
ring = Ring.attach(int(sys.argv[1])); c = RingConsumer(ring); n = int(sys.argv[2])
expect, bad, end = 0, 0, time.monotonic() + 60
while expect < n and time.monotonic() < end:
    batch = c.read(64)
    for kind, data, pos in batch:
        seq = int.from_bytes(data[:8], "little")
        if seq != expect or int.from_bytes(data[8:12], "little") != zlib.crc32(data[12:]) or kind != seq % 5:
            bad += 1
        expect = seq + 1
        data.release()
    if batch:
        c.release(c.pos)
print(expect, bad)
"""


def test_a_consumer_in_another_process_sees_every_message_intact():
    """Lock-free across processes: 50 000 messages through a 16 KiB ring, producer never waits."""
    rng = np.random.default_rng(5)
    ring = Ring.create(16384)
    p = RingProducer(ring)
    n = 50000
    proc = subprocess.Popen([sys.executable, "-c", CONSUMER, str(ring.fd), str(n)], pass_fds=(ring.fd,),
                            stdout=subprocess.PIPE, text=True)
    payloads = [_payload(i, rng) for i in range(256)]
    i = refused = 0
    while i < n:
        msg = i.to_bytes(8, "little") + payloads[i % 256][8:]
        if p.push(i % 5, msg):
            i += 1
        else:
            refused += 1
    out, _ = proc.communicate(timeout=60)
    assert out.split() == [str(n), "0"], out
    assert refused > 0  # the ring really was full at times: the wrap and release paths ran
    ring.close()


@dataclasses.dataclass(slots=True)
class _GrownRecord(TickRecord):
    """A record with fields the tick might add: an array of another dtype, a numpy int, an object."""

    test_mask: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(7, bool))
    test_count: int = 0
    test_extra: object = None


def _grown(base: TickRecord, **new) -> _GrownRecord:
    return _GrownRecord(**{f.name: getattr(base, f.name) for f in dataclasses.fields(TickRecord)}, **new)


def _tick_record(rng, **kw):
    q = rng.normal(size=7)
    return TickRecord(1.25, "reach", (("reach", np.float64(0.5)), ("keep", 0.25)), q, -q, 2 * q,
                      {"reach": np.float64(0.01), "keep": 0.002}, np.float64(1e-4), 2, 3, **kw)


def test_records_round_trip_with_numpy_scalars_everywhere():
    rng = np.random.default_rng(0)
    r = _tick_record(rng, fault="", events=("grasped",), done=False)
    packer = RecordPacker(r)
    kind, data = packer.pack(r)
    assert kind == RecordPacker.MARSHAL
    back = RecordUnpacker(packer.layout).unpack(kind, data)
    assert back.t == 1.25 and back.label == "reach" and back.events == ("grasped",) and back.done is False
    assert back.active == (("reach", 0.5), ("keep", 0.25)) and isinstance(back.active[0][1], float)
    assert back.errors == {"reach": 0.01, "keep": 0.002} and back.damping == 1e-4 and isinstance(back.damping, float)
    np.testing.assert_array_equal(back.q, r.q)
    np.testing.assert_array_equal(back.u, r.u)
    assert (back.clamped, back.overruns) == (2, 3)


def test_a_new_field_crosses_without_a_change_here():
    rng = np.random.default_rng(1)
    r = _grown(_tick_record(rng), test_mask=np.array([1, 0, 0, 1, 0, 0, 0], bool), test_count=np.int64(7))
    packer = RecordPacker(r)
    back = RecordUnpacker(packer.layout).unpack(*packer.pack(r))
    assert back.test_mask.dtype == bool and back.test_mask.tolist() == [True, False, False, True, False, False, False]
    assert back.test_count == 7 and type(back.test_count) is int  # an np.int64 by its annotation, not read as a float
    np.testing.assert_array_equal(back.q, r.q)
    # arrays inside a container (seen in the first record) arrive as lists, not as their bytes
    r.test_extra = {"nested": np.arange(3.0)}
    packer = RecordPacker(r)
    assert packer.layout["nested"] == ["test_extra"]
    back = RecordUnpacker(packer.layout).unpack(*packer.pack(r))
    assert back.test_extra == {"nested": [0.0, 1.0, 2.0]}
    # an object marshal cannot write goes the slow way (pickle), and still arrives
    r.test_extra = fractions.Fraction(1, 3)
    kind, data = packer.pack(r)
    assert kind == RecordPacker.PICKLE
    assert RecordUnpacker(packer.layout).unpack(kind, data).test_extra == fractions.Fraction(1, 3)


def test_bad_layouts_and_records_are_named():
    with pytest.raises(WireError, match="expected a dataclass instance"):
        RecordPacker({"t": 0.0})
    with pytest.raises(WireError, match="record layout"):
        RecordUnpacker({"no": "fields"})
    rng = np.random.default_rng(2)
    packer = RecordPacker(_tick_record(rng))
    n = len(packer.layout["fields"])
    short = RecordUnpacker(dict(packer.layout, fields=packer.layout["fields"][:-1]))
    with pytest.raises(WireError, match=f"{n + 1} values for {n} fields"):  # the fields and the wall-clock stamp
        short.unpack(*packer.pack(_tick_record(rng)))


def test_every_record_carries_the_wall_clock_of_its_packing():
    rng = np.random.default_rng(3)
    r = _tick_record(rng)
    packer = RecordPacker(r)
    unpack = RecordUnpacker(packer.layout).unpack
    w0 = time.time_ns()
    a, b = unpack(*packer.pack(r)), unpack(*packer.pack(r))
    w1 = time.time_ns()
    assert w0 <= a.wall_ns <= b.wall_ns <= w1 and type(a.wall_ns) is int
    assert packer.layout["stamp"] == "wall_ns" and len(packer.pack(r)[1]) == len(packer.pack(r)[1])  # fixed size
    # a record type that stamps itself keeps its own stamp
    own = _grown(r, test_count=5)
    own_type = dataclasses.make_dataclass("Stamped", [("wall_ns", int, dataclasses.field(default=0))], bases=(type(own),))
    s = own_type(**{f.name: getattr(own, f.name) for f in dataclasses.fields(own)}, wall_ns=42)
    p = RecordPacker(s)
    assert p.layout["stamp"] is None and RecordUnpacker(p.layout).unpack(*p.pack(s)).wall_ns == 42
