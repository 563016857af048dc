"""The tick-side cost of packing a record for the ring (``record_codec.RecordPacker.pack``).

Packs a 7-DOF panda ``TickRecord`` (two active primitives, their errors) `--n` times per
repeat, `--repeats` times, and prints the per-call cost [us] as median with p10/p90 over the
repeats, against the floor measured in the same run: ``marshal.dumps`` of the same field
tuple (what packing cannot go below) and the attrgetter alone; and the same packer without
its wall-clock stamp (the path before the stamp was added), interleaved repeat by repeat.

Usage: OPENBLAS_NUM_THREADS=1 python bench/record_pack.py [--n 20000] [--repeats 25]
"""
from __future__ import annotations

import argparse
import marshal
import os
import sys
import time

import numpy as np


def _per_call(fn, arg, n: int, repeats: int) -> np.ndarray:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        for _ in range(n):
            fn(arg)
        out.append((time.perf_counter_ns() - t0) / n / 1e3)
    return np.array(out)


def _line(name: str, a: np.ndarray) -> str:
    return f"{name:<34} median {np.median(a):.3f}  p10 {np.percentile(a, 10):.3f}  p90 {np.percentile(a, 90):.3f} us"


def main(argv=None) -> int:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=25)
    args = ap.parse_args(argv)

    from motorik.runtime.io.ring.record_codec import RecordPacker
    from motorik.runtime.loop.record import TickRecord

    rng = np.random.default_rng(0)
    q = rng.normal(size=7)
    r = TickRecord(1.25, "reach", (("reach", np.float64(0.5)), ("keep", 0.25)), q, -q, 2 * q,
                   {"reach": np.float64(0.01), "keep": 0.002}, np.float64(1e-4), 2, 3)
    packer = RecordPacker(r)
    get = packer._get
    bare = RecordPacker(r)
    bare._clock = None  # no wall-clock stamp: the pack of before
    pack, unstamped = [], []
    for _ in range(args.repeats):  # interleaved: the machine's load hits both alike
        pack.extend(_per_call(packer.pack, r, args.n, 1))
        unstamped.extend(_per_call(bare.pack, r, args.n, 1))
    pack, unstamped = np.array(pack), np.array(unstamped)
    floor = _per_call(lambda rec: marshal.dumps(get(rec)), r, args.n, args.repeats)
    getter = _per_call(get, r, args.n, args.repeats)
    print(f"RecordPacker.pack, 7-DOF TickRecord, {args.repeats} x {args.n} calls; load average {os.getloadavg()[0]:.2f} "
          "(shared machine)")
    print(_line("pack (what the tick pays)", pack))
    print(_line("pack without the stamp (before)", unstamped))
    print(_line("floor: marshal.dumps(attrgetter)", floor))
    print(_line("attrgetter alone", getter))
    print(f"pack / before: {np.median(pack) / np.median(unstamped):.3f}x (+{np.median(pack) - np.median(unstamped):.3f} us); "
          f"pack / floor: {np.median(pack) / np.median(floor):.3f}x; record {len(packer.pack(r)[1])} B "
          f"(before {len(bare.pack(r)[1])} B)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
