"""The tick as it runs in production, beside the physics floor, and a stage breakdown that adds up.

Floor (the physics a 1 kHz tick cannot avoid), measured in the same run, in rounds
interleaved with the runtime's: Pinocchio ``computeAllTerms`` of the controller's model + one
raw DART ``world.step`` of **the skill's own world** (its scene's objects, contacts and
sensors; the robot alone for a skill without a scene).

Production pass (nothing wrapped): each skill runs in real time at 1 kHz exactly as
``motorik run`` runs it — the compiled core where the skill allows it, joint limits on,
records pushed into the shared-memory ring, the I/O process (``io.writer``) publishing on a
loopback Zenoh peer and writing the MCAP log, a subscriber in a third process. The tick's
compute time is what the pacer's own clock reads give (``RealtimeStats.compute``: start to
end of each tick). When the skill ends it is restarted, so every tick is a controlled one.

Stage pass (separate, instrumented, fast mode, same skill and path): the tick, and inside
it the graph step, the model (Pinocchio terms + frames), the core's numeric work (DMP steps,
rows, limits, null-space law, Gauss solve), the DART step and the record push, each timed
per tick; "other" is the tick minus their sum (bookkeeping in Python), so the rows add up to
the instrumented tick, whose median is printed beside the production one.

Fast mode as a user runs it (``run_skill_file(fast=True)``, what ``motorik run --fast
--no-bus --no-plot`` calls): wall time per tick of whole runs without a log and with
``--log``, against whole runs (start to done: the same ticks) of the bare fast ``Runtime.tick()``
loop of the same skill, interleaved with them (targets: within 1.2x without a log, 1.5x with one).

Usage: python bench/tick.py [--seconds 10] [--skills fork_join wipe_table] [--rounds 3]
Prints medians with p10/p90 and the ratio to the floor (target: tick <= 4x floor).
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
from _floor import floor_times  # noqa: E402
from _subscriber import CountingSubscriber  # noqa: E402

SKILLS = os.path.join(HERE, "..", "skills")


def _q(a, p):
    return float(np.percentile(np.asarray(a, dtype=float), p))


def _row(name, a_us, floor_us, width=22):
    med, p10, p90 = _q(a_us, 50), _q(a_us, 10), _q(a_us, 90)
    return f"{name:<{width}} {med:>8.1f} [{p10:>7.1f}, {p90:>7.1f}]  {med / floor_us:>6.2f}x"


def _runtime(robot, skill, **kw):
    """The runtime `motorik run` builds for `skill` (with its world when it has a scene)."""
    from motorik.runtime.learning.world_runtime import make_runtime

    return make_runtime(skill, robot, **kw)


def floor_round(robot, skill_path, n):
    """``n`` (computeAllTerms, DART step) pairs on the rest posture, with the controller's model
    and the raw ``world.step`` of the skill's own world; returns their sums [us]."""
    from motorik.runtime.loop.config import RuntimeConfig
    from motorik.tasks import load_skill

    rt = _runtime(robot, load_skill(skill_path), config=RuntimeConfig(realtime=False))
    return floor_times(rt.model, rt.sim, n)


