"""Site comparison tab: the four sites side by side, optimised designs and the current design at each."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import holoviews as hv
import numpy as np
import pandas as pd
import panel as pn

from wecviz.dashboard import backend
from wecviz.dashboard.style import html
from wecviz.dashboard.tabs import TabDeferrer

TAB = 3
"""Index of this tab in the page's Tabs."""
from wecviz.dashboard.ga import STUDY_LABELS, GASession
from wecviz.dashboard.model import FarmModel
from wecviz.dashboard.plots import layout_thumbnail, probability_map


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


def metrics_table(results: dict[str, Any]) -> pd.DataFrame:
    """Display table (kW/m^3, kW, MWh/yr, -) of per-site metrics."""
    rows = []
    for s, m in results.items():
        rows.append({"Site": s, "p_v (kW/m³)": round(float(m.p_v_kw_per_m3), 4),
                     "Farm power (kW)": round(float(m.farm_power_w) / 1e3, 2),
                     "AEP (MWh/yr)": round(float(m.aep_mwh), 1), "q-factor (-)": round(float(m.q_factor), 4),
                     "Max heave/D (-)": round(float(m.max_significant_heave_over_draft), 3)})
    return pd.DataFrame(rows)


def optimum_table(ga: GASession, study: str, scenario: str) -> pd.DataFrame:
    """Seed Tables 2-4 style: the optimised design per site for one study (runs of this session)."""
    rows = []
    for s in backend.SITES:
        r = ga.results.get((study, s, scenario))
        if r is None or r.best_design is None:
            rows.append({"Site": s, "R (m)": None, "AR (-)": None, "B (kN s/m)": "", "K (kN/m)": "",
                         "p_v (kW/m³)": None, "generations": None, "time/gen (s)": None})
            continue
        d = r.best_design
        b, k = np.asarray(d.pto_damping) / 1e3, np.asarray(d.pto_stiffness) / 1e3
        uniform = np.ptp(b) == 0 and np.ptp(k) == 0
        rows.append({"Site": s, "R (m)": round(d.radius, 2), "AR (-)": round(d.aspect_ratio, 2),
                     "B (kN s/m)": f"{b[0]:.2f}" if uniform else "per device",
                     "K (kN/m)": f"{k[0]:.2f}" if uniform else "per device",
                     "p_v (kW/m³)": round(r.best_p_v, 4), "generations": r.n_gen,
                     "time/gen (s)": round(r.elapsed_s / max(r.n_gen, 1), 2)})
    return pd.DataFrame(rows)


class CompareTab:
    """Four sites side by side for one session."""

    def __init__(self, model: FarmModel, ga: GASession, defer: TabDeferrer | None = None) -> None:
        self.model, self.ga = model, ga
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
        self.optima = pn.widgets.Tabulator(optimum_table(ga, "I", model.scenario), show_index=False, disabled=True,
                                           height=170, sizing_mode="stretch_width", layout="fit_columns")
        self.bars = pn.pane.HoloViews(sizing_mode="stretch_width", height=260)
        self.grid = pn.GridBox(ncols=4, sizing_mode="stretch_width", css_classes=["wv-site-grid"])
        self.results: dict[str, Any] = {}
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
        self.current.value = df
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

    def _refresh_optima(self, *_: Any) -> None:
        self.optima.value = optimum_table(self.ga, self.study.value, self.model.scenario)
        self._update_cells(thumbs=True)

    def _build_grid(self) -> None:
        """Create the four site cells once; later updates change only their objects."""
        self._names, self._heats, self._thumbs = {}, {}, {}
        cells = []
        for s in backend.SITES:
            self._names[s] = html(self._name_html(s), css_classes=["wv-site-name"])
            self._heats[s] = pn.pane.HoloViews(self._heat(s), height=220, sizing_mode="stretch_width")
            self._thumbs[s] = pn.pane.HoloViews(self._thumb(s), height=230, sizing_mode="stretch_width")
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
        r = self.ga.results.get((self.study.value, s, self.model.scenario))
        design = r.best_design if r is not None and r.best_design is not None else self.model.design
        if design is None:
            return hv.Text(0, 0, "no valid design yet")
        which = f"optimised ({self.study.value})" if r is not None else "current design"
        return layout_thumbnail(design, f"Layout: {which} (m)", height=220)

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

    def panel(self) -> pn.viewable.Viewable:
        """The tab's layout."""
        return pn.Column(
            pn.Row(self.evaluate, self.study, self.batch, sizing_mode="stretch_width"), self.msg,
            pn.Row(pn.Column(html('<div class="wv-section">Current design at each site</div>'),
                             self.current, sizing_mode="stretch_width"),
                   pn.Column(html('<div class="wv-section">Optimised design per site (this session)</div>'),
                             self.optima, sizing_mode="stretch_width"), sizing_mode="stretch_width"),
            self.bars, self.grid, sizing_mode="stretch_width")
