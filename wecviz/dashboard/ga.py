"""The per-session GA: one background optimisation per browser session, streamed through a queue.

The worker thread runs the library's optimise pipeline
(:func:`wecviz.optimize.pipeline.optimise`, the one ``wecviz optimize`` runs) and only puts
``GenerationEvent`` records in a queue; :meth:`GASession.drain`, called on the
event loop by the session's periodic callback (or by hand in tests), moves them
into the parameters the views watch. ``Stop`` sets a ``threading.Event`` that
the runner checks between generations. A process-wide semaphore caps the number
of GA runs that execute at once; the rest wait in their own thread, shown as
"Queued", and leave without a slot when stopped or when their session closes. A
slot is released on finish, stop and error (``try/finally``). Queue waits and run
times go to the ``wecviz.dashboard.ga`` log (INFO, in the ``panel serve`` output).
"""

from __future__ import annotations

import functools
import logging
import os
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

import param

from wecviz.dashboard import backend
from wecviz.optimize.pipeline import OptimiseResult, optimise
from wecviz.optimize.problems import make_problem
from wecviz.optimize.runner import GASettings

GA_SLOTS_TOTAL = 2
"""How many GA runs execute at once in the server process."""
GA_SLOTS = threading.BoundedSemaphore(GA_SLOTS_TOTAL)
"""Process-wide cap on concurrently running GAs (deliberately shared by all sessions)."""

SLOT_POLL_S = 0.2
"""How often (s) a queued run checks its stop event while it waits for a slot."""

GA_THREAD_NICE = 10
"""How much lower than the server's the GA worker thread's CPU priority is (Linux nice, per thread).

The GA shares the process with the server's event loop; on a busy machine the loop starved and a
Stop click was handled seconds (tens of generations) late. A nicer worker leaves the loop the CPU."""


def lower_thread_priority(increment: int = GA_THREAD_NICE) -> bool:
    """Raise the calling thread's nice value by ``increment`` (Linux: per thread). False where unsupported."""
    try:
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, os.getpriority(os.PRIO_PROCESS, tid) + increment)
    except (AttributeError, OSError):  # not Linux, or not permitted: the thread keeps its priority
        return False
    return True

log = logging.getLogger(__name__)

STUDY_LABELS: dict[str, str] = {
    "I": "Study I: plant + layout, fixed control",
    "II": "Study II: plant + farm-level control + layout",
    "III": "Study III: plant + device-level control + layout",
    "P": "P: plant only", "C": "C: control only (farm level)", "L": "L: layout only",
    "LP": "LP: layout + plant", "PC": "PC: plant + control", "PCL": "PCL: plant + control + layout",
}

_DONE = object()


def better_run(a: Any, b: Any) -> bool:
    """Whether GA result ``a`` beats ``b``: feasible first, then the higher best p_v (kW/m^3)."""
    return (bool(a.feasible), float(a.best_p_v)) > (bool(b.feasible), float(b.best_p_v))


MOTION_LIMITS = ("heave_limit", "relative_heave_limit", "stroke_limit_m")
"""The GASession's optional motion limits, keyword arguments of :class:`wecviz.optimize.problems.FarmProblem`."""