def production_round(robot, skill_path, seconds, log_path, *, rt_priority=None, spin_margin=None):
    """One real-time run with the production I/O (the I/O process listens on a loopback port,
    with the scene's sink for a skill with a scene, as `motorik run` has it; a viewer in a third
    process subscribes to the state); returns (compute [us], stats dict, path taken, log
    result, states the viewer received). `rt_priority`/`spin_margin` as for ``RuntimeConfig``."""
    from motorik.runtime.control.scene_binding import robot_scene
    from motorik.runtime.io import endpoint, free_port
    from motorik.runtime.io.log.metadata import run_metadata
    from motorik.runtime.io.ring.writer import WriterProcess, io_priority
    from motorik.runtime.io.scene_view import scene_config
    from motorik.runtime.loop.config import RuntimeConfig
    from motorik.tasks import load_skill

    skill = load_skill(skill_path)
    scene = scene_config(*robot_scene(skill.scene)) if getattr(skill, "scene", None) is not None else None
    port = free_port()
    io = WriterProcess(robot.name, urdf_xml=robot.source.xml, zenoh={"listen": endpoint(port)}, state_every=1,
                       rt_priority=io_priority(rt_priority), scene=scene)
    viewer = CountingSubscriber(endpoint(port))
    try:
        config = RuntimeConfig(realtime=True, rt_priority=rt_priority,
                               **({} if spin_margin is None else {"spin_margin": spin_margin}))
        rt = _runtime(robot, skill, config=config, on_record=io.record, on_event=io.event)
        io.open_log(log_path, run_metadata(skill, rt.config, rt.sim.state()[0]))
        n_total = int(round(seconds / rt.config.dt))
        k = 0
        while k < n_total:
            k += rt.run((n_total - k) * rt.config.dt, until_done=True, between_ticks=io.supervise)
            if k < n_total:
                rt.restart()
        path = "reference" if rt.reference_reason else rt.config.core  # the path this skill took
        compute = np.asarray(rt.realtime.compute, dtype=float) * 1e6
        stats = rt.realtime.as_dict()
        log = io.close_log()
    finally:
        io.close()
        received = viewer.stop()
    return compute, stats, path, log, received


def fast_round(robot, skill_path, n):
    """Fast mode as learning runs it (no I/O, no pacing): ``n`` ticks; returns (wall [s] per
    tick for each block of up to 500 ticks, real-time factor of the whole, restarts of the
    skill included as learning has them)."""
    from motorik.runtime.loop.config import RuntimeConfig
    from motorik.tasks import load_skill

    rt = _runtime(robot, load_skill(skill_path), config=RuntimeConfig(realtime=False))
    blocks, done = [], 0
    t_all = time.perf_counter()
    while done < n:
        t0 = time.perf_counter()
        k = rt.run(500 * rt.config.dt, until_done=True)
        if k:  # the block's ticks only: the restart below is not a tick
            blocks.append((time.perf_counter() - t0) / k)
        if k < 500:
            rt.restart()
        done += max(k, 1)
    wall = time.perf_counter() - t_all
    return np.asarray(blocks), done * rt.config.dt / wall


def stage_round(robot, skill_path, n):
    """``n`` instrumented fast-mode ticks; returns {stage: per-tick [us]}."""
    from motorik.runtime.io.ring.writer import WriterProcess
    from motorik.runtime.loop.config import RuntimeConfig
    from motorik.runtime.loop.tick import Runtime
    from motorik.tasks import load_skill

    skill = load_skill(skill_path)
    io = WriterProcess(robot.name, urdf_xml=robot.source.xml, zenoh=None, state_every=1)
    stages = ("graph", "model", "core", "sim", "push")
    acc = dict.fromkeys(stages, 0)

    def timed(obj, attr, key):
        fn = getattr(obj, attr)

        def wrapper(*a, **kw):
            t0 = time.perf_counter_ns()
            out = fn(*a, **kw)
            acc[key] += time.perf_counter_ns() - t0
            return out
        setattr(obj, attr, wrapper)

    try:
        rt = _runtime(robot, skill, config=RuntimeConfig(realtime=False), on_record=io.record, on_event=io.event)
        rt.on_record = io.record
        timed(rt, "on_record", "push")
        timed(rt.sim, "step", "sim")  # a plant without step_clamped, and the safe hold's step
        if getattr(rt, "_step_clamped", None) is not None:  # the DART path's step after the compiled clamp
            timed(rt, "_step_clamped", "sim")
        timed(skill.graph, "step", "graph")
        act = rt._active
        if act.compiled is not None:
            timed(act.compiled[0], "compute", "model")
            timed(act.compiled[1], "tick", "core")
        else:  # the reference path: the model, then the solver (DMP steps fall into "other")
            timed(rt.model, "compute", "model")
            timed(rt.solver, "solve", "core")
        out = {k: np.empty(n) for k in stages + ("tick",)}
        for i in range(n):
            for key in stages:
                acc[key] = 0
            t0 = time.perf_counter_ns()
            rec = rt.tick()
            out["tick"][i] = (time.perf_counter_ns() - t0) / 1e3
            for key in stages:
                out[key][i] = acc[key] / 1e3
            io.supervise()
            if rec.done:
                rt.restart()
        out["other"] = out["tick"] - sum(out[k] for k in stages)
        return out, ("compiled" if act.compiled is not None else "reference")
    finally:
        io.close()


