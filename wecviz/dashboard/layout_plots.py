"""The Layout tab's two small charts, drawn by the server as inline SVG in HTML panes.

Per device (0-based WEC numbers): mean absorbed power (kW, bars, left axis) and q-factor (-, diamonds,
right axis). Over ω: the farm's absorbed power per ω bin (kW, line, left axis) and the site's lifetime
weights W(ω) (m², shaded, right axis), so where the farm absorbs can be read against where the site's
waves are. Hovering a bar, a diamond or a point of the curve shows its numbers (SVG ``<title>``).

SVG rather than Bokeh figures: each Bokeh figure cost the browser about 0.17 s to build, lay out and
draw when the page loads (docs/dashboard.md, "Session 7"), an SVG in an HTML pane a few milliseconds;
an update sends about 3-10 kB of text.
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from wecviz.dashboard.style import html as html_pane

PLOT_HEIGHT = 260
"""Height (px) of each chart's pane; its SVG keeps the aspect of :data:`VIEW` within it."""
VIEW = (560, 260)
"""The charts' SVG coordinate box (width, height)."""
FRAME = (62, 62, 30, 44)
"""Margins (left, right, top, bottom) of the data frame in the SVG box: axes, labels and the title."""
POWER_COLOR, Q_COLOR, WEIGHTS_COLOR = "#1565c0", "#00897b", "#ef6c00"
AXIS_COLOR, GRID_COLOR, TEXT_COLOR = "#5b6b78", "#e3e8ec", "#1d2b36"
Q_RANGE = (0.0, 1.1)
"""Default q-factor axis (-) (see :func:`q_range`)."""
MAX_X_LABELS = 20
"""Most WEC numbers written under the per-device bars (every k-th beyond)."""
PER_DEVICE_TITLE = "Per-device power (kW, bars) and q (-, ◆)"
SPECTRUM_TITLE = "Farm power per ω bin (kW), site W(ω) (m²)"


def q_range(q: np.ndarray) -> tuple[float, float]:
    """The q-factor axis (-): :data:`Q_RANGE`, widened to hold every finite value with a 0.05 margin."""
    q = q[np.isfinite(q)]
    if not q.size:
        return Q_RANGE
    return min(Q_RANGE[0], float(q.min()) - 0.05), max(Q_RANGE[1], float(q.max()) + 0.05)


def nice_step(span: float, count: int = 5) -> float:
    """A tick step of 1, 2 or 5 times a power of ten giving about ``count`` steps over ``span`` (> 0)."""
    raw = span / count
    power = 10.0 ** math.floor(math.log10(raw))
    return next(m * power for m in (1.0, 2.0, 5.0, 10.0) if m * power >= raw * (1 - 1e-9))


def ticks(lo: float, hi: float, count: int = 5) -> list[float]:
    """Tick values at a :func:`nice_step` inside [lo, hi] (hi > lo)."""
    step = nice_step(hi - lo, count)
    first = math.ceil(lo / step - 1e-9)
    return [k * step for k in range(first, math.floor(hi / step + 1e-9) + 1)]


def zero_based_top(values: np.ndarray, headroom: float = 1.1) -> float:
    """Top of an axis from 0 holding every finite value of ``values`` with ``headroom``, on a tick (1 if none > 0)."""
    finite = values[np.isfinite(values)]
    top = float(finite.max()) * headroom if finite.size and finite.max() > 0 else 1.0
    step = nice_step(top)
    return math.ceil(top / step - 1e-9) * step


def _label(value: float) -> str:
    """A tick label: at most 3 significant digits, no trailing zeros."""
    return f"{value:.3g}" if value else "0"


class Frame:
    """The data frame of a chart: maps data to SVG coordinates on a bottom axis and two side axes."""

    def __init__(self, x: tuple[float, float], left: tuple[float, float], right: tuple[float, float]) -> None:
        (w, h), (ml, mr, mt, mb) = VIEW, FRAME
        self.x0, self.x1, self.y0, self.y1 = ml, w - mr, h - mb, mt  # y0: bottom (SVG y grows down)
        self.x_range, self.left, self.right = x, left, right

    def x(self, v: float) -> float:
        """SVG x of data x ``v``."""
        a, b = self.x_range
        return self.x0 + (v - a) / (b - a) * (self.x1 - self.x0)

    def y(self, v: float, side: str = "left") -> float:
        """SVG y of ``v`` on the ``side`` ("left" or "right") axis."""
        a, b = self.left if side == "left" else self.right
        return self.y0 - (v - a) / (b - a) * (self.y0 - self.y1)


def _text(x: float, y: float, text: str, anchor: str = "middle", size: int = 11, color: str = AXIS_COLOR,
          rotate: float | None = None, weight: str = "normal") -> str:
    turn = f' transform="rotate({rotate:g} {x:.1f} {y:.1f})"' if rotate is not None else ""
    return (f'<text x="{x:.1f}" y="{y:.1f}" text-anchor="{anchor}" font-size="{size}" fill="{color}" '
            f'font-weight="{weight}"{turn}>{html.escape(text)}</text>')


