"""Site comparison tab: the four sites side by side, optimised designs and the current design at each."""

from __future__ import annotations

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
from wecviz.dashboard.style import html
from wecviz.dashboard.tabs import TabDeferrer

TAB = 3
"""Index of this tab in the page's Tabs."""
from wecviz.dashboard.ga import STUDY_LABELS, GASession
from wecviz.dashboard.model import FarmModel
from wecviz.dashboard.plots import layout_thumbnail, probability_map
from wecviz.design import DesignError, FarmDesign
from wecviz.optimize.results import RESULT_SCHEMA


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

THUMB_PX = 220
"""Frame size (px, square) of one layout thumbnail."""
THUMB_CELL_PX = THUMB_PX + 80
"""Height (px) of one thumbnail with its title and axes."""
TITLE_CHARS = 26
"""Longest file name shown in a thumbnail title (the table shows it in full)."""


def short_name(name: str, limit: int = TITLE_CHARS) -> str:
    """``name`` cut to ``limit`` characters with an ellipsis, so a plot title fits its frame."""
    return name if len(name) <= limit else name[: limit - 1] + "…"

SESSION_SOURCE = "this session"
"""Source label of the optima found by this session's GA runs."""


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


def metrics_table(results: dict[str, Any]) -> pd.DataFrame:
    """Display table (kW/m^3, kW, MWh/yr, -) of per-site metrics."""
    rows = []
    for s, m in results.items():
        rows.append({"Site": s, "p_v (kW/m³)": round(float(m.p_v_kw_per_m3), 4),
                     "Farm power (kW)": round(float(m.farm_power_w) / 1e3, 2),
                     "AEP (MWh/yr)": round(float(m.aep_mwh), 1), "q-factor (-)": round(float(m.q_factor), 4),
                     "Max heave/D (-)": round(float(m.max_significant_heave_over_draft), 3)})
    return pd.DataFrame(rows)


def _optimum_row(site: str, source: str, method: str, design: Any, p_v: float, n_gen: int | None,
                 per_gen_s: float) -> dict[str, Any]:
    b, k = np.asarray(design.pto_damping) / 1e3, np.asarray(design.pto_stiffness) / 1e3
    uniform = np.ptp(b) == 0 and np.ptp(k) == 0
    return {"Site": site, "Source": source, "Method": method, "R (m)": round(design.radius, 2),
            "AR (-)": round(design.aspect_ratio, 2), "B (kN s/m)": f"{b[0]:.2f}" if uniform else "per device",
            "K (kN/m)": f"{k[0]:.2f}" if uniform else "per device", "p_v (kW/m³)": round(p_v, 4),
            "generations": n_gen, "time/gen (s)": None if math.isnan(per_gen_s) else round(per_gen_s, 2)}


