"""The Layout tab's true-scale farm map as one Bokeh figure whose data sources are patched in place.

Every WEC is a row of one ``ColumnDataSource``: the draggable marker (``PointDrawTool``), its
number, its body circle (radius R) and its dotted keep-out circle (diameter 2R + s_d) are all
glyphs of that source, so BokehJS moves them together while the user drags, and after a drop the
server only sends the columns that changed (the devices' colours), not a new plot. Plant changes
update glyph radii, the allowed box and the wave arrow are annotations whose coordinates change,
and the ranges follow the farm: the default view holds the allowed area and every WEC (a device
dragged outside the box stays in view); "Zoom to farm" fits the devices' keep-out circles.
Both axes always have the same metres per pixel.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from bokeh.models import (
    Arrow,
    BoxAnnotation,
    ColumnDataSource,
    HoverTool,
    Label,
    LabelSet,
    PanTool,
    PointDrawTool,
    Range1d,
    ResetTool,
    VeeHead,
    WheelZoomTool,
)
from bokeh.plotting import figure

from wecviz.dashboard import backend
from wecviz.dashboard.plots import (
    ACCENT,
    STATUS_COLORS,
    Extent,
    area_and_farm_extent,
    farm_extent,
    fit_aspect,
    map_extent,
)

TITLE = "Farm layout (true scale, m)"
FRAME_HEIGHT = 470
"""Plot frame height (px); the width follows the allowed area's aspect ratio."""
ZOOM_MARGIN = 0.15
"""Margin around the farm's keep-out circles when zoomed to the farm (fraction of the span)."""

def device_columns(x: list[float], y: list[float], status: list[str]) -> dict[str, list]:
    """The WEC source's columns: x, y (m), 0-based number, its label, status and colour."""
    return {"x": [float(v) for v in x], "y": [float(v) for v in y], "wec": list(range(len(x))),
            "label": [str(i) for i in range(len(x))], "status": list(status),
            "color": [STATUS_COLORS.get(s, STATUS_COLORS["ok"]) for s in status]}


