"""Real-time pacing with the production I/O: N seconds of 1 kHz ticks, publish + log off the tick.

Runs `skills/travelling_salesman.yaml` on `panda` in real-time mode, over and over, exactly as
`motorik run`/`motorik daemon` do: the tick pushes its record into the shared-memory ring and
the I/O process (``runtime/io/ring/writer_main.py``) publishes state/tf/events on a loopback Zenoh
peer and writes the MCAP log. A subscriber in another process measures the state latency
(push in the tick -> arrival there, both on CLOCK_MONOTONIC).

Prints: ticks, overruns (ticks that ended after the next was due), the worst overrun, the
p50/p99 start lateness (jitter), the tick's compute time, the cost of the tick-side push
(``on_record``) with its spread, the state latency p50/p99, and the log's record count
against the tick count. ``--compare S`` first runs S seconds with the old in-tick
publish + log (``sinks.RecordSink`` on a bus and a logger in the tick's thread) and prints
both push costs side by side (same skill, same machine, same run).

Usage: python bench/realtime.py [--seconds 60] [--rt-priority 80] [--compare 10]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from _subscriber import CountingSubscriber  # noqa: E402


def _pct(a, unit=1e3) -> str:
    a = np.asarray(a, dtype=float) / unit
    if not a.size:
        return "n/a"
    return (f"median {np.median(a):.2f}, p10 {np.percentile(a, 10):.2f}, p90 {np.percentile(a, 90):.2f}, "
            f"p99 {np.percentile(a, 99):.2f}, max {a.max():.1f}")


def _run(rt, seconds, compute, between=None):
    """Run `rt` for `seconds`, looping its skill; the tick's compute time (push included) into `compute`."""
    tick = rt.tick

    def timed_tick():
        t0 = time.perf_counter_ns()
        r = tick()
        compute.append(time.perf_counter_ns() - t0)
        return r

    rt.tick = timed_tick

    def restart_when_done():
        if between is not None:
            between()
        if rt.skill_done:
            rt.reset()

    w0 = time.perf_counter()
    n = rt.run(seconds, until_done=False, between_ticks=restart_when_done, progress=True)
    return n, time.perf_counter() - w0


