"""Dask clusters for the parallel front ends: one way to open a ``distributed.Client``.

Used by the surrogates' training and validation (``wecviz train``, ``wecviz validate``) and by the
frequency-chunked MS solve (``wecviz evaluate --method ms --scheduler``,
:mod:`wecviz.hydro.dask_solve`). ``distributed`` is imported inside :func:`open_client`, so
importing this module costs nothing.
"""

from __future__ import annotations

import os
from typing import Any

THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
"""Environment variables set to 1 (unless already set) before a LocalCluster starts its workers."""

CONNECT_TIMEOUT_S = 10.0
"""How long (s) :func:`open_client` tries to reach a scheduler address by default."""


def open_client(scheduler: str | None = None, n_workers: int = 2, processes: bool = True,
                timeout_s: float = CONNECT_TIMEOUT_S) -> Any:
    """A ``distributed.Client``: of the scheduler at ``scheduler`` (``tcp://host:8786``), else of a new LocalCluster.

    Args:
        scheduler: address of a running scheduler; None starts a LocalCluster of ``n_workers`` workers
            with one thread each (worker processes, or threads of this process with ``processes=False``).
        timeout_s: how long to try to reach ``scheduler`` (s).

    Raises:
        ValueError: a malformed address (no port, unknown scheme).
        OSError: nothing answered at the address within ``timeout_s``.
    """
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout=timeout_s)
    for var in THREAD_VARIABLES:
        os.environ.setdefault(var, "1")
    cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=processes,
                           dashboard_address=":0", silence_logs=40)
    return Client(cluster)