def user_fast_round(robot, skill_path, log_dir, n_runs):
    """``n_runs`` whole runs as ``motorik run --fast --no-bus --no-plot`` makes them, without a
    log and with ``--log``, each beside a whole run of the bare fast ``Runtime.tick()`` loop of
    the same skill (from its start until it is done: the same ticks, the same phases; blocks of
    the first ticks would compare a free-space approach with a run that also wipes). Returns
    (per-tick wall [s] of each bare run, each run without, each with a log; the last log's
    records and ticks; the I/O process's CPU [s] per record of each logged run, its drain loop
    from ``writer_main``'s own clock)."""
    from motorik.runtime.loop.config import RuntimeConfig
    from motorik.runtime.service.run_session import run_skill_file
    from motorik.tasks import load_skill

    bare, plain, logged, last, io_cpu = [], [], [], (0, 0), []
    for i in range(n_runs):
        rt = _runtime(robot, load_skill(skill_path), config=RuntimeConfig(realtime=False))
        t0 = time.perf_counter()
        k = rt.run(60.0, until_done=True)  # run_skill_file's cap is longer; every shipped skill ends sooner
        bare.append((time.perf_counter() - t0) / max(k, 1))
        s = run_skill_file(skill_path, fast=True, bus=False, log_path=None, plot_path=None)
        plain.append(s.wall_s / max(s.ticks, 1))
        log = os.path.join(log_dir, f"user-{os.path.basename(skill_path)}-{i}.mcap")
        s = run_skill_file(skill_path, fast=True, bus=False, log_path=log, plot_path=None)
        logged.append(s.wall_s / max(s.ticks, 1))
        last = (int((s.log_result or {}).get("records") or 0), s.ticks)
        writer = (getattr(s, "io", None) or {}).get("writer") or {}
        io_cpu.append(float(writer.get("cpu_s", np.nan)) / max(int(writer.get("records") or 0), 1))
    return np.asarray(bare), np.asarray(plain), np.asarray(logged), last, np.asarray(io_cpu)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="real-time seconds per skill per round")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--skills", nargs="+", default=["fork_join", "travelling_salesman"])
    ap.add_argument("--stage-ticks", type=int, default=3000)
    ap.add_argument("--user-runs", type=int, default=3, help="whole `motorik run --fast` runs per variant")
    args = ap.parse_args(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

    import dartpy
    import pinocchio as pin
    import zenoh

    from motorik.robots import load_robot

    robot = load_robot("panda")
    tmp = tempfile.mkdtemp(prefix="motorik-bench-")
    print(f"motorik tick on panda; pin {pin.__version__}, dartpy {getattr(dartpy, '__version__', '?')}, "
          f"zenoh {getattr(zenoh, '__version__', '?')}, numpy {np.__version__}; load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    for name in args.skills:
        path = os.path.join(SKILLS, f"{name}.yaml")
        floors, ticks, overruns, n_ticks, taken, logged, received = [], [], 0, 0, "", 0, 0
        for r in range(args.rounds):
            floors.append(floor_round(robot, path, 2000))
            compute, stats, taken, log, got = production_round(robot, path, args.seconds,
                                                               os.path.join(tmp, f"{name}-{r}.mcap"))
            received += max(got, 0)
            ticks.append(compute)
            overruns += stats["overruns"]
            n_ticks += stats["ticks"]
            logged += int((log or {}).get("records", 0))
        floors.append(floor_round(robot, path, 2000))
        floor = np.concatenate(floors)
        tick = np.concatenate(ticks)
        f50 = _q(floor, 50)
        stage, stage_path = stage_round(robot, path, args.stage_ticks)
        fast_blocks, rt_factor = fast_round(robot, path, args.stage_ticks)
        user_bare, user_plain, user_log, (user_records, user_ticks), user_io = user_fast_round(robot, path, tmp,
                                                                                              args.user_runs)
        print(f"\n== {name}: {args.rounds} x {args.seconds:g} s at 1 kHz, core path {taken!r} "
              f"(stage pass: {stage_path!r})")
        print(f"{'':<22} {'median':>8} [{'p10':>7}, {'p90':>7}]  x floor   (us)")
        print(_row("floor (cAT + DART)", floor, f50))
        print(_row("production tick", tick, f50) + f"   p99 {_q(tick, 99):.1f} us; target <= 4x: "
              + ("met" if _q(tick, 50) <= 4 * f50 else "NOT met"))
        print(f"  overruns {overruns} of {n_ticks} ticks ({100 * overruns / max(n_ticks, 1):.2f} %); "
              f"records logged {logged} of {n_ticks}; states received by the viewer (another process) {received}")
        print(f"fast mode (no I/O, no pacing, as learning runs): {_q(fast_blocks, 50) * 1e6:.1f} us per tick "
              f"[p10 {_q(fast_blocks, 10) * 1e6:.1f}, p90 {_q(fast_blocks, 90) * 1e6:.1f}] over blocks of 500, "
              f"{rt_factor:.1f}x real time (target >= 30x: {'met' if rt_factor >= 30 else 'NOT met'})")
        fast50 = _q(user_bare, 50) * 1e6
        print(f"fast Runtime.tick() loop over whole runs (start to done, as the runs below): {fast50:.1f} us per tick "
              f"[p10 {_q(user_bare, 10) * 1e6:.1f}, p90 {_q(user_bare, 90) * 1e6:.1f}] over {len(user_bare)} runs")
        for what, a, target in (("no log", user_plain, 1.2), ("--log", user_log, 1.5)):
            med = _q(a, 50) * 1e6
            print(f"motorik run --fast --no-bus ({what}): {med:.1f} us per tick [p10 {_q(a, 10) * 1e6:.1f}, "
                  f"p90 {_q(a, 90) * 1e6:.1f}] over {len(a)} runs, {1e-3 / (med * 1e-6):.1f}x real time, "
                  f"{med / fast50:.2f}x the fast Runtime.tick() loop (target <= {target}x: "
                  f"{'met' if med <= target * fast50 else 'NOT met'}), {med / f50:.2f}x floor")
        print(f"  the last --log run logged {user_records} records of {user_ticks} ticks; the I/O process's CPU "
              f"{_q(user_io, 50) * 1e6:.1f} us per record [p10 {_q(user_io, 10) * 1e6:.1f}, p90 {_q(user_io, 90) * 1e6:.1f}]"
              f" (its drain loop, all threads), against {fast50:.1f} us per tick")
        print("stage pass (instrumented; rows add up to its tick):")
        for key in ("graph", "model", "core", "sim", "push", "other", "tick"):
            print("  " + _row(key, stage[key], f50, width=20))
        total = sum(_q(stage[k], 50) for k in ("graph", "model", "core", "sim", "push", "other"))
        print(f"  sum of stage medians {total:.1f} us vs instrumented tick median {_q(stage['tick'], 50):.1f} us "
              f"(medians of a sum and a sum of medians differ by the spread only)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