class GASession(param.Parameterized):
    """Settings, state and streamed history of this session's GA run."""

    study = param.Selector(default="I", objects=list(STUDY_LABELS), doc="study or toolbox")
    site = param.Selector(default=backend.SITES[0], objects=list(backend.SITES), doc="site")
    scenario = param.Selector(default="hist", objects=list(backend.SCENARIOS), doc="scenario")
    method = param.Selector(default="ms-mbe", objects=list(backend.METHODS), doc="hydrodynamics method")
    pop_size = param.Integer(20, bounds=(4, 400), doc="population size")
    n_gen = param.Integer(15, bounds=(1, 1000), doc="generations")
    seed = param.Integer(1, bounds=(0, 2**31 - 1), doc="random seed")
    heave_limit = param.Number(None, allow_None=True, bounds=(0.01, 100.0), doc="max Hs-amplitude / D (-), or None")
    relative_heave_limit = param.Number(None, allow_None=True, bounds=(0.01, 100.0),
                                        doc="max significant relative heave / D (-), or None")
    stroke_limit_m = param.Number(None, allow_None=True, bounds=(0.01, 100.0),
                                  doc="max significant PTO stroke (m), or None")

    running = param.Boolean(False, doc="a run is in progress")
    generation = param.Integer(0, doc="last generation received")
    history = param.List(default=[], doc="GenerationEvent records received so far")
    best_design = param.Parameter(None, doc="best FarmDesign so far")
    best_p_v = param.Number(None, allow_None=True, doc="best p_v so far (kW/m^3)")
    stop_generation = param.Integer(None, allow_None=True,
                                    doc="generations the worker had finished when Stop reached the server (None: not stopped)")
    status = param.String("Idle.", doc="human-readable status")
    result = param.Parameter(None, doc="GAResult of the last finished run")
    results = param.Dict(default={}, doc="(study, site, scenario) -> best GAResult of the runs made in this session")

    def __init__(self, evaluator_factory=None, baseline_factory=None, **params: Any) -> None:
        params.setdefault("method", backend.default_method())
        super().__init__(**params)
        self._evaluator_factory = evaluator_factory or backend.evaluator
        self._baseline_factory = baseline_factory
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._run_id = 0
        self._batch: list[str] = []
        self._batch_due = False
        self._run_method = self.method
        self._result_methods: dict[tuple, str] = {}

    def start(self, _: Any = None) -> bool:
        """Start a run with the current settings (no-op while one is running)."""
        if self.running:
            return False
        try:
            evaluator = self._evaluator_factory(self.site, self.scenario, self.method)
            baseline = self._baseline_factory() if self._baseline_factory else None
            kwargs: dict[str, Any] = {name: getattr(self, name) for name in MOTION_LIMITS}
            if baseline is not None:
                kwargs["baseline"] = baseline
            problem = make_problem(evaluator, self.study, **kwargs)
            run = functools.partial(optimise, problem, GASettings(pop_size=self.pop_size, n_gen=self.n_gen,
                                                                  seed=self.seed))
        except Exception as exc:
            self.status = f"Cannot start: {type(exc).__name__}: {exc}"
            return False
        self._stop = threading.Event()
        self._queue = queue.SimpleQueue()
        self._run_id += 1
        self._run_method = self.method
        key = (self.study, self.site, self.scenario)
        self.param.update(running=True, generation=0, history=[], best_design=None, best_p_v=None,
                          result=None, stop_generation=None, status=f"Starting {STUDY_LABELS[self.study]} at {self.site}…")
        name = f"wecviz-ga-{id(self):x}-{self._run_id}"
        log.info("%s: start %s %s pop %d x %d gen", name, self.study, self.site, self.pop_size, self.n_gen)
        self._thread = threading.Thread(target=self._work, args=(run, self._queue, self._stop, key, name),
                                        name=name, daemon=True)
        self._thread.start()
        return True

    def start_batch(self, sites: list[str] | None = None) -> bool:
        """Run the current study at each site in turn (the site comparison's batch)."""
        if self.running:
            return False
        self._batch = list(sites or backend.SITES)
        self.site = self._batch.pop(0)
        ok = self.start()
        if not ok:
            self._batch = []
        return ok

    @property
    def batch_pending(self) -> list[str]:
        """Sites still waiting in the batch."""
        return list(self._batch)

    def stop(self, _: Any = None) -> None:
        """Ask the running GA to stop after the current generation (and drop any queued batch).

        Sets the stop event, then drains the queue (event loop only, like :meth:`drain`), so
        :attr:`stop_generation` counts the generations the worker had finished when the click arrived;
        the run ends with at most one more (the one in progress: :meth:`wecviz.optimize.runner.GARunner.run`
        checks the event before each generation).
        """
        self._batch, self._batch_due = [], False
        if not self.running:
            return
        self._stop.set()  # first: a generation that ends during the drain below is then the last one
        self.drain()
        log.info("session %x: stop requested at generation %d", id(self), self.generation)
        if self.running:
            self.param.update(stop_generation=self.generation, status="Stopping after the current generation…")

    @staticmethod
    def _work(run: Callable[..., OptimiseResult], q: queue.SimpleQueue, stop: threading.Event, key: tuple,
              name: str) -> None:
        """Worker thread: wait for a slot (leaving at once on stop), run, always release the slot.

        ``run(on_generation=, stop_event=)`` is the optimise pipeline bound to this run's problem and
        settings. Never touches Panel or HoloViews objects; everything goes through ``q``.
        """
        t0 = time.perf_counter()
        lower_thread_priority()
        if not GA_SLOTS.acquire(blocking=False):
            q.put(("queued",))
            log.info("%s: queued (all GA slots busy)", name)
            while not GA_SLOTS.acquire(timeout=SLOT_POLL_S):
                if stop.is_set():
                    log.info("%s: stopped while queued after %.1f s", name, time.perf_counter() - t0)
                    q.put((_DONE, None, "Stopped while queued (never started).", key))
                    return
        try:
            waited = time.perf_counter() - t0
            log.info("%s: slot acquired after %.1f s", name, waited)
            if stop.is_set():
                q.put((_DONE, None, "Stopped before starting.", key))
                return
            q.put(("started", waited))
            result = run(on_generation=q.put, stop_event=stop).ga
            log.info("%s: %s after %d generations, %.1f s", name, "stopped" if result.stopped else "finished",
                     result.n_gen, result.elapsed_s)
            q.put((_DONE, result, None, key))
        except Exception as exc:  # reported in the page
            log.exception("%s: GA failed", name)
            q.put((_DONE, None, f"GA failed: {type(exc).__name__}: {exc}", key))
        finally:
            GA_SLOTS.release()

    def drain(self) -> int:
        """Move queued worker records into the parameters (event loop only). Returns how many generations arrived.

        Everything that arrived is applied in **one** ``param.update``, so each view rebuilds at most
        once per call. Two rebuilds of one pane inside one held document batch (e.g. a generation
        and the final result in the same 200 ms tick) made Panel send an event for a figure the
        browser never received; BokehJS then rejected the whole patch ("reference pNNNN isn't
        known") and the final status was lost: the load test's "GA never seen to finish".
        """
        if self._batch_due and not self.running:  # a batch's next site starts one tick after the last result
            self._batch_due = False
            self.site = self._batch.pop(0)
            self.start()
            return 0
        events, done, changes = [], None, {}
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                break
            if isinstance(item, tuple) and item and item[0] is _DONE:
                done = item
            elif isinstance(item, tuple) and item and item[0] == "queued":
                changes["status"] = (f"Queued: all {GA_SLOTS_TOTAL} GA slots of the server are busy; "
                                     f"{STUDY_LABELS[self.study]} at {self.site} starts when one frees up…")
            elif isinstance(item, tuple) and item and item[0] == "started":
                waited = f" (queued {item[1]:.1f} s)" if item[1] >= 0.5 else ""
                changes["status"] = f"Running {STUDY_LABELS[self.study]} at {self.site}{waited}…"
            else:
                events.append(item)
        if events:
            last = events[-1]
            changes.update(
                history=self.history + events, generation=int(last.generation), best_design=last.best_design,
                best_p_v=float(last.best_p_v),
                status=(f"Generation {last.generation}/{self.n_gen}: best p_v = {last.best_p_v:.4g} kW/m³, "
                        f"{100 * last.feasible_fraction:.0f}% feasible, {last.elapsed_s:.1f} s"))
        if done is not None:
            changes.update(self._finished(*done[1:]))
        if changes:
            self.param.update(**changes)
        return len(events)

    def _finished(self, result: Any, error: str | None, key: tuple) -> dict[str, Any]:
        """Parameter changes for a finished run; marks the batch's next site as due."""
        log.info("session %x: run over, final status delivered (%s)", id(self), error or "ok")
        if error:
            self._batch = []
            return {"running": False, "status": error}
        self._batch_due = bool(self._batch) and not result.stopped
        if not self._batch_due:
            self._batch = []
        kept = self.results.get(key)
        keep_earlier = kept is not None and better_run(kept, result)
        if not keep_earlier:
            self._result_methods[key] = self._run_method
        what = "Stopped" if result.stopped else "Finished"
        pressed = (f", Stop pressed after generation {self.stop_generation}"
                   if result.stopped and self.stop_generation is not None else "")
        note = (f"; the comparison keeps this session's earlier, better run here (p_v = {kept.best_p_v:.4g} kW/m³)"
                if keep_earlier else "")
        return {"running": False, "result": result, "best_design": result.best_design, "best_p_v": result.best_p_v,
                "results": self.results if keep_earlier else {**self.results, key: result},
                "status": (f"{what} after {result.n_gen} generations ({result.n_evals} evaluations{pressed}, "
                           f"{result.elapsed_s:.1f} s): best p_v = {result.best_p_v:.4g} kW/m³"
                           f"{'' if result.feasible else ' (infeasible)'}{note}")}

    def result_method(self, study: str, site: str, scenario: str) -> str:
        """The hydrodynamics method of this session's run for ``results[(study, site, scenario)]``."""
        return self._result_methods.get((study, site, scenario), "?")

    def join(self, timeout: float = 120.0) -> None:
        """Wait for the worker thread (tests and scripts)."""
        if self._thread is not None:
            self._thread.join(timeout)

    def shutdown(self) -> None:
        """Stop the run and drop the batch (session closed); a queued run leaves without taking a slot."""
        self._batch, self._batch_due = [], False
        self._stop.set()
