"""Tick-time breakdown of the runtime on `panda` with a two-level stack, beside the floor.

Floor (the physics a 1 kHz tick cannot avoid), measured in the same run:
Pinocchio ``computeAllTerms`` + one DART ``world.step``.

Stages timed inside real ticks (the skill is `skills/fork_join.yaml`: a hand position reach
at priority 0 and a joint posture primitive at priority 1, i.e. a two-level stack):
graph step, primitives (DMP steps), constraints, solver, sim step, publish (Zenoh, loopback
peer, subscriber in another process), log (MCAP, in the tick: a zstd chunk every 50 ms).

Usage: python bench/tick.py [--ticks N] [--skill PATH]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from _subscriber import CountingSubscriber  # noqa: E402



def _timed(fn, bucket):
    def wrapper(*a, **k):
        t0 = time.perf_counter_ns()
        out = fn(*a, **k)
        bucket.append(time.perf_counter_ns() - t0)
        return out
    return wrapper


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=3000)
    ap.add_argument("--skill", default=os.path.join(HERE, "..", "skills", "fork_join.yaml"))
    args = ap.parse_args(argv)

    import dartpy
    import pinocchio as pin
    import zenoh

    from motorik.robots import load_robot
    from motorik.runtime.io import Bus, endpoint, free_port, open_session
    from motorik.runtime.io.mcap_log import McapLogger
    from motorik.runtime.loop.tick import Runtime, RuntimeConfig
    from motorik.runtime.io.sinks import RecordSink
    from motorik.tasks import load_skill

    robot = load_robot("panda")
    skill = load_skill(args.skill)

    # --- floor ---------------------------------------------------------------------------
    m = robot.model
    sim = robot.simulation(1e-3)
    q, qd = m.q_rest.copy(), np.zeros(m.nv)
    floor_pin, floor_dart = [], []
    for _ in range(args.ticks):
        t0 = time.perf_counter_ns()
        pin.computeAllTerms(m.pin_model, m.data, q, qd)
        t1 = time.perf_counter_ns()
        sim.step(m.gravity(q))
        t2 = time.perf_counter_ns()
        floor_pin.append(t1 - t0)
        floor_dart.append(t2 - t1)
    # the gravity() call above is not part of the DART step: time the bare step too
    floor_dart = []
    u = m.gravity(q)
    for _ in range(args.ticks):
        sim.skeleton.setForces(u)
        t0 = time.perf_counter_ns()
        sim.world.step()
        floor_dart.append(time.perf_counter_ns() - t0)
    floor = statistics.median(floor_pin) + statistics.median(floor_dart)

    # --- the runtime, instrumented -----------------------------------------------------------
    port = free_port()
    session = open_session(listen=endpoint(port))
    counter = CountingSubscriber(endpoint(port))  # a viewer in another process (see _subscriber.py)
    time.sleep(0.3)
    bus = Bus(session, "panda")
    tmp = tempfile.mkdtemp()
    logger = McapLogger(os.path.join(tmp, "bench.mcap"), robot="panda", metadata={"skill_source": skill.source})
    sink_pub = RecordSink(robot.model, bus=bus, tf_every=0)
    sink_log = RecordSink(robot.model, logger=logger, tf_every=0)
    b = {k: [] for k in ("tick", "graph", "primitives", "constraints", "solver", "sim", "publish", "log")}

    def on_record(r):
        t0 = time.perf_counter_ns()
        sink_pub(r)
        t1 = time.perf_counter_ns()
        sink_log(r)
        b["publish"].append(t1 - t0)
        b["log"].append(time.perf_counter_ns() - t1)

    rt = Runtime(skill, robot, config=RuntimeConfig(), on_record=on_record)
    rt.solver.solve = _timed(rt.solver.solve, b["solver"])
    rt.sim.step = _timed(rt.sim.step, b["sim"])
    graph = skill.graph
    graph.step = _timed(graph.step, b["graph"])
    for bp in rt._bound.values():
        bp.dmp.step = _timed(bp.dmp.step, b["primitives"])
        bp.constraint.compute = _timed(bp.constraint.compute, b["constraints"])
    per_tick_prims, per_tick_cons = [], []
    for _ in range(args.ticks):
        n_p, n_c = len(b["primitives"]), len(b["constraints"])
        t0 = time.perf_counter_ns()
        rt.tick()
        b["tick"].append(time.perf_counter_ns() - t0)
        per_tick_prims.append(sum(b["primitives"][n_p:]))
        per_tick_cons.append(sum(b["constraints"][n_c:]))
    b["primitives"], b["constraints"] = per_tick_prims, per_tick_cons
    logger.close()
    mcap_bytes = os.path.getsize(os.path.join(tmp, "bench.mcap"))
    bus.close()
    session.close()
    received = [counter.stop()]

    med = {k: statistics.median(v) / 1e3 for k, v in b.items() if v}
    print(f"motorik tick breakdown on panda, skill {os.path.basename(args.skill)}, {args.ticks} ticks")
    print(f"versions: pin {pin.__version__}, dartpy {getattr(dartpy, '__version__', '?')}, zenoh {zenoh.__version__ if hasattr(zenoh, '__version__') else '?'}, numpy {np.__version__}")
    print(f"floor: computeAllTerms {statistics.median(floor_pin) / 1e3:.1f} us + DART step {statistics.median(floor_dart) / 1e3:.1f} us = {floor / 1e3:.1f} us")
    print(f"{'stage':<12} {'median us':>10} {'x floor':>8}")
    for k in ("graph", "primitives", "constraints", "solver", "sim", "publish", "log", "tick"):
        if k in med:
            print(f"{k:<12} {med[k]:>10.1f} {med[k] * 1e3 / floor:>8.2f}")
    print(f"full tick (incl. publish + log): {med['tick']:.1f} us = {med['tick'] * 1e3 / floor:.2f}x floor (target <= 6x); "
          f"1 kHz budget used {med['tick'] / 10:.0f} %")
    print(f"subscriber (another process) received {received[0]} of {args.ticks} states; MCAP {mcap_bytes / args.ticks:.0f} B/tick")
    return 0


if __name__ == "__main__":
    sys.exit(main())
