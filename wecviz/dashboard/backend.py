"""What the dashboard's sessions share: site data, evaluators, the exact-check worker process.

Everything here is process-wide and **read-only** once built (site climates and
evaluators are cached per process and shared by all browser sessions); mutable
per-session state lives in :mod:`wecviz.dashboard.model` objects created by
``create_app()`` for each session. The views import the library's pure functions and
types (designs, the sites' CSV reader, the wave field, the optimise pipeline) directly;
what they share across sessions goes through this module. The identifiers below come from
the library (``wecviz.sites``, ``wecviz.hydro.providers``); only their display labels live here.
"""

from __future__ import annotations

import asyncio
import atexit
import contextlib
import ctypes
import functools
import itertools
import multiprocessing
import os
import threading
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from tornado.iostream import StreamClosedError
from tornado.websocket import WebSocketClosedError

from wecviz.dashboard.jobs import Cancelled
from wecviz.design import PAPER_BOUNDS, PRESCRIBED_LAYOUTS, SCALABLE_LAYOUTS
from wecviz.evaluate import FarmEvaluator
from wecviz.hydro._threads import single_threaded_torch
from wecviz.hydro.providers import METHODS as HYDRO_METHODS
from wecviz.hydro.providers import MBEProvider, get_provider
from wecviz.resources import data_path
from wecviz.sites import SCENARIOS as SITE_SCENARIOS
from wecviz.sites import SITE_IDS, load_site

SITES: tuple[str, ...] = SITE_IDS
"""The four sites of the seed paper (:data:`wecviz.sites.SITE_IDS`)."""

SITE_LABELS: dict[str, str] = {
    "NAWC24": "NAWC24 (Alaska, west coast)",
    "NAEC8": "NAEC8 (north-east coast)",
    "PI14": "PI14 (Pacific islands)",
    "N46229": "N46229 (Oregon buoy)",
}

_SCENARIO_LABELS = {"hist": "Historical", "rcp45": "RCP4.5", "rcp85": "RCP8.5"}
SCENARIOS: dict[str, str] = {s: _SCENARIO_LABELS.get(s, s) for s in SITE_SCENARIOS}
"""Scenario identifier (:data:`wecviz.sites.SCENARIOS`) -> display label."""

_METHOD_LABELS = {
    "sm-mbe": "SM-MBE (surrogate, fast)",
    "ms-mbe": "MS-MBE (exact pairs, MBE)",
    "ms": "MS (exact multiple scattering)",
}
METHODS: dict[str, str] = {m: _METHOD_LABELS.get(m, m) for m in reversed(HYDRO_METHODS)}
"""Evaluator method (:data:`wecviz.hydro.providers.METHODS`, listed fastest first) -> display label."""

EXACT_METHOD = "ms"
"""Method used for the background "exact" check."""

MAX_WECS = 50
"""Largest farm the dashboard offers (the surrogate MBE's pair models hold for any n; MS at 50 takes minutes)."""

SPREAD_MAX_WECS = 10
"""Largest farm whose fast evaluations also assemble every committee member for the p_v spread: it
multiplies the cost of a drag by the committee size plus one (1.5 s instead of about 0.25 s at 50 WECs)."""

OWN_PROCESS_MIN_WECS = SPREAD_MAX_WECS + 1
"""Smallest farm whose exact check runs in a process of its own, ended when superseded (MS takes minutes
at 50 WECs); smaller farms use the shared warm worker (seconds)."""

POLL_S = 0.2
"""How often (s) a waiting exact check looks at its cancel flag."""

EXACT_CHECK_NICENESS = 10
"""Niceness the exact-check processes (the shared worker, a large farm's own process) add to their own: the
server's interactive work (a drag's evaluation and the page update) then gets the CPU first on a busy
machine, and the background check takes what is left."""

REPO_ROOT = Path(__file__).resolve().parents[2]
MODELS_DIR = data_path("models")
VALIDATION_DIR = data_path("validation")

_lock = threading.Lock()
_process_torch = contextlib.ExitStack()
"""Holds :func:`single_threaded_torch` entered for the rest of the process (left at exit)."""
atexit.register(_process_torch.close)  # leave it while torch is still importable
_torch_pinned = False


def box_half_width(n: int) -> float:
    """Half-width of the allowed farm area (m): x in [0, L], y in [-L, L] (seed Table 1)."""
    return PAPER_BOUNDS.half_width(n)


def min_spacing(radius: float) -> float:
    """Minimum centre-to-centre distance 2 R + s_d (m)."""
    return PAPER_BOUNDS.min_spacing(radius)


