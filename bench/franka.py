"""The FR3 through pylibfranka against franky-sim, as `motorik run SKILL --robot-ip` runs it.

One run of ``--seconds`` (default 20) at the robot's 1 kHz: the shipped ``reach_fr3`` (reach,
then hold), production path (the I/O process publishing on a loopback Zenoh peer and writing
the MCAP log). franky-sim (tests/franky_server.py) is a child process on 127.0.0.1: its loop is
Python (MuJoCo step, state out, sleep to the next millisecond), so on a loaded machine *its*
period, not motorik's, sets the cycle.

Prints, with the machine's load average:
- missed robot cycles (cycles the robot's clock advanced without a command from us: readOnce's
  duration above 1 ms), as a share of the robot's cycles; target <= 0.5 %;
- the cycle period (wall clock between states) and motorik's time from a state's arrival to the
  end of its tick, p10 / p50 / p90, and the tick's p50 as a share of the 1 ms budget;
- the hand's distance from its goal at the end;
- the logged command stream against the FCI's limits (torque sent = logged u - g(q); torque
  rate; measured velocity, acceleration, jerk; positions): worst use of each as a share of its limit;
- ``replay --resim`` of the log: the same skill on DART from where the robot stood, the sim-to-real
  gap (MuJoCo's joint friction, armature and damping that the URDF model does not have).

Usage: python bench/franka.py [--seconds 20] [--loss-cycles 8]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))  # franky_server: the tests' server fixture

from franky_server import FrankySim  # noqa: E402

from motorik.robots import FR3_LIMITS, check_stream, load_robot  # noqa: E402
from motorik.runtime.io.log.mcap_log import read_messages  # noqa: E402
from motorik.runtime.service.run_session import run_skill_file  # noqa: E402

SKILL = os.path.join(HERE, "..", "skills", "reach_fr3.yaml")
GOAL = np.array([0.45, 0.15, 0.35])  # skills/reach_fr3.yaml


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--loss-cycles", type=int, default=None, help="the plant's loss threshold (default its 8)")
    ap.add_argument("--kills", type=int, default=5,
                    help="then kill franky-sim this many times mid-run: robot cycles until the fault (target <= 10)")
    args = ap.parse_args()
    code = _steady(args)
    if args.kills:
        _kills(args.kills)
    return code


def _kills(n: int) -> None:
    """How many robot cycles after its last state the plant reports a killed server, over `n` runs."""
    import re
    import threading

    seen, early = [], 0
    for _ in range(n):
        with tempfile.TemporaryDirectory() as tmp, FrankySim() as sim:
            killed = threading.Event()

            def kill(sim=sim, killed=killed):
                sim.kill()
                killed.set()

            timer = threading.Timer(1.5, kill)  # [s of wall clock] the handshake comes first
            timer.start()
            summary = run_skill_file(SKILL, fast=False, duration=5.0, log_path=os.path.join(tmp, "k.mcap"), bus=False,
                                     robot_ip=sim.host)
            timer.cancel()
        m = re.search(r"no state for (\d+) cycles|closed its connection \((\d+) cycles", summary.fault or "")
        if m and killed.is_set():
            seen.append(int(m.group(1) or m.group(2)))
        else:
            early += 1  # franky-sim fell silent on its own before the kill (a true fault, not this measure)
    if seen:
        c = np.array(seen)
        print(f"  killed server -> fault: {len(seen)} runs, cycles after the last state p50 {np.median(c):.0f}, "
              f"max {c.max()} (target <= 10: {'met' if c.max() <= 10 else 'NOT met'}); {early} runs ended before the kill")
    else:
        print(f"  killed server -> fault: no run lasted until the kill ({early} ended early)")


def _steady(args) -> int:
    robot = load_robot("fr3")
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp, FrankySim() as sim:
        log = os.path.join(tmp, "franka.mcap")
        summary = run_skill_file(SKILL, fast=False, duration=args.seconds, log_path=log, bus=True,
                                 robot_ip=sim.host, loss_cycles=args.loss_cycles)
        states = [json.loads(m.data) for m in read_messages(log, topics=["motorik/fr3/state"])]
        from motorik.runtime.service.resim import resimulate

        gap = resimulate(log)  # the same skill on DART from where the robot stood: the sim-to-real gap
    load_after = os.getloadavg()
    if summary.fault.startswith("plant fault"):
        states = states[:-1]  # the tick that found the robot lost sent nothing: its record is not a command
    rt = summary.realtime
    ticks, missed = rt["ticks"], rt["overruns"]
    t = np.array([s["t"] for s in states])
    q = np.array([s["q"] for s in states])
    qd = np.array([s["qd"] for s in states])
    u = np.array([s["u"] for s in states])
    sent = u - np.array([robot.model.gravity(x) for x in q])
    check = check_stream(t, q, qd, sent, FR3_LIMITS, robot.model.joint_names)
    error = np.linalg.norm(robot.model.frame_position(q[-1], "hand_tcp") - GOAL)
    dt = 1e-3
    print(f"bench/franka.py: reach_fr3 through pylibfranka {__import__('pylibfranka').__version__} against franky-sim "
          f"at {sim.host}, {args.seconds:.0f} s; load average {load_before[0]:.2f} before, {load_after[0]:.2f} after "
          f"({os.cpu_count()} CPUs)")
    print(f"  ended: {summary.label}{' (done)' if summary.done else ''}"
          + (f"; FAULT: {summary.fault}" if summary.fault else "") + f"; {summary.t_end:.3f} s robot time in "
          f"{summary.wall_s:.2f} s wall ({summary.t_end / summary.wall_s:.2f}x real time: franky-sim's pace)")
    share = missed / max(1, ticks + missed)
    print(f"  missed robot cycles: {missed} of {ticks + missed} = {share:.3%} (target <= 0.5 %: "
          f"{'met' if share <= 0.005 else 'NOT met'}; ratio {share / 0.005:.2f}x the target)")
    print(f"  cycle period (wall, between states): p10 {(dt + rt['lateness_p10_s']) * 1e3:.3f} / p50 "
          f"{(dt + rt['lateness_p50_s']) * 1e3:.3f} / p90 {(dt + rt['lateness_p90_s']) * 1e3:.3f} ms; longest {(dt + rt['lateness_max_s']) * 1e3:.1f} ms")
    print(f"  state -> end of tick: p10 {rt['compute_p10_s'] * 1e6:.0f} / p50 {rt['compute_p50_s'] * 1e6:.0f} / p90 "
          f"{rt['compute_p90_s'] * 1e6:.0f} / p99 {rt['compute_p99_s'] * 1e6:.0f} us; p50 = "
          f"{rt['compute_p50_s'] / dt:.2f}x the 1 ms cycle")
    print(f"  goal error at the end: {error * 1e3:.3f} mm (target < 2 mm: {'met' if error < 2e-3 else 'NOT met'})")
    print(f"  logged commands vs the FCI limits: {check.line()}")
    print(f"  {gap.line()}")
    print(f"  I/O: {summary.io.get('records')} records pushed, {summary.io.get('dropped_records')} dropped")
    return 0 if (share <= 0.005 and error < 2e-3 and check.torque <= 1 and check.torque_rate <= 1) else 1


if __name__ == "__main__":
    sys.exit(main())
