"""Bus and log benchmark: state latency to a subscriber in another process, publish cost per
message, MCAP write rate; each beside a floor measured in the same run.

    .venv/bin/python bench/bus.py [--seconds 5] [--dof 7]

- latency: the state record of a 1 kHz loop (pre-declared publisher, DROP, express) to a
  Zenoh subscriber in another process over tcp/127.0.0.1; floor: the same bytes over a raw
  loopback TCP socket (TCP_NODELAY, length-prefixed) to the same kind of process.
  CLOCK_MONOTONIC is system-wide on Linux, so send and receive stamps compare across processes.
- publish cost: StateEncoder.encode + Publisher.put per message; floor: socket.send of the
  same bytes.
- MCAP write: McapLogger (zstd, 50 ms chunks) vs the stock mcap Writer with its default 1 MiB
  chunks (peer) vs writing the raw bytes to a file (floor).
- tick-side handoff: what the tick's thread pays per record, paced at 1 kHz with a consumer
  in another process: the old in-tick publish + log (encode + Zenoh put + MCAP write), the
  shared-memory ring (``WriterProcess.record``: marshal + push), a pipe (marshal +
  ``os.write`` to a reader blocked in ``read``) and ``multiprocessing.Queue.put``.
"""
from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import platform
import socket
import statistics
import struct
import subprocess
import sys
import tempfile
import time

import numpy as np

from motorik.runtime.io import Bus, endpoint, free_port, open_session
from motorik.runtime.io.log.mcap_log import McapLogger
from motorik.runtime.io.wire.schemas import StateEncoder

SUBSCRIBER = r"""
import json, socket, struct, sys, threading, time
mode, where, count = sys.argv[1], sys.argv[2], int(sys.argv[3])
stamps, payloads = [], []
done = threading.Event()
if mode == "zenoh":
    from motorik.runtime.io import open_session
    s = open_session(connect=where)
    def on(sample):
        stamps.append(time.monotonic_ns())
        payloads.append(sample.payload.to_bytes())
        if len(stamps) >= count:
            done.set()
    sub = s.declare_subscriber("motorik/bench/state", on)
    print("ready", flush=True)
    done.wait(60)
    sub.undeclare(); s.close()
else:
    host, port = where.rsplit(":", 1)
    c = socket.create_connection((host, int(port)))
    print("ready", flush=True)
    f = c.makefile("rb")
    for _ in range(count):
        head = f.read(4)
        if len(head) < 4:
            break
        data = f.read(struct.unpack("<I", head)[0])
        stamps.append(time.monotonic_ns())
        payloads.append(data)
seqs = [json.loads(p)["overruns"] for p in payloads]
print(json.dumps({"seq": seqs, "ns": stamps}))
"""


def _versions() -> str:
    names = ["motorik", "eclipse-zenoh", "mcap", "zstandard", "numpy"]
    vs = {n: importlib.metadata.version(n) for n in names}
    return f"python {platform.python_version()}, " + ", ".join(f"{k} {v}" for k, v in vs.items()) + f", {platform.machine()} x{os.cpu_count()}"


def _records(n: int, dof: int) -> list[tuple]:
    rng = np.random.default_rng(0)
    return [(rng.normal(size=dof), rng.normal(size=dof), rng.normal(size=dof)) for _ in range(min(n, 1000))]


def _pace(i: int, start: float, period: float) -> None:
    delay = start + i * period - time.monotonic()
    if delay > 0:
        time.sleep(delay)


def _spawn(mode: str, where: str, count: int) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", SUBSCRIBER, mode, where, str(count)],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    return proc


def _latencies(proc: subprocess.Popen, sent_ns: list[int]) -> np.ndarray:
    out = json.loads(proc.communicate(timeout=120)[0].splitlines()[-1])
    lat = [(ns - sent_ns[s]) / 1e3 for s, ns in zip(out["seq"], out["ns"])]
    return np.asarray(lat)  # [us]


