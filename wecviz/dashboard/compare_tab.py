"""Site comparison tab: the four sites side by side, optimised designs and the current design at each."""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from html import escape
from pathlib import PurePath
from types import SimpleNamespace
from typing import Any

import holoviews as hv
import numpy as np
import pandas as pd
import panel as pn
import param

from wecviz.dashboard import backend
from wecviz.dashboard.ga import STUDY_LABELS, GASession
from wecviz.dashboard.jobs import JobResult
from wecviz.dashboard.model import FarmModel
from wecviz.dashboard.plots import layout_thumbnail, probability_map
from wecviz.dashboard.style import html
from wecviz.dashboard.tabs import TabDeferrer
from wecviz.design import DesignError, FarmDesign
from wecviz.optimize.results import RESULT_SCHEMA

TAB = 3
"""Index of this tab in the page's Tabs."""


def evaluate_at_sites(method: str, scenario: str, design: Any, evaluator_factory=None) -> dict[str, Any]:
    """Metrics of one design at every shipped site (worker thread; read-only evaluators).

    The hydrodynamic coefficients do not depend on the site, so they are computed once and
    combined with each site's climate (``FarmEvaluator.metrics_from_coefficients``).
    """
    factory = evaluator_factory or backend.evaluator
    evaluators = {s: factory(s, scenario, method) for s in backend.SITES}
    first = evaluators[backend.SITES[0]]
    if not hasattr(first, "metrics_from_coefficients"):
        return {s: ev.evaluate(design) for s, ev in evaluators.items()}
    r, d = np.array([design.radius]), np.array([design.draft])
    b, k = np.array([design.pto_damping]), np.array([design.pto_stiffness])
    coeffs = first.hydrodynamics(r, d, np.array([design.x]), np.array([design.y]), design.beta)
    out = {}
    for s, ev in evaluators.items():
        pm = ev.metrics_from_coefficients(coeffs, r, d, b, k)
        out[s] = SimpleNamespace(**{name: float(np.asarray(getattr(pm, name))[0]) for name in (
            "p_v_kw_per_m3", "farm_power_w", "aep_mwh", "q_factor", "max_significant_heave_over_draft")})
    return out


MAX_RESULT_BYTES = 20_000_000
"""Largest result file accepted (bytes); the GA history makes real ones 0.1-2 MB."""

HEAT_PX = 260
"""Height (px) of a site's small probability map (with its colour bar, %)."""
BARS_PX = 250
"""Height (px) of the current-design bar charts (their pane is 40 px taller, for the axis label)."""
BAR_CHARTS = {"p_v (kW/m³)": ("p_v at each site (kW/m³)", "#1565c0"), "AEP (MWh/yr)": ("AEP at each site (MWh/yr)", "#00897b")}
"""The current-design bar charts: column of the metrics table -> (title after "Current design: ", colour)."""
THUMB_PX = 220
"""Frame size (px, square) of one layout thumbnail."""
TITLE_CHARS = 26
"""Longest file name shown in a thumbnail title (the table shows it in full)."""


@functools.lru_cache(maxsize=64)
def shared_thumbnail(design: FarmDesign, title: str) -> hv.Overlay:
    """:func:`layout_thumbnail` at this tab's size, built once per process for each (design, title).

    Every new session shows the same opening design at all four sites; HoloViews elements are
    data (a pane renders them without changing them), so the sessions share them.
    """
    return layout_thumbnail(design, title, THUMB_PX)


def short_name(name: str, limit: int = TITLE_CHARS) -> str:
    """``name`` cut to ``limit`` characters with an ellipsis, so a plot title fits its frame."""
    return name if len(name) <= limit else name[: limit - 1] + "…"


SESSION_SOURCE = "this session"
"""Source label of the optima found by this session's GA runs."""
RECHECK_KEY = "compare-recheck"
"""Job key of the re-evaluation of loaded result files."""


class ResultFileError(ValueError):
    """A result file that cannot be shown; the message names the file and the field."""


@dataclass(frozen=True)
class LoadedOptimum:
    """The optimum of one result file written by ``wecviz optimize`` / ``wecviz study``.

    Attributes:
        source: file name (the table's "Source" label).
        study, site, scenario, method: from the file's ``settings`` (and ``method``).
        design: the optimised FarmDesign (SI units), inside the paper's bounds.
        p_v: p_v of the design by ``method`` (kW/m^3).
        n_gen: GA generations run; per_gen_s: GA wall time per generation (s), ``nan`` if absent.
    """

    source: str
    study: str
    site: str
    scenario: str
    method: str
    design: Any
    p_v: float
    n_gen: int | None
    per_gen_s: float


