"""Layout tab: draggable true-scale farm map, metric cards, per-device bars, spectra, wave field,
save / load of the design and the metrics.

Latency: a drop is answered in two steps. The metric cards and the status go out first (a
few hundred bytes, and the map's colours as a column patch: the map is a plain Bokeh figure
whose sources BokehJS already moved, see :mod:`wecviz.dashboard.layout_map`); the table and
the four plots follow on the next tick of the event loop, in a second message.
"""

from __future__ import annotations

import html as html_text
import io
from typing import Any

import numpy as np
import pandas as pd
import panel as pn
import param

from wecviz.dashboard import backend, export
from wecviz.dashboard.jobs import JobResult
from wecviz.dashboard.layout_map import LayoutMap
from wecviz.dashboard.layout_plots import LayoutPlots
from wecviz.dashboard.model import CARD_METRICS, FarmModel
from wecviz.dashboard.style import html
from wecviz.dashboard.tabs import TabDeferrer
from wecviz.dashboard.wavefield import WaveFieldView
from wecviz.schema import get_metric


def _fmt(v: float | None, key: str = "") -> str:
    """Display format of a card value: q-factor with 4 decimals, others with 4 significant digits."""
    if v is None or not np.isfinite(v):
        return "–"
    if key == "q":
        return f"{v:.4f}"
    if abs(v) >= 1e4:
        return f"{v:,.0f}"
    return f"{v:.4g}"


TAB = 0
"""Index of this tab in the page's Tabs."""
MAP_WIDTH = 400
UPLOAD_JOB = "design-upload"
LINEAR_HEAVE_LIMIT = 1.0
"""Significant relative heave over draft above which the float leaves the water or is submerged
(slamming, green water): linear theory is no longer trustworthy."""


def _pretty(text: str) -> str:
    """Schema text as HTML: p_v with a subscript, powers as superscripts."""
    return text.replace("p_v", "p<sub>v</sub>").replace("^3", "³").replace("^2", "²")


def _card_title(name: str) -> str:
    label = get_metric(name).label
    return _pretty(label if label.startswith("p_v") else label[:1].upper() + label[1:])


def method_label(method: str) -> str:
    """Short display name of an evaluation method ("SM-MBE", "MS", ...)."""
    return backend.METHODS.get(method, method).split(" (")[0]


def cards_html(model: FarmModel) -> str:
    """The metric cards (HTML) for the shown metrics, each labelled with the method that computed it,
    with the exact MS numbers when known. Titles and units come from :mod:`wecviz.schema`."""
    s = model.summary()
    if not s:
        return '<div class="wv-cards"><div class="wv-card">No valid design evaluated yet.</div></div>'
    method = method_label(model.metrics_method)
    exact = model.exact is not None and model.metrics_method != backend.EXACT_METHOD
    parts = ['<div class="wv-cards metrics">']
    for key, name in CARD_METRICS.items():
        value = s.get(key)
        fast = f'{method}: <span class="wv-fast">{_fmt(value, key)}</span>'
        spread = ""
        if key == "p_v" and s.get("p_v_std") is not None:
            spread = f" ± {_fmt(s['p_v_std'])} (committee spread)"
        headline = value
        if exact and s.get(f"{key}_exact") is not None:
            ev = s[f"{key}_exact"]
            diff = 100.0 * (value - ev) / ev if ev and np.isfinite(ev) and value is not None else float("nan")
            sub = f'<div class="wv-sub">{fast}{spread} · Δ {diff:+.2f}% vs exact</div>'
            value_html = f'{_fmt(ev, key)}<span class="wv-badge">exact MS</span>'
            headline = ev
        else:
            sub = f'<div class="wv-sub">{fast}{spread}</div>'
            value_html = _fmt(value, key)
        warn = ""
        if key == "heave" and headline is not None and headline > LINEAR_HEAVE_LIMIT:
            warn = (f'<div class="wv-warn">Above the linear-theory range: significant heave relative to the '
                    f'wave is {headline:.3g} × the draft (&gt; {LINEAR_HEAVE_LIMIT:g}: the float emerges or '
                    'submerges); treat the power as optimistic.</div>')
        unit = _pretty(get_metric(name).shown_unit) or "–"
        parts.append(f'<div class="wv-card{" wv-card-warn" if warn else ""}" data-key="{key}">'
                     f'<div class="wv-title">{_card_title(name)}</div>'
                     f'<div class="wv-value">{value_html}</div><div class="wv-unit">{unit}</div>{sub}{warn}</div>')
    parts.append("</div>")
    if model.evaluating:
        parts.append(f'<div class="wv-status wv-running">Computing with {method_label(model.method)}…; the cards '
                     f"show the {method} values of the last evaluated design.</div>")
    return "".join(parts)


