"""Real-time pacing: N seconds of 1 kHz ticks with publishing and logging; overruns and jitter.

Runs `skills/travelling_salesman.yaml` on `panda` in real-time mode, over and over, with the
state published on a loopback Zenoh peer (one subscriber in another process) and logged to
MCAP, exactly as `motorik daemon` would. Prints the tick count, overruns (ticks that ended
after the next tick was due), the worst overrun and the p50/p99 start lateness (jitter),
beside the median compute time of a tick (the part of the 1 ms budget that is used).

Usage: python bench/realtime.py [--seconds 60]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from _subscriber import CountingSubscriber  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rt-priority", type=int, default=None, help="SCHED_FIFO priority of the loop (needs root)")
    ap.add_argument("--skill", default=os.path.join(HERE, "..", "skills", "travelling_salesman.yaml"))
    args = ap.parse_args(argv)

    from motorik.robots import load_robot
    from motorik.runtime.io import Bus, endpoint, free_port, open_session
    from motorik.runtime.io.mcap_log import McapLogger
    from motorik.runtime.loop.tick import Runtime, RuntimeConfig
    from motorik.runtime.io.sinks import RecordSink
    from motorik.tasks import load_skill

    robot = load_robot("panda")
    skill = load_skill(args.skill)
    port = free_port()
    session = open_session(listen=endpoint(port))
    counter = CountingSubscriber(endpoint(port))  # a viewer in another process (see _subscriber.py)
    time.sleep(0.3)
    bus = Bus(session, "panda")
    log_path = os.path.join(tempfile.mkdtemp(), "realtime.mcap")
    logger = McapLogger(log_path, robot="panda", metadata={"skill_source": skill.source})
    sink = RecordSink(robot.model, bus=bus, logger=logger)
    compute = []

    rt = Runtime(skill, robot, config=RuntimeConfig(realtime=True, rt_priority=args.rt_priority), on_record=sink)
    tick = rt.tick

    def timed_tick():
        t0 = time.perf_counter_ns()
        r = tick()
        compute.append(time.perf_counter_ns() - t0)
        return r

    rt.tick = timed_tick

    def restart_when_done():
        if rt.skill_done:
            rt.reset()

    w0 = time.perf_counter()
    rt.run(args.seconds, until_done=False, between_ticks=restart_when_done, progress=True)
    wall = time.perf_counter() - w0
    logger.close()
    bus.close()
    session.close()
    got = [counter.stop()]
    st = rt.realtime
    late = np.array(st.lateness) * 1e6
    print(f"motorik real-time pacing: {args.seconds:.0f} s at 1 kHz on panda, skill {os.path.basename(args.skill)} (looping), "
          f"publish + MCAP log on, SCHED_FIFO {args.rt_priority or 'off'}; {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    print(f"ticks {st.ticks} in {wall:.2f} s wall; overruns {st.overruns} ({100 * st.overruns / max(st.ticks, 1):.3f} %), "
          f"worst overrun {st.worst_overrun * 1e3:.3f} ms")
    print(f"start lateness (jitter): p50 {np.percentile(late, 50):.1f} us, p99 {np.percentile(late, 99):.1f} us, "
          f"max {late.max():.1f} us")
    c = np.array(compute) / 1e3
    print(f"tick compute: median {np.median(c):.1f} us, p99 {np.percentile(c, 99):.1f} us "
          f"({np.median(c) / 10:.0f} % / {np.percentile(c, 99) / 10:.0f} % of the 1 ms period)")
    print(f"subscriber received {got[0]} of {st.ticks} states; log {os.path.getsize(log_path) / 1e6:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
