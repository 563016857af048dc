"""A gap is one event with a count (issue 24, item 4): the tick's side of the ring, driven by hand.

A 15 s SIGSTOP of the I/O process cost 535 records, reported as 535 separate ``log_gap``
events: once the writer drained again, slower than the tick pushed, a LOSS message (48 B) fitted
wherever a record (~1 KB) did not, so every dropped record was reported alone. Here the
consumer frees 600 B per tick while the tick pushes 1 KB: a writer that drains again, slowly.
"""
import collections
import marshal

from motorik.runtime.io import handoff as H
from motorik.runtime.io.ring import Ring, RingConsumer, RingProducer
from motorik.runtime.io.writer import LOSS_EVERY, WriterProcess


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
        # every drop is in one of a few gaps, each at most LOSS_EVERY long (not one gap per record)
        assert 1 <= len(losses) <= 4000 * dt / LOSS_EVERY + 1, len(losses)
        reported = sum(n for n, _, _, _ in losses) + (io._loss[0] if io._loss else 0)
        assert reported == io.dropped_records
        assert all(t1 - t0 <= LOSS_EVERY + 2 * dt for _, _, t0, t1 in losses), losses
    finally:
        ring.close()