def bench_zenoh(n: int, dof: int, period: float, express: bool) -> tuple[np.ndarray, np.ndarray, int]:
    port = free_port()
    enc = StateEncoder()
    recs = _records(n, dof)
    with open_session(listen=endpoint(port)) as session:
        bus = Bus(session, "bench")
        if not express:
            from motorik.runtime.io import zenoh_encoding
            import zenoh

            bus._state_pub.undeclare()
            bus._state_pub = session.declare_publisher(bus.keys.state, encoding=zenoh_encoding("motorik.State"),
                                                       congestion_control=zenoh.CongestionControl.DROP, express=False)
            bus.publish_state = bus._state_pub.put
        proc = _spawn("zenoh", endpoint(port), n)
        while not bus._state_pub.matching_status.matching:
            time.sleep(0.001)
        sent_ns, cost = [0] * n, np.empty(n)
        start = time.monotonic()
        for i in range(n):
            q, qd, u = recs[i % len(recs)]
            t0 = time.perf_counter_ns()
            sent_ns[i] = time.monotonic_ns()
            bus.publish_state(enc.encode(i * period, "reach", [("reach", 0.5)], q, qd, u, {"reach": 0.1}, 1e-4, 0, i))
            cost[i] = (time.perf_counter_ns() - t0) / 1e3
            _pace(i + 1, start, period)
        lat = _latencies(proc, sent_ns)
        bus.close()
    return lat, cost, len(lat)


def bench_tcp(n: int, dof: int, period: float) -> tuple[np.ndarray, np.ndarray]:
    enc = StateEncoder()
    recs = _records(n, dof)
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    proc = _spawn("tcp", f"127.0.0.1:{srv.getsockname()[1]}", n)
    conn, _ = srv.accept()
    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    sent_ns, cost = [0] * n, np.empty(n)
    start = time.monotonic()
    for i in range(n):
        q, qd, u = recs[i % len(recs)]
        t0 = time.perf_counter_ns()
        sent_ns[i] = time.monotonic_ns()
        p = enc.encode(i * period, "reach", [("reach", 0.5)], q, qd, u, {"reach": 0.1}, 1e-4, 0, i)
        conn.sendall(struct.pack("<I", len(p)) + p)
        cost[i] = (time.perf_counter_ns() - t0) / 1e3
        _pace(i + 1, start, period)
    lat = _latencies(proc, sent_ns)
    conn.close()
    srv.close()
    return lat, cost


def bench_encode(dof: int, n: int = 20000) -> float:
    enc = StateEncoder()
    q, qd, u = _records(1, dof)[0]
    t0 = time.perf_counter()
    for i in range(n):
        enc.encode(i * 1e-3, "reach", [("reach", 0.5)], q, qd, u, {"reach": 0.1}, 1e-4, 0, i)
    return (time.perf_counter() - t0) / n * 1e6


def bench_mcap(n: int, dof: int) -> dict[str, tuple[float, float]]:
    from mcap.writer import CompressionType, Writer

    enc = StateEncoder()
    recs = _records(n, dof)
    payloads = [enc.encode(i * 1e-3, "reach", [("reach", 0.5)], *recs[i % len(recs)], {"reach": 0.1}, 1e-4, 0, i) for i in range(n)]
    size = sum(map(len, payloads))
    out: dict[str, tuple[float, float]] = {}
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        with McapLogger(os.path.join(d, "a.mcap"), robot="bench") as lg:
            for i, p in enumerate(payloads):
                lg.log_state(p, i * 1e-3)
        dt = time.perf_counter() - t0
        out["McapLogger (zstd, 50 ms chunks)"] = (n / dt, size / dt / 1e6)
        t0 = time.perf_counter()
        with open(os.path.join(d, "b.mcap"), "wb") as f:
            w = Writer(f, compression=CompressionType.ZSTD)
            w.start()
            sid = w.register_schema("motorik.State", "jsonschema", b"{}")
            cid = w.register_channel("motorik/bench/state", "json", sid)
            for i, p in enumerate(payloads):
                w.add_message(cid, log_time=i * 1_000_000, data=p, publish_time=i * 1_000_000, sequence=i)
            w.finish()
        dt = time.perf_counter() - t0
        out["mcap Writer (zstd, 1 MiB chunks)"] = (n / dt, size / dt / 1e6)
        t0 = time.perf_counter()
        with open(os.path.join(d, "c.bin"), "wb") as f:
            for p in payloads:
                f.write(p)
        dt = time.perf_counter() - t0
        out["raw file write (floor)"] = (n / dt, size / dt / 1e6)
        out["_ratio_bytes"] = (os.path.getsize(os.path.join(d, "a.mcap")) / size, 0.0)
    return out


