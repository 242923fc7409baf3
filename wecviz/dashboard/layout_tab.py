"""Layout tab: draggable true-scale farm map, metric cards, per-device bars, spectra, wave field."""

from __future__ import annotations

from typing import Any

import holoviews as hv
import numpy as np
import pandas as pd
import panel as pn
import param

from wecviz.dashboard import backend
from wecviz.dashboard.model import FarmModel
from wecviz.dashboard.plots import STATUS_COLORS, layout_decor, map_extent
from wecviz.dashboard.style import html
from wecviz.dashboard.tabs import TabDeferrer
from wecviz.dashboard.wavefield import WaveFieldView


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
MAP_WIDTH, MAP_HEIGHT = 380, 560
PLOT_HEIGHT = 240

CARD_SPECS = (
    # key, title, unit
    ("p_v", "Power per volume p<sub>v</sub>", "kW/m³"),
    ("power_kw", "Farm mean power", "kW"),
    ("aep", "Annual energy (AEP)", "MWh/yr"),
    ("q", "q-factor", "–"),
    ("heave", "Max heave / draft", "H<sub>s</sub>-amplitude / D"),
)


_COMMON = dict(responsive=True, height=PLOT_HEIGHT, tools=["hover"], fontsize={"title": "10pt"}, framewise=True)


def _power_bars(data: dict) -> hv.Bars:
    return hv.Bars((data["wec"], data["p"]), "WEC", "mean power (kW)").opts(
        title="Per-device mean power (kW)", color="#1565c0", **_COMMON)


def _q_bars(data: dict) -> hv.Bars:
    q = data["q"]
    lo, hi = (min(0.0, float(q.min()) - 0.05), max(1.1, float(q.max()) + 0.05)) if q.size else (0.0, 1.1)
    return hv.Bars((data["wec"], q), "WEC", "q-factor (-)").opts(
        title="Per-device q-factor (-)", color="#00897b", ylim=(lo, hi), **_COMMON)


def _spectrum(data: dict) -> hv.Curve:
    return hv.Curve((data["omega"], data["spec"]), "ω (rad/s)", "farm power per bin (kW)").opts(
        color="#1565c0", line_width=2, title="Farm power vs frequency (kW per ω bin)", **_COMMON)


def _weights(data: dict) -> hv.Area:
    return hv.Area((data["omega"], data["weights"]), "ω (rad/s)", "W(ω) (m²)").opts(
        color="#ef6c00", alpha=0.35, line_color="#ef6c00", title="Site lifetime weights W(ω) (m²)", **_COMMON)


def cards_html(model: FarmModel) -> str:
    """The metric cards (HTML) for the shown metrics, with the exact MS numbers when known."""
    s = model.summary()
    if not s:
        return '<div class="wv-cards"><div class="wv-card">No valid design evaluated yet.</div></div>'
    method = backend.METHODS.get(model.method, model.method).split(" (")[0]
    exact = model.exact is not None and model.method != backend.EXACT_METHOD
    parts = ['<div class="wv-cards metrics">']
    for key, title, unit in CARD_SPECS:
        value = s.get(key)
        fast = f'{method}: <span class="wv-fast">{_fmt(value, key)}</span>'
        spread = ""
        if key == "p_v" and s.get("p_v_std") is not None:
            spread = f" ± {_fmt(s['p_v_std'])} (committee spread)"
        if exact and f"{key}_exact" in s:
            ev = s[f"{key}_exact"]
            diff = 100.0 * (value - ev) / ev if ev not in (0, None) and np.isfinite(ev) else float("nan")
            sub = f'<div class="wv-sub">{fast}{spread} · Δ {diff:+.2f}% vs exact</div>'
            value_html = f'{_fmt(ev, key)}<span class="wv-badge">exact MS</span>'
        else:
            sub = f'<div class="wv-sub">{fast}{spread}</div>'
            value_html = _fmt(value, key)
        parts.append(f'<div class="wv-card" data-key="{key}"><div class="wv-title">{title}</div>'
                     f'<div class="wv-value">{value_html}</div><div class="wv-unit">{unit}</div>{sub}</div>')
    parts.append("</div>")
    return "".join(parts)


def status_html(model: FarmModel) -> str:
    """One-line status: message (violations, errors), timing and the exact check state."""
    bits = []
    if model.message:
        bits.append(f'<div class="wv-alert">{model.message}</div>')
    st = model.exact_status
    if model.method == backend.EXACT_METHOD:
        ex = "metrics are exact (MS)"
    elif st == "running":
        ex = "exact MS check running in the background…"
    elif st.startswith("done") or st.startswith("failed"):
        ex = f"exact MS check {st}"
    else:
        ex = "exact MS check off" if not model.auto_exact else ""
    if model.evaluating:
        label = backend.METHODS.get(model.method, model.method).split(" (")[0]
        bits.append(f'<div class="wv-status wv-running">Evaluating the entered design with {label} in the '
                    "background; the cards show the last evaluated design…</div>")
    bits.append(f'<div class="wv-status">{model.n_wecs} WECs · R = {model.radius:.2f} m · '
                f'D = {model.draft:.3f} m · evaluation {model.eval_ms:.0f} ms'
                f'{" · " + ex if ex else ""}</div>')
    return "".join(bits)


