"""HoloViews elements shared by the dashboard tabs (pure functions of data; no session state)."""

from __future__ import annotations

import math
from typing import Any

import holoviews as hv
import numpy as np

from wecviz.dashboard import backend

STATUS_COLORS = {"ok": "#1565c0", "fixed": "#37474f", "violates": "#d32f2f"}
"""Device status -> colour on the layout map."""

ACCENT = "#0b6e99"


def circle(xc: float, yc: float, r: float, n: int = 48) -> np.ndarray:
    """Closed circle polygon (n+1, 2) of radius r (m) around (xc, yc)."""
    t = np.linspace(0.0, 2.0 * np.pi, n + 1)
    return np.column_stack([xc + r * np.cos(t), yc + r * np.sin(t)])


def map_extent(n: int) -> tuple[tuple[float, float], tuple[float, float]]:
    """x and y limits (m) of the layout map for an n-device box, with margins for the arrow."""
    half = backend.box_half_width(n)
    return (-0.32 * half, 1.12 * half), (-1.12 * half, 1.12 * half)


Extent = tuple[float, float, float, float]
"""(x0, x1, y0, y1) in m."""


def fit_aspect(extent: Extent, frame_width: int, frame_height: int) -> Extent:
    """Grow the shorter side of ``extent`` (m) about its centre so both axes have equal m per px."""
    x0, x1, y0, y1 = extent
    per_px = max((x1 - x0) / frame_width, (y1 - y0) / frame_height)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    hw, hh = per_px * frame_width / 2, per_px * frame_height / 2
    return cx - hw, cx + hw, cy - hh, cy + hh


def union(a: Extent, b: Extent) -> Extent:
    """Smallest extent holding both (m)."""
    return min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3])


def farm_extent(x: list[float], y: list[float], reach: float, margin: float = 0.0) -> Extent:
    """Extent (m) of circles of radius ``reach`` around the devices, plus ``margin`` of the span."""
    x0, x1 = min(x) - reach, max(x) + reach
    y0, y1 = min(y) - reach, max(y) + reach
    pad = margin * max(x1 - x0, y1 - y0)
    return x0 - pad, x1 + pad, y0 - pad, y1 + pad


def area_and_farm_extent(x: list[float], y: list[float], radius: float) -> Extent:
    """The map's extent (m): the allowed area with its arrow margin, and every device's keep-out circle."""
    (bx0, bx1), (by0, by1) = map_extent(len(x))
    return union((bx0, bx1, by0, by1), farm_extent(x, y, backend.min_spacing(radius) / 2, 0.03))


def layout_decor(x: list[float], y: list[float], radius: float, status: list[str], beta_deg: float,
                 n: int, small: bool = False) -> hv.Overlay:
    """True-scale bodies (radius R), keep-out circles (diameter 2R + s_d), the allowed box and the wave arrow."""
    half = backend.box_half_width(n)
    s_min = backend.min_spacing(radius)
    bodies = [{("x", "y"): circle(xi, yi, radius), "status": st} for xi, yi, st in zip(x, y, status)]
    rings = [{("x", "y"): circle(xi, yi, s_min / 2.0), "status": st} for xi, yi, st in zip(x, y, status)]
    cmap = hv.dim("status").categorize(STATUS_COLORS, default="#1565c0")
    box = hv.Bounds((0.0, -half, half, half), label="allowed area").opts(
        color="#2e7d32", line_dash="dashed", line_width=1.5)
    body_el = hv.Polygons(bodies, vdims="status").opts(color=cmap, line_color=cmap, alpha=0.9)
    ring_el = hv.Path(rings, vdims="status").opts(color=cmap, line_dash="dotted", line_width=1.2)
    # wave-direction arrow in the left margin
    b = math.radians(beta_deg)
    (x0, x1), _ = map_extent(n)
    cx, cy, length = x0 * 0.5, 0.78 * half, 0.22 * half
    ux, uy = math.cos(b), math.sin(b)
    tail = (cx - ux * length / 2, cy - uy * length / 2)
    tip = (cx + ux * length / 2, cy + uy * length / 2)
    hw = 0.05 * half
    head = np.array([tip, (tip[0] - ux * 2 * hw - uy * hw, tip[1] - uy * 2 * hw + ux * hw),
                     (tip[0] - ux * 2 * hw + uy * hw, tip[1] - uy * 2 * hw - ux * hw)])
    shaft = hv.Path([np.array([tail, (tip[0] - ux * hw, tip[1] - uy * hw)])]).opts(color=ACCENT, line_width=3)
    head_el = hv.Polygons([head]).opts(color=ACCENT, line_color=ACCENT)
    overlay = box * ring_el * body_el * shaft * head_el
    if not small:
        label = hv.Text(cx, cy - 0.16 * half, f"waves {beta_deg:.0f}°").opts(text_color=ACCENT, text_font_size="9pt")
        overlay = overlay * label
    return overlay


THUMBNAIL_PX = 220
"""Default frame size (px, square) of a layout thumbnail."""


