"""Validation tab: how far to trust the surrogate, from the shipped validation study (`wecviz validate`).

The table is the shipped summary (``data/validation/summary.json``, read through
:mod:`wecviz.resources` via ``backend.VALIDATION_DIR``): per comparison the number of designs and
the median, 95th, 99th percentile and worst relative p_v error, the numbers the README and
``docs/validation.md`` quote. The histograms and parity plots (with the y = x line) use the
per-design p_v of the same study (``designs.csv``: every design by sm-mbe and ms-mbe, a subset by ms).
"""

from __future__ import annotations

import functools
import json
from html import escape
from pathlib import Path

import holoviews as hv
import numpy as np
import pandas as pd
import panel as pn

from wecviz.dashboard import backend
from wecviz.dashboard.style import html

SUMMARY_FILE = "summary.json"
DESIGNS_FILE = "designs.csv"
COMPARISONS = (("sm-mbe", "ms-mbe", "surrogate error"), ("ms-mbe", "ms", "MBE truncation error"),
               ("sm-mbe", "ms", "total error"))
"""(estimate, reference, meaning) of each comparison, keyed ``"<estimate>_vs_<reference>"`` in the summary."""


def p_v_column(method: str) -> str:
    """Column of ``designs.csv`` holding p_v (kW/m^3) by ``method``."""
    return "p_v_" + method.replace("-", "_")


def load_study(directory: Path = backend.VALIDATION_DIR) -> tuple[dict | None, pd.DataFrame | None]:
    """The shipped summary and per-design table, or ``(None, None)`` when either is missing or unreadable."""
    try:
        summary = json.loads((directory / SUMMARY_FILE).read_text())
        designs = pd.read_csv(directory / DESIGNS_FILE)
    except (OSError, ValueError):
        return None, None
    if not isinstance(summary.get("errors"), dict):
        return None, None
    return summary, designs


def relative_error_pct(designs: pd.DataFrame, est: str, ref: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(reference p_v, estimated p_v, 100 (est - ref) / ref) over the designs that both methods evaluated."""
    a, b = designs[p_v_column(est)].to_numpy(float), designs[p_v_column(ref)].to_numpy(float)
    ok = np.isfinite(a) & np.isfinite(b) & (b != 0)
    return b[ok], a[ok], 100.0 * (a[ok] - b[ok]) / b[ok]


def parity_plot(ref: np.ndarray, est: np.ndarray, a: str, b: str) -> hv.Overlay:
    """Estimated against reference p_v (kW/m^3) with the y = x line."""
    lo, hi = float(min(ref.min(), est.min())), float(max(ref.max(), est.max()))
    points = hv.Scatter((ref, est), kdims=[f"p_v by {b} (kW/m³)"], vdims=[f"p_v by {a} (kW/m³)"]).opts(
        size=3, alpha=0.5, color="#00897b", tools=["hover"])
    identity = hv.Curve([(lo, lo), (hi, hi)], kdims=[f"p_v by {b} (kW/m³)"], vdims=[f"p_v by {a} (kW/m³)"],
                        label="y = x").opts(color="grey", line_dash="dashed")
    return (points * identity).opts(title=f"Parity: {a} vs {b} (kW/m³)", responsive=True, height=260,
                                    legend_position="top_left")


def summary_table(summary: dict) -> str:
    """HTML table of the summary's error percentiles (%)."""
    rows = []
    for a, b, meaning in COMPARISONS:
        e = summary["errors"].get(f"{a}_vs_{b}")
        if not e:
            continue
        rows.append(f"<tr><td>{a} vs {b}</td><td>{meaning}</td><td>{e['n']}</td>"
                    + "".join(f"<td>{100 * e[k]:.3g}</td>" for k in ("median", "p95", "p99", "max")) + "</tr>")
    return ("<table class='wv-valtable'><tr><th>comparison</th><th>meaning</th><th>designs</th>"
            "<th>median |e| (%)</th><th>95th (%)</th><th>99th (%)</th><th>worst (%)</th></tr>"
            + "".join(rows) + "</table>")


def study_stamp(directory: Path) -> tuple[int, int] | None:
    """Modification times (ns) of the study's two files, or None when either is missing."""
    try:
        return (directory / SUMMARY_FILE).stat().st_mtime_ns, (directory / DESIGNS_FILE).stat().st_mtime_ns
    except OSError:
        return None


@functools.lru_cache(maxsize=4)
def study_figures(directory: Path, stamp: tuple[int, int] | None) -> tuple[str, tuple[hv.Element, ...]] | None:
    """The tab's heading HTML (with the error table) and its histograms and parity plots, or None without a
    study; built once per process for each version (``stamp``, :func:`study_stamp`) of the files, as every
    session shows the same (HoloViews elements are data, which a pane renders without changing)."""
    summary, designs = load_study(directory)
    if summary is None:
        return None
    plots = []
    for a, b, meaning in COMPARISONS:
        if p_v_column(a) not in designs or p_v_column(b) not in designs:
            continue
        ref, est, err = relative_error_pct(designs, a, b)
        if not err.size:
            continue
        freq, edges = np.histogram(err, bins=40)
        plots.append(hv.Histogram((edges, freq), kdims=[f"relative error of p_v, {a} vs {b} (%)"],
                                  vdims=["designs (-)"]).opts(
            title=f"{meaning}: {a} vs {b} (%), {err.size} designs", color="#1565c0", responsive=True, height=260))
        plots.append(parity_plot(ref, est, a, b))
    site, when = escape(str(summary.get("site", "?"))), escape(str(summary.get("date", "?")))
    head = (f'<div class="wv-section">Surrogate validation: relative p<sub>v</sub> error on random designs '
            f"(site {site}, {when})</div>{summary_table(summary)}")
    return head, tuple(plots)


def validation_view(directory: Path = backend.VALIDATION_DIR) -> pn.viewable.Viewable:
    """The shipped study's error table, histograms and parity plots, or a clear 'not available yet'."""
    figures = study_figures(directory, study_stamp(directory))
    if figures is None:
        return html(
            '<div class="wv-alert validation-missing">Validation data not available yet: no '
            f'<code>{SUMMARY_FILE}</code> and <code>{DESIGNS_FILE}</code> in <code>{directory.name}/</code>. Run '
            '<code>wecviz validate --samples N</code> (shipped with the surrogate models) and reload.</div>',
            sizing_mode="stretch_width")
    head, plots = figures
    return pn.Column(html(head, sizing_mode="stretch_width"),
                     pn.GridBox(*[pn.pane.HoloViews(p, sizing_mode="stretch_width", height=270) for p in plots],
                                ncols=2, sizing_mode="stretch_width"),
                     sizing_mode="stretch_width")
