"""Timers shared by the benchmark sections: best and median of repeated calls (s)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def best_of(func: Callable[[], object], repeat: int = 3) -> float:
    """Smallest wall time (s) of ``repeat`` calls of ``func``."""
    return best_of_wall_cpu(func, repeat)[0]


def best_of_wall_cpu(func: Callable[[], object], repeat: int = 3) -> tuple[float, float]:
    """Smallest wall time and smallest process CPU time (s) of ``repeat`` calls of ``func``.

    On a shared machine the CPU time (all threads of this process) is the better measure of
    the work done; the wall time includes waiting for other jobs.
    """
    walls, cpus = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        func()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return min(walls), min(cpus)


def median_time(func: Callable[[], object], repeat: int) -> float:
    """Median wall time (s) of ``repeat`` calls of ``func``."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)
