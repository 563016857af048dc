"""Reproductions of the proposal's policy-search experiments (Sec. 3.3.2, 3.4) and two
outside tasks with published setups (dmpbbo's via-point task, Kober's PoWER sample).

Run ``python -m motorik.learners.studies NAME --seeds N --out DIR``; names:
``gradient-angle``, ``cartpole``, ``swingup``, ``dmp1d``, ``probability-matching``,
``viapoint``, ``power1d``. Each writes ``DIR/NAME.csv`` (``method,seed,episode,return``;
gradient-angle: ``method,problem,seed,samples,angle_deg``), ``DIR/NAME.png`` and
``DIR/NAME_summary.txt`` (episodes to reach 95 % of the best achievable return).

This subpackage is the one place in ``learners`` allowed to import ``motorik.primitives``
(the carve-out in README.md, "Layout"); ``cma`` (the CMA-ES peer) is imported lazily where used.
"""

STUDY_NAMES = ("gradient-angle", "cartpole", "swingup", "dmp1d", "probability-matching", "viapoint", "power1d")


def get_study(name):
    """The ``run(seeds, out, workers, quick)`` function of a study."""
    from ..errors import LearnerError

    if name == "gradient-angle":
        from .gradient_angle import run
    elif name == "cartpole":
        from .control import run_cartpole as run
    elif name == "swingup":
        from .control import run_swingup as run
    elif name == "probability-matching":
        from .probability_matching import run
    elif name in ("dmp1d", "viapoint", "power1d"):
        from . import dmp_tasks

        run = {"dmp1d": dmp_tasks.run_dmp1d, "viapoint": dmp_tasks.run_viapoint, "power1d": dmp_tasks.run_power1d}[name]
    else:
        raise LearnerError(f"unknown study {name!r}; expected one of {STUDY_NAMES}")
    return run
