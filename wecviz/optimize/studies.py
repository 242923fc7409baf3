"""One study at one site (GA, optional refinement, check), and the seed's study grid on Dask.

:func:`run_study` is what ``wecviz optimize`` calls: the optimise pipeline
(:func:`wecviz.optimize.pipeline.optimise`, which the dashboard's Optimise tab also runs),
GA with the optimising method (``sm-mbe`` by default), optionally the gradient polish,
then a check of the answer by ``ms``. It returns a
:class:`~wecviz.optimize.results.StudyResult` (its JSON file: :mod:`wecviz.optimize.results`).

:func:`run_batch` runs the grid sites x studies as independent Dask tasks (a
``LocalCluster`` by default, or any scheduler address) and :func:`write_tables`
writes the seed paper's Tables 2-4 (Studies I-III) as CSV and Markdown with the
optimising and check methods side by side, plus a layout plot per site and study.
"""

from __future__ import annotations

import functools
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wecviz.bookkeeping import BOOKKEEPINGS
from wecviz.conventions import default_omega
from wecviz.design import FIXED_PTO_DAMPING, FIXED_PTO_STIFFNESS, FarmDesign
from wecviz.evaluate import FarmEvaluator
from wecviz.files import write_text_atomic
from wecviz.hydro._threads import single_threaded_torch
from wecviz.hydro.providers import MBEProvider, get_fast_provider, get_provider
from wecviz.optimize.baselines import plot_layout
from wecviz.optimize.grid_encoding import grid_baseline_layout
from wecviz.optimize.pipeline import optimise
from wecviz.optimize.problems import (
    LAYOUT_ENCODINGS,
    OBJECTIVES,
    FarmProblem,
    PopulationEvaluator,
    StudySpec,
    study_spec,
)
from wecviz.optimize.refine import refine
from wecviz.optimize.results import CheckOutcome, GAOutcome, StudyResult, StudyTimings, jsonable, versions
from wecviz.optimize.runner import GASettings, GenerationEvent
from wecviz.schema import study_metric_names
from wecviz.sites import SITE_IDS, load_site

__all__ = [
    "METRIC_FIELDS",
    "BatchResult",
    "StudyRequest",
    "make_evaluator",
    "refine_record",
    "run_batch",
    "run_study",
    "study_baseline",
    "study_tables",
    "write_tables",
]

MAX_STUDY_DEVICES: int = 200
"""Most devices of one study (the design limit of the command line)."""

METRIC_FIELDS: tuple[str, ...] = study_metric_names()
"""FarmMetrics fields kept in result records (the spectra are left out to keep files small)."""


