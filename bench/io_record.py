"""The I/O process's CPU per record: unpack, encode (state JSON, frame poses, link and object frames,
wrenches) and log, exactly as ``io.ring.writer_main`` handles a ring record, in this process.

Records are taken from a real fast run of each skill (its world's objects and wrenches
included, packed by ``RecordPacker`` as the tick packs them); then, in interleaved rounds, they
are handled as the I/O process handles them (``RecordUnpacker.unpack``, ``RecordSink``,
``SceneSink``, ``McapLogger(record_boundaries=True).end_record``), with each chunk writer the
logger has (``writer="lean"``: motorik's chunk builder, the default; ``writer="mcap"``: the
``mcap`` library's Writer, the oracle the tests hold it equal to), and without a log (the
unpack and encoding alone: what a run that only publishes pays). Prints the process's CPU time
per record (the machine is shared: wall time drifts with the other tenants' load), medians with
p10/p90 over the rounds, and the ratios in the same run.

A logged ``motorik run --fast`` goes at the I/O process's pace (backpressure), so this cost
per record is what bounds it: bench/tick.py's user rows show the whole run.

Usage: OPENBLAS_NUM_THREADS=1 python bench/io_record.py [--skills reach wipe_table] [--records 3000] [--rounds 7]
       [--baseline ../main/.venv/bin/python]   # the code before, in its own interpreter, round by round
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np

SKILLS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "skills")


def collect(robot, skill_path, n):
    """Up to `n` packed records of a fast run of the skill (restarted when it ends) and the
    packer's layout; the scene config for the I/O process (None without a scene)."""
    from motorik.runtime.control.scene_binding import robot_scene
    from motorik.runtime.io.ring.record_codec import RecordPacker
    from motorik.runtime.io.scene_view import scene_config
    from motorik.runtime.learning.world_runtime import make_runtime
    from motorik.runtime.loop.config import RuntimeConfig
    from motorik.tasks import load_skill

    skill = load_skill(skill_path)
    packer = RecordPacker()
    out = []

    def on_record(r):
        if packer.layout is None:
            packer.bind(r)
        out.append(packer.pack(r))

    rt = make_runtime(skill, robot, config=RuntimeConfig(realtime=False), on_record=on_record)
    while len(out) < n:
        k = rt.run(60.0, until_done=True)
        if len(out) < n:
            rt.restart()
        if not k:
            break
    scene = scene_config(*robot_scene(skill.scene)) if getattr(skill, "scene", None) is not None else None
    from motorik.runtime.service.robot_view import pose_frames

    return out[:n], packer.layout, scene, pose_frames(robot, skill)


def handle_round(robot, records, layout, scene, frames, path, writer):
    """Handle every record as the I/O process does; returns the CPU time per record [us] (the
    log's open and close, once per run, left out)."""
    import pinocchio as pin

    from motorik.runtime.io.log.storage import GuardedLog
    from motorik.runtime.io.ring.record_codec import RecordUnpacker
    from motorik.runtime.io.scene_view import scene_sink_from_config
    from motorik.runtime.io.sinks import RecordSink

    model = pin.buildModelFromXML(robot.source.xml)
    unpacker = RecordUnpacker(layout)
    log = None
    if writer is not None:
        kw = {} if writer == "default" else {"writer": writer}
        path = tempfile.mktemp(suffix=".mcap", dir=os.path.dirname(path))
        log = GuardedLog(path, robot=robot.name, record_boundaries=True, urdf=robot.source.xml, min_free=0, **kw)
    sink = RecordSink(model, logger=log, tf_every=20, frames=frames)
    world = scene_sink_from_config(scene, robot.name, logger=log) if scene else None
    if log is None:  # no log: the sinks encode as for a bus (a stand-in that takes the bytes)
        sink.bus = _Drop()
        if world is not None:
            world.bus = _Drop()
    t0 = time.process_time_ns()  # CPU time: what the I/O process spends, less hit by the other tenants' load
    for kind, payload in records:
        r = unpacker.unpack(kind, payload)
        sink(r)
        if world is not None:
            world(r)
        if log is not None:
            log.end_record()
    t1 = time.process_time_ns()  # opening and closing the log (once a run) are not a record's cost
    if log is not None:
        log.close()
    return (t1 - t0) / len(records) / 1e3


