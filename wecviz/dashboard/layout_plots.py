"""The Layout tab's two small plots as plain Bokeh figures whose data sources are replaced in place.

Per device (0-based WEC numbers): mean absorbed power (kW, bars, left axis) and q-factor (-, markers,
right axis). Over ω: the farm's absorbed power per ω bin (kW, line, left axis) and the site's lifetime
weights W(ω) (m², shaded, right axis), so where the farm absorbs can be read against where the site's
waves are. Built with ``bokeh.plotting`` rather than HoloViews, which rendered them for every session;
an update sends the new columns. Two figures rather than four: each figure costs the browser about
0.2 s to lay out and draw when the page loads (docs/dashboard.md, "Page load").
"""

from __future__ import annotations

from typing import Any

import numpy as np
from bokeh.models import ColumnDataSource, FactorRange, HoverTool, Legend, LinearAxis, Range1d
from bokeh.plotting import figure

PLOT_HEIGHT = 260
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


def _right_axis(fig: Any, name: str, y_range: Any, label: str, color: str) -> None:
    """A second y axis on the right of ``fig`` for the renderers drawn with ``y_range_name=name``."""
    fig.extra_y_ranges = {name: y_range}
    fig.add_layout(LinearAxis(y_range_name=name, axis_label=label, axis_label_text_color=color), "right")
    fig.yaxis[0].axis_label_text_color = POWER_COLOR


def _legend(fig: Any, items: list[tuple[str, list[Any]]]) -> None:
    fig.add_layout(Legend(items=items, location="top_right", orientation="horizontal", label_text_font_size="8pt",
                          background_fill_alpha=0.6, padding=2, margin=4, spacing=6), "center")


class LayoutPlots:
    """The two figures; :meth:`show` and :meth:`show_weights` replace their sources' data."""

    def __init__(self, data: dict[str, np.ndarray], weights: dict[str, np.ndarray]) -> None:
        self.devices = ColumnDataSource({"wec": [], "p": [], "q": []})
        self.spectrum_source = ColumnDataSource({"omega": [], "spec": []})
        self.weights_source = ColumnDataSource({"omega": [], "weights": []})
        self.per_device = _figure("Per-device power (kW, bars) and q (-, ◆)", "WEC",
                                  "mean absorbed power (kW)", x_range=FactorRange(factors=[]))
        bars = self.per_device.vbar(x="wec", top="p", width=0.7, source=self.devices, color=POWER_COLOR, alpha=0.45)
        _right_axis(self.per_device, "q", Range1d(*Q_RANGE), "q-factor (-)", Q_COLOR)
        q = self.per_device.scatter(x="wec", y="q", source=self.devices, y_range_name="q", size=13, color=Q_COLOR,
                                    marker="diamond", line_color="#004d40")
        self.per_device.add_tools(HoverTool(renderers=[bars, q], tooltips=[
            ("WEC", "@wec"), ("power (kW)", "@p{0.00}"), ("q (-)", "@q{0.000}")]))
        self.spectrum = _figure("Farm power per ω bin (kW), site W(ω) (m²)", "ω (rad/s)",
                                "farm power per bin (kW)")
        _right_axis(self.spectrum, "weights", Range1d(0.0, 1.0), "W(ω) (m²)", WEIGHTS_COLOR)
        area = self.spectrum.varea(x="omega", y1=0.0, y2="weights", source=self.weights_source, color=WEIGHTS_COLOR,
                                   alpha=0.3, y_range_name="weights")
        line = self.spectrum.line("omega", "spec", source=self.spectrum_source, color=POWER_COLOR, line_width=2)
        _legend(self.spectrum, [("farm power", [line]), ("W(ω)", [area])])
        self.spectrum.add_tools(HoverTool(renderers=[line], mode="vline",
                                          tooltips=[("ω (rad/s)", "@omega{0.000}"), ("power (kW)", "@spec{0.00}")]))
        self.show(data)
        self.show_weights(weights)

    @property
    def figures(self) -> tuple[Any, ...]:
        """Per-device power and q, farm power and W over ω."""
        return self.per_device, self.spectrum

    def show(self, data: dict[str, np.ndarray]) -> None:
        """Per-device power (kW) and q (-) for WECs ``data["wec"]``, farm power per ω bin ``data["spec"]`` (kW)."""
        wec = [str(w) for w in data["wec"]]
        if list(self.per_device.x_range.factors) != wec:
            self.per_device.x_range.factors = wec
        self.devices.data = {"wec": wec, "p": np.asarray(data["p"], float), "q": np.asarray(data["q"], float)}
        lo, hi = q_range(np.asarray(data["q"], float))
        self.per_device.extra_y_ranges["q"].update(start=lo, end=hi)
        self.spectrum_source.data = {"omega": np.asarray(data["omega"], float), "spec": np.asarray(data["spec"], float)}

    def show_weights(self, weights: dict[str, np.ndarray]) -> None:
        """The site's lifetime weights W(ω) (m²) at ``weights["omega"]`` (rad/s)."""
        w = np.asarray(weights["weights"], float)
        self.weights_source.data = {"omega": np.asarray(weights["omega"], float), "weights": w}
        top = float(np.nanmax(w)) if np.isfinite(w).any() and np.nanmax(w) > 0 else 1.0
        self.spectrum.extra_y_ranges["weights"].update(start=0.0, end=1.05 * top)