def thumbnail_extent(design: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    """Square x and y limits (m) holding the allowed box, the arrow margin and every body of ``design``."""
    (x0, x1), (y0, y1) = map_extent(len(design.x))
    r = float(design.radius)
    x0, x1 = min(x0, min(design.x) - 2 * r), max(x1, max(design.x) + 2 * r)
    y0, y1 = min(y0, min(design.y) - 2 * r), max(y1, max(design.y) + 2 * r)
    half = max(x1 - x0, y1 - y0) / 2.0
    cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    return (cx - half, cx + half), (cy - half, cy + half)


def layout_thumbnail(design: Any, title: str, frame_px: int = THUMBNAIL_PX) -> hv.Overlay:
    """A small non-interactive layout map of a FarmDesign (m), true scale.

    The frame is ``frame_px`` x ``frame_px`` px over square limits (:func:`thumbnail_extent`), so
    both axes have the same metres per pixel and every device is inside the view.
    """
    n = len(design.x)
    status = ["fixed"] + ["ok"] * (n - 1)
    pts = hv.Points({"x": list(design.x), "y": list(design.y)}, ["x", "y"]).opts(color="#1565c0", size=5)
    xlim, ylim = thumbnail_extent(design)
    return (layout_decor(list(design.x), list(design.y), design.radius, status,
                         math.degrees(design.beta), n, small=True) * pts).opts(
        hv.opts.Overlay(title=title, xlim=xlim, ylim=ylim, frame_width=frame_px, frame_height=frame_px,
                        framewise=True, xlabel="x (m)", ylabel="y (m)", toolbar=None, show_legend=False,
                        fontsize={"title": "10pt"}))


def probability_map(site_climate: Any, title: str = "", height: int = 300, colorbar: bool = True) -> hv.Element:
    """Mean annual probability (%) of the sea-state nodes on the (Tp, Hs) plane."""
    ss = site_climate.sea_states
    z = 100.0 * np.asarray(ss.matrix(), float)  # (n_h, n_t)
    return hv.QuadMesh((np.asarray(ss.tp_axis, float), np.asarray(ss.hs_axis, float), z),
                       ["Tp (s)", "Hs (m)"], "probability (%)").opts(
        cmap="Blues", colorbar=colorbar, clabel="probability (%)", xlabel="peak period Tp (s)",
        ylabel="significant wave height Hs (m)", title=title, height=height, responsive=True,
        tools=["hover"], fontsize={"title": "10pt"}, line_width=0)


FIELD_MAP_MAX_PX = (620, 420)
"""Largest frame (width, height) in px of the wave-field map; both axes keep the same px per metre."""


def wave_field_map(x: np.ndarray, y: np.ndarray, values: np.ndarray, quantity: str, design: Any,
                   omega: float) -> hv.Overlay:
    """True-scale map (m) of |eta|/A or Re(eta)/A, with the bodies' circles (radius R) on top.

    Args:
        x: (nx,) m, y: (ny,) m, evenly spaced.  values: (ny, nx), NaN inside the bodies.
        quantity: ``"abs"`` or ``"real"``.  design: the FarmDesign shown.  omega: rad/s.
    """
    label = "|η|/A" if quantity == "abs" else "Re(η)/A"
    step = float(x[1] - x[0]) if len(x) > 1 else 1.0
    bounds = (x[0] - step / 2, y[0] - step / 2, x[-1] + step / 2, y[-1] + step / 2)
    finite = values[np.isfinite(values)]
    if quantity == "abs":
        clim, cmap = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0), "viridis"
    else:
        top = float(np.abs(finite).max()) if finite.size else 1.0
        clim, cmap = (-top, top), "RdBu_r"
    width_m, height_m = bounds[2] - bounds[0], bounds[3] - bounds[1]
    scale = min(FIELD_MAP_MAX_PX[0] / width_m, FIELD_MAP_MAX_PX[1] / height_m)  # px per m, both axes
    image = hv.Image((x, y, values), kdims=["x (m)", "y (m)"], vdims=[(quantity, f"{label} (m/m)")]).opts(
        cmap=cmap, clim=clim, colorbar=True, clabel=f"{label} (m per m of incident amplitude)",
        clipping_colors={"NaN": "white"}, tools=["hover"])
    bodies = hv.Path([circle(xi, yi, design.radius) for xi, yi in zip(design.x, design.y)],
                     ["x (m)", "y (m)"]).opts(color="black", line_width=1.5)
    period = 2 * math.pi / omega
    return (image * bodies).opts(
        hv.opts.Overlay(frame_width=round(width_m * scale), frame_height=round(height_m * scale),
                        xlim=(bounds[0], bounds[2]), ylim=(bounds[1], bounds[3]), xlabel="x (m)", ylabel="y (m)",
                        title=f"Wave field {label}: T = {period:.1f} s, waves towards {math.degrees(design.beta):.0f}°",
                        toolbar="right", show_legend=False, fontsize={"title": "10pt"}))