def _side_axis(f: Frame, side: str, label: str, color: str) -> list[str]:
    """Ticks, tick labels and the label of a side axis (the left one also draws the grid lines)."""
    lo, hi = f.left if side == "left" else f.right
    x, sign = (f.x0, -1) if side == "left" else (f.x1, 1)
    out = [f'<line x1="{x:.1f}" y1="{f.y0:.1f}" x2="{x:.1f}" y2="{f.y1:.1f}" stroke="{color}"/>']
    for t in ticks(lo, hi):
        y = f.y(t, side)
        if side == "left":
            out.append(f'<line x1="{f.x0:.1f}" y1="{y:.1f}" x2="{f.x1:.1f}" y2="{y:.1f}" stroke="{GRID_COLOR}"/>')
        out.append(f'<line x1="{x:.1f}" y1="{y:.1f}" x2="{x + 4 * sign:.1f}" y2="{y:.1f}" stroke="{color}"/>')
        out.append(_text(x + 7 * sign, y + 4, _label(t), "end" if side == "left" else "start", 10, color))
    mid = (f.y0 + f.y1) / 2
    out.append(_text(x + 48 * sign, mid, label, "middle", 11, color, rotate=-90 if side == "left" else 90))
    return out


def _bottom_axis(f: Frame, positions: Sequence[tuple[float, str]], label: str) -> list[str]:
    out = [f'<line x1="{f.x0:.1f}" y1="{f.y0:.1f}" x2="{f.x1:.1f}" y2="{f.y0:.1f}" stroke="{AXIS_COLOR}"/>']
    for v, text in positions:
        x = f.x(v)
        out.append(f'<line x1="{x:.1f}" y1="{f.y0:.1f}" x2="{x:.1f}" y2="{f.y0 + 4:.1f}" stroke="{AXIS_COLOR}"/>')
        out.append(_text(x, f.y0 + 16, text, size=10))
    out.append(_text((f.x0 + f.x1) / 2, f.y0 + 34, label, size=11))
    return out


def _svg(title: str, body: list[str], css_class: str) -> str:
    w, h = VIEW
    return (f'<svg class="wv-chart {css_class}" viewBox="0 0 {w} {h}" width="100%" height="{PLOT_HEIGHT - 10}" '
            f'preserveAspectRatio="xMidYMid meet" font-family="system-ui, sans-serif" role="img" '
            f'aria-label="{html.escape(title)}">'
            + _text(w / 2, 18, title, size=13, color=TEXT_COLOR, weight="600") + "".join(body) + "</svg>")


def _empty(title: str, css_class: str, why: str) -> str:
    w, h = VIEW
    return _svg(title, [_text(w / 2, h / 2, why, size=12)], css_class)


def per_device_svg(data: dict[str, np.ndarray]) -> str:
    """Bars of mean absorbed power (kW) and diamonds of q (-) for WECs ``data["wec"]`` (``data["p"]``, ``data["q"]``)."""
    p, q = np.asarray(data["p"], float), np.asarray(data["q"], float)
    n = len(p)
    if n == 0:
        return _empty(PER_DEVICE_TITLE, "wv-per-device", "no valid design")
    f = Frame((0.0, float(n)), (0.0, zero_based_top(p)), q_range(q))
    every = math.ceil(n / MAX_X_LABELS)
    body = _side_axis(f, "left", "mean absorbed power (kW)", POWER_COLOR)
    body += _side_axis(f, "right", "q-factor (-)", Q_COLOR)
    body += _bottom_axis(f, [(i + 0.5, str(data["wec"][i])) for i in range(0, n, every)], "WEC")
    half = 0.35 * (f.x1 - f.x0) / n  # bar half-width: 0.7 of the band
    d = min(6.0, max(3.0, half))  # diamond half-size
    for i in range(n):
        cx = f.x(i + 0.5)
        tip = f"<title>WEC {html.escape(str(data['wec'][i]))}: {p[i]:.2f} kW, q = {q[i]:.3f}</title>"
        parts = []
        if np.isfinite(p[i]):
            top = f.y(max(p[i], 0.0))
            parts.append(f'<rect class="wv-bar" x="{cx - half:.2f}" y="{top:.2f}" width="{2 * half:.2f}" '
                         f'height="{f.y0 - top:.2f}" fill="{POWER_COLOR}" fill-opacity="0.45"/>')
        if np.isfinite(q[i]):
            cy = f.y(q[i], "right")
            parts.append(f'<polygon class="wv-q" points="{cx:.2f},{cy - d:.2f} {cx + d:.2f},{cy:.2f} '
                         f'{cx:.2f},{cy + d:.2f} {cx - d:.2f},{cy:.2f}" fill="{Q_COLOR}" stroke="#004d40"/>')
        body.append(f"<g>{tip}{''.join(parts)}</g>")
    return _svg(PER_DEVICE_TITLE, body, "wv-per-device")


def _polyline(points: list[tuple[float, float]]) -> str:
    return " ".join(f"{x:.2f},{y:.2f}" for x, y in points)


