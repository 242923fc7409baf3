"""Per-session background work: a small executor (two threads), results via a queue.

Worker threads never touch Panel or HoloViews objects. They put results into a
queue that the session drains on the event loop (one periodic callback per
session, or by hand in tests). Submitting a job under a key supersedes the
previous job under that key: a pending one is cancelled, a running one is
allowed to finish and its result is dropped. A job submitted with ``cancellable=True`` also gets
a ``cancelled`` event, set when it is superseded or cancelled, so that it can stop early (it
raises :class:`Cancelled`).
"""

from __future__ import annotations

import itertools
import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

HEAVY_JOBS = threading.BoundedSemaphore(1)
"""Process-wide cap on concurrent exact (MS) evaluations, deliberately shared by all sessions."""


class Cancelled(Exception):
    """A background job was superseded and stopped before it finished."""


@dataclass(frozen=True)
class JobResult:
    """A finished job: its key, the value or the error message, and its run time (s)."""

    key: str
    token: int
    value: Any
    error: str | None
    elapsed_s: float


class SessionJobs:
    """Two small executor threads per session (exact checks, site statistics); newest job per key wins."""

    def __init__(self) -> None:
        self._executor = ThreadPoolExecutor(max_workers=2, thread_name_prefix="wecviz-session")
        self._outbox: queue.SimpleQueue[JobResult] = queue.SimpleQueue()
        self._latest: dict[str, int] = {}
        self._futures: dict[str, Future] = {}
        self._cancel_flags: dict[str, threading.Event] = {}
        self._tokens = itertools.count(1)
        self._closed = False

    def submit(self, key: str, fn: Callable[..., Any], *args: Any, heavy: bool = True,
               cancellable: bool = False) -> int:
        """Run ``fn(*args)`` in the background, superseding the previous job under ``key``.

        ``cancellable``: call ``fn(*args, cancelled=event)``; the event is set when the job is superseded.
        """
        if self._closed:
            raise RuntimeError("session jobs are shut down")
        token = next(self._tokens)
        self._latest[key] = token
        self._stop(key)
        kwargs: dict[str, Any] = {}
        if cancellable:
            kwargs["cancelled"] = self._cancel_flags[key] = threading.Event()
        self._futures[key] = self._executor.submit(self._run, key, token, fn, args, kwargs, heavy)
        return token

    def _stop(self, key: str) -> None:
        """Cancel the pending job under ``key`` and tell a running cancellable one to stop."""
        future = self._futures.pop(key, None)
        if future is not None:
            future.cancel()
        flag = self._cancel_flags.pop(key, None)
        if flag is not None:
            flag.set()

    def cancel(self, key: str) -> None:
        """Drop the job under ``key`` (pending: cancelled; running: result discarded, a cancellable one stopped)."""
        self._latest[key] = -1
        self._stop(key)

    def is_current(self, key: str, token: int) -> bool:
        """Whether ``token`` is still the newest job under ``key``."""
        return self._latest.get(key) == token

    def _run(self, key: str, token: int, fn: Callable[..., Any], args: tuple, kwargs: dict[str, Any],
             heavy: bool) -> None:
        if not self.is_current(key, token):
            return
        lock = HEAVY_JOBS if heavy else None
        if lock is not None:
            lock.acquire()
        t0 = time.perf_counter()
        try:
            if not self.is_current(key, token):
                return
            value, error = fn(*args, **kwargs), None
        except Cancelled:  # superseded: nobody waits for this result
            return
        except ValueError as exc:  # an expected failure (bad input): its message names the culprit
            value, error = None, str(exc)
        except Exception as exc:  # reported in the page, never raised into the loop
            value, error = None, f"{type(exc).__name__}: {exc}"
        finally:
            if lock is not None:
                lock.release()
        self._outbox.put(JobResult(key, token, value, error, time.perf_counter() - t0))

    def drain(self) -> list[JobResult]:
        """Finished, still-current results (call on the event loop)."""
        out = []
        while True:
            try:
                item = self._outbox.get_nowait()
            except queue.Empty:
                return out
            if self.is_current(item.key, item.token):
                out.append(item)

    def wait(self, key: str, timeout: float = 60.0) -> None:
        """Block until the job under ``key`` is done (tests and scripts only)."""
        future = self._futures.get(key)
        if future is not None:
            future.result(timeout=timeout)

    def shutdown(self) -> None:
        """Cancel pending work; the running job finishes in the background."""
        self._closed = True
        for key in list(self._futures):
            self.cancel(key)
        self._executor.shutdown(wait=False, cancel_futures=True)