def optimum_table(ga: GASession, study: str, scenario: str, loaded: list[LoadedOptimum] | None = None) -> pd.DataFrame:
    """Seed Tables 2-4 style: the optimised design per site for one study.

    One row per source: this session's GA run and each loaded result file of that study and
    scenario; a site without any gets one empty row.
    """
    rows = []
    for s in backend.SITES:
        start = len(rows)
        r = ga.results.get((study, s, scenario))
        if r is not None and r.best_design is not None:
            rows.append(_optimum_row(s, SESSION_SOURCE, ga.result_method(study, s, scenario), r.best_design,
                                     r.best_p_v, r.n_gen, r.elapsed_s / max(r.n_gen, 1)))
        for opt in loaded or []:
            if (opt.study, opt.site, opt.scenario) == (study, s, scenario):
                rows.append(_optimum_row(s, opt.source, opt.method, opt.design, opt.p_v, opt.n_gen, opt.per_gen_s))
        if len(rows) == start:
            rows.append({"Site": s, "Source": "", "Method": "", "R (m)": None, "AR (-)": None, "B (kN s/m)": "",
                         "K (kN/m)": "", "p_v (kW/m³)": None, "generations": None, "time/gen (s)": None})
    return pd.DataFrame(rows)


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
                                            sizing_mode="stretch_width", layout="fit_columns")
        self.loaded: list[LoadedOptimum] = []
        self.files = pn.widgets.FileInput(accept=".json", multiple=True, css_classes=["wv-result-files"])
        self.files.param.watch(self._on_files, "value")
        self.load_msg = html('<div class="wv-help">Load result files (JSON) written by <code>wecviz optimize</code> or '
                             '<code>wecviz study</code> to compare their optima with this session\'s runs.</div>',
                             sizing_mode="stretch_width", css_classes=["wv-load-msg"])
        self.optima = pn.widgets.Tabulator(optimum_table(ga, "I", model.scenario), show_index=False, disabled=True,
                                           height=200, sizing_mode="stretch_width", layout="fit_columns",
                                           css_classes=["wv-optima"])
        self.bars = pn.pane.HoloViews(sizing_mode="stretch_width", height=260)
        self.grid = pn.GridBox(ncols=4, sizing_mode="stretch_width", css_classes=["wv-site-grid"])
        self.results: dict[str, Any] = {}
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
        self.model.jobs.submit("compare", evaluate_at_sites, self.model.method, self.model.scenario, d,
                               self.model._evaluator_factory, heavy=self.model.method == "ms")

    def apply(self, results: dict[str, Any], elapsed_s: float) -> None:
        """Show finished results (session pump)."""
        self.results = results
        df = metrics_table(results)
        self.current.value = df  # asked for from this tab, so normally shown (the GA's optima are deferred)
        self.defer.set(self.bars, (
            hv.Bars(df, "Site", "p_v (kW/m³)").opts(title="Current design: p_v at each site (kW/m³)",
                                                    color="#1565c0", responsive=True, height=250, tools=["hover"])
            + hv.Bars(df, "Site", "AEP (MWh/yr)").opts(title="Current design: AEP at each site (MWh/yr)",
                                                       color="#00897b", responsive=True, height=250, tools=["hover"])
        ).opts(shared_axes=False), TAB)
        self.defer.set(self.msg, f'<div class="wv-ok">Current design evaluated at 4 sites in {elapsed_s:.2f} s.</div>', TAB)
        self._update_cells(names=True, thumbs=True)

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
            self._refresh_optima()
        lines = [f'<div class="wv-alert">Not loaded: {escape(e)}</div>' for e in errors]
        for g in good:
            shown = (g.study, g.scenario) == (self.study.value, self.model.scenario)
            where = "" if shown else (f" (select {STUDY_LABELS[g.study]}"
                                      f"{'' if g.scenario == self.model.scenario else f', scenario {g.scenario}'}"
                                      " to see it)")
            lines.append(f'<div class="wv-ok">Loaded {escape(g.source)}: Study {g.study} at {g.site} ({g.scenario}, '
                         f'{escape(g.method)}), '
                         f'p<sub>v</sub> = {g.p_v:.4g} kW/m³{where}.</div>')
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
        self._set_table(self.optima, optimum_table(self.ga, self.study.value, self.model.scenario, self.loaded))
        self._update_cells(thumbs=True)

    def _build_grid(self) -> None:
        """Create the four site cells once; later updates change only their objects."""
        self._names, self._heats, self._thumbs = {}, {}, {}
        cells = []
        for s in backend.SITES:
            self._names[s] = html(self._name_html(s), css_classes=["wv-site-name"])
            self._heats[s] = pn.pane.HoloViews(self._heat(s), height=220, sizing_mode="stretch_width", linked_axes=False)
            self._thumbs[s] = pn.pane.HoloViews(height=THUMB_CELL_PX, sizing_mode="stretch_width", linked_axes=False)
            self._thumbs[s].object = self._thumb(s)
            cells.append(pn.Column(self._names[s], self._heats[s], self._thumbs[s], sizing_mode="stretch_width",
                                   css_classes=["wv-site-cell"]))
        self._scenario = self.model.scenario
        self.grid.objects = cells

    def _name_html(self, s: str) -> str:
        m = self.results.get(s)
        card = ('<div class="wv-mini">current design: not evaluated yet</div>' if m is None else
                f'<div class="wv-mini">current design: p<sub>v</sub> {m.p_v_kw_per_m3:.4g} kW/m³ · '
                f'{m.farm_power_w / 1e3:.1f} kW · q {m.q_factor:.3f}</div>')
        return f'<div class="wv-section">{backend.SITE_LABELS[s]}</div>{card}'

    def _heat(self, s: str) -> hv.Element:
        try:
            return probability_map(backend.site(s, self.model.scenario), title=f"{s}: P(Tp, Hs) (%)",
                                   height=210, colorbar=False)
        except Exception as exc:  # shown in place of the map
            return hv.Text(0, 0, f"site data unavailable: {exc}")

    def _thumb(self, s: str) -> hv.Element:
        """This session's optimum (or the current design) at site ``s``, then each loaded file's optimum."""
        key = (self.study.value, s, self.model.scenario)
        r = self.ga.results.get(key)
        design = r.best_design if r is not None and r.best_design is not None else self.model.design
        loaded = [o for o in self.loaded if (o.study, o.site, o.scenario) == key]
        session_title = f"This session, Study {self.study.value}" if r is not None else "Current design"
        maps = [] if design is None else [layout_thumbnail(design, f"{session_title} (m)", THUMB_PX)]
        maps += [layout_thumbnail(o.design, f"{short_name(o.source)}, {o.method} (m)", THUMB_PX) for o in loaded]
        self._thumbs[s].height = THUMB_CELL_PX * max(len(maps), 1)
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
            pn.Row(pn.Column(html('<div class="wv-section">Current design at each site</div>'),
                             self.current, sizing_mode="stretch_width"),
                   pn.Column(html('<div class="wv-section">Optimised design per site (this session and loaded files)</div>'),
                             self.optima, pn.Row(self.files, self.load_msg, sizing_mode="stretch_width"),
                             sizing_mode="stretch_width"), sizing_mode="stretch_width"),
            self.bars, self.grid, sizing_mode="stretch_width")
