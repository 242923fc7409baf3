"""Validation tab: how far to trust the surrogate (error histogram and parity plot of `wecviz validate`).

Reads the newest JSON record in ``data/validation/`` (shipped with the models). A
record is used when it holds per-design p_v values by method, found as
``records``/``samples``/``designs`` (a list of dicts) or as parallel lists, with
keys naming the method (``sm-mbe``/``sm_mbe``, ``ms-mbe``/``ms_mbe``, ``ms``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import holoviews as hv
import numpy as np
import panel as pn

from wecviz.dashboard import backend
from wecviz.dashboard.style import html

_ALIASES = {"sm-mbe": ("sm_mbe", "sm-mbe", "smmbe"), "ms-mbe": ("ms_mbe", "ms-mbe", "msmbe"), "ms": ("ms",)}


def _method_of(key: str) -> str | None:
    k = key.lower().replace("p_v_", "").replace("_kw_per_m3", "").replace("p_v", "").strip("_-")
    for method, names in _ALIASES.items():
        if k in names:
            return method
    return None


def extract_pv(record: Any) -> dict[str, np.ndarray]:
    """Per-method p_v arrays (kW/m^3) from a validation record (see the module docstring)."""
    out: dict[str, list[float]] = {}
    rows = None
    if isinstance(record, dict):
        for name in ("records", "samples", "designs", "rows"):
            if isinstance(record.get(name), list) and record[name] and isinstance(record[name][0], dict):
                rows = record[name]
                break
        if rows is None:
            src = record.get("p_v", record)
            if isinstance(src, dict):
                for k, v in src.items():
                    m = _method_of(k)
                    if m and isinstance(v, list) and v and all(isinstance(t, (int, float)) for t in v):
                        out[m] = v
    elif isinstance(record, list) and record and isinstance(record[0], dict):
        rows = record
    if rows is not None:
        for row in rows:
            src = row.get("p_v", row) if isinstance(row.get("p_v"), dict) else row
            for k, v in src.items():
                m = _method_of(k)
                if m and isinstance(v, (int, float)):
                    out.setdefault(m, []).append(float(v))
    n = min((len(v) for v in out.values()), default=0)
    return {k: np.asarray(v[:n], float) for k, v in out.items() if n}


def find_record(directory: Path = backend.VALIDATION_DIR) -> tuple[Path | None, dict[str, np.ndarray]]:
    """The newest JSON file in ``directory`` with usable p_v data."""
    if not directory.is_dir():
        return None, {}
    for path in sorted(directory.glob("*.json"), key=lambda p: p.stat().st_mtime, reverse=True):
        try:
            pv = extract_pv(json.loads(path.read_text()))
        except (OSError, ValueError):
            continue
        if len(pv) >= 2:
            return path, pv
    return None, {}


def validation_view(directory: Path = backend.VALIDATION_DIR) -> pn.viewable.Viewable:
    """Error histograms and parity plots, or a clear 'not available yet'."""
    path, pv = find_record(directory)
    if path is None:
        return html(
            '<div class="wv-alert validation-missing">Validation data not available yet: no usable record in '
            f'<code>{directory.relative_to(backend.REPO_ROOT) if directory.is_relative_to(backend.REPO_ROOT) else directory}'
            '</code>. Run <code>wecviz validate --samples N --json</code> (shipped with the surrogate models) '
            'and reload.</div>', sizing_mode="stretch_width")
    pairs = [(a, b, label) for a, b, label in (("sm-mbe", "ms-mbe", "surrogate error"),
                                               ("ms-mbe", "ms", "MBE truncation error"),
                                               ("sm-mbe", "ms", "total error")) if a in pv and b in pv]
    plots, rows = [], []
    for a, b, label in pairs:
        ref, est = pv[b], pv[a]
        ok = np.abs(ref) > 0
        err = 100.0 * (est[ok] - ref[ok]) / ref[ok]
        abs_err = np.abs(err)
        rows.append(f"<tr><td>{a} vs {b}</td><td>{label}</td><td>{ok.sum()}</td>"
                    f"<td>{np.median(abs_err):.3f}</td><td>{np.percentile(abs_err, 95):.3f}</td>"
                    f"<td>{np.percentile(abs_err, 99):.3f}</td><td>{abs_err.max():.3f}</td></tr>")
        freq, edges = np.histogram(err, bins=40)
        plots.append(hv.Histogram((edges, freq), kdims=[f"relative error of p_v, {a} vs {b} (%)"], vdims=["designs (-)"]).opts(
            title=f"{label}: {a} vs {b} (%)", color="#1565c0", responsive=True, height=260))
        lim = (float(min(ref.min(), est.min())), float(max(ref.max(), est.max())))
        plots.append((hv.Scatter((ref, est), kdims=[f"p_v by {b} (kW/m³)"], vdims=[f"p_v by {a} (kW/m³)"]).opts(
            size=3, alpha=0.5, color="#00897b", tools=["hover"])
            * hv.Curve([lim, lim]).opts(color="grey", line_dash="dashed")).opts(
            title=f"Parity: {a} vs {b} (kW/m³)", responsive=True, height=260))
    table = ("<table class='wv-valtable'><tr><th>comparison</th><th>meaning</th><th>designs</th><th>median |e| (%)</th>"
             "<th>95th (%)</th><th>99th (%)</th><th>worst (%)</th></tr>" + "".join(rows) + "</table>")
    head = html(f'<div class="wv-section">Surrogate validation ({path.name})</div>{table}',
                        sizing_mode="stretch_width")
    return pn.Column(head, pn.GridBox(*[pn.pane.HoloViews(p, sizing_mode="stretch_width", height=270)
                                        for p in plots], ncols=2, sizing_mode="stretch_width"),
                     sizing_mode="stretch_width")