def spectrum_svg(data: dict[str, np.ndarray], weights: dict[str, np.ndarray]) -> str:
    """Farm power per ω bin (kW, ``data["spec"]`` at ``data["omega"]``, rad/s) over the site's W(ω) (m²)."""
    omega, spec = np.asarray(data["omega"], float), np.asarray(data["spec"], float)
    w_omega, w = np.asarray(weights["omega"], float), np.asarray(weights["weights"], float)
    keep, w_keep = np.isfinite(omega) & np.isfinite(spec), np.isfinite(w_omega) & np.isfinite(w)
    omega, spec, w_omega, w = omega[keep], spec[keep], w_omega[w_keep], w[w_keep]
    xs = np.concatenate([omega, w_omega])
    if xs.size < 2 or xs.max() <= xs.min():
        return _empty(SPECTRUM_TITLE, "wv-spectrum", "no valid design" if not omega.size else "no ω range")
    top_w = float(w.max()) * 1.05 if w.size and w.max() > 0 else 1.0
    f = Frame((float(xs.min()), float(xs.max())), (0.0, zero_based_top(spec)), (0.0, top_w))
    body = _side_axis(f, "left", "farm power per bin (kW)", POWER_COLOR)
    body += _side_axis(f, "right", "W(ω) (m²)", WEIGHTS_COLOR)
    body += _bottom_axis(f, [(t, _label(t)) for t in ticks(*f.x_range)], "ω (rad/s)")
    order = np.argsort(w_omega)
    if order.size:
        area = [(f.x(w_omega[order[0]]), f.y0)] + [(f.x(a), f.y(b, "right")) for a, b in zip(w_omega[order], w[order])]
        area.append((f.x(w_omega[order[-1]]), f.y0))
        body.append(f'<polygon class="wv-weights" points="{_polyline(area)}" fill="{WEIGHTS_COLOR}" fill-opacity="0.3"/>')
    if not omega.size:  # the site's W(ω) alone
        body.append(_text((f.x0 + f.x1) / 2, (f.y0 + f.y1) / 2, "no valid design", size=12))
    order = np.argsort(omega)
    line = [(f.x(a), f.y(b)) for a, b in zip(omega[order], spec[order])]
    body.append(f'<polyline class="wv-spec" points="{_polyline(line)}" fill="none" stroke="{POWER_COLOR}" '
                f'stroke-width="2"/>')
    body += [f'<circle cx="{x:.2f}" cy="{y:.2f}" r="4" fill="{POWER_COLOR}" fill-opacity="0.01">'
             f"<title>ω = {a:.3f} rad/s: {b:.2f} kW</title></circle>"
             for (x, y), a, b in zip(line, omega[order], spec[order])]
    lx = f.x1 - 170
    body += [f'<line x1="{lx:.1f}" y1="{f.y1 + 10:.1f}" x2="{lx + 18:.1f}" y2="{f.y1 + 10:.1f}" stroke="{POWER_COLOR}" '
             'stroke-width="2"/>', _text(lx + 22, f.y1 + 14, "farm power", "start", 10, TEXT_COLOR),
             f'<rect x="{lx + 92:.1f}" y="{f.y1 + 4:.1f}" width="14" height="12" fill="{WEIGHTS_COLOR}" '
             'fill-opacity="0.3"/>', _text(lx + 110, f.y1 + 14, "W(ω)", "start", 10, TEXT_COLOR)]
    return _svg(SPECTRUM_TITLE, body, "wv-spectrum")


class LayoutPlots:
    """The two chart panes; :meth:`show` and :meth:`show_weights` redraw them.

    ``place(pane, svg)`` puts a new SVG into a pane: the Layout tab's goes through its ``TabDeferrer``,
    which holds an update back while the tab is hidden (a pane of a hidden dynamic tab must not re-render).
    """

    def __init__(self, data: dict[str, np.ndarray], weights: dict[str, np.ndarray],
                 place: Callable[[Any, str], None]) -> None:
        pane: Callable[[str], Any] = lambda css: html_pane(sizing_mode="stretch_width", height=PLOT_HEIGHT,
                                                          css_classes=[css])
        self.per_device, self.spectrum = pane("wv-per-device-pane"), pane("wv-spectrum-pane")
        self._data, self._weights, self._place = data, weights, place
        self.show(data)

    @property
    def panes(self) -> tuple[Any, ...]:
        """Per-device power and q, farm power and W over ω."""
        return self.per_device, self.spectrum

    def show(self, data: dict[str, np.ndarray]) -> None:
        """Per-device power (kW) and q (-) for WECs ``data["wec"]``, farm power per ω bin ``data["spec"]`` (kW)."""
        self._data = data
        self._place(self.per_device, per_device_svg(data))
        self._place(self.spectrum, spectrum_svg(data, self._weights))

    def show_weights(self, weights: dict[str, np.ndarray]) -> None:
        """The site's lifetime weights W(ω) (m²) at ``weights["omega"]`` (rad/s)."""
        self._weights = weights
        self._place(self.spectrum, spectrum_svg(self._data, weights))