class LayoutTab(pn.viewable.Viewer):
    """The layout map with PointDraw, cards, table and plots for one session's FarmModel."""

    model = param.ClassSelector(class_=FarmModel, constant=True, doc="the session's state (FarmModel)")

    def __init__(self, model: FarmModel, defer: TabDeferrer | None = None) -> None:
        super().__init__(model=model)
        self.defer = defer or TabDeferrer()
        self.pipe = hv.streams.Pipe(data=self._frame())
        self.points = hv.DynamicMap(self._points, streams=[self.pipe])
        self.draw = hv.streams.PointDraw(source=self.points, data=self._frame_lists(), add=False,
                                         tooltip="Drag a WEC; WEC 0 is fixed at the origin")
        self.draw.param.watch(self._on_draw, "data")
        self.decor_pipe = hv.streams.Pipe(data=self._decor_args())
        decor = hv.DynamicMap(lambda data: layout_decor(**data), streams=[self.decor_pipe])
        self.decor = decor
        self._map_n = model.n_wecs
        self.map = pn.pane.HoloViews(self._map_object(), width=MAP_WIDTH, height=MAP_HEIGHT,
                                     sizing_mode="fixed", css_classes=["wv-map"])
        self.cards = html(cards_html(model), sizing_mode="stretch_width", css_classes=["wv-cards-pane"])
        self.status = html(status_html(model), sizing_mode="stretch_width", css_classes=["wv-status-pane"])
        self.table = pn.widgets.Tabulator(
            self._table_frame(), show_index=False, height=230, sizing_mode="stretch_width",
            editors={"WEC": None}, formatters={}, layout="fit_columns", css_classes=["wv-table"])
        self.table.on_edit(self._on_table_edit)
        # plots fed through one Pipe: a drag updates their data sources, not whole figures
        self.plot_pipe = hv.streams.Pipe(data=self._plot_data())
        self.power_bars = pn.pane.HoloViews(hv.DynamicMap(_power_bars, streams=[self.plot_pipe]),
                                            sizing_mode="stretch_width", height=PLOT_HEIGHT)
        self.q_bars = pn.pane.HoloViews(hv.DynamicMap(_q_bars, streams=[self.plot_pipe]),
                                        sizing_mode="stretch_width", height=PLOT_HEIGHT)
        self.spectrum = pn.pane.HoloViews(hv.DynamicMap(_spectrum, streams=[self.plot_pipe]),
                                          sizing_mode="stretch_width", height=PLOT_HEIGHT)
        self.weights = pn.pane.HoloViews(hv.DynamicMap(_weights, streams=[self.plot_pipe]),
                                         sizing_mode="stretch_width", height=PLOT_HEIGHT)
        self.verify = pn.widgets.Button(label="Verify with MS", color="primary", on_click=self._on_verify,
                                        description="Run the exact multiple-scattering solver for this design",
                                        width=160, sizing_mode="fixed")
        self.wavefield = WaveFieldView(model, self.defer, TAB)
        model.param.watch(self._refresh, ["revision", "layout_reset", "exact", "exact_status"])

    # ------------------------------------------------------------ data
    def _frame(self) -> pd.DataFrame:
        return pd.DataFrame(self.model.positions_frame())

    def _frame_lists(self) -> dict[str, list]:
        return {k: list(v) for k, v in self.model.positions_frame().items()}

    def _decor_args(self) -> dict[str, Any]:
        m = self.model
        return dict(x=list(m.x), y=list(m.y), radius=m.radius, status=list(m.positions_frame()["status"]),
                    beta_deg=m.beta_deg, n=m.n_wecs)

    @staticmethod
    def _points(data: pd.DataFrame) -> hv.Points:
        color = hv.dim("status").categorize(STATUS_COLORS, default="#1565c0")
        return hv.Points(data, ["x", "y"], ["wec", "status"]).opts(
            color=color, size=13, line_color="white", line_width=1.5, tools=["hover"],
            hover_tooltips=[("WEC", "@wec"), ("x (m)", "@x{0.0}"), ("y (m)", "@y{0.0}"), ("status", "@status")])

    def _table_frame(self) -> pd.DataFrame:
        m = self.model
        return pd.DataFrame({"WEC": np.arange(len(m.x)), "x (m)": np.round(m.x, 2), "y (m)": np.round(m.y, 2),
                             "B (kN s/m)": np.round(np.asarray(m.damping_per_device()) / 1e3, 3),
                             "K (kN/m)": np.round(np.asarray(m.stiffness_per_device()) / 1e3, 3)})

    # ------------------------------------------------------------ events
    def _on_draw(self, event: Any) -> None:
        data = event.new or {}
        xs, ys = list(data.get("x", [])), list(data.get("y", []))
        m = self.model
        if len(xs) == len(m.x) and np.allclose(xs, m.x) and np.allclose(ys, m.y):
            return
        m.set_positions(xs, ys)

    def _on_table_edit(self, event: Any) -> None:
        df = self.table.value
        m = self.model
        col = event.column
        if col in ("x (m)", "y (m)"):
            m.set_positions(df["x (m)"].astype(float).tolist(), df["y (m)"].astype(float).tolist())
        elif col in ("B (kN s/m)", "K (kN/m)"):
            b = (df["B (kN s/m)"].astype(float) * 1e3).tolist()
            k = (df["K (kN/m)"].astype(float) * 1e3).tolist()
            if m.control == "farm" and (len(set(b)) > 1 or len(set(k)) > 1):
                m.param.update(control="device", device_damping=b, device_stiffness=k)
            elif m.control == "farm":
                m.param.update(pto_damping=b[0], pto_stiffness=k[0])
            else:
                m.param.update(device_damping=b, device_stiffness=k)

    def _on_verify(self, _: Any = None) -> None:
        self.model.verify_exact()

    def _refresh(self, *events: Any) -> None:
        names = {e.name for e in events}
        m = self.model
        with pn.io.hold():
            if names & {"revision", "layout_reset"}:
                self.pipe.send(self._frame())
                self.decor_pipe.send(self._decor_args())
                if m.n_wecs != self._map_n:
                    self._map_n = m.n_wecs
                    self.defer.set(self.map, self._map_object(), TAB)
                self.table.value = self._table_frame()
                self._update_plots()
            self.defer.set(self.cards, cards_html(m), TAB)
            self.defer.set(self.status, status_html(m), TAB)

    # ------------------------------------------------------------ plots
    def _map_object(self) -> hv.Overlay:
        (x0, x1), (y0, y1) = map_extent(self.model.n_wecs)
        fh = MAP_HEIGHT - 90
        fw = int(fh * (x1 - x0) / (y1 - y0))
        return (self.decor * self.points).opts(
            hv.opts.Overlay(xlim=(x0, x1), ylim=(y0, y1), frame_width=fw, frame_height=fh,
                            xlabel="x (m)", ylabel="y (m)", title="Farm layout (true scale, m)",
                            show_legend=False, active_tools=["point_draw"], toolbar="below"))

    def _plot_data(self) -> dict[str, np.ndarray]:
        m = self.model.metrics
        if m is None:
            z = np.zeros(0)
            return {"wec": np.zeros(0, str), "p": z, "q": z, "omega": z, "spec": z, "weights": z}
        omega = np.asarray(m.omega, float)
        try:
            weights = np.asarray(self.model.site_climate().lifetime_weights(omega), float)
        except Exception:  # the site failed to load: the message is in the Sites tab
            weights = np.full_like(omega, np.nan)
        p = np.asarray(m.device_power_w, float) / 1e3
        return {"wec": np.array([str(i) for i in range(len(p))]), "p": p,
                "q": np.asarray(m.device_q_factor, float), "omega": omega,
                "spec": np.asarray(m.power_spectrum_w, float).sum(axis=1) / 1e3, "weights": weights}

    def _update_plots(self) -> None:
        if self.model.metrics is not None:
            self.plot_pipe.send(self._plot_data())

    def __panel__(self) -> pn.viewable.Viewable:
        """The tab's layout."""
        help_md = html(
            '<div class="wv-help">Drag a WEC and drop it to update. WEC 0 stays at the origin. Red: the device '
            "breaks a constraint (dotted keep-out circles of diameter 2R + 10 m must not overlap; stay inside "
            f"the dashed area). 1 to {backend.MAX_WECS} WECs.</div>", width=MAP_WIDTH, sizing_mode="fixed")
        left = pn.Column(self.map, help_md, width=MAP_WIDTH + 10, sizing_mode="fixed")
        right = pn.Column(self.cards, self.status, self.verify,
                          html('<div class="wv-section">Positions and PTO (editable)</div>'),
                          self.table, sizing_mode="stretch_width")
        return pn.Column(
            pn.Row(left, right, sizing_mode="stretch_width"),
            html('<div class="wv-section">Wave field (one regular wave, exact MS)</div>'),
            self.wavefield,
            pn.Row(self.power_bars, self.q_bars, sizing_mode="stretch_width"),
            pn.Row(self.spectrum, self.weights, sizing_mode="stretch_width"),
            sizing_mode="stretch_width")
