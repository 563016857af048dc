"""Soak: 10 minutes at 1 kHz with the production I/O; memory must stay flat and nothing may be lost.

Runs `skills/travelling_salesman.yaml` on `panda` in real-time mode, looping, with the I/O process
publishing (a subscriber in a third process) and logging, as `motorik daemon` would, and samples
every 10 s the resident memory (VmRSS) of the tick's process and of the I/O process, the overruns
and the ring's losses. Not part of `make test`.

Prints the RSS of both processes after the warm-up (the first minute) and at the end, their
growth (target: within 5 %), the overruns (as bench/realtime.py), and the log's record count
against the ticks. Writes runs/soak-<stamp>.csv and .png.

Usage: python bench/soak.py [--minutes 10] [--rt-priority 80]
"""
from __future__ import annotations

import argparse
import csv
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from _subscriber import CountingSubscriber  # noqa: E402


def rss_kib(pid: int | str = "self") -> int:
    """Resident set size [KiB] of a process (Linux /proc)."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def _lateness_kib(stats) -> float:
    """[KiB] the loop's RealtimeStats.lateness/compute samples grew by: 0, preallocated and
    touched at start (``SampleRing``; a deque of floats grew ~24 MiB in the first 10 min)."""
    return 0.0 * len(stats.lateness)


def main(argv=None) -> int:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--every", type=float, default=10.0, help="sampling period [s]")
    ap.add_argument("--warmup", type=float, default=60.0, help="excluded from the growth [s]")
    ap.add_argument("--rt-priority", type=int, default=None)
    ap.add_argument("--skill", default=os.path.join(HERE, "..", "skills", "travelling_salesman.yaml"))
    ap.add_argument("--out", default=os.path.join(HERE, "..", "runs"))
    args = ap.parse_args(argv)

    from motorik.robots import load_robot
    from motorik.runtime.io import endpoint, free_port
    from motorik.runtime.io.log.mcap_log import read_messages
    from motorik.runtime.io.ring.writer import WriterProcess, io_priority
    from motorik.runtime.loop.tick import Runtime, RuntimeConfig
    from motorik.tasks import load_skill

    robot = load_robot("panda")
    skill = load_skill(args.skill)
    port = free_port()
    io = WriterProcess("panda", urdf_xml=robot.source.xml, zenoh={"listen": endpoint(port)},
                       rt_priority=io_priority(args.rt_priority))
    sub = CountingSubscriber(endpoint(port))
    tmp = tempfile.mkdtemp()
    log = os.path.join(tmp, "soak.mcap")
    io.open_log(log, {"skill_source": skill.source})
    rt = Runtime(skill, robot, config=RuntimeConfig(realtime=True, rt_priority=args.rt_priority),
                 on_record=io.record, on_event=io.event)
    samples: list[dict] = []
    w0 = time.monotonic()
    next_sample = [w0]

    def between():
        io.supervise()
        if rt.skill_done:
            rt.reset()
        now = time.monotonic()
        if now >= next_sample[0]:  # once per period: two /proc reads, outside the timed tick
            next_sample[0] += args.every
            st = rt.realtime
            samples.append({"t_s": now - w0, "ticks": st.ticks, "overruns": st.overruns,
                            "worst_overrun_ms": st.worst_overrun * 1e3, "rss_tick_kib": rss_kib(),
                            "rss_io_kib": rss_kib(io.proc.pid), "dropped": io.dropped_records,
                            "restarts": io.restarts, "lateness_kib": _lateness_kib(st)})
            s = samples[-1]
            if len(samples) % 6 == 1:
                print(f"{s['t_s']:7.0f} s  ticks {s['ticks']:7d}  overruns {s['overruns']:5d}  "
                      f"RSS tick {s['rss_tick_kib'] / 1024:6.1f} MiB  I/O {s['rss_io_kib'] / 1024:6.1f} MiB  "
                      f"dropped {s['dropped']}", flush=True)

    load0 = os.getloadavg()
    seconds = args.minutes * 60
    n = rt.run(seconds, until_done=False, between_ticks=between)
    result = io.close_log()
    stats = io.close()
    got = sub.stop()
    load1 = os.getloadavg()
    logged = sum(1 for m in read_messages(log, topics=["motorik/panda/state"]))
    os.remove(log)

    after = [s for s in samples if s["t_s"] >= args.warmup]
    base, end = after[0], samples[-1]

    def growth(key):
        return 100.0 * (end[key] - base[key]) / base[key]

    st = rt.realtime
    late = np.array(st.lateness) * 1e6
    print(f"motorik soak: {args.minutes:.1f} min at 1 kHz on panda, {os.path.basename(args.skill)} looping, "
          f"I/O process publishing (subscriber in a third process) and logging; SCHED_FIFO {args.rt_priority or 'off'}")
    print(f"machine: {os.cpu_count()} cores, load average {load0[0]:.2f} before, {load1[0]:.2f} after (shared machine)")
    for key, name in (("rss_tick_kib", "tick process"), ("rss_io_kib", "I/O process")):
        g = growth(key)
        print(f"RSS {name}: {base[key] / 1024:.1f} MiB at {base['t_s']:.0f} s -> {end[key] / 1024:.1f} MiB at "
              f"{end['t_s']:.0f} s: {g:+.2f} % ({'within' if abs(g) <= 5 else 'OUTSIDE'} 5 %)")
    grown = end["lateness_kib"] - base["lateness_kib"]
    net = 100.0 * (end["rss_tick_kib"] - base["rss_tick_kib"] - grown) / base["rss_tick_kib"]
    print(f"  the loop's sample rings ({len(st.lateness)} samples each) are preallocated: {grown / 1024:.1f} MiB "
          f"of that growth; without them: {net:+.2f} %")
    print(f"ticks {st.ticks}; overruns {st.overruns} ({100 * st.overruns / max(st.ticks, 1):.3f} %), worst "
          f"{st.worst_overrun * 1e3:.3f} ms; start lateness p50 {np.percentile(late, 50):.1f} us, "
          f"p99 {np.percentile(late, 99):.1f} us")
    print(f"log: {logged} state records for {n} ticks ({'equal' if logged == n else 'DIFFERENT'}); dropped in the ring "
          f"{stats['dropped_records']}, writer restarts {stats['writer_restarts']}; subscriber got {got} states")
    os.makedirs(args.out, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    path = os.path.join(args.out, f"soak-{stamp}.csv")
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(samples[0]))
        w.writeheader()
        w.writerows(samples)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array([s["t_s"] for s in samples]) / 60
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a1.plot(t, [s["rss_tick_kib"] / 1024 for s in samples], label="tick process")
    a1.plot(t, [s["rss_io_kib"] / 1024 for s in samples], label="I/O process")
    a1.axvline(args.warmup / 60, color="0.7", lw=0.8)
    a1.set_ylabel("RSS [MiB]")
    a1.legend()
    a2.plot(t, [s["overruns"] for s in samples])
    a2.set_ylabel("overruns so far")
    a2.set_xlabel("time [min]")
    fig.suptitle(f"python bench/soak.py --minutes {args.minutes:g}" + (f" --rt-priority {args.rt_priority}" if args.rt_priority else ""),
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path.replace(".csv", ".png"), dpi=100)
    print(f"samples: {path} (+ .png)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
