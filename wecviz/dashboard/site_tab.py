"""Site tab: site and scenario, joint (Hs, Tp) probability, energy flux per year, CSV upload.

An uploaded CSV is size-checked, decoded and parsed by the library (:func:`wecviz.sites.load_csv_site`,
the bounds the CLI applies) in the session's worker, never on the server's event loop; the result
comes back through the session pump. Every user string shown (file name, messages quoting cells)
is HTML-escaped.
"""

from __future__ import annotations

import io
from html import escape
from pathlib import PurePath
from typing import Any

import holoviews as hv
import numpy as np
import panel as pn
import param

from wecviz.dashboard import backend
from wecviz.dashboard.jobs import JobResult
from wecviz.dashboard.model import FarmModel
from wecviz.dashboard.plots import probability_map
from wecviz.dashboard.style import html
from wecviz.dashboard.tabs import TabDeferrer
from wecviz.sites import SiteDataError, load_csv_site

TAB = 1
"""Index of this tab in the page's Tabs."""
CSV_KEY = "site-csv"
"""Job key of an upload being parsed."""
MAX_CSV_BYTES = 16_000_000
"""Largest site CSV accepted (bytes): 30 years of hourly records with ISO times are about 8 MB."""


def parse_site_csv(filename: str, data: bytes | str) -> tuple[Any, str | None]:
    """Worker: ``(SiteClimate, None)`` for a valid upload, else ``(None, why)`` naming the line or the limit."""
    if len(data) > MAX_CSV_BYTES:
        return None, f"the file is {len(data) / 1e6:.1f} MB, more than the {MAX_CSV_BYTES / 1e6:.0f} MB allowed"
    try:
        text = data.decode("utf-8-sig") if isinstance(data, bytes) else str(data)
    except UnicodeDecodeError as exc:
        return None, (f"not a UTF-8 text CSV file (byte {exc.start} is 0x{data[exc.start]:02x}); "
                      "save it as CSV (UTF-8) with columns Hs (m) and Tp (s)")
    name = PurePath(filename or "custom.csv").stem or "custom"
    try:
        climate = load_csv_site(io.StringIO(text), name=name)
        _ = climate.sea_states  # the probabilities, computed here rather than on the event loop
    except (SiteDataError, ValueError) as exc:
        return None, str(exc)
    return climate, None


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
        self._upload_name = ""
        model.result_handlers[CSV_KEY] = self._on_parsed
        self.upload_msg = html("", sizing_mode="stretch_width", css_classes=["wv-upload-msg"])
        model.param.watch(self._refresh, ["site", "scenario"])
        self._refresh()

    def _refresh(self, *_: Any) -> None:
        m = self.model
        label = backend.SITE_LABELS.get(m.site, m.site)
        scen = backend.SCENARIOS.get(m.scenario, m.scenario) if m.site not in m.custom_sites else "uploaded CSV"
        self.defer.set(self.title, f'<div class="wv-section big">{escape(label)} · {escape(scen)}</div>', TAB)
        try:
            climate = m.site_climate()
            self.defer.set(self.heatmap, probability_map(
                climate, title="Mean annual probability of (Tp, Hs), percent per node", height=330), TAB)
        except Exception as exc:
            self.defer.set(self.heatmap, None, TAB)
            self.defer.set(self.cards, f'<div class="wv-alert">Site data unavailable: {escape(str(exc))}</div>', TAB)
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
        """Parse the new upload in the session's worker (an empty file is an upload too)."""
        if event.new is None:
            return
        filename = self.upload.filename or "custom.csv"
        self.upload_msg.object = f'<div class="wv-help">Checking {escape(filename)}…</div>'
        self._upload_name = filename
        self.model.jobs.submit(CSV_KEY, parse_site_csv, filename, event.new, heavy=False)

    def _on_parsed(self, res: JobResult) -> None:
        """A parsed upload (event loop, via FarmModel.pump): select it, or say why not."""
        filename = escape(self._upload_name)
        climate, error = res.value if res.error is None else (None, res.error)
        if climate is None:
            self.upload_msg.object = f'<div class="wv-alert">Not loaded: {filename}: {escape(error)}</div>'
            return
        name = PurePath(self._upload_name).stem or "custom"
        key = self.model.add_custom_site(name, climate)
        self.upload_msg.object = (f'<div class="wv-ok">Loaded {filename}: {climate.years} year(s), '
                                  f'{climate.hs_hourly.size:,} records. Selected as site "{escape(key)}" '
                                  "(this session only).</div>")
        if self._on_upload_cb is not None:
            self._on_upload_cb()

    def __panel__(self) -> pn.viewable.Viewable:
        """The tab's layout."""
        pickers = pn.Row(
            pn.widgets.Select.from_param(self.model.param.site, label="Site", width=260),
            pn.widgets.Select.from_param(self.model.param.scenario, label="Scenario", width=180,
                                         options={v: k for k, v in backend.SCENARIOS.items()}),
            pn.Column(html("<b>Bring your own site</b> (CSV with Hs (m), Tp (s), optional ISO time; "
                           f"UTF-8, at most {MAX_CSV_BYTES / 1e6:.0f} MB)",
                                   margin=(0, 10)), self.upload, self.upload_msg, width=420))
        return pn.Column(self.title, pickers, self.cards, pn.Row(self.heatmap, self.flux, sizing_mode="stretch_width"),
                         sizing_mode="stretch_width")
