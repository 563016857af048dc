"""Reproductions of the proposal's policy-search experiments (Sec. 3.2-3.4) and outside
tasks with published setups (dmpbbo's via-point task, Kober's PoWER task, a user's point
mass), each with the claims it tests.

Run ``python -m lab.learners NAME --seeds N --out DIR`` (or ``all``), then
``python -m lab.learners report --out DIR`` to write ``REPORT.md`` beside this
file from the CSVs of the last run. Names: see :data:`STUDY_NAMES`. Each study writes
``DIR/NAME.csv`` (curves: ``method,seed,episode,return[,return_eval]``; gradient-angle:
``method,problem,seed,samples,angle_deg``), ``DIR/NAME_tuning.csv`` (the step-size
search on tuning seeds 1000-1002, disjoint from the reporting seeds 0..N-1),
``DIR/NAME_meta.json`` (the run's settings), ``DIR/NAME.png`` and ``DIR/NAME_summary.txt``;
``claims(DIR)`` of its module turns those into tested statements (:class:`.claims.Claim`).

This subpackage is the one place in ``learners`` allowed to import ``motorik.primitives``
(the carve-out in README.md, "Layout"); ``cma`` (the CMA-ES peer) is imported lazily where used.
"""

# name -> (module, run function, claims function or None, default seeds)
STUDIES = {
    "theory-figures": ("theory_figures", "run", "claims", 0),
    "gradient-angle": ("gradient_angle", "run", "claims", 30),
    "cartpole": ("cartpole", "run", "claims", 20),
    "swingup": ("swingup", "run", "claims", 20),
    "dmp1d": ("dmp_studies", "run_dmp1d", "claims", 20),
    "probability-matching": ("probability_matching", "run", "claims", 20),
    "viapoint": ("dmp_studies", "run_viapoint", "claims", 20),
    "power1d": ("dmp_studies", "run_power1d", "claims", 20),
    "pointmass": ("pointmass", "run", "claims", 20),
}
STUDY_NAMES = tuple(STUDIES)


def _module(name):
    import importlib

    from motorik.learners.errors import LearnerError

    if name not in STUDIES:
        raise LearnerError(f"unknown study {name!r}; expected one of {STUDY_NAMES}", field="name", value=name)
    return importlib.import_module(f"{__name__}.{STUDIES[name][0]}")


def get_study(name):
    """The ``run(seeds, out, workers, quick)`` function of a study."""
    return getattr(_module(name), STUDIES[name][1])


def get_claims(name):
    """``claims(out) -> list[Claim]`` of a study (reads the CSVs of its last run in ``out``)."""
    mod = _module(name)
    fn = getattr(mod, STUDIES[name][2])
    if mod.__name__.endswith("dmp_studies"):
        return lambda out: fn(out, name)
    return fn


def default_seeds(name) -> int:
    return STUDIES[name][3]