_PIPE_READER = r"""
import os, sys
fd = int(sys.argv[1]); n = 0
while True:
    b = os.read(fd, 1 << 16)
    if not b:
        break
    n += len(b)
print(n)
"""


def _queue_reader(q) -> None:
    while q.get() is not None:
        pass


def _paced(fn, n: int, period: float = 1e-3) -> np.ndarray:
    """Per-call cost [us] of ``fn(i)`` called once per period (caches as cold as between ticks)."""
    cost = np.empty(n)
    start = time.monotonic()
    for i in range(n):
        t0 = time.perf_counter_ns()
        fn(i)
        cost[i] = (time.perf_counter_ns() - t0) / 1e3
        _pace(i + 1, start, period)
    return cost


def bench_handoff(n: int, dof: int) -> dict[str, np.ndarray]:
    import marshal
    import multiprocessing as mp

    from motorik.runtime.io.sinks import RecordSink
    from motorik.runtime.io.ring.writer import WriterProcess
    from motorik.runtime.loop.record import TickRecord

    recs = [TickRecord(i * 1e-3, "reach", (("reach", 0.5), ("keep", 1.0)), q, qd, u, {"reach": 0.1, "keep": 0.01},
                       1e-4, 0, 0) for i, (q, qd, u) in enumerate(_records(n, dof))]
    out: dict[str, np.ndarray] = {}
    with tempfile.TemporaryDirectory() as d:
        port = free_port()
        with open_session(listen=endpoint(port)) as session:  # the old way: all of it in the tick's thread
            proc = _spawn("zenoh", endpoint(port), n)
            bus = Bus(session, "bench")
            while not bus._state_pub.matching_status.matching:
                time.sleep(0.001)
            with McapLogger(os.path.join(d, "old.mcap"), robot="bench") as lg:
                sink = RecordSink(None, bus=bus, logger=lg)
                out["in-tick encode + zenoh put + MCAP write (old)"] = _paced(lambda i: sink(recs[i % len(recs)]), n)
            proc.kill()
            proc.wait()
            bus.close()
        io = WriterProcess("bench", zenoh={"listen": endpoint(free_port())})  # the ring, drained and published
        io.open_log(os.path.join(d, "ring.mcap"))
        out["ring: marshal + push (WriterProcess.record)"] = _paced(lambda i: io.record(recs[i % len(recs)]), n)
        io.close()
        r, w = os.pipe()
        os.set_blocking(w, False)
        reader = subprocess.Popen([sys.executable, "-c", _PIPE_READER, str(r)], pass_fds=(r,), stdout=subprocess.PIPE)
        os.close(r)
        fields = [f for f in TickRecord.__dataclass_fields__]

        def pipe_push(i):
            rec = recs[i % len(recs)]
            os.write(w, marshal.dumps(tuple(getattr(rec, f) for f in fields)))

        out["pipe: marshal + os.write (reader blocked in read)"] = _paced(pipe_push, n)
        os.close(w)
        reader.wait(30)
        ctx = mp.get_context("spawn")
        q = ctx.Queue()
        consumer = ctx.Process(target=_queue_reader, args=(q,))
        consumer.start()
        out["multiprocessing.Queue.put (pickle, feeder thread)"] = _paced(
            lambda i: q.put(tuple(getattr(recs[i % len(recs)], f) for f in fields)), n)
        q.put(None)
        consumer.join(30)
    return out