def prescribed_layouts() -> dict[str, str]:
    """Display label -> name of the prescribed layouts: the toolbox's 5-WEC ones, then grid and
    staggered rows for any n (:meth:`wecviz.design.FarmDesign.from_layout`)."""
    fixed = {f"{name} ({len(xy[0])} WECs)": name for name, xy in PRESCRIBED_LAYOUTS.items()}
    return {**fixed, **{f"{'staggered rows' if name == 'staggered' else name} (any n)": name
                        for name in SCALABLE_LAYOUTS}}


@functools.lru_cache(maxsize=1)
def surrogate_available() -> bool:
    """True when the shipped sm-mbe models load (checked once per process)."""
    if not (MODELS_DIR.is_dir() and any(MODELS_DIR.iterdir())):
        return False
    try:
        get_provider("sm-mbe")
    except Exception:  # missing or unreadable models: fall back to ms-mbe
        return False
    return True


def available_methods() -> list[str]:
    """Evaluator methods usable on this installation (sm-mbe only when its models exist)."""
    return [m for m in METHODS if m != "sm-mbe" or surrogate_available()]


def default_method() -> str:
    """sm-mbe when shipped, else ms-mbe."""
    return "sm-mbe" if surrogate_available() else "ms-mbe"


@functools.lru_cache(maxsize=16)
def site(site_id: str, scenario: str = "hist") -> Any:
    """The site climate (cached per process, read-only)."""
    return load_site(site_id, scenario)


def _evaluator_for(site_climate: Any, method: str, spread: bool) -> Any:
    shared = FarmEvaluator(site_climate, method=method)
    if spread or not getattr(shared.provider, "spread", False):
        return shared
    return FarmEvaluator(site_climate, method=method,
                         provider=MBEProvider(shared.provider.terms, shared.method, shared.env, spread=False))


def with_spread(n: int) -> bool:
    """Whether fast evaluations of an ``n``-WEC farm report the committee spread (:data:`SPREAD_MAX_WECS`)."""
    return n <= SPREAD_MAX_WECS


@functools.lru_cache(maxsize=48)
def evaluator(site_id: str, scenario: str, method: str, spread: bool = True) -> Any:
    """A FarmEvaluator for a shipped site (cached per process; evaluate() is read-only).

    ``spread=False``: committee mean only (no p_v spread), for large farms (:func:`with_spread`).
    """
    return _evaluator_for(site(site_id, scenario), method, spread)


def custom_evaluator(site_climate: Any, method: str, spread: bool = True) -> Any:
    """An evaluator for an uploaded site (owned by the session that uploaded it)."""
    return _evaluator_for(site_climate, method, spread)


@functools.lru_cache(maxsize=16)
def site_summary(site_id: str, scenario: str = "hist") -> dict[str, Any]:
    """SiteClimate.summary() of a shipped site (a few seconds the first time; cached per process)."""
    return site(site_id, scenario).summary()


def torch_single_threaded_for_process() -> None:
    """One torch intra-op thread for the rest of this process (the server, the exact-check worker).

    Enters the library's :func:`wecviz.optimize.studies.single_threaded_torch` once and never
    leaves it (idempotent; a no-op without torch). Sessions already run in parallel; on a loaded
    2-core machine two intra-op threads made one sm-mbe evaluation ~25x slower (1.46 s vs 58 ms
    median, measured 2026-12-13).
    """
    global _torch_pinned
    with _lock:
        if _torch_pinned:
            return
        with contextlib.suppress(ImportError):
            _process_torch.enter_context(single_threaded_torch())
        _torch_pinned = True


MEMORY_RELEASE_DELAY_S = 2.0
"""How long (s) after a session is destroyed the server hands freed heap memory back to the OS: after
Bokeh's garbage collection of that session, and once for sessions that close together."""

_release_pending = False


def _c_library_function(name: str) -> Any:
    """The C library's function ``name`` of this process, or None (``malloc_trim``: glibc only)."""
    try:
        return getattr(ctypes.CDLL(None), name, None)
    except OSError:
        return None


def release_freed_memory() -> bool:
    """Return the C heap's free pages to the OS (glibc ``malloc_trim(0)``); False where unavailable.

    A closed session's objects are freed, but glibc keeps the freed pages mapped inside its heaps
    (resident) until something trims them: with nothing of the closed sessions alive, the load test's
    server grew 3-5 MiB per round (glibc ``mallinfo2``, docs/dashboard.md "Memory").
    """
    trim = _c_library_function("malloc_trim")
    if trim is None:  # not glibc (macOS, musl)
        return False
    trim(0)
    return True


def release_freed_memory_soon() -> None:
    """Schedule :func:`release_freed_memory` :data:`MEMORY_RELEASE_DELAY_S` from now on the running
    event loop (once for any number of calls meanwhile); runs it at once without a loop."""
    global _release_pending
    try:
        loop = asyncio.get_running_loop()
    except RuntimeError:  # no event loop in this thread (tests, scripts)
        release_freed_memory()
        return
    with _lock:
        if _release_pending:
            return
        _release_pending = True

    def run() -> None:
        global _release_pending
        with _lock:
            _release_pending = False
        release_freed_memory()

    loop.call_later(MEMORY_RELEASE_DELAY_S, run)



