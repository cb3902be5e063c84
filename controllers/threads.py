"""Thread limits for worker processes: W workers use W cores, not W times a thread pool."""

from __future__ import annotations

THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
}
"""Set in every worker process (bench episodes, offline syntheses)."""

__all__ = ["THREAD_ENV"]
