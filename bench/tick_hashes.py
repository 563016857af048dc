"""Fingerprints of every shipped skill's run: the check that a change to the tick changes no number.

For each ``skills/*.yaml`` and the fresh kinds of ``bench/core_kinds.py``, ``make_runtime(skill)`` (a `WorldRuntime` for a scene skill) on its
robot, fast mode, joint limits on, ``--ticks`` ticks (a skill that ends is restarted, as a
learner's episodes restart it), on each path asked for (``auto``: the compiled core where the
skill runs on it; ``reference``: the Python oracle). Prints per skill and path the sha256 of the
records' numbers and names — t, q, qd, u (float64 bytes), the active primitives with their
phases, the label, errors, damping, clamp count, fault, events, done, limits, blend — and of
the events handed to ``on_event``. Two checkouts that print the same lines computed the same
runs bit for bit (on one machine: BLAS kernels differ between CPUs).

Usage: python bench/tick_hashes.py [--ticks 4000] [--paths auto reference] [--skills reach tball]
"""
from __future__ import annotations

import argparse
import glob
import hashlib
import os
import struct
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SKILLS = os.path.join(HERE, "..", "skills")
sys.path.insert(0, HERE)
from core_kinds import FRESH  # noqa: E402  the kinds written afresh (impedance wipe, passive reach)


def _record_bytes(rec) -> bytes:
    parts = [struct.pack("<d", rec.t), np.ascontiguousarray(rec.q, dtype="<f8").tobytes(),
             np.ascontiguousarray(rec.qd, dtype="<f8").tobytes(), np.ascontiguousarray(rec.u, dtype="<f8").tobytes()]
    text = repr((rec.label, tuple((n, float(p)) for n, p in rec.active),
                 tuple(sorted((n, float(e)) for n, e in rec.errors.items())), float(rec.damping), int(rec.clamped),
                 rec.fault, tuple(rec.events), bool(rec.done), tuple(rec.limits), float(rec.blend),
                 None if rec.marking is None else tuple(sorted(rec.marking.items()))))
    parts.append(text.encode())
    for world in ("objects", "wrenches"):  # a world skill's record: object states, sensor readings
        value = getattr(rec, world, None)
        if value is not None:
            parts.append(np.ascontiguousarray(value, dtype="<f8").tobytes())
    return b"".join(parts)


def run(name: str, core: str, ticks: int) -> tuple[str, str, str]:
    """``(path taken, records sha256, events sha256)`` of ``ticks`` ticks of the skill ``name``
    (a ``skills/*.yaml`` or one of `core_kinds.FRESH`)."""
    from motorik.robots import load_robot
    from motorik.runtime import RuntimeConfig
    from motorik.runtime.learning.world_runtime import make_runtime

    from core_kinds import load

    skill, overrides = load(name)
    robot = load_robot(getattr(skill, "robot", "panda") or "panda")
    rec_hash, ev_hash = hashlib.sha256(), hashlib.sha256()

    def on_event(t, kind, message):
        ev_hash.update(repr((float(t), kind, message)).encode())

    def on_record(rec):
        rec_hash.update(_record_bytes(rec))

    rt = make_runtime(skill, robot, config=RuntimeConfig(realtime=False, core=core, **overrides), on_record=on_record,
                      on_event=on_event)
    for _ in range(ticks):
        rec = rt.tick()
        if rec.done or rec.fault:
            rt.restart()
    taken = rt.config.core
    return taken, rec_hash.hexdigest()[:16], ev_hash.hexdigest()[:16]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=4000)
    ap.add_argument("--paths", nargs="+", default=["auto", "reference"], choices=["auto", "reference"])
    ap.add_argument("--skills", nargs="+", default=None, help="skill names (default: every skills/*.yaml)")
    args = ap.parse_args(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    names = args.skills or sorted(os.path.splitext(os.path.basename(p))[0]
                                  for p in glob.glob(os.path.join(SKILLS, "*.yaml"))) + list(FRESH)
    for name in names:
        for core in args.paths:
            taken, rec, ev = run(name, core, args.ticks)
            print(f"{name:<22} {core:<9} -> {taken:<9} records {rec}  events {ev}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