def main(argv=None) -> int:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rt-priority", type=int, default=None, help="SCHED_FIFO priority of the loop (needs root)")
    ap.add_argument("--compare", type=float, default=0.0, metavar="S",
                    help="first run S seconds with the old in-tick publish + log, for the push cost side by side")
    ap.add_argument("--sub-priority", type=int, default=0, metavar="P",
                    help="run the subscriber under SCHED_FIFO P (root): a loaded machine's scheduling of the viewer "
                         "then stays out of the latency")
    ap.add_argument("--skill", default=os.path.join(HERE, "..", "skills", "travelling_salesman.yaml"))
    args = ap.parse_args(argv)

    from motorik.robots import load_robot
    from motorik.runtime.io import Bus, endpoint, free_port, open_session
    from motorik.runtime.io.log.mcap_log import McapLogger, read_messages
    from motorik.runtime.io.sinks import RecordSink
    from motorik.runtime.io.ring.writer import WriterProcess, io_priority
    from motorik.runtime.loop.tick import Runtime, RuntimeConfig
    from motorik.tasks import load_skill

    robot = load_robot("panda")
    skill = load_skill(args.skill)
    cfg = RuntimeConfig(realtime=True, rt_priority=args.rt_priority)
    tmp = tempfile.mkdtemp()
    load0 = os.getloadavg()
    old = None
    if args.compare > 0:  # --- the old way: encode, publish and log inside the tick's thread
        port = free_port()
        session = open_session(listen=endpoint(port))
        counter = CountingSubscriber(endpoint(port))
        time.sleep(0.3)
        bus = Bus(session, "panda")
        logger = McapLogger(os.path.join(tmp, "old.mcap"), robot="panda", metadata={"skill_source": skill.source})
        sink = RecordSink(robot.model, bus=bus, logger=logger)
        cost: list[int] = []

        def old_on_record(r):
            t0 = time.perf_counter_ns()
            sink(r)
            cost.append(time.perf_counter_ns() - t0)

        rt = Runtime(skill, robot, config=cfg, on_record=old_on_record, on_event=sink.event)
        compute: list[int] = []
        n, wall = _run(rt, args.compare, compute)
        logger.close()
        bus.close()
        session.close()
        old = {"ticks": n, "cost": cost, "overruns": rt.realtime.overruns, "got": counter.stop(), "compute": compute}

    # --- production: the ring and the I/O process
    port = free_port()
    io = WriterProcess("panda", urdf_xml=robot.source.xml, zenoh={"listen": endpoint(port)},
                       info={"skill": skill.name}, rt_priority=io_priority(args.rt_priority))
    sub = CountingSubscriber(endpoint(port), latency=True, priority=args.sub_priority)
    time.sleep(0.5)
    log = os.path.join(tmp, "realtime.mcap")
    io.open_log(log, {"skill_source": skill.source})
    n_max = int(args.seconds * 1000) + 10
    pushed_at = np.zeros(n_max, dtype=np.int64)  # [ns] CLOCK_MONOTONIC when tick k's record was pushed
    pushed_t = np.zeros(n_max)  # [s] that record's t
    cost = np.zeros(n_max, dtype=np.int64)
    k = [0]
    record = io.record
    clock = time.perf_counter_ns  # CLOCK_MONOTONIC on Linux, like the subscriber's time.monotonic_ns

    def on_record(r):
        t0 = clock()
        record(r)
        t1 = clock()
        i = k[0]
        if i < n_max:
            pushed_at[i] = t0
            pushed_t[i] = r.t
            cost[i] = t1 - t0
        k[0] = i + 1

    rt = Runtime(skill, robot, config=cfg, on_record=on_record, on_event=io.event)
    compute: list[int] = []
    n, wall = _run(rt, args.seconds, compute, between=io.supervise)
    result = io.close_log()
    stats = io.close()
    got, t_sub, ns_sub = sub.stop()
    load1 = os.getloadavg()
    st = rt.realtime
    late = np.array(st.lateness) * 1e6
    logged = sum(1 for m in read_messages(log) if m.topic.endswith("/state"))
    lat = _latency(t_sub, ns_sub, pushed_t[:n], pushed_at[:n])
    print(f"motorik real-time pacing: {args.seconds:.0f} s at 1 kHz on panda, skill {os.path.basename(args.skill)} (looping), "
          f"publish + MCAP log in the I/O process, a subscriber in a third process, SCHED_FIFO {args.rt_priority or 'off'}")
    print(f"machine: {os.cpu_count()} cores, load average {load0[0]:.2f} before, {load1[0]:.2f} after "
          "(shared machine: other jobs ran alongside)")
    print(f"ticks {st.ticks} in {wall:.2f} s wall; overruns {st.overruns} ({100 * st.overruns / max(st.ticks, 1):.3f} %), "
          f"worst overrun {st.worst_overrun * 1e3:.3f} ms")
    print(f"start lateness (jitter) [us]: p50 {np.percentile(late, 50):.1f}, p99 {np.percentile(late, 99):.1f}, "
          f"max {late.max():.1f}")
    print(f"tick compute [us]: {_pct(compute)}")
    print(f"tick-side push (on_record -> ring) [us]: {_pct(cost[:n])}")
    if old is not None:
        oc = np.asarray(old["cost"])
        print(f"old in-tick publish + log (RecordSink, {args.compare:.0f} s before) [us]: {_pct(oc)}; "
              f"overruns {old['overruns']} of {old['ticks']}")
        print(f"  push / old: median {np.median(cost[:n]) / np.median(oc):.3f}x, p99 "
              f"{np.percentile(cost[:n], 99) / np.percentile(oc, 99):.3f}x")
    print(f"state latency tick -> subscriber process [ms]: {_pct(lat, 1e6)} ({len(lat)} samples; subscriber "
          f"{'SCHED_FIFO ' + str(args.sub_priority) if args.sub_priority else 'at normal priority'}, I/O process "
          f"{'SCHED_FIFO ' + str(io_priority(args.rt_priority)) if args.rt_priority else 'at normal priority'})")
    print(f"subscriber received {got} of {n} states (DROP); log: {logged} state records for {n} ticks "
          f"({'equal' if logged == n else 'DIFFERENT'}); dropped in the ring {stats['dropped_records']}, "
          f"writer restarts {stats['writer_restarts']}; log {os.path.getsize(log) / 1e6:.1f} MB")
    return 0


def _latency(t_sub, ns_sub, pushed_t, pushed_at) -> np.ndarray:
    """Arrival minus push [ns] of each state the subscriber got, matched on the state's t [s]
    (the simulated time never goes back, also when the skill restarts)."""
    at = {round(float(t), 6): int(ns) for t, ns in zip(pushed_t, pushed_at)}
    return np.array([ns - at[round(t, 6)] for t, ns in zip(t_sub, ns_sub) if round(t, 6) in at])


if __name__ == "__main__":
    sys.exit(main())
