"""``python -m motorik.learners.studies NAME --seeds N --out DIR``."""

import argparse
import sys
import time

from . import STUDY_NAMES, get_study


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m motorik.learners.studies", description=__doc__)
    ap.add_argument("name", choices=STUDY_NAMES)
    ap.add_argument("--seeds", type=int, default=10, help="independent runs per method (default 10)")
    ap.add_argument("--out", default="runs/studies", help="output directory (default runs/studies)")
    ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    ap.add_argument("--quick", action="store_true", help="a small version (tests)")
    a = ap.parse_args(argv)
    t0 = time.time()
    summary = get_study(a.name)(seeds=a.seeds, out=a.out, workers=a.workers, quick=a.quick)
    print(summary)
    print(f"[{a.name}] {time.time() - t0:.1f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
