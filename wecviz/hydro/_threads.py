"""Thread control for the MS solver: single-threaded BLAS, frequency chunks in parallel.

The solver's LAPACK calls act on stacks of small matrices (a few hundred rows), where
OpenBLAS threading brings no speed-up and, on a shared machine, thrashes badly (measured 5x
slower on 2 loaded cores). The heavy sections therefore run with one BLAS thread;
``WECVIZ_BLAS_THREADS=N`` overrides (0 = leave the library's setting alone). Independent
frequency chunks run on ``WECVIZ_THREADS`` worker threads (default: the number of CPUs, at
most 4; numpy releases the GIL in LAPACK and in the large element-wise operations).

:class:`FrequencyProgress` turns the solver's per-chunk "frequencies done" counts into calls of a
caller's ``progress(done, total)`` from whichever worker thread finishes a chunk; a callback that
raises stops the solve (:func:`parallel_map` cancels the chunks not yet started).

Torch gets the same treatment: the optimiser's and the surrogate's tensors are small (a
population of designs x frequencies), and on a shared 2-core machine two intra-op threads made
one sm-mbe generation of 200 designs 2-7x slower (:func:`single_threaded_torch` for a block,
:func:`set_torch_threads` for a whole process such as the dashboard server).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import AbstractContextManager, contextmanager, nullcontext
from typing import TypeVar

T = TypeVar("T")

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


def worker_threads() -> int:
    """Number of worker threads for independent frequency chunks (``WECVIZ_THREADS``)."""
    try:
        n = int(os.environ.get("WECVIZ_THREADS", "0"))
    except ValueError:
        n = 0
    if n <= 0:
        n = min(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1), 4)
    return max(n, 1)


def parallel_map(func: Callable[[int], T], items: Iterable[int]) -> list[T]:
    """``[func(i) for i in items]`` on worker threads (in order); serial for one item or thread."""
    items = list(items)
    n = min(worker_threads(), len(items))
    if n <= 1:
        return [func(i) for i in items]
    with ThreadPoolExecutor(max_workers=n) as pool:
        futures = [pool.submit(func, i) for i in items]
        try:
            return [f.result() for f in futures]
        except BaseException:  # the first error stops the map: chunks not yet started never run
            for f in futures:
                f.cancel()
            raise


class FrequencyProgress:
    """Counts solved frequencies and reports them to ``callback(done, total)`` (None: counts nothing).

    :meth:`advance` may be called from any worker thread; the calls are serialised, so the callback
    sees ``done`` increase and its last call is ``(total, total)``. Once the callback has raised,
    every later :meth:`advance` re-raises that exception without calling it again, so each worker
    stops at its next chunk boundary (a raising callback cancels the solve).
    """

    def __init__(self, callback: Callable[[int, int], object] | None, total: int) -> None:
        self.callback = callback
        self.total = int(total)
        self.done = 0
        self._lock = threading.Lock()
        self._error: BaseException | None = None

    def advance(self, count: int) -> None:
        """``count`` more frequencies are solved."""
        if self.callback is None:
            return
        with self._lock:
            if self._error is not None:
                raise self._error
            self.done = min(self.done + int(count), self.total)
            try:
                self.callback(self.done, self.total)
            except BaseException as exc:
                self._error = exc
                raise


def set_torch_threads(n: int) -> int | None:
    """Set torch's intra-op thread count to ``n`` (>= 1); return the previous one (None without torch)."""
    if n < 1:
        raise ValueError(f"n: torch intra-op threads must be >= 1, got {n}")
    try:
        import torch  # a plain import waits for another thread's import to finish (sys.modules may be partial)
    except ImportError:
        return None
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    return before


@contextmanager
def single_threaded_torch() -> Iterator[None]:
    """Run torch ops on one intra-op thread inside the block (restored after); also a decorator."""
    before = set_torch_threads(1)
    try:
        yield
    finally:
        if before is not None:
            set_torch_threads(before)
