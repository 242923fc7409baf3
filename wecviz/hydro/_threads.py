"""BLAS thread control for the batched small dense solves of the MS solver.

The solver's LAPACK calls act on stacks of small matrices (a few hundred rows), where
OpenBLAS threading brings no speed-up and, on a shared machine, thrashes badly (measured 5x
slower on 2 loaded cores). The heavy sections therefore run with one BLAS thread;
``WECVIZ_BLAS_THREADS=N`` overrides (0 = leave the library's setting alone).
"""

from __future__ import annotations

import os
from contextlib import AbstractContextManager, nullcontext

_CONTROLLER = None


def blas_threads() -> AbstractContextManager:
    """Context manager limiting BLAS to ``WECVIZ_BLAS_THREADS`` (default 1) threads."""
    global _CONTROLLER
    try:
        n = int(os.environ.get("WECVIZ_BLAS_THREADS", "1"))
    except ValueError:
        n = 1
    if n <= 0:
        return nullcontext()
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:  # optional: without it the library's default threading is used
        return nullcontext()
    if _CONTROLLER is None:
        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER.limit(limits=n, user_api="blas")
