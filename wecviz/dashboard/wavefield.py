"""Wave-field map of the Layout tab: the free-surface elevation around the farm in one regular wave.

The field itself is :func:`wecviz.wavefield.farm_wave_field` (exact MS with the design's
motions), run in the session's worker; this module only holds the controls and plots the
returned DataArray.

:class:`WaveFieldView` computes nothing while hidden. While shown, each newly accepted design
(a drop, a table edit, a slider release) marks the map stale and recomputes it in the
background; a newer request supersedes an older one, and hiding the map cancels the pending one.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import panel as pn
import param
import xarray as xr

from wecviz.conventions import default_omega
from wecviz.dashboard.jobs import JobResult
from wecviz.dashboard.model import FarmModel
from wecviz.dashboard.plots import wave_field_map
from wecviz.dashboard.style import html
from wecviz.dashboard.tabs import TabDeferrer
from wecviz.design import FarmDesign
from wecviz.wavefield import GRID_POINTS, PERIOD_RANGE, farm_wave_field
from wecviz.waves import energy_period

JOB_KEY = "wavefield"
QUANTITIES = {"|η|/A (amplitude)": "abs", "Re(η)/A (snapshot at t = 0)": "real"}
"""Select label -> shown part of the elevation per unit incident amplitude."""


def shown_values(field: xr.DataArray, quantity: str) -> np.ndarray:
    """|eta|/A (``"abs"``) or Re(eta)/A (``"real"``) of a field, (ny, nx), NaN inside the bodies."""
    if quantity not in ("abs", "real"):
        raise ValueError(f"quantity: must be 'abs' or 'real', got {quantity!r}")
    eta = field.values
    return np.abs(eta) if quantity == "abs" else eta.real


class WaveFieldView(pn.viewable.Viewer):
    """Toggle, period, quantity, status and the field map of one session's FarmModel."""

    model = param.ClassSelector(class_=FarmModel, constant=True, doc="the session's state")

    def __init__(self, model: FarmModel, defer: TabDeferrer | None = None, tab: int = 0,
                 n_points: int = GRID_POINTS) -> None:
        super().__init__(model=model)
        self.defer, self.tab, self.n_points = defer or TabDeferrer(), tab, n_points
        self.field: xr.DataArray | None = None
        self.field_design: FarmDesign | None = None
        self._requested: tuple[Any, float] | None = None
        self.toggle = pn.widgets.Toggle(label="Show wave field", value=False, color="primary",
                                        width=160, sizing_mode=None, css_classes=["wv-field-toggle"])
        start, end = PERIOD_RANGE
        self.period = pn.widgets.FloatSlider(label="Wave period T (s)", start=start, end=end, step=0.1,
                                             value=self._default_period(), sizing_mode="stretch_width")
        self.quantity = pn.widgets.Select(label="Show", options=QUANTITIES, value="abs", sizing_mode="stretch_width")
        self.status = html(self._status_html(""), sizing_mode="stretch_width", css_classes=["wv-field-status"])
        self.map = pn.pane.HoloViews(None, visible=False, sizing_mode="fixed", css_classes=["wv-field-map"])
        model.result_handlers[JOB_KEY] = self._on_result
        self.toggle.param.watch(self._on_show, "value")
        self.period.param.watch(lambda _: self.request(), "value_throttled")
        self.quantity.param.watch(lambda _: self._render(), "value")
        model.param.watch(lambda _: self.request(), ["design"])
        model.param.watch(self._on_site, ["site", "scenario"])

    # ------------------------------------------------------------ state
    @property
    def omega(self) -> float:
        """The chosen frequency (rad/s)."""
        return 2 * math.pi / float(self.period.value)

    @property
    def computing(self) -> bool:
        """A field request is in flight."""
        return self._requested is not None

    @property
    def stale(self) -> bool:
        """The shown field is not that of the current design and period."""
        f = self.field
        return f is None or self.field_design != self.model.design or not math.isclose(f.attrs["omega"], self.omega)

    def _default_period(self) -> float:
        """The site's energy period (s), clipped to :data:`PERIOD_RANGE`; 10 s if the site fails to load."""
        try:
            omega = default_omega()
            te = energy_period(omega, self.model.site_climate().lifetime_weights(omega))
        except Exception:  # the site failed to load: the Sites tab says why
            te = 10.0
        return round(min(max(te, PERIOD_RANGE[0]), PERIOD_RANGE[1]), 1)

    # ------------------------------------------------------------ events
    def _on_site(self, *_: Any) -> None:
        """A new site or scenario: the period follows its energy period Te (and a shown map, its period)."""
        self.period.value = self._default_period()
        self.request()
        self._refresh_status()

    def _on_show(self, event: Any) -> None:
        self.map.visible = bool(event.new)
        self.toggle.label = "Hide wave field" if event.new else "Show wave field"
        if event.new:
            self.request()
        else:
            self.model.jobs.cancel(JOB_KEY)
            self._requested = None
            self._refresh_status()

    def request(self) -> None:
        """Compute the field of the current design and period in the background, if shown and stale."""
        design = self.model.design
        if not self.toggle.value:
            return
        if design is None:
            self._refresh_status()
            return
        key = (design, self.omega)
        if not self.stale:
            self.model.jobs.cancel(JOB_KEY)  # back to the shown field: drop a newer pending request
            self._requested = None
            self._render()
        elif key != self._requested:
            self._requested = key
            self.model.jobs.submit(JOB_KEY, farm_wave_field, design, self.omega, self.n_points, heavy=False)
        self._refresh_status()

    def _on_result(self, res: JobResult) -> None:
        """A finished field (event loop, via FarmModel.pump)."""
        self._requested = None
        if res.error:
            self._refresh_status(f"Wave field failed: {res.error}. Showing the last field.")
            return
        self.field = res.value
        self.field_design = FarmDesign.from_json(res.value.attrs["design"])
        self._render()
        self._refresh_status()

    # ------------------------------------------------------------ views
    def _render(self) -> None:
        f = self.field
        if f is None or not self.toggle.value:
            return
        quantity = self.quantity.value
        self.defer.set(self.map, wave_field_map(f.x.values, f.y.values, shown_values(f, quantity), quantity,
                                                self.field_design, f.attrs["omega"]), self.tab)

    def _refresh_status(self, error: str = "") -> None:
        self.defer.set(self.status, self._status_html(error), self.tab)

    def _status_html(self, error: str) -> str:
        te = self._default_period()
        bits = [f'<div class="wv-alert">{error}</div>'] if error else []
        if not self.toggle.value:
            text, cls = f"Wave field off (site energy period Te = {te:.1f} s).", ""
        elif self.model.design is None:
            text, cls = "No valid design to show.", ""
        elif self.computing:
            what = "Design or period changed: recomputing" if self.field is not None else "Computing"
            text, cls = f"{what} the wave field (MS, T = {self.period.value:.1f} s)…", " wv-running"
        elif self.stale:
            text, cls = "Wave field is stale.", " wv-running"
        else:
            f = self.field
            text, cls = (f"T = {f.attrs['period']:.1f} s (ω = {f.attrs['omega']:.3f} rad/s) · {f.sizes['x']} × "
                         f"{f.sizes['y']} points · computed in {f.attrs['elapsed_s']:.2f} s · site Te = {te:.1f} s"), ""
        bits.append(f'<div class="wv-status{cls}">{text}</div>')
        return "".join(bits)

    def __panel__(self) -> pn.viewable.Viewable:
        """Controls and map."""
        controls = pn.Column(
            self.toggle, self.period, self.quantity, self.status,
            html('<div class="wv-help">Free-surface elevation of one regular wave of unit amplitude A around '
                 "the shown design (exact MS: incident + scattered + radiated, with the devices' PTO). While "
                 "shown it follows each accepted design; white: inside the bodies.</div>"),
            width=320, sizing_mode=None)
        return pn.Row(controls, self.map, sizing_mode="stretch_width")