def _is_closed_page_write(context: dict[str, Any]) -> bool:
    """Whether an event-loop error is a write to a browser page's websocket that had already closed."""
    return isinstance(context.get("exception"), (WebSocketClosedError, StreamClosedError))


def quiet_closed_page_writes(loop: asyncio.AbstractEventLoop | None = None) -> None:
    """Keep the server log free of "Task exception was never retrieved" for messages that Bokeh was still
    sending to a page the user had just closed (Tornado's WebSocketClosedError / StreamClosedError):
    nothing is wrong on the server. Every other event-loop error goes to the handler that was there.
    Idempotent per loop; ``loop``: the running one by default."""
    loop = loop or asyncio.get_running_loop()
    if getattr(loop.get_exception_handler(), "wecviz_quiet", False):
        return
    previous = loop.get_exception_handler()

    def handler(the_loop: asyncio.AbstractEventLoop, context: dict[str, Any]) -> None:
        if _is_closed_page_write(context):
            return
        if previous is not None:
            previous(the_loop, context)
        else:
            the_loop.default_exception_handler(context)

    handler.wecviz_quiet = True  # type: ignore[attr-defined]
    loop.set_exception_handler(handler)


_pool: ProcessPoolExecutor | None = None
_pool_progress: Any = None
"""The shared worker's progress queue of (job, done, total) (parent side; created with the pool)."""
_worker_progress: Any = None
"""The same queue, in the worker process (set by :func:`_worker_init`)."""
_job_ids = itertools.count(1)
_job_progress: dict[int, tuple[int, int]] = {}
"""Latest (done, total) of each shared-worker job still waited for (job id -> progress)."""

Progress = Callable[[int, int], object]
"""``progress(done, total)``: frequencies of the exact check solved so far, and in all."""


def _background_priority() -> None:
    """Lower this (exact-check) process's CPU priority by :data:`EXACT_CHECK_NICENESS` (POSIX only)."""
    if hasattr(os, "nice"):
        os.nice(EXACT_CHECK_NICENESS)


def _worker_init(progress_queue: Any = None) -> None:
    global _worker_progress
    _worker_progress = progress_queue
    _background_priority()
    torch_single_threaded_for_process()


def exact_pool() -> ProcessPoolExecutor:
    """One worker process shared by all sessions for slow (ms, ms-mbe) evaluations.

    Running them in threads of the server process would hold the GIL for long stretches and
    starve the event loop that serves every session; a process does not.
    """
    global _pool, _pool_progress
    with _lock:
        if _pool is None:
            ctx = multiprocessing.get_context("spawn")
            _pool_progress = ctx.SimpleQueue()
            _pool = ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=_worker_init,
                                        initargs=(_pool_progress,))
    return _pool


EXACT_RESULTS_CACHED = 32
"""Exact results a process keeps, per (site, scenario, method, design): the worker its results, the server those
its sessions received. Every new session opens on the same default farm, whose check is then answered at once
instead of taking a core for seconds."""

_exact_results: OrderedDict[tuple, Any] = OrderedDict()


def clear_exact_results() -> None:
    """Forget this process's cached exact results."""
    _exact_results.clear()


def _recall(key: tuple) -> Any | None:
    """The result kept under ``key`` (now the most recently used), or None."""
    if key not in _exact_results:
        return None
    _exact_results.move_to_end(key)
    return _exact_results[key]


def _remember(key: tuple, result: Any) -> Any:
    """Keep ``result`` under ``key`` among this process's last :data:`EXACT_RESULTS_CACHED` results."""
    _exact_results[key] = result
    while len(_exact_results) > EXACT_RESULTS_CACHED:
        _exact_results.popitem(last=False)
    return result


def known_exact(site_id: str, scenario: str, design: Any) -> Any | None:
    """The exact (MS) metrics of ``design`` at a shipped site if this process already holds them, else None.

    The server process keeps the exact results its sessions received (:func:`remember_exact`), so a new
    session that opens on a farm checked before (every session opens on the same default farm) shows the
    exact numbers at once, with no job in the worker and no update after the page has arrived.
    """
    return _recall((site_id, scenario, EXACT_METHOD, design))


def remember_exact(site_id: str, scenario: str, design: Any, result: Any) -> None:
    """Keep the exact (MS) metrics of ``design`` at a shipped site for :func:`known_exact`."""
    _remember((site_id, scenario, EXACT_METHOD, design), result)