def status_html(model: FarmModel) -> str:
    """The messages that apply (one alert each), the state of the evaluation and of the exact check."""
    bits = [f'<div class="wv-alert">{html_text.escape(line)}</div>' for line in model.message.splitlines() if line]
    st = model.exact_status
    if model.evaluating:
        ex = ""
    elif model.metrics_method == backend.EXACT_METHOD:
        ex = "metrics are exact (MS)"
    elif st == "running":
        ex = f"{model.exact_progress_text()} (a newer design cancels it)…"
    elif st.startswith(("done", "failed")):
        ex = f"exact MS check {st}"
    else:
        ex = "exact MS check off" if not model.auto_exact else ""
    if model.evaluating:
        bits.append(f'<div class="wv-status wv-running">Evaluating the entered design with '
                    f"{method_label(model.method)} in the background; the cards show the last evaluated "
                    "design…</div>")
    timing = (f"last valid design evaluated in {model.eval_ms:.0f} ms ({method_label(model.metrics_method)})"
              if model.metrics is not None else "no valid design evaluated yet")
    bits.append(f'<div class="wv-status">{model.n_wecs} WECs · R = {model.radius:.2f} m · '
                f'D = {model.draft:.3f} m · {timing}{" · " + ex if ex else ""}</div>')
    bits.append(trust_html(model))
    return "".join(bits)


def trust_html(model: FarmModel) -> str:
    """The fast-path verdict (:func:`wecviz.hydro.trust.fast_path_verdict`) of the shown metrics: trusted
    or not, with the estimated p_v error; '' before a valid design and once the metrics are exact."""
    verdict = model.trust()
    if verdict is None or model.metrics_method == backend.EXACT_METHOD:
        return ""
    state = "wv-trusted" if verdict.trusted else "wv-untrusted"
    s = model.design.smallest_spacing()
    spacing = f", smallest spacing {s:.1f} m" if np.isfinite(s) else ""
    return (f'<div class="wv-status wv-trust {state}" data-trusted="{str(verdict.trusted).lower()}">'
            f"Fast path ({model.n_wecs} WECs{spacing}): {html_text.escape(verdict.message)}</div>")


def next_tick(callback: Any) -> None:
    """Run ``callback`` after the current message has gone out (at once outside a server session)."""
    if pn.state.curdoc is not None and pn.state.curdoc.session_context is not None:
        pn.state.execute(callback, schedule=True)
    else:
        callback()