class LayoutMap:
    """The figure and its sources; ``update`` patches them to a new state, ``on_drop`` reports drags."""

    def __init__(self, x: list[float], y: list[float], status: list[str], radius: float, beta_deg: float,
                 on_drop: Callable[[list[float], list[float]], None]) -> None:
        self.n = len(x)
        (bx0, bx1), (by0, by1) = map_extent(self.n)
        self.frame_width = int(FRAME_HEIGHT * (bx1 - bx0) / (by1 - by0))
        self.zoomed = False
        self.source = ColumnDataSource(device_columns(x, y, status))
        self.fig = figure(
            title=TITLE, frame_width=self.frame_width, frame_height=FRAME_HEIGHT, x_range=Range1d(0, 1),
            y_range=Range1d(0, 1), x_axis_label="x (m)", y_axis_label="y (m)", toolbar_location="below",
            tools=[], output_backend="canvas")
        self.fig.title.text_font_size = "10pt"
        self.box = BoxAnnotation(fill_alpha=0.0, line_color="#2e7d32", line_dash="dashed", line_width=1.5,
                                 editable=False)
        self.fig.add_layout(self.box)
        self.keep_out = self.fig.circle("x", "y", radius=1.0, source=self.source, fill_alpha=0.0,
                                        line_color="color", line_dash="dotted", line_width=1.2)
        self.bodies = self.fig.circle("x", "y", radius=1.0, source=self.source, fill_color="color",
                                      line_color="color", fill_alpha=0.9)
        self.markers = self.fig.scatter("x", "y", source=self.source, size=13, fill_color="color",
                                        line_color="white", line_width=1.5, fill_alpha=0.55)
        self.fig.add_layout(LabelSet(x="x", y="y", text="label", source=self.source, x_offset=7, y_offset=5,
                                     text_font_size="9pt", text_color="#1d2b36", text_font_style="bold"))
        self.arrow = Arrow(end=VeeHead(size=10, fill_color=ACCENT, line_color=ACCENT), line_color=ACCENT,
                           line_width=3, x_start=0, y_start=0, x_end=0, y_end=0)
        self.fig.add_layout(self.arrow)
        self.arrow_label = Label(x=0, y=0, text="", text_color=ACCENT, text_font_size="9pt", text_align="center")
        self.fig.add_layout(self.arrow_label)
        draw = PointDrawTool(renderers=[self.markers], add=False, description="Drag a WEC; WEC 0 is fixed at the origin")
        hover = HoverTool(renderers=[self.markers], tooltips=[("WEC", "@wec"), ("x (m)", "@x{0.0}"),
                                                              ("y (m)", "@y{0.0}"), ("status", "@status")])
        self.fig.add_tools(draw, PanTool(), WheelZoomTool(), ResetTool(), hover)
        self.fig.toolbar.active_multi = draw
        self.fig.toolbar.active_drag = None
        self.fig.toolbar.active_scroll = None
        self._on_drop = on_drop
        self.source.on_change("data", self._changed)
        self.update(x, y, status, radius, beta_deg)

    # ------------------------------------------------------------ browser -> server
    def _changed(self, attr: str, old: Any, new: dict) -> None:
        """A drop (or Backspace) in the browser: pass the positions on unless they are ours."""
        xs, ys = [float(v) for v in new.get("x", [])], [float(v) for v in new.get("y", [])]
        if xs != self._sent[0] or ys != self._sent[1]:
            self._on_drop(xs, ys)

    # ------------------------------------------------------------ server -> browser
    def view_extent(self, x: list[float], y: list[float], radius: float) -> Extent:
        """Equal-scale extent (m): the farm's keep-out circles if zoomed, else the allowed area and every WEC."""
        if self.zoomed:
            wanted = farm_extent(x, y, backend.min_spacing(radius) / 2, ZOOM_MARGIN)
        else:
            wanted = area_and_farm_extent(x, y, radius)
        return fit_aspect(wanted, self.frame_width, FRAME_HEIGHT)

    def update(self, x: list[float], y: list[float], status: list[str], radius: float, beta_deg: float) -> None:
        """Show a state: patch only the source columns that changed; move the ranges, box and arrow."""
        cols = device_columns(x, y, status)
        self._sent = (cols["x"], cols["y"])
        cur = self.source.data
        if len(cur.get("x", [])) != len(cols["x"]):
            self.source.data = cols
        else:  # one patch of every changed column: column by column, a new x with the old y would come back
            # through on_change as a drop of a layout nobody made (and be evaluated)
            changed = {name: values for name, values in cols.items() if list(cur[name]) != values}
            if changed:
                self.source.data.update(changed)
        self.n = len(x)
        self.keep_out.glyph.radius = backend.min_spacing(radius) / 2
        self.bodies.glyph.radius = radius
        half = backend.box_half_width(self.n)
        self.box.update(left=0.0, right=half, bottom=-half, top=half)
        self.set_view(x, y, radius)
        self._place_arrow(beta_deg, half)

    def set_view(self, x: list[float], y: list[float], radius: float) -> None:
        """Set both ranges (and what Reset returns to) to :meth:`view_extent`."""
        x0, x1, y0, y1 = self.view_extent(x, y, radius)
        xr, yr = self.fig.x_range, self.fig.y_range
        if (xr.start, xr.end, yr.start, yr.end) != (x0, x1, y0, y1):
            xr.update(start=x0, end=x1, reset_start=x0, reset_end=x1)
            yr.update(start=y0, end=y1, reset_start=y0, reset_end=y1)

    def _place_arrow(self, beta_deg: float, half: float) -> None:
        """The wave-direction arrow in the left margin of the allowed area."""
        b = math.radians(beta_deg)
        (x0, _), _ = map_extent(self.n)
        cx, cy, length = x0 * 0.5, 0.78 * half, 0.22 * half
        ux, uy = math.cos(b), math.sin(b)
        self.arrow.update(x_start=cx - ux * length / 2, y_start=cy - uy * length / 2,
                          x_end=cx + ux * length / 2, y_end=cy + uy * length / 2)
        self.arrow_label.update(x=cx, y=cy - 0.2 * half, text=f"waves {beta_deg:.0f}°")

    def drop(self, xs: list[float], ys: list[float]) -> None:
        """Simulate a drop in the browser (tests, benchmarks): the source's positions change, as BokehJS sends."""
        n = len(xs)  # fewer points: a deleted row (Backspace), every column shortened
        self.source.data = {**{k: list(v)[:n] for k, v in self.source.data.items()},
                            "x": [float(v) for v in xs], "y": [float(v) for v in ys]}