def _evaluate_in_worker(site_id: str, scenario: str, method: str, design: Any, job: int | None = None) -> Any:
    """The evaluation (in the shared worker), from the last ``EXACT_RESULTS_CACHED`` results when it was
    already made; progress goes to the pool's queue tagged with ``job``."""
    key = (site_id, scenario, method, design)
    known = _recall(key)
    if known is not None:
        return known
    progress = None
    if job is not None and _worker_progress is not None:
        def progress(done: int, total: int) -> None:
            _worker_progress.put((job, done, total))
    return _remember(key, evaluator(site_id, scenario, method).evaluate(design, progress=progress))


def _shared_worker_progress(job: int) -> tuple[int, int] | None:
    """Read the shared worker's progress queue (every job's messages) and return job ``job``'s latest."""
    with _lock:
        while _pool_progress is not None and not _pool_progress.empty():
            other, done, total = _pool_progress.get()
            if other in _job_progress:  # messages of jobs nobody waits for any more are dropped
                _job_progress[other] = (done, total)
        return _job_progress.get(job)


def evaluate_out_of_process(site_id: str, scenario: str, method: str, design: Any) -> Any:
    """``evaluator(site_id, scenario, method).evaluate(design)`` in the shared worker process (blocks)."""
    return exact_pool().submit(_evaluate_in_worker, site_id, scenario, method, design).result()


def _evaluate_to_pipe(conn: Any, site_id: str, scenario: str, method: str, design: Any) -> None:
    """Child process: evaluate, sending ("progress", done, total) as it goes, then ("ok", metrics) or
    ("error", message), through ``conn``."""
    _background_priority()
    torch_single_threaded_for_process()
    try:
        metrics = evaluator(site_id, scenario, method).evaluate(
            design, progress=lambda done, total: conn.send(("progress", done, total)))
        conn.send(("ok", metrics))
    except Exception as exc:  # sent to the parent, which raises it in the session's job
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


def evaluate_cancellable(site_id: str, scenario: str, method: str, design: Any,
                         cancelled: threading.Event, progress: Progress | None = None) -> Any:
    """Like :func:`evaluate_out_of_process`, but stopped when ``cancelled`` is set (raises :class:`Cancelled`).

    Farms of at least :data:`OWN_PROCESS_MIN_WECS` WECs run in a process of their own that is
    terminated on cancel (a running MS solve cannot be interrupted otherwise, and the shared worker
    serves every session); smaller ones in the shared worker, where a cancel drops a pending request
    and a running one finishes (seconds) with its result discarded.

    ``progress(done, total)`` is called in the calling thread with the frequencies solved so far, as
    the worker's messages arrive (through the shared worker's queue, read every :data:`POLL_S`, or the
    own process's pipe); never after a cancel.
    """
    if len(design.x) < OWN_PROCESS_MIN_WECS:
        return _in_shared_worker(site_id, scenario, method, design, cancelled, progress)
    ctx = multiprocessing.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_evaluate_to_pipe, args=(child, site_id, scenario, method, design), daemon=True)
    proc.start()
    child.close()
    try:
        while True:
            if cancelled.is_set():
                raise Cancelled("superseded")
            if not parent.poll(POLL_S):
                if not proc.is_alive() and not parent.poll(0):
                    raise RuntimeError(f"the exact-check process exited with code {proc.exitcode}")
                continue
            latest = None
            try:
                while parent.poll(0):  # every message that is there: the last progress, or the result
                    message = parent.recv()
                    if message[0] != "progress":
                        break
                    latest = message[1:]
            except EOFError:
                raise RuntimeError(f"the exact-check process exited with code {proc.exitcode}") from None
            if message[0] != "progress":
                status, value = message
                break
            if progress is not None and latest is not None and not cancelled.is_set():
                progress(*latest)
    finally:
        if proc.is_alive():
            proc.terminate()
        proc.join(5.0)
        parent.close()
    if status == "error":
        raise RuntimeError(value)
    return value


def _in_shared_worker(site_id: str, scenario: str, method: str, design: Any, cancelled: threading.Event,
                      progress: Progress | None) -> Any:
    """:func:`evaluate_cancellable` of a small farm: the shared worker, its progress through the pool's queue."""
    pool = exact_pool()
    job = next(_job_ids)
    with _lock:
        _job_progress[job] = (0, 0)
    try:
        future = pool.submit(_evaluate_in_worker, site_id, scenario, method, design, job)
        shown = None
        while not future.done():
            if cancelled.wait(POLL_S):
                future.cancel()
                raise Cancelled("superseded")
            latest = _shared_worker_progress(job)
            if progress is not None and latest != shown and latest[1]:
                progress(*latest)
                shown = latest
        return future.result()
    finally:
        with _lock:
            _job_progress.pop(job, None)