class LayoutTab(pn.viewable.Viewer):
    """The layout map, cards, table, plots and save/load for one session's FarmModel."""

    model = param.ClassSelector(class_=FarmModel, constant=True, doc="the session's state (FarmModel)")

    def __init__(self, model: FarmModel, defer: TabDeferrer | None = None) -> None:
        super().__init__(model=model)
        self.defer = defer or TabDeferrer()
        frame = model.positions_frame()
        self.layout_map = LayoutMap(list(model.x), list(model.y), list(frame["status"]), model.radius,
                                    model.beta_deg, on_drop=self._on_drop)
        self.map = pn.pane.Bokeh(self.layout_map.fig, css_classes=["wv-map"], sizing_mode=None)
        self.zoom = pn.widgets.Toggle(label="Zoom to farm", value=False, width=130, sizing_mode=None,
                                      css_classes=["wv-zoom"])
        self.zoom.param.watch(self._on_zoom, "value")
        self.cards = html(cards_html(model), sizing_mode="stretch_width", css_classes=["wv-cards-pane"])
        self.status = html(status_html(model), sizing_mode="stretch_width", css_classes=["wv-status-pane"])
        self.table = pn.widgets.Tabulator(
            self._table_frame(), show_index=False, height=230, sizing_mode="stretch_width",
            editors={"WEC": None}, formatters={}, layout="fit_data_stretch", css_classes=["wv-table"])
        self.table.on_edit(self._on_table_edit)
        # SVG charts (layout_plots): a drop redraws them as text, no Bokeh figure to build in the browser
        self.plots = LayoutPlots(self._plot_data(), self._weights_data(),
                                 place=lambda pane, svg: self.defer.set(pane, svg, TAB))
        self.per_device, self.spectrum = self.plots.panes
        self._weights_for = self._weights_key()
        self.verify = pn.widgets.Button(label="Verify with MS", color="primary", on_click=self._on_verify,
                                        description="Run the exact multiple-scattering solver for this design",
                                        width=160, sizing_mode=None)
        self.save_design = pn.widgets.FileDownload(
            callback=self._design_file, filename="design.json", label="Design (JSON)", width=150,
            sizing_mode=None, css_classes=["wv-save-design"])
        self.save_metrics = pn.widgets.FileDownload(
            callback=self._metrics_json, filename="metrics.json", label="Metrics (JSON)", width=150,
            sizing_mode=None, css_classes=["wv-save-metrics"])
        self.save_csv = pn.widgets.FileDownload(
            callback=self._metrics_csv, filename="metrics.csv", label="Metrics (CSV)", width=150,
            sizing_mode=None, css_classes=["wv-save-csv"])
        self.upload = pn.widgets.FileInput(accept=".json", multiple=False, css_classes=["wv-design-upload"],
                                           sizing_mode="stretch_width")
        self.upload.param.watch(self._on_upload, "value")
        self.upload_msg = html("", css_classes=["wv-upload-msg"])
        model.result_handlers[UPLOAD_JOB] = self._on_upload_result
        self.wavefield = WaveFieldView(model, self.defer, TAB)
        self._rest_pending = False
        model.param.watch(self._refresh, ["revision", "layout_reset", "exact", "exact_status", "message"])
        model.param.watch(self._refresh_status, ["exact_elapsed_s"])

    # ------------------------------------------------------------ data
    def _table_frame(self) -> pd.DataFrame:
        m = self.model
        return pd.DataFrame({"WEC": np.arange(len(m.x)), "x (m)": np.round(m.x, 2), "y (m)": np.round(m.y, 2),
                             "B (kN s/m)": np.round(np.asarray(m.damping_per_device()) / 1e3, 3),
                             "K (kN/m)": np.round(np.asarray(m.stiffness_per_device()) / 1e3, 3)})

    # ------------------------------------------------------------ events
    def _on_drop(self, xs: list[float], ys: list[float]) -> None:
        """Positions from the map (a drop; Backspace removes a point, which the model refuses)."""
        m = self.model
        if len(xs) == len(m.x) and np.allclose(xs, m.x) and np.allclose(ys, m.y):
            return
        m.set_positions(xs, ys)

    def _on_zoom(self, event: Any) -> None:
        self.layout_map.zoomed = bool(event.new)
        self.zoom.label = "Show whole area" if event.new else "Zoom to farm"
        m = self.model
        self.layout_map.set_view(list(m.x), list(m.y), m.radius)

    def _on_table_edit(self, event: Any) -> None:
        df = self.table.value
        m = self.model
        col = event.column
        if col in ("x (m)", "y (m)"):
            m.set_positions(df["x (m)"].astype(float).tolist(), df["y (m)"].astype(float).tolist())
        elif col in ("B (kN s/m)", "K (kN/m)"):
            b = (df["B (kN s/m)"].astype(float) * 1e3).tolist()
            k = (df["K (kN/m)"].astype(float) * 1e3).tolist()
            if m.control == "farm" and len(set(b)) == 1 and len(set(k)) == 1:
                try:
                    m.param.update(pto_damping=b[0], pto_stiffness=k[0])
                except ValueError as exc:  # outside the farm-level sliders' range
                    m.refuse(str(exc))
            else:
                m.param.update(control="device", device_damping=b, device_stiffness=k)

    def _on_verify(self, _: Any = None) -> None:
        self.model.verify_exact()

    def _refresh(self, *events: Any) -> None:
        """Cards and status now; the map's changed columns now (small); the table on the next tick, the
        charts on the one after (the browser shows the table before it re-renders the charts' SVG)."""
        names = {e.name for e in events}
        m = self.model
        with pn.io.hold():
            self.defer.set(self.cards, cards_html(m), TAB)
            self.defer.set(self.status, status_html(m), TAB)
            if names & {"revision", "layout_reset"}:
                frame = m.positions_frame()
                self.layout_map.update(list(m.x), list(m.y), list(frame["status"]), m.radius, m.beta_deg)
                self._schedule_rest()

    def _refresh_status(self, *_: Any) -> None:
        """The status alone (the running exact check's seconds, once a second)."""
        self.defer.set(self.status, status_html(self.model), TAB)

    def _schedule_rest(self) -> None:
        """Run :meth:`_refresh_rest` after this message has gone out (at once outside a server session)."""
        if self._rest_pending:
            return
        self._rest_pending = True
        next_tick(self._refresh_rest)

    def _refresh_rest(self) -> None:
        self._rest_pending = False
        self.table.value = self._table_frame()
        next_tick(self._refresh_charts)

    def _refresh_charts(self) -> None:
        with pn.io.hold():
            if self.model.metrics is not None:
                self.plots.show(self._plot_data())
            key = self._weights_key()
            if key != self._weights_for:
                self._weights_for = key
                self.plots.show_weights(self._weights_data())

    # ------------------------------------------------------------ save / load
    def _design_file(self) -> io.StringIO:
        d = self.model.design
        return io.StringIO(export.design_json(d) if d is not None else "")

    def _metrics_json(self) -> io.StringIO:
        m = self.model.metrics
        return io.StringIO(export.metrics_json(m) if m is not None else "")

    def _metrics_csv(self) -> io.StringIO:
        m = self.model.metrics
        return io.StringIO(export.metrics_csv(m) if m is not None else "")

    def _on_upload(self, event: Any) -> None:
        """Parse an uploaded design in the session's worker (not on the event loop)."""
        if not event.new:
            return
        name = self.upload.filename or "design.json"
        self.upload_msg.object = f'<div class="wv-status wv-running">Reading {html_text.escape(name)}…</div>'
        self.model.jobs.submit(UPLOAD_JOB, export.parse_design_upload, bytes(event.new), name, heavy=False)

    def _on_upload_result(self, res: JobResult) -> None:
        if res.error:
            self.upload_msg.object = f'<div class="wv-alert">Not loaded: {html_text.escape(res.error)}</div>'
            return
        self.model.apply_design(res.value)
        self.upload_msg.object = (f'<div class="wv-ok">Loaded {html_text.escape(self.upload.filename or "")}: '
                                  f"{len(res.value.x)} WECs, R = {res.value.radius:g} m.</div>")

    # ------------------------------------------------------------ plots
    def _weights_key(self) -> tuple[str, str]:
        return self.model.site, self.model.scenario

    def _weights_data(self) -> dict[str, np.ndarray]:
        m = self.model.metrics
        omega = np.asarray(m.omega, float) if m is not None else np.zeros(0)
        try:
            weights = np.asarray(self.model.site_climate().lifetime_weights(omega), float)
        except Exception:  # the site failed to load: the message is in the Sites tab
            weights = np.full_like(omega, np.nan)
        return {"omega": omega, "weights": weights}

    def _plot_data(self) -> dict[str, np.ndarray]:
        m = self.model.metrics
        if m is None:
            z = np.zeros(0)
            return {"wec": np.zeros(0, str), "p": z, "q": z, "omega": z, "spec": z}
        p = np.asarray(m.device_power_w, float) / 1e3
        return {"wec": np.array([str(i) for i in range(len(p))]), "p": p,
                "q": np.asarray(m.device_q_factor, float), "omega": np.asarray(m.omega, float),
                "spec": np.asarray(m.power_spectrum_w, float).sum(axis=1) / 1e3}

    def __panel__(self) -> pn.viewable.Viewable:
        """The tab's layout."""
        help_md = html(
            '<div class="wv-help">Drag a WEC and drop it to update. WEC 0 stays at the origin. Red: the device '
            "breaks a constraint (dotted keep-out circles of diameter 2R + 10 m must not overlap; stay inside "
            f"the dashed area). 1 to {backend.MAX_WECS} WECs.</div>", width=MAP_WIDTH, sizing_mode=None)
        left = pn.Column(self.map, self.zoom, help_md, width=MAP_WIDTH + 10, sizing_mode=None)
        files = pn.Column(
            html('<div class="wv-section">Save and load</div>'),
            pn.Row(self.save_design, self.save_metrics, self.save_csv, sizing_mode="stretch_width"),
            html(f'<div class="wv-help">Load a design JSON (as <code>wecviz evaluate</code> reads; at most '
                 f"{export.MAX_DESIGN_BYTES // 1000} kB). The page's address carries the site, scenario, "
                 "method and design: copy it to share this farm.</div>"),
            self.upload, self.upload_msg, sizing_mode="stretch_width")
        right = pn.Column(self.cards, self.status, self.verify,
                          html('<div class="wv-section">Positions and PTO (editable)</div>'),
                          self.table, files, sizing_mode="stretch_width")
        return pn.Column(
            pn.Row(left, right, sizing_mode="stretch_width"),
            html('<div class="wv-section">Wave field (one regular wave, exact MS)</div>'),
            self.wavefield,
            pn.Row(self.per_device, self.spectrum, sizing_mode="stretch_width"),
            sizing_mode="stretch_width")