def _pct(a: np.ndarray) -> str:
    return f"p50 {np.percentile(a, 50):7.1f}  p99 {np.percentile(a, 99):7.1f}  max {a.max():8.1f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="duration of each 1 kHz latency run [s]")
    ap.add_argument("--dof", type=int, default=7)
    args = ap.parse_args()
    n, period = int(args.seconds * 1000), 1e-3
    print(f"bench/bus.py: {_versions()}")
    print(f"state record: {args.dof} DOF, {len(StateEncoder().encode(0.0, 'reach', [('reach', 0.5)], *_records(1, args.dof)[0], {'reach': 0.1}, 1e-4, 0, 0))} B; {n} messages at 1 kHz per run\n")
    enc_us = bench_encode(args.dof)
    lat_z, cost_z, got = bench_zenoh(n, args.dof, period, express=True)
    lat_zb, _, got_b = bench_zenoh(n, args.dof, period, express=False)
    lat_t, cost_t = bench_tcp(n, args.dof, period)
    print("latency to a subscriber in another process [us]")
    print(f"  zenoh, express       {_pct(lat_z)}   received {got}/{n}")
    print(f"  zenoh, batched       {_pct(lat_zb)}   received {got_b}/{n}")
    print(f"  raw TCP (floor)      {_pct(lat_t)}")
    print(f"  ratio zenoh/floor    p50 {np.median(lat_z) / np.median(lat_t):.2f}x  p99 {np.percentile(lat_z, 99) / np.percentile(lat_t, 99):.2f}x\n")
    print("publish cost per message, encode included [us] (median)")
    print(f"  StateEncoder.encode only       {enc_us:6.2f}")
    print(f"  encode + zenoh put             {statistics.median(cost_z):6.2f}  (p99 {np.percentile(cost_z, 99):.2f})")
    print(f"  encode + socket.send (floor)   {statistics.median(cost_t):6.2f}  (p99 {np.percentile(cost_t, 99):.2f})")
    print(f"  ratio zenoh/floor              {statistics.median(cost_z) / statistics.median(cost_t):6.2f}x")
    print(f"  share of a 1 ms tick           {statistics.median(cost_z) / 10:6.2f} %\n")
    m = bench_mcap(max(n, 20000), args.dof)
    ratio = m.pop("_ratio_bytes")[0]
    floor = m["raw file write (floor)"]
    print("MCAP write rate (state records)")
    for name, (mps, mbs) in m.items():
        print(f"  {name:34s} {mps:10.0f} msg/s  {mbs:7.1f} MB/s  ({floor[0] / mps:5.1f}x floor time)")
    print(f"  McapLogger file size / payload bytes: {ratio:.3f} (zstd)")
    print(f"  headroom at 1 kHz: {m['McapLogger (zstd, 50 ms chunks)'][0] / 1000:.0f}x\n")
    h = bench_handoff(min(n, 5000), args.dof)
    old = h["in-tick encode + zenoh put + MCAP write (old)"]
    print(f"tick-side handoff per record at 1 kHz, consumer in another process [us]; load average {os.getloadavg()[0]:.1f}")
    for name, cost in h.items():
        print(f"  {name:52s} p10 {np.percentile(cost, 10):6.2f}  p50 {np.median(cost):6.2f}  p90 "
              f"{np.percentile(cost, 90):6.2f}  p99 {np.percentile(cost, 99):7.2f}   {np.median(cost) / np.median(old):.3f}x old")
    return 0


if __name__ == "__main__":
    sys.exit(main())
