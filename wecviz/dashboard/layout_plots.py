"""The Layout tab's four small plots as plain Bokeh figures whose data sources are replaced in place.

Per-device mean absorbed power (kW) and q-factor (-) as bars over the 0-based WEC numbers, the
farm's absorbed power per ω bin (kW) and the site's lifetime weights W(ω) (m²). Built with
``bokeh.plotting`` rather than HoloViews, which rendered them for every session (about 0.15 s of CPU
for the four, and Panel linked their axes, another 0.1 s); an update sends the new columns.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from bokeh.models import ColumnDataSource, FactorRange, HoverTool, Range1d
from bokeh.plotting import figure

PLOT_HEIGHT = 240
TOOLS = "pan,box_zoom,reset,save"
POWER_COLOR, Q_COLOR, WEIGHTS_COLOR = "#1565c0", "#00897b", "#ef6c00"
Q_RANGE = (0.0, 1.1)
"""Default q-factor axis (-) (see :func:`q_range`)."""


def q_range(q: np.ndarray) -> tuple[float, float]:
    """The q-factor axis (-): :data:`Q_RANGE`, widened to hold every value with a 0.05 margin."""
    if not q.size:
        return Q_RANGE
    return min(Q_RANGE[0], float(q.min()) - 0.05), max(Q_RANGE[1], float(q.max()) + 0.05)


def _figure(title: str, x_label: str, y_label: str, **kw: Any) -> Any:
    fig = figure(title=title, height=PLOT_HEIGHT, sizing_mode="stretch_width", tools=TOOLS,
                 x_axis_label=x_label, y_axis_label=y_label, toolbar_location="right", **kw)
    fig.title.text_font_size = "10pt"
    return fig


class LayoutPlots:
    """The four figures; :meth:`show` and :meth:`show_weights` replace their sources' data."""

    def __init__(self, data: dict[str, np.ndarray], weights: dict[str, np.ndarray]) -> None:
        self.devices = ColumnDataSource({"wec": [], "p": [], "q": []})
        self.spectrum_source = ColumnDataSource({"omega": [], "spec": []})
        self.weights_source = ColumnDataSource({"omega": [], "weights": []})
        wecs = FactorRange(factors=[])
        self.power_bars = _figure("Per-device mean absorbed power (kW)", "WEC", "mean absorbed power (kW)",
                                  x_range=wecs)
        bars = self.power_bars.vbar(x="wec", top="p", width=0.8, source=self.devices, color=POWER_COLOR)
        self.power_bars.add_tools(HoverTool(renderers=[bars], tooltips=[("WEC", "@wec"), ("power (kW)", "@p{0.00}")]))
        self.q_bars = _figure("Per-device q-factor (-)", "WEC", "q-factor (-)", x_range=wecs,
                              y_range=Range1d(*Q_RANGE))
        bars = self.q_bars.vbar(x="wec", top="q", width=0.8, source=self.devices, color=Q_COLOR)
        self.q_bars.add_tools(HoverTool(renderers=[bars], tooltips=[("WEC", "@wec"), ("q (-)", "@q{0.000}")]))
        self.spectrum = _figure("Farm absorbed power vs frequency (kW per ω bin)", "ω (rad/s)",
                                "farm absorbed power per bin (kW)")
        line = self.spectrum.line("omega", "spec", source=self.spectrum_source, color=POWER_COLOR, line_width=2)
        self.spectrum.add_tools(HoverTool(renderers=[line], mode="vline",
                                          tooltips=[("ω (rad/s)", "@omega{0.000}"), ("power (kW)", "@spec{0.00}")]))
        self.weights = _figure("Site lifetime weights W(ω) (m²)", "ω (rad/s)", "W(ω) (m²)")
        self.weights.varea(x="omega", y1=0.0, y2="weights", source=self.weights_source, color=WEIGHTS_COLOR,
                           alpha=0.35)
        line = self.weights.line("omega", "weights", source=self.weights_source, color=WEIGHTS_COLOR)
        self.weights.add_tools(HoverTool(renderers=[line], mode="vline",
                                         tooltips=[("ω (rad/s)", "@omega{0.000}"), ("W (m²)", "@weights{0.000}")]))
        self.show(data)
        self.show_weights(weights)

    @property
    def figures(self) -> tuple[Any, ...]:
        """Power bars, q bars, spectrum, weights."""
        return self.power_bars, self.q_bars, self.spectrum, self.weights

    def show(self, data: dict[str, np.ndarray]) -> None:
        """Per-device power (kW) and q (-) for WECs ``data["wec"]``, farm power per ω bin ``data["spec"]`` (kW)."""
        wec = [str(w) for w in data["wec"]]
        if list(self.power_bars.x_range.factors) != wec:
            self.power_bars.x_range.factors = wec
        self.devices.data = {"wec": wec, "p": np.asarray(data["p"], float), "q": np.asarray(data["q"], float)}
        lo, hi = q_range(np.asarray(data["q"], float))
        self.q_bars.y_range.update(start=lo, end=hi)
        self.spectrum_source.data = {"omega": np.asarray(data["omega"], float), "spec": np.asarray(data["spec"], float)}

    def show_weights(self, weights: dict[str, np.ndarray]) -> None:
        """The site's lifetime weights W(ω) (m²) at ``weights["omega"]`` (rad/s)."""
        self.weights_source.data = {"omega": np.asarray(weights["omega"], float),
                                    "weights": np.asarray(weights["weights"], float)}
