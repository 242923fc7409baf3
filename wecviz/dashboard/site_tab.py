"""Site tab: site and scenario, joint (Hs, Tp) probability, energy flux per year, CSV upload."""

from __future__ import annotations

import io
from pathlib import PurePath
from typing import Any

import holoviews as hv
import numpy as np
import panel as pn
import param

from wecviz.dashboard import backend
from wecviz.dashboard.style import html
from wecviz.dashboard.tabs import TabDeferrer

TAB = 1
"""Index of this tab in the page's Tabs."""
from wecviz.dashboard.model import FarmModel
from wecviz.dashboard.plots import probability_map
from wecviz.sites import SiteDataError, load_csv_site


def summary_html(summary: dict[str, Any]) -> str:
    """Cards for a SiteClimate.summary() record."""
    items = [
        ("Mean energy flux", f"{summary['mean_energy_flux_kw_per_m']:.1f}", "kW/m"),
        ("Flux range over years", f"{summary['energy_flux_kw_per_m_min_year']:.1f}–"
                                  f"{summary['energy_flux_kw_per_m_max_year']:.1f}", "kW/m"),
        ("In-grid energy fraction", f"{100 * summary['in_grid_energy_fraction']:.1f}",
         "% of m0 in ω = 0.3–2 rad/s"),
        ("Mean Hs / Tp", f"{summary['mean_hs_m']:.2f} / {summary['mean_tp_s']:.1f}", "m / s"),
        ("Years", f"{summary['years']}", f"{summary['hours']:,} hourly records"),
    ]
    cards = "".join(f'<div class="wv-card"><div class="wv-title">{t}</div><div class="wv-value">{v}</div>'
                    f'<div class="wv-unit">{u}</div></div>' for t, v, u in items)
    return f'<div class="wv-cards site-cards">{cards}</div>'


def flux_bars(summary: dict[str, Any]) -> hv.Bars:
    """Mean energy flux of each year (kW/m)."""
    flux = summary["energy_flux_kw_per_m_by_year"]
    return hv.Bars((np.arange(1, len(flux) + 1), flux), "year of record", "mean energy flux (kW/m)").opts(
        title="Energy flux per year (kW/m)", color="#0b6e99", responsive=True, height=300, tools=["hover"],
        xrotation=90 if len(flux) > 15 else 0)


class SiteTab(pn.viewable.Viewer):
    """Views of the model's current site."""

    model = param.ClassSelector(class_=FarmModel, constant=True, doc="the session's state (FarmModel)")

    def __init__(self, model: FarmModel, on_upload=None, defer: TabDeferrer | None = None) -> None:
        super().__init__(model=model)
        self.defer = defer or TabDeferrer()
        self._on_upload_cb = on_upload
        self.heatmap = pn.pane.HoloViews(sizing_mode="stretch_width", height=340)
        self.flux = pn.pane.HoloViews(sizing_mode="stretch_width", height=340)
        self.cards = html(sizing_mode="stretch_width")
        self.title = html(sizing_mode="stretch_width")
        self.upload = pn.widgets.FileInput(accept=".csv", multiple=False, label="Upload a site CSV")
        self.upload.param.watch(self._on_upload, "value")
        self.upload_msg = html("", sizing_mode="stretch_width", css_classes=["wv-upload-msg"])
        model.param.watch(self._refresh, ["site", "scenario"])
        self._refresh()

    def _refresh(self, *_: Any) -> None:
        m = self.model
        label = backend.SITE_LABELS.get(m.site, m.site)
        scen = backend.SCENARIOS.get(m.scenario, m.scenario) if m.site not in m.custom_sites else "uploaded CSV"
        self.defer.set(self.title, f'<div class="wv-section big">{label} · {scen}</div>', TAB)
        try:
            climate = m.site_climate()
            self.defer.set(self.heatmap, probability_map(
                climate, title="Mean annual probability of (Tp, Hs), percent per node", height=330), TAB)
        except Exception as exc:
            self.defer.set(self.heatmap, None, TAB)
            self.defer.set(self.cards, f'<div class="wv-alert">Site data unavailable: {exc}</div>', TAB)
            return
        self.defer.set(self.cards, '<div class="wv-help">Computing site statistics…</div>', TAB)
        if m.site in m.custom_sites:
            m.jobs.submit("site", climate.summary, heavy=False)
        else:
            m.jobs.submit("site", backend.site_summary, m.site, m.scenario, heavy=False)

    def apply(self, summary: dict[str, Any]) -> None:
        """Show a finished summary (called from the session pump)."""
        self.defer.set(self.cards, summary_html(summary), TAB)
        self.defer.set(self.flux, flux_bars(summary), TAB)

    def _on_upload(self, event: Any) -> None:
        data = event.new
        if not data:
            return
        name = PurePath(self.upload.filename or "custom.csv").stem or "custom"
        try:
            text = data.decode("utf-8-sig") if isinstance(data, bytes) else str(data)
            climate = load_csv_site(io.StringIO(text), name=name)
            _ = climate.sea_states
        except (SiteDataError, UnicodeDecodeError, ValueError) as exc:
            self.defer.set(self.upload_msg, f'<div class="wv-alert">{self.upload.filename}: {exc}</div>', TAB)
            return
        key = self.model.add_custom_site(name, climate)
        self.upload_msg.object = (f'<div class="wv-ok">Loaded {self.upload.filename}: {climate.years} year(s), '
                                  f'{climate.hs_hourly.size:,} records. Selected as site "{key}" '
                                  "(this session only).</div>")
        if self._on_upload_cb is not None:
            self._on_upload_cb()

    def __panel__(self) -> pn.viewable.Viewable:
        """The tab's layout."""
        pickers = pn.Row(
            pn.widgets.Select.from_param(self.model.param.site, label="Site", width=260),
            pn.widgets.Select.from_param(self.model.param.scenario, label="Scenario", width=180,
                                         options={v: k for k, v in backend.SCENARIOS.items()}),
            pn.Column(html("<b>Bring your own site</b> (CSV with Hs (m), Tp (s), optional ISO time)",
                                   margin=(0, 10)), self.upload, self.upload_msg, width=420))
        return pn.Column(self.title, pickers, self.cards, pn.Row(self.heatmap, self.flux, sizing_mode="stretch_width"),
                         sizing_mode="stretch_width")
