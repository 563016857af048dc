"""A gap is one event with a count (issue 24, item 4): the tick's side of the ring, driven by hand.

A 15 s SIGSTOP of the I/O process cost 535 records, reported as 535 separate ``log_gap``
events: once the writer drained again, slower than the tick pushed, a LOSS message (48 B) fitted
wherever a record (~1 KB) did not, so every dropped record was reported alone. Here the
consumer frees 600 B per tick while the tick pushes 1 KB: a writer that drains again, slowly.
"""
import collections
import marshal

from motorik.runtime.io.ring import handoff as H
from motorik.runtime.io.ring.ring import Ring, RingConsumer, RingProducer
from motorik.runtime.io.ring.writer import LOSS_EVERY, WriterProcess


def _tick_side(ring: Ring) -> WriterProcess:
    """The push/loss bookkeeping of a WriterProcess, without its process."""
    io = WriterProcess.__new__(WriterProcess)
    io.ring, io.producer = ring, RingProducer(ring)
    io._backlog, io._foreign, io._notices = collections.deque(), collections.deque(), collections.deque()
    io._pending, io._loss, io.dropped_records, io.dropped_events = False, None, 0, 0
    return io


def test_records_dropped_while_the_writer_drains_slowly_are_few_gaps_with_their_counts():
    ring = Ring.create(64 * 1024)
    try:
        io, consumer = _tick_side(ring), RingConsumer(ring)
        record = b"r" * 1000
        losses, released, dt = [], ring.release_pos, 1e-3
        for k in range(4000):  # 4 s at 1 kHz
            t = k * dt
            if io._pending:
                io._flush_pending()
            if not io.producer.push(H.RECORD, record):
                io._lose(t, records=1)
            for kind, payload, _ in consumer.read(1 << 20):  # read at once, released slowly (as on disk)
                if kind == H.LOSS:
                    losses.append(marshal.loads(payload))
                payload.release()
            if k > 200:  # stopped for 0.2 s, then draining at 60 % of the push rate
                released = min(consumer.pos, released + 600)
                consumer.release(released)
        assert io.dropped_records > 1000
        # every drop is in one of a few gaps, each at most LOSS_EVERY of draining long (not one gap per record)
        assert 1 <= len(losses) <= 4000 * dt / LOSS_EVERY + 1, len(losses)
        reported = sum(n for n, _, _, _ in losses) + (io._loss[0] if io._loss else 0)
        assert reported == io.dropped_records
        # the clock of a gap starts when the writer drains again (t = 0.201 s), not when the ring filled
        assert all(t1 - max(t0, 0.201) <= LOSS_EVERY + 2 * dt for _, _, t0, t1 in losses), losses
    finally:
        ring.close()


def test_a_long_stall_is_one_gap_even_when_the_writer_resumes_slowly():
    """A 1.5 s stall, longer than LOSS_EVERY, then a writer that frees the ring a little at a time
    before it catches up (as after SIGCONT, with the disk still behind): one gap for the stall.
    Reporting on the first free bytes (because the loss was already LOSS_EVERY long) split it in two."""
    ring = Ring.create(64 * 1024)
    try:
        io, consumer = _tick_side(ring), RingConsumer(ring)
        record = b"r" * 1000
        losses, released = [], ring.release_pos
        for k in range(3000):  # 3 s at 1 kHz
            t = k * 1e-3
            if io._pending:
                io._flush_pending()
            if not io.producer.push(H.RECORD, record):
                io._lose(t, records=1)
            for kind, payload, _ in consumer.read(1 << 20):
                if kind == H.LOSS:
                    losses.append(marshal.loads(payload))
                payload.release()
            if k >= 1800:  # resumed: 50 ticks at half the push rate, then three times it
                released = min(consumer.pos, released + (500 if k < 1850 else 3000))
                consumer.release(released)
        assert io._loss is None and io.dropped_records > 1500
        (records, events, t0, t1), = losses
        assert records == io.dropped_records and events == 0
        assert t0 < 0.1 and t1 > 1.8, (t0, t1)  # the stall and the slow start of the catch-up
    finally:
        ring.close()
