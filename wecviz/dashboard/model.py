"""The per-session farm model: design inputs in, derived metrics out.

``FarmModel`` holds the design a user is editing (plant R and AR, PTO control
B and K at farm or device level, positions, wave direction) and the evaluation
context (site, scenario, method). One watcher recomputes the derived outputs
once per batch of changes (never per widget): it builds a candidate
:class:`wecviz.design.FarmDesign`, checks its constraint violations and, only if
it is feasible, evaluates it. An infeasible candidate keeps the last good design
and metrics and says why in ``message``; the violating devices are listed in
``violators``. An exact (MS) evaluation of each new good design then runs in
the background; the newest request supersedes older ones.
"""

from __future__ import annotations

import functools
import math
import re
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import param

from wecviz.dashboard import backend
from wecviz.dashboard.jobs import Cancelled, JobResult, SessionJobs
from wecviz.design import (
    FIXED_PTO_DAMPING,
    FIXED_PTO_STIFFNESS,
    PAPER_BOUNDS,
    PRESCRIBED_LAYOUTS,
    SCALABLE_LAYOUTS,
    FarmDesign,
)
from wecviz.hydro.trust import TrustVerdict, fast_path_verdict
from wecviz.schema import get_metric

DESIGN_INPUTS = (
    "radius", "aspect_ratio", "control", "pto_damping", "pto_stiffness", "device_damping",
    "device_stiffness", "x", "y", "beta_deg",
)
CONTEXT_INPUTS = ("site", "scenario", "method")

_INDEX_RE = re.compile(r"\d+")
_REVERTED_FIELD = re.compile(r"pto_(damping|stiffness)\[\d+\]$")
"""Violations of these fields are values outside their own range: refused and reverted, not kept."""


CARD_METRICS: dict[str, str] = {
    "p_v": "p_v_kw_per_m3", "power_kw": "farm_power_w", "power_delivered_kw": "farm_power_delivered_w",
    "aep": "aep_mwh", "q": "q_factor", "heave": "max_significant_relative_heave_over_draft",
    "stroke": "max_significant_pto_stroke_m",
}
"""Card key (the page's ``data-key``) -> metric of :mod:`wecviz.schema` shown on it."""


def _shown(metrics: Any, name: str) -> float | None:
    """A scalar metric in its display unit (:meth:`wecviz.schema.Metric.display`), None when absent."""
    value = getattr(metrics, name, None)
    return None if value is None else get_metric(name).display(float(value))


def _violators(violations: list[Any], n: int) -> list[int]:
    """Device indices (0-based) named in the violations' field names, e.g. 'x[3]' or 'spacing[1,2]'."""
    out: set[int] = set()
    for v in violations:
        field = str(getattr(v, "field", ""))
        if "[" in field or "(" in field:
            out.update(int(i) for i in _INDEX_RE.findall(field) if int(i) < n)
    return sorted(out)


def free_position(x: list[float], y: list[float], radius: float, n: int) -> tuple[float, float]:
    """A point inside the allowed box for ``n`` devices that keeps the minimum spacing (m)."""
    half = backend.box_half_width(n)
    gap = backend.min_spacing(radius) * 1.5
    for ring in range(1, 40):
        r = ring * gap
        for k in range(max(6, ring * 6)):
            a = -math.pi / 2 + math.pi * k / max(6, ring * 6 - 1)
            px, py = r * math.cos(a), r * math.sin(a)
            if not (0 <= px <= half and -half <= py <= half):
                continue
            if all(math.hypot(px - xi, py - yi) >= gap for xi, yi in zip(x, y)):
                return round(px, 2), round(py, 2)
    raise ValueError(f"no free position for WEC {len(x) + 1} in the allowed area")