def _field(data: dict[str, Any], path: str) -> Any:
    """``data["a"]["b"]`` for ``path = "a.b"``; raises ResultFileError naming the missing field."""
    value: Any = data
    for i, name in enumerate(path.split(".")):
        if not isinstance(value, dict) or name not in value:
            where = ".".join(path.split(".")[:i]) or "the file"
            raise ResultFileError(f"missing field '{path}' (not in {where})")
        value = value[name]
    return value


def _choice(data: dict[str, Any], path: str, allowed: list[str]) -> str:
    value = _field(data, path)
    if value not in allowed:
        raise ResultFileError(f"field '{path}' = {value!r} is not one of {', '.join(allowed)}")
    return value


def parse_result_file(name: str, content: bytes) -> LoadedOptimum:
    """Validate a result file (JSON only, never pickle) and return its optimum.

    Checks, in order: size, UTF-8 JSON, the result schema (``wecviz.optimize-result/1``),
    ``settings.site`` (one of the shipped sites), ``settings.scenario``, ``settings.study``,
    the ``design`` structure and its bounds (``FarmDesign.violations``, the paper's Table 1)
    and ``p_v_kw_per_m3``. Raises ResultFileError with "NAME: message naming the field".
    """
    try:
        if len(content) > MAX_RESULT_BYTES:
            raise ResultFileError(f"file is {len(content) / 1e6:.1f} MB, more than the "
                                  f"{MAX_RESULT_BYTES / 1e6:.0f} MB allowed")
        try:
            data = json.loads(content.decode("utf-8"))
        except UnicodeDecodeError as exc:
            raise ResultFileError(f"not UTF-8 text (byte {exc.start}); expected a JSON result file") from None
        except json.JSONDecodeError as exc:
            raise ResultFileError(f"malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}") from None
        if not isinstance(data, dict):
            raise ResultFileError(f"expected a JSON object, got a {type(data).__name__}")
        if data.get("schema") != RESULT_SCHEMA:
            raise ResultFileError(f"field 'schema' = {data.get('schema')!r}: not a wecviz optimisation result "
                                  f"(expected {RESULT_SCHEMA!r}, written by 'wecviz optimize' or 'wecviz study')")
        site = _choice(data, "settings.site", list(backend.SITES))
        scenario = _choice(data, "settings.scenario", list(backend.SCENARIOS))
        study = _choice(data, "settings.study", list(STUDY_LABELS))
        try:
            design = FarmDesign.from_dict(_field(data, "design"))
        except (DesignError, TypeError, ValueError) as exc:
            fields = ", ".join(f"'design.{v.field}'" if v.field != "design" else "'design'"
                               for v in getattr(exc, "violations", [])) or "'design'"
            raise ResultFileError(f"field {fields}: {exc}") from None
        bad = design.violations()
        if bad:
            listed = "; ".join(f"'design.{v.field}': {v.message}" for v in bad[:3])
            more = f" (+{len(bad) - 3} more)" if len(bad) > 3 else ""
            raise ResultFileError(f"design out of bounds: {listed}{more}")
        p_v = data.get("p_v_kw_per_m3")
        if isinstance(p_v, bool) or not isinstance(p_v, (int, float)) or not math.isfinite(p_v):
            raise ResultFileError(f"field 'p_v_kw_per_m3' = {p_v!r} must be a finite number (kW/m³)")
        ga = data.get("ga") if isinstance(data.get("ga"), dict) else {}
        per_gen = (data.get("timings") or {}).get("per_generation_s") if isinstance(data.get("timings"), dict) else None
        return LoadedOptimum(
            source=PurePath(name).name or "uploaded.json", study=study, site=site, scenario=scenario,
            method=str(data.get("method", "?")), design=design, p_v=float(p_v),
            n_gen=int(ga["n_gen"]) if isinstance(ga.get("n_gen"), int) else None,
            per_gen_s=float(per_gen) if isinstance(per_gen, (int, float)) else float("nan"))
    except ResultFileError as exc:
        raise ResultFileError(f"{name}: {exc}") from None