@dataclass(frozen=True)
class StudyRequest:
    """One optimisation: a study (I/II/III or a toolbox) at one site.

    Attributes:
        site: site id (``NAWC24``, ``NAEC8``, ``PI14``, ``N46229``).
        study: ``I``, ``II``, ``III`` or a toolbox (``P``, ``C``, ``L``, ``LP``, ``PC``, ``PCL``).
        control: ``farm`` or ``device`` for toolboxes with C (``None``: the study's own).
        scenario: climate scenario (``hist``, ``rcp45``, ``rcp85``).
        method: the optimising hydrodynamics (``sm-mbe``, ``ms-mbe`` or ``ms``).
        check_method: method of the check of the answer (``None``: no check).
        pop_size, n_gen, seed: GA settings.
        refine: run the gradient polish after the GA.
        refine_maxiter: SLSQP iterations of the polish.
        objective: ``p_v``, ``farm_power`` or ``aep``.
        heave_limit: optional limit on max significant heave amplitude / draft.
        relative_heave_limit: optional limit on max significant relative heave / draft.
        stroke_limit_m: optional limit on the max significant PTO stroke (m).
        device_power_limit_w: optional limit on each device's mean power (W).
        n_omega: frequencies of the evaluators' grid on [0.3, 2.0] rad/s (``None``: the default 200).
        bookkeeping: ``physical`` or ``toolbox``: the objective as the reference toolbox books it
            (:mod:`wecviz.bookkeeping`; the optimising and check evaluators both book it).
        n_devices: number of devices (5: the paper's; otherwise a grid baseline, :func:`study_baseline`).
        layout_encoding: ``xy`` (per-device x, y) or ``grid`` (grid plus offsets, for large farms).
    """

    site: str
    study: str = "III"
    control: str | None = None
    scenario: str = "hist"
    method: str = "sm-mbe"
    check_method: str | None = "ms"
    pop_size: int = 200
    n_gen: int = 100
    seed: int | None = 0
    refine: bool = False
    refine_maxiter: int = 50
    objective: str = "p_v"
    heave_limit: float | None = None
    device_power_limit_w: float | None = None
    n_omega: int | None = None
    relative_heave_limit: float | None = None
    stroke_limit_m: float | None = None
    bookkeeping: str = "physical"
    n_devices: int = 5
    layout_encoding: str = "xy"

    def __post_init__(self) -> None:
        study_spec(self.study, self.control)  # validates study and control
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective: {self.objective!r} is not one of {', '.join(OBJECTIVES)}")
        if self.bookkeeping not in BOOKKEEPINGS:
            raise ValueError(f"bookkeeping: must be one of {', '.join(BOOKKEEPINGS)}, got {self.bookkeeping!r}")
        if self.bookkeeping != "physical" and self.objective == "aep":
            raise ValueError("objective: 'aep' has no toolbox bookkeeping; choose p_v or farm_power")
        GASettings(pop_size=self.pop_size, n_gen=self.n_gen, seed=self.seed)
        if self.n_omega is not None and int(self.n_omega) < 2:
            raise ValueError(f"n_omega: must be >= 2, got {self.n_omega!r}")
        if int(self.n_devices) != self.n_devices or not 2 <= self.n_devices <= MAX_STUDY_DEVICES:
            raise ValueError(f"n_devices: must be an integer in [2, {MAX_STUDY_DEVICES}], got {self.n_devices!r}")
        if self.layout_encoding not in LAYOUT_ENCODINGS:
            raise ValueError(f"layout_encoding: {self.layout_encoding!r} is not one of {', '.join(LAYOUT_ENCODINGS)}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def study_baseline(spec: StudySpec, n_devices: int):
    """The design supplying a study's fixed variables: ``None`` (the problem's 5-device default) for
    5 devices, else a near-square grid (:func:`grid_baseline_layout`, R 3 m, D 0.5 m) with the
    spec's control or the paper's fixed control."""
    if n_devices == 5:
        return None

    x, y = grid_baseline_layout(n_devices)
    damping = FIXED_PTO_DAMPING if spec.pto_damping is None else spec.pto_damping
    stiffness = FIXED_PTO_STIFFNESS if spec.pto_stiffness is None else spec.pto_stiffness
    return FarmDesign(radius=3.0, draft=0.5, x=tuple(x), y=tuple(y), pto_damping=(damping,) * n_devices,
                      pto_stiffness=(stiffness,) * n_devices)


@functools.lru_cache(maxsize=16)
def make_evaluator(
    site: str,
    scenario: str = "hist",
    method: str = "sm-mbe",
    n_omega: int | None = None,
    spread: bool = False,
    bookkeeping: str = "physical",
) -> PopulationEvaluator:
    """``FarmEvaluator(load_site(site, scenario), method, omega, bookkeeping=...)``, cached per process.

    For ``sm-mbe`` with ``spread=False`` (the optimiser's hot path) the provider skips the
    committee members (``MBEProvider(spread=False)``), so each call evaluates the committee mean
    only instead of the mean plus every member (the spread is reported for final designs with
    ``spread=True``), and, unless ``n_omega`` is given, the fast path: the site-placed
    ``omega="adaptive"`` grid with the distilled students (:func:`wecviz.hydro.providers.get_fast_provider`;
    p_v within the 0.1 % p99 budget of the 200-point grid and the full committee: docs/validation.md).
    """
    omega = None if n_omega is None else default_omega(int(n_omega))
    climate = load_site(site, scenario)
    if method == "sm-mbe" and not spread:
        base = get_provider("sm-mbe")
        if callable(getattr(getattr(base, "terms", None), "members", None)):
            if omega is None:
                return FarmEvaluator(climate, omega="adaptive", provider=get_fast_provider(), bookkeeping=bookkeeping)
            return FarmEvaluator(climate, omega=omega, provider=MBEProvider(base.terms, "sm-mbe", spread=False),
                                 bookkeeping=bookkeeping)
    return FarmEvaluator(climate, method=method, omega=omega, bookkeeping=bookkeeping)


def _evaluators(
    request: StudyRequest, evaluator: PopulationEvaluator | None, check_evaluator: PopulationEvaluator | None
) -> tuple[PopulationEvaluator, PopulationEvaluator | None, PopulationEvaluator | None]:
    """(optimising evaluator, check evaluator, the one made here or None) for ``request``; overrides kept."""
    made = (
        None
        if evaluator is not None
        else make_evaluator(request.site, request.scenario, request.method, request.n_omega,
                            bookkeeping=request.bookkeeping)
    )
    if check_evaluator is None and request.check_method:
        check_evaluator = make_evaluator(request.site, request.scenario, request.check_method, request.n_omega,
                                         bookkeeping=request.bookkeeping)
    return evaluator or made, check_evaluator, made


def _reporter(request: StudyRequest, evaluator: PopulationEvaluator, made: PopulationEvaluator | None):
    """The evaluator of the final designs' metrics: for a made sm-mbe one, the committee mean and spread."""
    if evaluator is made and request.method == "sm-mbe":
        return make_evaluator(request.site, request.scenario, request.method, request.n_omega, spread=True,
                              bookkeeping=request.bookkeeping)
    return evaluator


def _metrics_record(evaluator: PopulationEvaluator, design) -> dict[str, Any]:
    metrics = evaluator.evaluate(design)
    return {
        name: jsonable(getattr(metrics, name)) for name in METRIC_FIELDS if getattr(metrics, name, None) is not None
    }


def _scalar(record: dict[str, Any], name: str) -> float:
    value = record.get(name)
    if value is None:
        return float("nan")
    return float(np.ravel(value)[0])


@single_threaded_torch()
def run_study(
    request: StudyRequest,
    on_generation: Callable[[GenerationEvent], None] | None = None,
    stop_event: threading.Event | None = None,
    evaluator: PopulationEvaluator | None = None,
    check_evaluator: PopulationEvaluator | None = None,
) -> StudyResult:
    """GA (+ optional polish) + check for one request; returns the typed result.

    ``evaluator`` / ``check_evaluator`` override the ones built from the request (tests, dashboard).
    Runs with one torch intra-op thread (:func:`single_threaded_torch`).
    """
    t0 = time.perf_counter()
    evaluator, check_evaluator, made = _evaluators(request, evaluator, check_evaluator)
    method = str(getattr(evaluator, "method", request.method))
    check_method = str(getattr(check_evaluator, "method", request.check_method)) if check_evaluator else None
    spec = study_spec(request.study, request.control)
    problem = FarmProblem(
        evaluator,
        spec,
        baseline=study_baseline(spec, request.n_devices),
        objective=request.objective,
        heave_limit=request.heave_limit,
        device_power_limit_w=request.device_power_limit_w,
        relative_heave_limit=request.relative_heave_limit,
        stroke_limit_m=request.stroke_limit_m,
        bookkeeping=request.bookkeeping,
        layout_encoding=request.layout_encoding,
    )
    t_setup = time.perf_counter() - t0
    outcome = optimise(
        problem,
        GASettings(pop_size=request.pop_size, n_gen=request.n_gen, seed=request.seed),
        polish_maxiter=request.refine_maxiter if request.refine else None,
        check_evaluator=check_evaluator,
        on_generation=on_generation,
        stop_event=stop_event,
    )
    ga, design = outcome.ga, outcome.design
    refinement = outcome.refinement.to_dict() if outcome.refinement is not None else None
    t_refine = outcome.refinement.elapsed_s if outcome.refinement is not None else 0.0
    t1 = time.perf_counter()
    reporter = _reporter(request, evaluator, made)
    metrics = _metrics_record(reporter, design)
    ga_metrics = _metrics_record(reporter, ga.best_design)
    check = None
    if check_evaluator is not None:
        check_metrics = _metrics_record(check_evaluator, design)
        check = CheckOutcome(method=check_method, metrics=check_metrics,
                             ga_metrics=_metrics_record(check_evaluator, ga.best_design),
                             p_v_kw_per_m3=_scalar(check_metrics, "p_v_kw_per_m3"))
    t_check = time.perf_counter() - t1
    total = time.perf_counter() - t0
    return StudyResult(
        design=design,
        p_v_kw_per_m3=_scalar(metrics, "p_v_kw_per_m3"),
        method=method,
        objective=request.objective,
        feasible=bool(design.is_feasible()) and (refinement["feasible"] if refinement else ga.feasible),
        metrics=metrics,
        ga=GAOutcome(design=ga.best_design, p_v_kw_per_m3=ga.best_p_v, objective=ga.best_objective,
                     feasible=ga.feasible, metrics=ga_metrics, n_gen=ga.n_gen, n_evals=ga.n_evals,
                     stopped=ga.stopped),
        refinement=refinement,
        check=check,
        history=jsonable([e.to_dict() | {"best_design": None} for e in ga.history]),
        settings=jsonable({
            **request.to_dict(),
            "toolbox": spec.toolbox,
            "control_level": spec.control if spec.has_control else "fixed",
            "variables": list(problem.variable_names),
            "constraints": list(problem.constraint_names),
            "ga": ga.settings.to_dict(),
        }),
        versions=versions(),
        timings=StudyTimings(setup_s=t_setup, ga_s=ga.elapsed_s, per_generation_s=ga.elapsed_s / max(ga.n_gen, 1),
                             refine_s=t_refine, check_s=t_check, total_s=total),
        stopped=ga.stopped,
    )


def refine_record(
    record: StudyResult,
    request: StudyRequest,
    evaluator: PopulationEvaluator | None = None,
    check_evaluator: PopulationEvaluator | None = None,
) -> StudyResult:
    """Polish the design of an earlier result with ``request.method`` (e.g. MS steps after an sm-mbe GA).

    Returns a new result: ``design``, ``p_v_kw_per_m3``, ``method``, ``feasible``, ``metrics``,
    ``refinement`` and ``check`` are replaced; the GA answer and history are kept.
    """
    t0 = time.perf_counter()
    evaluator, check_evaluator, made = _evaluators(request, evaluator, check_evaluator)
    problem = FarmProblem(  # the polish moves each device: the xy encoding, whatever the GA's
        evaluator,
        study_spec(request.study, request.control),
        baseline=None if record.design.n == 5 else record.design,
        objective=request.objective,
        heave_limit=request.heave_limit,
        device_power_limit_w=request.device_power_limit_w,
        relative_heave_limit=request.relative_heave_limit,
        stroke_limit_m=request.stroke_limit_m,
        bookkeeping=request.bookkeeping,
    )
    res = refine(problem, problem.encode(record.design), check_evaluator=check_evaluator,
                 maxiter=request.refine_maxiter)
    reporter = _reporter(request, evaluator, made)
    check = record.check
    if check_evaluator is not None:
        check_metrics = _metrics_record(check_evaluator, res.refined_design)
        check = CheckOutcome(method=str(getattr(check_evaluator, "method", request.check_method)),
                             metrics=check_metrics, p_v_kw_per_m3=_scalar(check_metrics, "p_v_kw_per_m3"),
                             ga_metrics=record.check.ga_metrics if record.check else None)
    timings = record.timings
    return record.replace(
        design=res.refined_design,
        method=str(getattr(evaluator, "method", request.method)),
        p_v_kw_per_m3=res.p_v_refined,
        feasible=res.feasible,
        metrics=_metrics_record(reporter, res.refined_design),
        refinement=jsonable(res.to_dict()),
        check=check,
        timings=StudyTimings(**(timings.to_dict() | {"refine_s": res.elapsed_s,
                                                     "total_s": timings.total_s + time.perf_counter() - t0})),
        settings=record.settings | {"refined_with": request.to_dict()},
    )


def _task(request_dict: dict[str, Any]) -> StudyResult:
    """Dask task: one study at one site (plain-data arguments, a picklable result)."""
    return run_study(StudyRequest(**request_dict))


@dataclass
class BatchResult:
    """Results of a batch run and the files written."""

    records: list[StudyResult]
    files: list[Path] = field(default_factory=list)
    elapsed_s: float = 0.0


def _expand(sites: Sequence[str] | str, studies: Sequence[str] | str) -> tuple[list[str], list[str]]:
    if isinstance(sites, str):
        sites = list(SITE_IDS) if sites.strip().lower() == "all" else [s.strip() for s in sites.split(",") if s.strip()]
    if isinstance(studies, str):
        studies = [s.strip().upper() for s in studies.split(",") if s.strip()]
    for s in sites:
        if s not in SITE_IDS:
            raise ValueError(f"sites: {s!r} is not one of {', '.join(SITE_IDS)} (or 'all')")
    for s in studies:
        study_spec(s)
    return list(sites), list(studies)


def run_batch(
    sites: Sequence[str] | str = "all",
    studies: Sequence[str] | str = ("I", "II", "III"),
    out_dir: str | Path | None = None,
    scheduler: str | None = None,
    client: Any = None,
    cluster_kwargs: dict[str, Any] | None = None,
    task: Callable[[dict[str, Any]], StudyResult] | None = None,
    on_done: Callable[[StudyResult], None] | None = None,
    **request_kwargs: Any,
) -> BatchResult:
    """Run every (site, study) as a Dask task; write per-run JSON, Tables 2-4 and layout plots to ``out_dir``.

    Args:
        sites: site ids or ``"all"``; studies: ``I``, ``II``, ``III`` (or toolboxes).
        out_dir: output folder (``None``: nothing written).
        scheduler: address of a running Dask scheduler; ``client``: an existing ``Client``;
            otherwise a ``LocalCluster(**cluster_kwargs)`` is started and closed.
        task: the function run per request dict (default: :func:`run_study` on a fresh request).
        on_done: called with each record as it completes.
        request_kwargs: :class:`StudyRequest` fields shared by every run (method, pop_size, ...).
    """
    from dask.distributed import Client, LocalCluster, as_completed

    t0 = time.perf_counter()
    site_list, study_list = _expand(sites, studies)
    requests = [StudyRequest(site=s, study=st, **request_kwargs) for st in study_list for s in site_list]
    own_client = own_cluster = None
    if client is None:
        if scheduler:
            client = own_client = Client(scheduler)
        else:
            own_cluster = LocalCluster(
                **({"n_workers": 2, "threads_per_worker": 1, "dashboard_address": ":0"} | (cluster_kwargs or {}))
            )
            client = own_client = Client(own_cluster)
    try:
        fn = task or _task
        futures = [
            client.submit(fn, r.to_dict(), key=f"wecviz-study-{r.study}-{r.site}-{i}", pure=False)
            for i, r in enumerate(requests)
        ]
        records = []
        for fut in as_completed(futures):
            rec = fut.result()
            records.append(rec)
            if out_dir is not None:  # each run is kept as soon as it completes
                st = rec.settings
                rec.write(Path(out_dir) / "runs" / f"{_run_stem(st)}.json")
            if on_done is not None:
                on_done(rec)
    finally:
        if own_client is not None:
            own_client.close()
        if own_cluster is not None:
            own_cluster.close()
    order = {(r.study, r.site): i for i, r in enumerate(requests)}
    records.sort(key=lambda rec: order.get((rec.settings["study"].upper(), rec.settings["site"]), 0))
    files: list[Path] = []
    if out_dir is not None:
        files = write_tables(records, out_dir)
    return BatchResult(records=records, files=files, elapsed_s=time.perf_counter() - t0)


_TABLE_NAMES = {"I": "table2_study_I", "II": "table3_study_II", "III": "table4_study_III"}


def _booked_suffix(settings: dict[str, Any]) -> str:
    """``-toolbox`` for a toolbox-booked run (file names differ when the bookkeeping does), else empty."""
    bookkeeping = settings.get("bookkeeping", "physical")
    return "" if bookkeeping == "physical" else f"-{bookkeeping}"


def _run_stem(settings: dict[str, Any]) -> str:
    """``study-<study>-<site>[-toolbox]``: the stem of a batch run's files."""
    return f"study-{settings['study']}-{settings['site']}{_booked_suffix(settings)}"


def study_tables(records: Sequence[StudyResult]) -> dict[str, Any]:
    """pandas DataFrames, one per study: the seed's Tables 2-4 with both methods side by side."""
    import pandas as pd

    rows: dict[str, list[dict[str, Any]]] = {}
    for rec in records:
        s = rec.settings
        study = str(s["study"]).upper()
        d = rec.design
        m, meth = rec.metrics, rec.method
        row: dict[str, Any] = {"site": s["site"], "R (m)": d.radius, "AR": d.aspect_ratio, "D (m)": d.draft}
        spec = study_spec(study, s.get("control"))
        if spec.has_control and spec.control == "farm":
            row["B (kN s/m)"] = d.pto_damping[0] / 1e3
            row["K (kN/m)"] = d.pto_stiffness[0] / 1e3
        elif spec.has_control:
            row["B (kN s/m)"] = " ".join(f"{b / 1e3:.1f}" for b in d.pto_damping)
            row["K (kN/m)"] = " ".join(f"{k / 1e3:.1f}" for k in d.pto_stiffness)
        row[f"p_v {meth} (kW/m3)"] = rec.p_v_kw_per_m3
        check = rec.check
        if check:
            row[f"p_v {check.method} (kW/m3)"] = check.p_v_kw_per_m3
        row[f"P {meth} (kW)"] = _scalar(m, "farm_power_delivered_w") / 1e3
        if check:
            row[f"P {check.method} (kW)"] = _scalar(check.metrics, "farm_power_delivered_w") / 1e3
        if m.get("objective_toolbox_mw") is not None:
            row[f"P toolbox {meth} (MW)"] = _scalar(m, "objective_toolbox_mw")
            if check:
                row[f"P toolbox {check.method} (MW)"] = _scalar(check.metrics, "objective_toolbox_mw")
            row[f"p_v toolbox {meth} (kW/m3)"] = _scalar(m, "p_v_toolbox_kw_per_m3")
        if not spec.has_control:
            row[f"q {meth}"] = _scalar(m, "q_factor")
            if check:
                row[f"q {check.method}"] = _scalar(check.metrics, "q_factor")
        if rec.refinement:
            ref = rec.refinement
            row[f"p_v GA {meth} (kW/m3)"] = ref["p_v_ga_kw_per_m3"]
            if ref.get("p_v_ga_check_kw_per_m3") is not None:
                row[f"p_v GA {ref['check_method']} (kW/m3)"] = ref["p_v_ga_check_kw_per_m3"]
        row["s/gen"] = rec.timings.per_generation_s
        row["total (s)"] = rec.timings.total_s
        rows.setdefault(study, []).append(row)
    return {study: pd.DataFrame(r) for study, r in rows.items()}


def _markdown(df: Any, floatfmt: str = "{:.4g}") -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for _, row in df.iterrows():
        cells = [floatfmt.format(v) if isinstance(v, (float, np.floating)) else str(v) for v in row.tolist()]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_tables(records: Sequence[StudyResult], out_dir: str | Path) -> list[Path]:
    """Write each result's JSON, the study tables (CSV + Markdown) and a layout plot per result."""
    out = Path(out_dir)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    (out / "layouts").mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    for rec in records:
        s = rec.settings
        stem = _run_stem(s)
        files.append(rec.write(out / "runs" / f"{stem}.json"))
        design = rec.design
        title = (
            f"Study {s['study']} at {s['site']}: R = {design.radius:.2f} m, D = {design.draft:.2f} m, "
            f"p_v = {rec.p_v_kw_per_m3:.3g} kW/m3"
        )
        files.append(plot_layout(design, out / "layouts" / f"{stem}.png", title=title))
    suffixes = {str(rec.settings["study"]).upper(): _booked_suffix(rec.settings) for rec in records}
    for study, df in study_tables(records).items():
        name = _TABLE_NAMES.get(study, f"table_study_{study}") + suffixes[study]
        csv = out / f"{name}.csv"
        write_text_atomic(csv, df.to_csv(index=False))
        md = out / f"{name}.md"
        write_text_atomic(md, f"### Study {study}\n\n" + _markdown(df))
        files += [csv, md]
    return files

