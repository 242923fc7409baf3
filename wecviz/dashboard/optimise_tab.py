"""Optimise tab: GA settings, Start/Stop, live convergence, best layout, apply to layout."""

from __future__ import annotations

from typing import Any

import holoviews as hv
import numpy as np
import pandas as pd
import panel as pn

from wecviz.dashboard import backend
from wecviz.dashboard.style import html
from wecviz.dashboard.tabs import TabDeferrer

TAB = 2
"""Index of this tab in the page's Tabs."""
from wecviz.dashboard.ga import STUDY_LABELS, GASession
from wecviz.dashboard.model import FarmModel
from wecviz.dashboard.plots import layout_thumbnail


def history_frame(ga: GASession) -> pd.DataFrame:
    """generation, best and mean p_v (kW/m^3) and feasible fraction (%) of the streamed history."""
    h = ga.history
    return pd.DataFrame({
        "generation": [e.generation for e in h], "best": [e.best_p_v for e in h],
        "mean": [e.mean_p_v for e in h], "feasible": [100 * e.feasible_fraction for e in h]})


def convergence(data: pd.DataFrame) -> hv.Overlay:
    """Best and mean p_v per generation."""
    if data.empty:
        data = pd.DataFrame({"generation": [0], "best": [np.nan], "mean": [np.nan]})
    kw = dict(responsive=True, height=320, tools=["hover"], framewise=True)
    best = hv.Curve(data, "generation", ("best", "p_v (kW/m³)"), label="best").opts(
        color="#1565c0", line_width=2.5, **kw)
    mean = hv.Curve(data, "generation", ("mean", "p_v (kW/m³)"), label="population mean (feasible)").opts(
        color="#ef6c00", line_dash="dashed", **kw)
    pts = hv.Scatter(data, "generation", ("best", "p_v (kW/m³)")).opts(color="#1565c0", size=5, framewise=True)
    return (best * mean * pts).opts(
        title="GA convergence: p_v (kW/m³) per generation", xlabel="generation (-)", ylabel="p_v (kW/m³)",
        legend_position="bottom_right", framewise=True)


class OptimiseTab:
    """Views of one session's GASession, with 'apply to layout' into its FarmModel."""

    def __init__(self, ga: GASession, model: FarmModel, defer: TabDeferrer | None = None) -> None:
        self.ga, self.model = ga, model
        self.defer = defer or TabDeferrer()
        self.settings = pn.Param(
            ga, parameters=["study", "site", "scenario", "method", "pop_size", "n_gen", "seed", "heave_limit"],
            show_name=False, sizing_mode="stretch_width", css_classes=["wv-ga-settings"],
            widgets={
                "study": {"type": pn.widgets.Select, "label": "Study", "options": {v: k for k, v in STUDY_LABELS.items()}},
                "site": {"type": pn.widgets.Select, "label": "Site"},
                "scenario": {"type": pn.widgets.Select, "label": "Scenario",
                             "options": {v: k for k, v in backend.SCENARIOS.items()}},
                "method": {"type": pn.widgets.Select, "label": "Hydrodynamics",
                           "options": {backend.METHODS[k]: k for k in backend.available_methods()}},
                "pop_size": {"type": pn.widgets.IntInput, "label": "Population (-)"},
                "n_gen": {"type": pn.widgets.IntInput, "label": "Generations (-)"},
                "seed": {"type": pn.widgets.IntInput, "label": "Seed"},
                "heave_limit": {"type": pn.widgets.FloatInput, "label": "Heave limit Hs-amp./D (-), blank = off"},
            })
        self.start = pn.widgets.Button(label="Start", color="primary", on_click=self._on_start,
                                       disabled=ga.param.running, css_classes=["wv-start"])
        self.stop = pn.widgets.Button(label="Stop", color="danger", on_click=ga.stop,
                                      disabled=ga.param.running.rx.not_(), css_classes=["wv-stop"])
        self.apply = pn.widgets.Button(label="Apply best to layout", on_click=self._on_apply,
                                       disabled=ga.param.best_design.rx.is_(None))
        self.check = pn.widgets.Button(label="Apply + MS check", on_click=self._on_check,
                                       disabled=ga.param.best_design.rx.is_(None))
        self.status = html(self._status_html(), css_classes=["wv-ga-status"], sizing_mode="stretch_width")
        self.pipe = hv.streams.Pipe(data=history_frame(ga))
        self.plot = pn.pane.HoloViews(hv.DynamicMap(convergence, streams=[self.pipe]), sizing_mode="stretch_width",
                                      height=330, css_classes=["wv-convergence"])
        self.best = pn.pane.HoloViews(self._best_plot(), sizing_mode="stretch_width", height=300)
        self.best_md = html(self._best_html(), sizing_mode="stretch_width")
        ga.param.watch(self._on_ga, ["history", "status", "best_design", "running"])

    def _on_start(self, _: Any = None) -> None:
        self.ga.start()

    def _on_apply(self, _: Any = None) -> None:
        d = self.ga.best_design
        if d is not None:
            self.model.param.update(site=self.ga.site, scenario=self.ga.scenario)
            self.model.apply_design(d)

    def _on_check(self, _: Any = None) -> None:
        self._on_apply()
        self.model.verify_exact()

    def _status_html(self) -> str:
        cls = "wv-running" if self.ga.running else "wv-idle"
        return f'<div class="wv-status {cls}"><span class="gen">{self.ga.status}</span></div>'

    def _best_html(self) -> str:
        d = self.ga.best_design
        if d is None:
            return '<div class="wv-help">No best design yet.</div>'
        b = np.asarray(d.pto_damping) / 1e3
        k = np.asarray(d.pto_stiffness) / 1e3
        ctrl = (f"B = {b[0]:.1f} kN s/m, K = {k[0]:.2f} kN/m" if np.ptp(b) == 0 and np.ptp(k) == 0 else
                f"B = {b.min():.1f}–{b.max():.1f} kN s/m, K = {k.min():.2f}–{k.max():.2f} kN/m (per device)")
        return (f'<div class="wv-best">Best so far: <b>p<sub>v</sub> = {self.ga.best_p_v:.4g} kW/m³</b> · '
                f'R = {d.radius:.2f} m, AR = {d.aspect_ratio:.2f} (D = {d.draft:.3f} m) · {ctrl}</div>')

    def _best_plot(self) -> hv.Element:
        d = self.ga.best_design
        if d is None:
            return hv.Points([], ["x", "y"]).opts(title="Best layout so far (m)", xlabel="x (m)", ylabel="y (m)",
                                                  responsive=True, height=290)
        return layout_thumbnail(d, "Best layout so far (true scale, m)", height=290)

    def _on_ga(self, *events: Any) -> None:
        names = {e.name for e in events}
        with pn.io.hold():
            if "history" in names:
                self.pipe.send(history_frame(self.ga))
            if "best_design" in names:
                self.defer.set(self.best, self._best_plot(), TAB)
                self.defer.set(self.best_md, self._best_html(), TAB)
            self.defer.set(self.status, self._status_html(), TAB)

    def panel(self) -> pn.viewable.Viewable:
        """The tab's layout."""
        buttons = pn.Row(self.start, self.stop, self.apply, self.check, sizing_mode="stretch_width")
        left = pn.Column(html('<div class="wv-section">GA settings</div>'), self.settings,
                         width=320, sizing_mode="fixed")
        right = pn.Column(buttons, self.status, self.plot, self.best_md, self.best, sizing_mode="stretch_width")
        return pn.Row(left, right, sizing_mode="stretch_width")
