"""Guard evaluation and task-graph step cost (median ns per call), against plain Python floors.

    .venv/bin/python bench/guards.py [--calls 20000] [--repeats 31]

The typical guard ``phase('reach') > 0.95 and dist('panda_hand', goal) < 0.01`` is compiled
by motorik.tasks from the skill's text and evaluated the way the graph does it (one call
of the compiled function on a Snapshot). Floors, measured in the same run on the same
Snapshot: a hand-written lambda with numpy (``np.linalg.norm(p - goal)``, what one would
write naively) and a hand-optimised lambda (``math.dist`` on Python floats, what the
compiler emits). Target: under 2 µs. Then the full ``graph.step`` of the shipped skills
(what the runtime pays per 1 ms tick for the discrete layer).
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time

import networkx
import numpy as np
import yaml

from motorik.tasks import Loc, Snapshot, load_skill
from motorik.tasks.expr import Env, compile_expr

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GUARD = "phase('reach') > 0.95 and dist('panda_hand', goal) < 0.01"


def per_call_ns(fn, calls: int, repeats: int) -> tuple[float, float, float]:
    """(median, p25, p75) ns per call of fn() over `repeats` batches of `calls` calls."""
    rng = range(calls)
    for _ in rng:  # warm up
        fn()
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        for _ in rng:
            fn()
        out.append((time.perf_counter_ns() - t0) / calls)
    q = statistics.quantiles(out, n=4)
    return statistics.median(out), q[0], q[2]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=31)
    args = ap.parse_args(argv)
    N, R = args.calls, args.repeats

    print(f"bench/guards.py  python {platform.python_version()}  numpy {np.__version__}  "
          f"networkx {networkx.__version__}  pyyaml {yaml.__version__}  ({platform.machine()}, {os.cpu_count()} cpus)")
    print(f"{N} calls x {R} repeats; ns per call: median [p25, p75]\n")

    goal = np.array([0.5, 0.0, 0.4])
    env = Env(primitives={"reach": 3}, constants={"goal": goal})
    e = compile_expr(GUARD, Loc("bench", 1, 1), env)
    S = Snapshot(t=1.0, q=np.zeros(7), qd=np.zeros(7), phase={"reach": 0.97},
                 frames={"panda_hand": np.array([0.5, 0.0, 0.405])}, errors={"reach": 0.004})
    E, fn = S.events, e.fn
    goal_t = tuple(goal.tolist())
    naive = lambda s: s.phase["reach"] > 0.95 and np.linalg.norm(s.frames["panda_hand"] - goal) < 0.01  # noqa: E731
    tuned = lambda s: s.phase["reach"] > 0.95 and math.dist(s.frames["panda_hand"].tolist(), goal_t) < 0.01  # noqa: E731
    assert fn(S, 0.0, E) == naive(S) == tuned(S) is True
    empty = lambda: None  # noqa: E731 - the cost of the timing loop's call itself

    rows = []
    m_empty = per_call_ns(empty, N, R)
    m_motorik = per_call_ns(lambda: fn(S, 0.0, E), N, R)
    m_naive = per_call_ns(lambda: naive(S), N, R)
    m_tuned = per_call_ns(lambda: tuned(S), N, R)
    rows += [("guard, motorik compiled", m_motorik), ("floor: plain lambda, numpy norm", m_naive),
             ("floor: plain lambda, math.dist", m_tuned), ("loop overhead (empty call)", m_empty)]
    for name, (med, lo, hi) in rows:
        print(f"  {name:38s} {med:8.0f}  [{lo:6.0f}, {hi:6.0f}]")
    net = lambda m: m[0] - m_empty[0]  # noqa: E731
    print(f"\n  typical guard: {m_motorik[0] / 1000:.2f} us (target < 2 us: {'met' if m_motorik[0] < 2000 else 'MISSED'})")
    print(f"  ratio motorik / numpy lambda       = {m_motorik[0] / m_naive[0]:.2f}  "
          f"(net of loop overhead {net(m_motorik) / net(m_naive):.2f})")
    print(f"  ratio motorik / math.dist lambda   = {m_motorik[0] / m_tuned[0]:.2f}  "
          f"(net of loop overhead {net(m_motorik) / net(m_tuned):.2f})")

    # other guard shapes
    print("\n  other guards (motorik compiled):")
    env2 = Env(primitives={"reach": 3, "hold": 3}, constants={"goal": goal})
    env2.done_src["reach"] = ("(phase('reach') >= 0.99) and (error('reach') < 0.01)", Loc("bench", 1, 1))
    for text in ["done('reach')", "time_in_mode > 2.0", "event('grasped') or t > 5",
                 "phase('reach') >= learn(switch_1, 0.9)", "q[3] < -1.5 and abs(qd[3]) < 0.1",
                 "norm(pos('panda_hand') - goal) < 0.01"]:
        g = compile_expr(text, Loc("bench", 1, 1), env2).fn
        med, lo, hi = per_call_ns(lambda: g(S, 0.0, E), N, R)
        print(f"    {text:44s} {med:8.0f}  [{lo:6.0f}, {hi:6.0f}]")

    # full graph steps of the shipped skills
    print("\n  graph.step per tick (shipped skills, steady state: guards false, no switch):")
    for fname in ("reach.yaml", "fork_join.yaml", "travelling_salesman.yaml"):
        sk = load_skill(os.path.join(ROOT, "skills", fname))
        g = sk.graph
        Sk = Snapshot(t=0.0, q=np.zeros(7), qd=np.zeros(7), phase={n: 0.3 for n in sk.primitives},
                      frames={"panda_hand": np.array([0.45, 0.0, 0.5])}, errors={n: 0.1 for n in sk.primitives})
        g.reset()
        g.step(Sk)
        Sk.t = 0.001
        g.step(Sk)  # the fork of fork_join fires here; afterwards nothing switches
        Sk.t = 0.002
        med, lo, hi = per_call_ns(lambda: g.step(Sk), N, R)
        print(f"    {fname:30s} {g.kind:9s} label={g.label:22s} {med:8.0f}  [{lo:6.0f}, {hi:6.0f}]")

    # a switch: reset + step to the first switch, timed per sequence
    sk = load_skill(os.path.join(ROOT, "skills", "reach.yaml"))
    g = sk.graph
    S0 = Snapshot(t=0.0, q=np.zeros(7), qd=np.zeros(7), phase={"reach": 0.97},
                  frames={"panda_hand": np.array([0.5, 0.0, 0.405])})
    S1 = Snapshot(t=0.001, q=np.zeros(7), qd=np.zeros(7), phase={"reach": 0.97},
                  frames={"panda_hand": np.array([0.5, 0.0, 0.405])})

    def switch():
        g.reset()
        g.step(S0)
        return g.step(S1)

    assert switch().label == "hold"
    med, lo, hi = per_call_ns(switch, N // 4, R)
    print(f"\n  reach.yaml reset + start + switch with reset eval  {med:8.0f}  [{lo:6.0f}, {hi:6.0f}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