def metrics_table(results: dict[str, Any], stale: bool = False) -> pd.DataFrame:
    """Display table (kW/m^3, kW, MWh/yr, -) of per-site metrics; ``stale``: the design changed since."""
    rows = []
    for s, m in results.items():
        rows.append({"Site": s, "Design": "stale (changed since)" if stale else "current", "p_v (kW/m³)": round(float(m.p_v_kw_per_m3), 4),
                     "Farm power (kW)": round(float(m.farm_power_w) / 1e3, 2),
                     "AEP (MWh/yr)": round(float(m.aep_mwh), 1), "q-factor (-)": round(float(m.q_factor), 4),
                     "Max heave/D (-)": round(float(m.max_significant_heave_over_draft), 3)})
    return pd.DataFrame(rows)


NO_VALUE = "-"
"""Shown in a table cell that has no value (a site without a run, a number a row does not have)."""
CHECKING = "checking…"
"""Shown as a loaded file's p_v until this session has re-evaluated its design."""


def _optimum_row(site: str, source: str, method: str, design: Any, p_v: float | str, claimed: str,
                 n_gen: int | None, per_gen_s: float) -> dict[str, Any]:
    b, k = np.asarray(design.pto_damping) / 1e3, np.asarray(design.pto_stiffness) / 1e3
    uniform = np.ptp(b) == 0 and np.ptp(k) == 0
    return {"Site": site, "Source": source, "Method": method,
            "p_v (kW/m³)": round(p_v, 4) if isinstance(p_v, float) else p_v, "p_v claimed in file (kW/m³)": claimed,
            "R (m)": round(design.radius, 2), "AR (-)": round(design.aspect_ratio, 2),
            "B (kN s/m)": f"{b[0]:.2f}" if uniform else "per device",
            "K (kN/m)": f"{k[0]:.2f}" if uniform else "per device",
            "generations": NO_VALUE if n_gen is None else n_gen,
            "time/gen (s)": NO_VALUE if math.isnan(per_gen_s) else round(per_gen_s, 2)}


def claimed_text(opt: LoadedOptimum, checked: float | None) -> str:
    """The file's own p_v (kW/m^3) and method, with its difference from this session's re-evaluation."""
    text = f"{opt.p_v:.4f} ({opt.method})"
    if checked is not None and checked != 0:
        text += f", Δ {100 * (opt.p_v - checked) / abs(checked):+.1f}%"
    return text


def optimum_table(ga: GASession, study: str, scenario: str, loaded: list[LoadedOptimum] | None = None,
                  checked: dict[str, tuple[str, float]] | None = None) -> pd.DataFrame:
    """Seed Tables 2-4 style: the optimised design per site for one study.

    One row per source: this session's GA run (the best of its runs there) and each loaded result
    file of that study and scenario; a site without any gets one "no run" row. A file's p_v is
    the one this session computed for its design (``checked``: source -> (method, p_v)); the
    file's own number is shown beside it as claimed.
    """
    rows, checked = [], checked or {}
    for s in backend.SITES:
        start = len(rows)
        r = ga.results.get((study, s, scenario))
        if r is not None and r.best_design is not None:
            rows.append(_optimum_row(s, SESSION_SOURCE, ga.result_method(study, s, scenario), r.best_design,
                                     float(r.best_p_v), NO_VALUE, r.n_gen, r.elapsed_s / max(r.n_gen, 1)))
        for opt in loaded or []:
            if (opt.study, opt.site, opt.scenario) == (study, s, scenario):
                method, p_v = checked.get(opt.source, (NO_VALUE, None))
                rows.append(_optimum_row(s, opt.source, method, opt.design, CHECKING if p_v is None else float(p_v),
                                         claimed_text(opt, p_v), opt.n_gen, opt.per_gen_s))
        if len(rows) == start:
            rows.append({"Site": s, "Source": "no run", "Method": NO_VALUE, "p_v (kW/m³)": NO_VALUE,
                         "p_v claimed in file (kW/m³)": NO_VALUE, "R (m)": NO_VALUE, "AR (-)": NO_VALUE,
                         "B (kN s/m)": NO_VALUE, "K (kN/m)": NO_VALUE, "generations": NO_VALUE,
                         "time/gen (s)": NO_VALUE})
    return pd.DataFrame(rows)


def recheck_p_v(evaluate: Any, optima: list[LoadedOptimum]) -> dict[str, float]:
    """Worker: p_v (kW/m^3) of each loaded design by this session's evaluators (``evaluate(opt) -> metrics``)."""
    return {o.source: float(evaluate(o).p_v_kw_per_m3) for o in optima}