class FarmModel(param.Parameterized):
    """Design inputs, evaluation context and derived outputs of one browser session."""

    # ---- plant
    radius = param.Number(3.0, bounds=PAPER_BOUNDS.radius, step=0.05, doc="WEC radius R (m)")
    aspect_ratio = param.Number(6.0, bounds=PAPER_BOUNDS.aspect_ratio, step=0.05, doc="aspect ratio R/D (-)")
    # ---- control (seed Study I defaults)
    control = param.Selector(default="farm", objects=["farm", "device"], doc="farm-level or device-level PTO")
    pto_damping = param.Number(FIXED_PTO_DAMPING, bounds=PAPER_BOUNDS.pto_damping, step=5e3,
                               doc="farm-level PTO damping B (N s/m)")
    pto_stiffness = param.Number(FIXED_PTO_STIFFNESS, bounds=PAPER_BOUNDS.pto_stiffness, step=1e3,
                                 doc="farm-level PTO stiffness K (N/m)")
    device_damping = param.List(default=[], item_type=float, doc="per-device B (N s/m), device-level control")
    device_stiffness = param.List(default=[], item_type=float, doc="per-device K (N/m), device-level control")
    # ---- layout
    x = param.List(default=[], item_type=float, doc="device x (m); x[0] = 0")
    y = param.List(default=[], item_type=float, doc="device y (m); y[0] = 0")
    n_wecs = param.Integer(5, bounds=(1, backend.MAX_WECS), doc="number of WECs")
    beta_deg = param.Number(0.0, bounds=(-180.0, 180.0), step=5.0, doc="wave direction of travel (deg, 0 = +x)")
    # ---- context
    site = param.Selector(default=backend.SITES[0], objects=list(backend.SITES), doc="site")
    scenario = param.Selector(default="hist", objects=list(backend.SCENARIOS), doc="climate scenario")
    method = param.Selector(default="ms-mbe", objects=list(backend.METHODS), doc="hydrodynamics method")
    auto_exact = param.Boolean(True, doc="run an exact MS check of each new design in the background")
    evaluation = param.Selector(default="auto", objects=["auto", "sync", "background"],
                                doc="evaluate in the callback (sync) or in the session's worker; auto: sync for sm-mbe")

    # ---- derived (read by views; set only by the model)
    design = param.Parameter(None, doc="last good FarmDesign")
    metrics = param.Parameter(None, doc="FarmMetrics of `design` with `metrics_method`")
    metrics_method = param.String("", doc="the method `metrics` was computed with (may lag `method` while "
                                          "a background evaluation runs)")
    exact = param.Parameter(None, doc="FarmMetrics of `design` with MS, once the background check is done")
    exact_status = param.String("", doc="'', 'running', 'done', 'failed: ...'")
    exact_elapsed_s = param.Integer(0, doc="whole seconds the running exact check has run (updated by the pump)")
    exact_done = param.Integer(0, doc="frequencies the running exact check has solved (updated by the pump)")
    exact_total = param.Integer(0, doc="frequencies the running exact check solves in all; 0 until it reports")
    violations = param.List(default=[], doc="violations of the candidate design")
    violators = param.List(default=[], item_type=int, doc="0-based indices of devices that violate a constraint")
    message = param.String("", doc="every message that applies, one per line: why the shown metrics are not "
                                   "those of the entered design, errors, and notices about the last input")
    eval_ms = param.Number(0.0, doc="wall time of the evaluation of the shown metrics (ms)")
    evaluating = param.Boolean(False, doc="a background evaluation of the entered design is running")
    revision = param.Integer(0, doc="incremented after every recompute")
    layout_reset = param.Event(doc="fired when a drag was rejected and the map must show the model's positions")

    def __init__(self, jobs: SessionJobs | None = None, evaluator_factory=None, **params: Any) -> None:
        params.setdefault("method", backend.default_method())
        super().__init__(**params)
        self.param.method.objects = list(backend.METHODS)
        self.jobs = jobs if jobs is not None else SessionJobs()
        self._evaluator_factory = evaluator_factory
        self.custom_sites: dict[str, Any] = {}
        self.result_handlers: dict[str, Callable[[JobResult], None]] = {}
        """Job key -> handler (event loop) for background results of views that share ``jobs``."""
        self._verify_next = False
        self._notices: list[str] = []
        """One-shot notices about the last input (snapped WEC 0, reverted values), shown with the problems."""
        self._problem = ""
        """Why the entered design is not the shown one (violations, failed evaluation); '' when it is."""
        if not self.x:
            self.apply_layout("near-symmetrical", recompute=False)
        self._sync_device_lists()
        self.param.watch(self._on_change, list(DESIGN_INPUTS + CONTEXT_INPUTS))
        self.param.watch(self._on_n, ["n_wecs"])
        self.recompute()

    # ------------------------------------------------------------------ inputs
    @property
    def draft(self) -> float:
        """D = R / AR (m)."""
        return self.radius / self.aspect_ratio

    def damping_per_device(self) -> list[float]:
        """B_pto of each device (N s/m) for the current control mode."""
        return list(self.device_damping) if self.control == "device" else [self.pto_damping] * self.n_wecs

    def stiffness_per_device(self) -> list[float]:
        """K_pto of each device (N/m) for the current control mode."""
        return list(self.device_stiffness) if self.control == "device" else [self.pto_stiffness] * self.n_wecs

    def _sync_device_lists(self) -> dict[str, list[float]]:
        n = len(self.x)
        upd = {}
        for name, farm in (("device_damping", self.pto_damping), ("device_stiffness", self.pto_stiffness)):
            cur = list(getattr(self, name))
            if len(cur) != n:
                upd[name] = (cur + [float(farm)] * n)[:n]
        if upd:
            with param.discard_events(self):
                self.param.update(**upd)
        return upd

    def set_positions(self, xs: list[float], ys: list[float]) -> bool:
        """Positions from a drag or the table (m). Returns False (and explains) when rejected.

        The first WEC (WEC 0) is fixed at the origin; the number of WECs changes only through ``n_wecs``.
        """
        xs = [float(v) for v in xs]
        ys = [float(v) for v in ys]
        if len(xs) != self.n_wecs or len(ys) != self.n_wecs:
            self._notify(f"Layout needs exactly {self.n_wecs} WECs (got {len(xs)}); use 'Number of WECs' "
                         "to add or remove devices. Previous layout kept.")
            self.param.trigger("layout_reset")
            return False
        if not all(math.isfinite(v) for v in xs + ys):
            self._notify("Positions must be finite numbers (m). Previous layout kept.")
            self.param.trigger("layout_reset")
            return False
        snapped = abs(xs[0]) > 1e-9 or abs(ys[0]) > 1e-9
        xs[0], ys[0] = 0.0, 0.0
        if snapped:
            self._notices.append("WEC 0 is fixed at the origin (0, 0) m.")
        if xs == list(self.x) and ys == list(self.y):
            if snapped:
                self._publish_message()
                self.param.trigger("layout_reset")
            return not snapped
        self.param.update(x=xs, y=ys)
        return True

    def refuse(self, reason: str) -> None:
        """Refuse an input the views could not even enter (e.g. a typed value outside a slider's range):
        say why and make the views show the model's state again."""
        self._notify(f"Refused: {reason}. Previous values kept.")
        self.param.trigger("layout_reset")

    def _notify(self, notice: str) -> None:
        """Show a notice now, beside the problems that still apply."""
        self._notices.append(notice)
        self._publish_message()

    def _publish_message(self) -> None:
        """``message`` = the pending notices and the current problem, one per line; the notices are consumed."""
        lines = [*dict.fromkeys(self._notices), *([self._problem] if self._problem else [])]
        self._notices = []
        self.message = "\n".join(lines)

    def apply_layout(self, name: str, recompute: bool = True) -> None:
        """Start from a prescribed layout: one of :data:`wecviz.design.PRESCRIBED_LAYOUTS` (5 WECs) or
        a grid / staggered rows (:data:`wecviz.design.SCALABLE_LAYOUTS`) of the current number of WECs."""
        n_layout = self.n_wecs if name in SCALABLE_LAYOUTS else len(PRESCRIBED_LAYOUTS[name][0])
        if self.n_wecs != n_layout:
            if recompute:
                self._notify(f"Prescribed layouts are defined for {n_layout} WECs; set 'Number of WECs' to "
                             f"{n_layout}.")
                return
            with param.discard_events(self):
                self.n_wecs = n_layout
        d = FarmDesign.from_layout(name, n=self.n_wecs, radius=self.radius, draft=self.draft,
                                   pto_damping=self.pto_damping, pto_stiffness=self.pto_stiffness)
        upd = dict(x=[float(v) for v in d.x], y=[float(v) for v in d.y])
        if recompute:
            self.param.update(**upd)
        else:
            with param.discard_events(self):
                self.param.update(**upd)

    def apply_design(self, design: Any, verify: bool = False, **context: str) -> None:
        """Copy a FarmDesign (e.g. the GA's best) and optional ``site``/``scenario`` into the inputs; one recompute.

        ``verify``: also run the exact MS check of that design once it is accepted (sm-mbe: now;
        ms-mbe / ms: when the background evaluation is done), even with ``auto_exact`` off.
        """
        unknown = set(context) - {"site", "scenario"}
        if unknown:
            raise TypeError(f"apply_design: unexpected context {sorted(unknown)}; allowed: site, scenario")
        self._verify_next = verify
        revision = self.revision
        n = len(design.x)
        b, k = list(map(float, design.pto_damping)), list(map(float, design.pto_stiffness))
        uniform = len(set(b)) == 1 and len(set(k)) == 1
        self.param.update(  # n with the positions in one batch: _on_n then finds them complete; the slider follows
            n_wecs=n, radius=float(design.radius), aspect_ratio=float(design.radius / design.draft),
            x=[float(v) for v in design.x], y=[float(v) for v in design.y],
            control="farm" if uniform else "device", pto_damping=b[0], pto_stiffness=k[0],
            device_damping=b, device_stiffness=k, beta_deg=math.degrees(float(design.beta)), **context,
        )
        if self._verify_next and self.revision == revision:
            self._verify_next = False  # nothing changed: check the shown design unless under way or done
            if not (self.exact_status == "running" or self.exact_status.startswith("done")):
                self.verify_exact()

    def _on_n(self, event: param.parameterized.Event) -> None:
        n_new = event.new
        xs, ys = list(self.x), list(self.y)
        if n_new < len(xs):
            xs, ys = xs[:n_new], ys[:n_new]
        while len(xs) < n_new:
            px, py = free_position(xs, ys, self.radius, n_new)
            xs.append(px)
            ys.append(py)
        b = (list(self.device_damping) + [float(self.pto_damping)] * n_new)[:n_new]
        k = (list(self.device_stiffness) + [float(self.pto_stiffness)] * n_new)[:n_new]
        self.param.update(x=xs, y=ys, device_damping=b, device_stiffness=k)

    # ------------------------------------------------------------------ derived
    def candidate(self) -> Any:
        """The FarmDesign for the current inputs (may violate constraints)."""
        return FarmDesign(
            radius=float(self.radius), draft=float(self.draft),
            x=tuple(float(v) for v in self.x), y=tuple(float(v) for v in self.y),
            pto_damping=tuple(float(v) for v in self.damping_per_device()),
            pto_stiffness=tuple(float(v) for v in self.stiffness_per_device()),
            beta=math.radians(float(self.beta_deg)),
        )

    def add_custom_site(self, name: str, climate: Any) -> str:
        """Register an uploaded SiteClimate for this session only and select it. Returns its key."""
        key = f"csv:{name}"
        self.custom_sites = {k: v for k, v in self.custom_sites.items() if not k.startswith(f"_eval::{key}::")}
        self.custom_sites[key] = climate
        if key not in self.param.site.objects:
            self.param.site.objects = [*self.param.site.objects, key]
        self.site = key
        return key

    def site_climate(self, site_id: str | None = None, scenario: str | None = None) -> Any:
        """The SiteClimate of the current (or a given) site and scenario."""
        site_id = site_id or self.site
        if site_id in self.custom_sites:
            return self.custom_sites[site_id]
        return backend.site(site_id, scenario or self.scenario)

    def evaluator(self, method: str | None = None, site_id: str | None = None, scenario: str | None = None) -> Any:
        """The evaluator for the current (or a given) context (process-cached for shipped sites)."""
        method = method or self.method
        site_id = site_id or self.site
        scenario = scenario or self.scenario
        if self._evaluator_factory is not None:
            return self._evaluator_factory(site_id, scenario, method)
        spread = backend.with_spread(self.n_wecs)
        if site_id in self.custom_sites:
            key = f"_eval::{site_id}::{method}::{spread}"
            if key not in self.custom_sites:
                self.custom_sites[key] = backend.custom_evaluator(self.custom_sites[site_id], method, spread)
            return self.custom_sites[key]
        return backend.evaluator(site_id, scenario, method, spread)

    def _on_change(self, *events: param.parameterized.Event) -> None:
        names = {e.name for e in events}
        if "control" in names and self.control == "device" and not names & {"device_damping", "device_stiffness"}:
            with param.discard_events(self):
                self.param.update(device_damping=[float(self.pto_damping)] * self.n_wecs,
                                  device_stiffness=[float(self.pto_stiffness)] * self.n_wecs)
        self.recompute()

    def recompute(self) -> None:
        """Check the candidate design, evaluate it if feasible, and queue the exact check.

        A per-device PTO value outside its allowed range (e.g. B < 0 typed into the table) is
        reverted to the shown design's value and named; a layout or a plant combination that
        breaks a constraint stays entered (its devices red) with the last good metrics shown.
        """
        t0 = time.perf_counter()
        self._sync_device_lists()
        try:
            cand = self.candidate()
            violations = list(cand.violations())
        except (ValueError, TypeError) as exc:
            self._problem = f"Invalid input: {exc}. Showing the last valid design."
            self._publish_message()
            self.param.update(revision=self.revision + 1)
            return
        if violations or not self.synchronous():
            self.jobs.cancel("eval")
            self._pending = None
        rejected = [v for v in violations if _REVERTED_FIELD.match(str(getattr(v, "field", "")))]
        if rejected and self.design is not None:
            self._revert_pto(rejected)
            return
        if violations:
            self._verify_next = False
            listed = "; ".join(str(getattr(v, "message", v)) for v in violations[:4])
            more = f" (+{len(violations) - 4} more)" if len(violations) > 4 else ""
            self._problem = f"Constraint violated: {listed}{more}. Metrics are those of the last valid design."
            self._publish_message()
            self.param.update(violations=violations, violators=_violators(violations, len(cand.x)),
                              evaluating=False, revision=self.revision + 1)
            return
        if not self.synchronous():
            self._pending = cand
            self._problem = ""
            self._publish_message()
            self.param.update(violations=[], violators=[], evaluating=True, revision=self.revision + 1)
            self._submit("eval", self.method, cand)
            return
        try:
            metrics = self.evaluator().evaluate(cand)
        except Exception as exc:  # shown in the page; the last good state stays
            self._failed(exc)
            return
        self._accept(cand, metrics, (time.perf_counter() - t0) * 1e3)

    def _revert_pto(self, rejected: list[Any]) -> None:
        """Put the shown design's B and K back into the inputs and say which values were refused."""
        d = self.design
        listed = "; ".join(str(getattr(v, "message", v)) for v in rejected[:4])
        self._notices.append(f"Refused: {listed}. Reverted to the last valid values.")
        b, k = [float(v) for v in d.pto_damping], [float(v) for v in d.pto_stiffness]
        n = len(self.x)
        b, k = (b + [b[-1]] * n)[:n], (k + [k[-1]] * n)[:n]
        with param.discard_events(self):
            self.param.update(device_damping=b, device_stiffness=k)
            if self.control == "farm":
                self.param.update(pto_damping=b[0], pto_stiffness=k[0])
        self.recompute()

    def synchronous(self) -> bool:
        """Whether evaluations run inside the callback (fast sm-mbe) or in the background."""
        return self.evaluation == "sync" or (self.evaluation == "auto" and self.method == "sm-mbe")

    def _failed(self, exc: BaseException | str) -> None:
        text = exc if isinstance(exc, str) else f"{type(exc).__name__}: {exc}"
        self._verify_next = False
        self._problem = f"Evaluation failed ({text}). Showing the last valid design."
        self._publish_message()
        self.param.update(violations=[], violators=[], evaluating=False, revision=self.revision + 1)

    def _accept(self, cand: Any, metrics: Any, elapsed_ms: float) -> None:
        self._problem = ""
        self._publish_message()
        method = str(getattr(metrics, "method", "") or self.method)
        self.param.update(design=cand, metrics=metrics, metrics_method=method, exact=None, violations=[],
                          violators=[], evaluating=False, eval_ms=elapsed_ms, exact_status="",
                          revision=self.revision + 1)
        verify, self._verify_next = self.auto_exact or self._verify_next, False
        if verify and self.metrics_method != backend.EXACT_METHOD:
            self.verify_exact()

    # ------------------------------------------------------------------ exact check
    def verify_exact(self) -> None:
        """Run MS for the current good design in the background (supersedes a previous check)."""
        if self.design is None:
            return
        if self.method == backend.EXACT_METHOD:
            self.param.update(exact=self.metrics, exact_status="done")
            return
        design = self.design
        self._exact_for = (design, self.site, self.scenario)
        known = backend.known_exact(self.site, self.scenario, design) if self._shared_results() else None
        if known is not None:
            self.param.update(exact=known, exact_status="done (this farm was checked before)")
            return
        self._exact_t0 = time.monotonic()
        self.param.update(exact_status="running", exact_elapsed_s=0, exact_done=0, exact_total=0)
        self._submit("exact", backend.EXACT_METHOD, design, progress=self._exact_progress_reporter())

    def wait_for_exact(self, timeout_s: float, poll_s: float = 0.05) -> bool:
        """Apply background results until the exact check is no longer running or ``timeout_s`` (s) have passed
        (outside a served page: a server's warm-up); returns whether the exact metrics are known."""
        deadline = time.monotonic() + timeout_s
        while self.exact_status == "running" and time.monotonic() < deadline:
            time.sleep(poll_s)
            self.pump()
        return self.exact is not None

    def _exact_progress_reporter(self) -> Callable[[int, int], None]:
        """A progress callback for a new exact check (any thread): it leaves (check, done, total) where the
        pump finds it; the checks it supersedes have other numbers, so their late reports are ignored."""
        check = self._exact_check = getattr(self, "_exact_check", 0) + 1

        def report(done: int, total: int) -> None:
            self._exact_progress = (check, done, total)
        return report

    def _shared_results(self) -> bool:
        """Whether evaluations run on the shipped evaluators of a shipped site (results any session may reuse)."""
        return self._evaluator_factory is None and self.site not in self.custom_sites

    def _submit(self, key: str, method: str, design: Any, progress: Callable[[int, int], None] | None = None) -> None:
        """Evaluate in the background, superseding the previous job under ``key``: for shipped sites in
        the shared worker process or, for large farms, in a process of its own that a newer request ends
        (:func:`backend.evaluate_cancellable`); else in a thread. ``progress(done, total)``: frequencies
        solved, reported from the job's thread (an exact check's; a superseded one stops at its next report
        in a thread)."""
        if self._shared_results():
            self.jobs.submit(key, functools.partial(backend.evaluate_cancellable, progress=progress), self.site,
                             self.scenario, method, design, heavy=len(design.x) >= backend.OWN_PROCESS_MIN_WECS,
                             cancellable=True)
        elif progress is not None:
            self.jobs.submit(key, _evaluate_in_thread, self.evaluator(method), design, progress,
                             heavy=method != "sm-mbe", cancellable=True)
        else:
            self.jobs.submit(key, self.evaluator(method).evaluate, design, heavy=method != "sm-mbe")

    def pump(self, results: list | None = None) -> list:
        """Apply finished evaluations and exact checks, pass registered keys to their handlers
        (event loop only); returns the other results (for the session)."""
        if self.exact_status == "running":
            elapsed = int(time.monotonic() - getattr(self, "_exact_t0", time.monotonic()))
            if elapsed != self.exact_elapsed_s:  # once a second: the seconds and the frequencies done
                check, done, total = getattr(self, "_exact_progress", (None, 0, 0))
                if check != getattr(self, "_exact_check", None):
                    done, total = 0, 0
                self.param.update(exact_elapsed_s=elapsed, exact_done=done, exact_total=total)
        others = []
        for res in self.jobs.drain() if results is None else results:
            if res.key == "eval":
                if res.error:
                    self._failed(res.error)
                elif res.value is not None and getattr(self, "_pending", None) is not None:
                    cand, self._pending = self._pending, None
                    self._accept(cand, res.value, res.elapsed_s * 1e3)
            elif res.key in self.result_handlers:
                self.result_handlers[res.key](res)
            elif res.key != "exact":
                others.append(res)
            elif res.error:
                self.exact_status = f"failed: {res.error}"
            elif getattr(self, "_exact_for", (None,))[0] is self.design:
                if self._shared_results():
                    design, site, scenario = self._exact_for  # what the check was made for
                    backend.remember_exact(site, scenario, design, res.value)
                self.param.update(exact=res.value, exact_status=f"done in {res.elapsed_s:.1f} s")
        return others

    # ------------------------------------------------------------------ helpers for views
    def exact_progress_text(self) -> str:
        """The running exact check's progress, e.g. 'exact MS of 50 WECs: 37/200 frequencies, 12 s'; '' if none."""
        if self.exact_status != "running":
            return ""
        if not self.exact_total:
            return f"exact MS check of {self.n_wecs} WECs running in the background for {self.exact_elapsed_s} s"
        return (f"exact MS of {self.n_wecs} WECs: {self.exact_done}/{self.exact_total} frequencies, "
                f"{self.exact_elapsed_s} s")

    def summary(self) -> dict[str, float | None]:
        """Display numbers of the shown metrics (:data:`CARD_METRICS` keys, in the schema's display units),
        ``p_v_std``, and ``<key>_exact`` for the exact ones when known."""
        m = self.metrics
        if m is None:
            return {}
        out: dict[str, float | None] = {key: _shown(m, name) for key, name in CARD_METRICS.items()}
        out["p_v_std"] = _shown(m, "p_v_std_kw_per_m3")
        if self.exact is not None:
            out.update({f"{key}_exact": _shown(self.exact, name) for key, name in CARD_METRICS.items()})
        return out

    def trust(self) -> TrustVerdict | None:
        """:func:`wecviz.hydro.trust.fast_path_verdict` of the shown metrics (n, smallest spacing, R, their
        method); None before any valid design or for a method it does not rate."""
        d, method = self.design, self.metrics_method
        if d is None or self.metrics is None or method not in ("ms", "ms-mbe", "sm-mbe"):
            return None
        return fast_path_verdict(d.n, d.smallest_spacing(), d.radius, method)

    def positions_frame(self) -> dict[str, np.ndarray]:
        """Columns for the layout map: x, y (m), WEC number (0-based, as in the messages), and a status."""
        n = len(self.x)
        bad = set(self.violators)
        status = ["fixed" if i == 0 else ("violates" if i in bad else "ok") for i in range(n)]
        if 0 in bad:
            status[0] = "violates"
        return {"x": np.asarray(self.x, float), "y": np.asarray(self.y, float),
                "wec": np.arange(n), "status": np.asarray(status)}


def _evaluate_in_thread(evaluator: Any, design: Any, progress: Callable[[int, int], None],
                        cancelled: threading.Event) -> Any:
    """``evaluator.evaluate(design)`` reporting ``progress``; once ``cancelled`` is set, its next report
    stops the solve (:class:`wecviz.dashboard.jobs.Cancelled`)."""
    def report(done: int, total: int) -> None:
        if cancelled.is_set():
            raise Cancelled("superseded")
        progress(done, total)

    return evaluator.evaluate(design, progress=report)
