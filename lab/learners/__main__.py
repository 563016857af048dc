"""``python -m lab.learners NAME|all [--seeds N] [--out DIR]`` runs studies;
``python -m lab.learners report [--out DIR]`` writes REPORT.md from their CSVs."""

import argparse
import sys
import time

from . import STUDY_NAMES, default_seeds, get_study


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m lab.learners", description=__doc__)
    ap.add_argument("name", choices=STUDY_NAMES + ("all", "report"))
    ap.add_argument("--seeds", type=int, default=None, help="reporting seeds per method (default: the study's)")
    ap.add_argument("--out", default="runs/studies", help="output directory (default runs/studies)")
    ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    ap.add_argument("--quick", action="store_true", help="a small version (tests)")
    ap.add_argument("--report", default=None, help="report: where to write (default lab/learners/REPORT.md)")
    a = ap.parse_args(argv)
    if a.name == "report":
        from .report import write_report

        path = write_report(a.out, a.report)
        print(f"wrote {path}")
        return
    for name in (STUDY_NAMES if a.name == "all" else (a.name,)):
        t0 = time.time()
        seeds = a.seeds if a.seeds is not None else default_seeds(name)
        print(get_study(name)(seeds=seeds, out=a.out, workers=a.workers, quick=a.quick))
        print(f"[{name}] {time.time() - t0:.1f} s", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
