"""One thread per process for every numeric library, fixed before any of them loads.

OpenBLAS, OpenMP and MKL read their thread counts once, when they load; a seed trained with
several BLAS threads can differ in its bits from the same seed trained with one. dpwa runs seeds
in parallel as processes (``execution.workers``) and each computes on one thread, so importing
``dpwa_cli`` (the first import of the CLI, every stage script and every seed worker) sets these
variables before numpy or torch loads. Where a numeric library was loaded before ``dpwa_cli``,
:data:`PINNED_IN_TIME` is False and the executor runs even a single seed in a fresh process
(pipeline/executor.py), so ``execution.workers`` and the number of seeds never change a bit.
"""

from __future__ import annotations

import os
import sys

#: the variables the numeric libraries read when they load: one thread each
THREAD_ENV = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                               "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")}
#: the libraries that read them (or load one that does)
NUMERIC = ("numpy", "torch", "scipy", "pandas", "pyarrow")


def pin() -> bool:
    """Set :data:`THREAD_ENV` in this process's environment (inherited by its workers); True if
    no numeric library is loaded yet, so the settings take effect here too."""
    os.environ.update(THREAD_ENV)
    return not any(name in sys.modules for name in NUMERIC)


#: whether this process pinned its threads before a numeric library loaded
PINNED_IN_TIME = pin()