class CompareTab(pn.viewable.Viewer):
    """Four sites side by side for one session."""

    model = param.ClassSelector(class_=FarmModel, constant=True, doc="the session's state (FarmModel)")
    ga = param.ClassSelector(class_=GASession, constant=True, doc="the session's GA run")

    def __init__(self, model: FarmModel, ga: GASession, defer: TabDeferrer | None = None) -> None:
        super().__init__(model=model, ga=ga)
        self.defer = defer or TabDeferrer()
        self.study = pn.widgets.Select(label="Study", options={v: k for k, v in STUDY_LABELS.items()}, value="I",
                                       width=320)
        self.evaluate = pn.widgets.Button(label="Evaluate current design at all 4 sites", color="primary",
                                          on_click=self.run_current, css_classes=["wv-compare-run"])
        self.batch = pn.widgets.Button(label="Optimise at all 4 sites (batch GA)", on_click=self._on_batch,
                                       disabled=ga.param.running)
        self.msg = html("", sizing_mode="stretch_width", css_classes=["wv-compare-msg"])
        self.current = pn.widgets.Tabulator(pd.DataFrame(), show_index=False, disabled=True, height=170,
                                            sizing_mode="stretch_width", layout="fit_data_table",
                                            css_classes=["wv-current"])
        self.loaded: list[LoadedOptimum] = []
        self.files = pn.widgets.FileInput(accept=".json", multiple=True, css_classes=["wv-result-files"])
        self.files.param.watch(self._on_files, "value")
        self.load_msg = html('<div class="wv-help">Load result files (JSON) written by <code>wecviz optimize</code> or '
                             '<code>wecviz study</code> to compare their optima with this session\'s runs.</div>',
                             sizing_mode="stretch_width", css_classes=["wv-load-msg"])
        self.optima = pn.widgets.Tabulator(optimum_table(ga, "I", model.scenario), show_index=False, disabled=True,
                                           height=200, sizing_mode="stretch_width", layout="fit_data_table",
                                           css_classes=["wv-optima"])
        # one pane per chart: a HoloViews Layout of two responsive charts (a Bokeh GridBox) laid their frames
        # out at zero size, every category drawn at one spot
        self.bars = {col: pn.pane.HoloViews(sizing_mode="stretch_width", height=BARS_PX + 40) for col in BAR_CHARTS}
        self.grid = pn.GridBox(ncols=2, sizing_mode="stretch_width", css_classes=["wv-site-grid"])
        self.results: dict[str, Any] = {}
        self.checked: dict[str, tuple[str, float]] = {}  # loaded file -> (method, p_v) by this session
        self._submitted: Any = None  # the design of the running current-design evaluation
        self._evaluated: Any = None  # the design the shown current-design results are for
        model.result_handlers[RECHECK_KEY] = self._on_rechecked
        model.param.watch(self._on_design, ["design"])
        self._tables_due: dict[int, tuple[pn.widgets.Tabulator, pd.DataFrame]] = {}
        self._watching_tabs = False
        self.study.param.watch(self._refresh_optima, "value")
        ga.param.watch(self._refresh_optima, ["results"])
        self._build_grid()

    def run_current(self, _: Any = None) -> None:
        """Evaluate the current good design at the four sites in the background."""
        d = self.model.design
        if d is None:
            self.defer.set(self.msg, '<div class="wv-alert">No valid design to evaluate.</div>', TAB)
            return
        self.defer.set(self.msg, f'<div class="wv-help">Evaluating the current design at 4 sites ({self.model.method})…</div>', TAB)
        self._submitted = d
        self.model.jobs.submit("compare", evaluate_at_sites, self.model.method, self.model.scenario, d,
                               self.model._evaluator_factory, heavy=self.model.method == "ms")

    def apply(self, results: dict[str, Any], elapsed_s: float) -> None:
        """Show finished results (session pump)."""
        self.results, self._evaluated = results, self._submitted
        df = metrics_table(results)
        self.current.value = df  # asked for from this tab, so normally shown (the GA's optima are deferred)
        for col, (title, color) in BAR_CHARTS.items():
            self.defer.set(self.bars[col], hv.Bars(df, "Site", col).opts(
                title=f"Current design: {title}", color=color, responsive=True, height=BARS_PX, tools=["hover"]), TAB)
        self.defer.set(self.msg, f'<div class="wv-ok">Current design evaluated at 4 sites in {elapsed_s:.2f} s.</div>', TAB)
        self._update_cells(names=True, thumbs=True)

    @property
    def stale(self) -> bool:
        """Whether the shown current-design results are for an earlier design than the layout's."""
        return bool(self.results) and self.model.design != self._evaluated

    def _on_design(self, *_: Any) -> None:
        """Mark the current-design results stale once the layout's design changed."""
        if not self.results:
            return
        stale = self.stale
        self._set_table(self.current, metrics_table(self.results, stale=stale))
        if stale:
            self.defer.set(self.msg, '<div class="wv-alert wv-stale">The design changed after this evaluation: the '
                                     'current-design numbers below are stale. Evaluate again to update them.</div>', TAB)
        self._update_cells(names=True, thumbs=True)

    def _recheck(self, optima: list[LoadedOptimum]) -> None:
        """Re-evaluate loaded designs with this session's method in the worker (the table says "checking…")."""
        method = self.model.method

        def evaluate(o: LoadedOptimum) -> Any:
            return self.model.evaluator(method, o.site, o.scenario).evaluate(o.design)

        self._recheck_method = method
        self.model.jobs.submit(RECHECK_KEY, recheck_p_v, evaluate, list(optima), heavy=method == backend.EXACT_METHOD)

    def _on_rechecked(self, res: JobResult) -> None:
        """Re-evaluated loaded designs (event loop, via FarmModel.pump)."""
        if res.error:
            self.defer.set(self.load_msg, f'<div class="wv-alert">Re-evaluating the loaded designs failed: '
                                          f"{escape(res.error)}; their p_v is only as claimed in the files.</div>", TAB)
            return
        self.checked.update({src: (self._recheck_method, p_v) for src, p_v in res.value.items()})
        self._refresh_optima()

    def _on_batch(self, _: Any = None) -> None:
        self.ga.study = self.study.value
        if self.ga.start_batch(list(backend.SITES)):
            self.msg.object = (f'<div class="wv-help">Batch GA started ({STUDY_LABELS[self.study.value]}); '
                               "follow it in the Optimise tab.</div>")

    def _on_files(self, _: Any = None) -> None:
        """Validate uploaded result files; good ones join the table, each bad one is named with its field."""
        values = self.files.value or []
        names = self.files.filename or []
        if isinstance(values, bytes):  # a single file
            values, names = [values], [names]
        self.load_files(list(zip(names, values)))

    def load_files(self, files: list[tuple[str, bytes]]) -> None:
        """Add the optima of ``(file name, content)`` result files; the table is unchanged by bad files."""
        good, errors = [], []
        for name, content in files:
            try:
                good.append(parse_result_file(name, content))
            except ResultFileError as exc:
                errors.append(str(exc))
        if good:
            names = {g.source for g in good}
            self.loaded = [o for o in self.loaded if o.source not in names] + good
            for n in names:
                self.checked.pop(n, None)
            self._refresh_optima()
            self._recheck(self.loaded)
        lines = [f'<div class="wv-alert">Not loaded: {escape(e)}</div>' for e in errors]
        for g in good:
            shown = (g.study, g.scenario) == (self.study.value, self.model.scenario)
            where = "" if shown else (f" (select {STUDY_LABELS[g.study]}"
                                      f"{'' if g.scenario == self.model.scenario else f', scenario {g.scenario}'}"
                                      " to see it)")
            lines.append(f'<div class="wv-ok">Loaded {escape(g.source)}: Study {g.study} at {g.site} ({g.scenario}, '
                         f'{escape(g.method)}), '
                         f'p<sub>v</sub> = {g.p_v:.4g} kW/m³ as claimed in the file{where}; '
                         f"re-evaluating its design with {escape(self.model.method)}.</div>")
        self.defer.set(self.load_msg, "".join(lines), TAB)

    def _set_table(self, table: pn.widgets.Tabulator, df: pd.DataFrame) -> None:
        """``table.value = df`` now if this tab is shown, else when it is next shown.

        A Tabulator updated inside a hidden dynamic tab makes Panel emit CDN stylesheet URLs
        (``cdn.holoviz.org/.../tabulator_fast.min.css``), which fail offline (see ``tabs.py``).
        """
        tabs = self.defer.tabs
        if tabs is None or tabs.active == TAB:
            self._tables_due.pop(id(table), None)
            table.value = df
            return
        self._tables_due[id(table)] = (table, df)
        if not self._watching_tabs:
            tabs.param.watch(self._on_tab, "active")
            self._watching_tabs = True

    def _on_tab(self, event: Any) -> None:
        if event.new == TAB:
            for table, df in self._tables_due.values():
                table.value = df
            self._tables_due.clear()

    def _refresh_optima(self, *_: Any) -> None:
        self._set_table(self.optima, optimum_table(self.ga, self.study.value, self.model.scenario, self.loaded,
                                                   self.checked))
        self._update_cells(thumbs=True)

    def _build_grid(self) -> None:
        """Create the four site cells once; later updates change only their objects."""
        self._names, self._heats, self._thumbs = {}, {}, {}
        cells = []
        for s in backend.SITES:
            self._names[s] = html(self._name_html(s), css_classes=["wv-site-name"])
            self._heats[s] = pn.pane.HoloViews(self._heat(s), height=HEAT_PX + 10, sizing_mode="stretch_width", linked_axes=False)
            # no pane height: the figure's own (fixed frame, plus title and axes in the page's font) keeps it true scale
            self._thumbs[s] = pn.pane.HoloViews(sizing_mode="fixed", linked_axes=False)
            self._thumbs[s].object = self._thumb(s)
            cells.append(pn.Column(self._names[s], self._heats[s], self._thumbs[s], sizing_mode="stretch_width",
                                   css_classes=["wv-site-cell"]))
        self._scenario = self.model.scenario
        self.grid.objects = cells

    def _name_html(self, s: str) -> str:
        m = self.results.get(s)
        stale = ' <span class="wv-stale">(stale: the design changed since)</span>' if self.stale else ""
        card = ('<div class="wv-mini">current design: not evaluated yet</div>' if m is None else
                f'<div class="wv-mini">current design: p<sub>v</sub> {m.p_v_kw_per_m3:.4g} kW/m³ · '
                f'{m.farm_power_w / 1e3:.1f} kW · q {m.q_factor:.3f}{stale}</div>')
        return f'<div class="wv-section">{backend.SITE_LABELS[s]}</div>{card}'

    def _heat(self, s: str) -> hv.Element:
        try:
            return probability_map(backend.site(s, self.model.scenario), title=f"{s}: P(Tp, Hs) (%)",
                                   height=HEAT_PX, colorbar=True)
        except Exception as exc:  # shown in place of the map
            return hv.Text(0, 0, f"site data unavailable: {exc}")

    def _thumb(self, s: str) -> hv.Element:
        """This session's optimum (or the current design) at site ``s``, then each loaded file's optimum."""
        key = (self.study.value, s, self.model.scenario)
        r = self.ga.results.get(key)
        design = r.best_design if r is not None and r.best_design is not None else self.model.design
        loaded = [o for o in self.loaded if (o.study, o.site, o.scenario) == key]
        session_title = f"This session, Study {self.study.value}" if r is not None else "Current design"
        maps = [] if design is None else [shared_thumbnail(design, f"{session_title} (m)")]
        maps += [shared_thumbnail(o.design, f"{short_name(o.source)}, {o.method} (m)") for o in loaded]
        if not maps:
            return hv.Text(0, 0, "no valid design yet")
        return maps[0] if len(maps) == 1 else hv.Layout(maps).cols(1)

    def _update_cells(self, names: bool = False, thumbs: bool = False) -> None:
        with pn.io.hold():
            if self.model.scenario != self._scenario:
                self._scenario = self.model.scenario
                for s in backend.SITES:
                    self.defer.set(self._heats[s], self._heat(s), TAB)
            for s in backend.SITES:
                if names:
                    self.defer.set(self._names[s], self._name_html(s), TAB)
                if thumbs:
                    self.defer.set(self._thumbs[s], self._thumb(s), TAB)

    def __panel__(self) -> pn.viewable.Viewable:
        """The tab's layout."""
        return pn.Column(
            pn.Row(self.evaluate, self.study, self.batch, sizing_mode="stretch_width"), self.msg,
            html('<div class="wv-section">Current design at each site</div>'), self.current,
            html('<div class="wv-section">Optimised design per site (this session and loaded files; a file\'s '
                 "p<sub>v</sub> is re-evaluated with this session's method, its own number shown as claimed)</div>"),
            self.optima, pn.Row(self.files, self.load_msg, sizing_mode="stretch_width"),
            pn.Row(*self.bars.values(), sizing_mode="stretch_width"), self.grid, sizing_mode="stretch_width")
