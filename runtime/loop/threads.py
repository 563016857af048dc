"""The loop's BLAS: single-threaded.

A tick does a few dozen products of 7x7 matrices. BLAS threads gain nothing there and lose
real time to their wake-ups; on a loaded 2-core machine a threaded OpenBLAS made the median
tick 11x slower (2572 us vs 227 us, fork_join, measured in one run). The CLI sets
``OPENBLAS_NUM_THREADS=1`` before numpy is imported; a program that imported numpy first gets
the same limit from threadpoolctl when its first `Runtime` is built (process-wide, once;
``RuntimeConfig(blas_threads=None)`` leaves BLAS alone).
"""
from __future__ import annotations

__all__ = ["limit_blas_threads"]

_limited: int | None = None


def limit_blas_threads(n: int) -> None:
    """Limit every loaded BLAS and OpenMP runtime to ``n`` threads (once per process; later calls with the same n are free)."""
    global _limited
    if _limited == n:
        return
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=n)  # BLAS and OpenMP (dartpy loads libgomp)
    _limited = n