class _Drop:
    """A bus that takes what it is given and sends nothing (the encoding cost without Zenoh)."""

    def publish_state(self, payload):
        pass

    def publish_tf(self, payload):
        pass

    def publish_wrench(self, name, payload):
        pass


def measure(robot, got, rounds, writers, tmp):
    """{variant: [us per record per round]} for one skill's collected records `got`, variants
    interleaved round by round (one warm-up round first, not counted)."""
    records, layout, scene, frames = got
    res: dict = {w: [] for w in writers + ["no log"]}
    for i in range(rounds + 1):  # interleaved: the machine's drift hits every variant alike
        for w in writers + ["no log"]:
            path = os.path.join(tmp, "x.mcap")
            us = handle_round(robot, records, layout, scene, frames, path, None if w == "no log" else w)
            if i:
                res[w].append(us)
    return res, (len(records), frames, scene is not None)


def _baseline_round(python, name, n_records) -> dict:
    """One round of this script in another interpreter (another checkout's venv: its motorik)."""
    import json
    import subprocess

    out = subprocess.run([python, os.path.abspath(__file__), "--skills", name, "--records", str(n_records),
                          "--rounds", "1", "--json"], capture_output=True, text=True, check=True,
                         env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    return json.loads(out.stdout.strip().splitlines()[-1])[name]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skills", nargs="+", default=["reach", "wipe_table"])
    ap.add_argument("--records", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--json", action="store_true", help="print {skill: {variant: [us...]}} as one JSON line")
    ap.add_argument("--baseline", metavar="PYTHON",
                    help="also run each round with this interpreter (e.g. a main checkout's .venv/bin/python: the "
                         "code before), interleaved with this one's rounds")
    args = ap.parse_args(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

    from motorik.runtime.io.log import mcap_log
    from motorik.robots import load_robot

    robot = load_robot("panda")
    writers = list(getattr(mcap_log, "WRITERS", ("default",)))
    tmp = tempfile.mkdtemp(prefix="motorik-io-bench-")
    if args.json:
        import json

        print(json.dumps({name: measure(robot, collect(robot, os.path.join(SKILLS, f"{name}.yaml"), args.records),
                                        args.rounds, writers, tmp)[0] for name in args.skills}))
        return 0
    print(f"I/O process CPU per record (unpack, encode, log as writer_main does); load average "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs (shared machine); writers {writers}"
          + (f"; baseline {args.baseline}" if args.baseline else ""))
    for name in args.skills:
        res: dict = {}
        got = collect(robot, os.path.join(SKILLS, f"{name}.yaml"), args.records)
        for _ in range(args.rounds):
            mine, meta = measure(robot, got, 1, writers, tmp)
            for k, v in mine.items():
                res.setdefault(k, []).extend(v)
            if args.baseline:
                for k, v in _baseline_round(args.baseline, name, args.records).items():
                    res.setdefault(f"before: {k}", []).extend(v)
        n, frames, scene = meta
        print(f"\n== {name}: {n} records x {args.rounds} rounds, frames {frames}, scene {'yes' if scene else 'no'}")
        base_key = "before: default" if args.baseline else writers[-1]
        base = np.median(res[base_key])
        for w, a in res.items():
            a = np.asarray(a)
            print(f"  {w:<16} {np.median(a):7.1f} us/record [p10 {np.percentile(a, 10):6.1f}, "
                  f"p90 {np.percentile(a, 90):6.1f}]  {np.median(a) / base:5.2f}x {base_key}")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
