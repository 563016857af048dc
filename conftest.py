"""Test-session settings that must hold before numpy is imported.

Single-threaded BLAS, as the `motorik` CLI runs (for tests/ and lab/tests/): the suite runs two pytest-xdist workers on
two cores, and BLAS threads on top of them only contend (and make floating-point reductions
depend on the thread count).
"""
import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
