"""Optimise tab: GA settings, Start/Stop, live convergence, best layout, gradient refinement, apply to layout.

"Refine" polishes the GA's best design with :func:`wecviz.optimize.pipeline.polish`, the optimise
pipeline's step that ``wecviz optimize --refine`` runs too (SLSQP on autograd gradients through
sm-mbe), in the session's worker; the result is never worse nor less feasible than
the GA's. "Apply" and "Apply + MS check" then use the refined design.
"""

from __future__ import annotations

import math
from html import escape
from typing import Any

import holoviews as hv
import numpy as np
import pandas as pd
import panel as pn
import param

from wecviz.dashboard import backend
from wecviz.dashboard.ga import MOTION_LIMITS, STUDY_LABELS, GASession
from wecviz.dashboard.jobs import JobResult
from wecviz.dashboard.model import FarmModel
from wecviz.dashboard.plots import layout_thumbnail
from wecviz.dashboard.style import html
from wecviz.dashboard.tabs import TabDeferrer
from wecviz.optimize.pipeline import polish
from wecviz.optimize.problems import make_problem

TAB = 2
"""Index of this tab in the page's Tabs."""
REFINE_KEY = "refine"
REFINE_MAXITER = 50
"""SLSQP iterations of a refinement (about 4 s for Study I, 5 WECs, sm-mbe, on the idle 2-core machine)."""
RUN_SETTINGS = ("study", "site", "scenario", "method", *MOTION_LIMITS)
"""GASession settings that define the problem a run solved (recorded when the run starts)."""
NUMBER_SETTINGS = {
    "pop_size": ("Population", pn.widgets.IntInput, None),
    "n_gen": ("Generations", pn.widgets.IntInput, None),
    "seed": ("Seed", pn.widgets.IntInput, None),
    "heave_limit": ("Heave limit (-)", pn.widgets.FloatInput,
                    "Largest significant heave amplitude over the draft D allowed for any device"),
    "relative_heave_limit": ("Relative-heave limit (-)", pn.widgets.FloatInput,
                             "Largest significant heave relative to the incident wave, over the draft D, allowed for "
                             "any device"),
    "stroke_limit_m": ("Stroke limit (m)", pn.widgets.FloatInput,
                       "Largest significant PTO stroke allowed for any device (m)")}
"""GASession numbers typed in the tab: label, widget and tooltip (bounds, and "blank = off" for a limit that
may be left out, from the GASession parameter). Labels stay short enough for the settings column."""
BEST_TITLE = "Best layout so far (true scale, m)"
BEST_FRAME_PX = 300
"""Frame size (px, square) of the best-layout map."""


def setting_error(ga: GASession, name: str, value: Any) -> str | None:
    """Why ``value`` cannot become ``ga.<name>`` (bounds named), or None when it can."""
    p = ga.param[name]
    label = NUMBER_SETTINGS[name][0]
    lo, hi = p.bounds
    allowed = f"{lo:g}–{hi:g}" + (" or blank (off)" if p.allow_None else "")
    if value is None:
        return None if p.allow_None else f"{label}: enter a number ({allowed})"
    v = float(value)
    if not math.isfinite(v) or not lo <= v <= hi:
        current = getattr(ga, name)
        return f"{label} must be {allowed}, got {value:g}; kept {'off' if current is None else current}"
    return None


def same_design(a: Any, b: Any) -> bool:
    """Whether two FarmDesigns agree to rounding (the layout recomputes D = R / AR)."""
    fields = ("radius", "draft", "x", "y", "pto_damping", "pto_stiffness", "beta", "depth")
    return len(a.x) == len(b.x) and all(
        np.allclose(np.asarray(getattr(a, f), float), np.asarray(getattr(b, f), float), rtol=1e-9, atol=1e-9)
        for f in fields)


def history_frame(ga: GASession) -> pd.DataFrame:
    """generation, best and mean p_v (kW/m^3) and feasible fraction (%) of the streamed history."""
    h = ga.history
    return pd.DataFrame({
        "generation": [e.generation for e in h], "best": [e.best_p_v for e in h],
        "mean": [e.mean_p_v for e in h], "feasible": [100 * e.feasible_fraction for e in h]})


def convergence(data: pd.DataFrame) -> hv.Overlay:
    """Best and mean p_v per generation."""
    if data.empty:
        data = pd.DataFrame({"generation": [0], "best": [np.nan], "mean": [np.nan]})
    kw = dict(responsive=True, height=320, tools=["hover"], framewise=True)
    best = hv.Curve(data, "generation", ("best", "p_v (kW/m³)"), label="best").opts(
        color="#1565c0", line_width=2.5, **kw)
    mean = hv.Curve(data, "generation", ("mean", "p_v (kW/m³)"), label="population mean (feasible)").opts(
        color="#ef6c00", line_dash="dashed", **kw)
    pts = hv.Scatter(data, "generation", ("best", "p_v (kW/m³)")).opts(color="#1565c0", size=5, framewise=True)
    return (best * mean * pts).opts(
        title="GA convergence: p_v (kW/m³) per generation", xlabel="generation (-)", ylabel="p_v (kW/m³)",
        legend_position="bottom_right", framewise=True)


class OptimiseTab(pn.viewable.Viewer):
    """Views of one session's GASession, with 'apply to layout' into its FarmModel."""

    ga = param.ClassSelector(class_=GASession, constant=True, doc="the session's GA run")
    model = param.ClassSelector(class_=FarmModel, constant=True, doc="the session's state (FarmModel)")

    def __init__(self, ga: GASession, model: FarmModel, defer: TabDeferrer | None = None) -> None:
        super().__init__(ga=ga, model=model)
        self.defer = defer or TabDeferrer()
        self.selects = pn.Param(
            ga, parameters=["study", "site", "scenario", "method"], show_name=False, sizing_mode="stretch_width",
            widgets={
                "study": {"type": pn.widgets.Select, "label": "Study", "options": {v: k for k, v in STUDY_LABELS.items()}},
                "site": {"type": pn.widgets.Select, "label": "Site"},
                "scenario": {"type": pn.widgets.Select, "label": "Scenario",
                             "options": {v: k for k, v in backend.SCENARIOS.items()}},
                "method": {"type": pn.widgets.Select, "label": "Hydrodynamics",
                           "options": {backend.METHODS[k]: k for k in backend.available_methods()}},
            })
        self.numbers: dict[str, pn.widgets.Widget] = {}
        for name, (label, widget, tip) in NUMBER_SETTINGS.items():
            lo, hi = ga.param[name].bounds
            blank = "; leave blank for none" if ga.param[name].allow_None else ""
            extra = {"description": f"{tip} ({lo:g}–{hi:g}){blank}"} if tip else {}
            self.numbers[name] = w = widget(label=f"{label}, {lo:g}–{hi:g}", value=getattr(ga, name),
                                            sizing_mode="stretch_width", **extra)
            w.param.watch(lambda e, name=name: self._on_number(name, e.new), "value")
        self.settings_msg = html("", css_classes=["wv-settings-msg"], sizing_mode="stretch_width")
        self.uses = html(self._uses_html(), css_classes=["wv-ga-uses"], sizing_mode="stretch_width")
        self.settings = pn.Column(self.selects, *self.numbers.values(), sizing_mode="stretch_width",
                                  css_classes=["wv-ga-settings"])
        self.run_settings = {k: getattr(ga, k) for k in RUN_SETTINGS}
        self.refined: Any = None  # RefineResult of the current best design, if refined
        self.refining = False
        self.refine_error = ""
        self._refining_from: Any = None  # the GA best design being refined
        self._checking: Any = None  # the design applied with "Apply + MS check"
        self.start = pn.widgets.Button(label="Start", color="primary", on_click=self._on_start, css_classes=["wv-start"])
        self.stop = pn.widgets.Button(label="Stop", color="danger", on_click=ga.stop, css_classes=["wv-stop"])
        self.refine = pn.widgets.Button(label="Refine (gradient)", on_click=self._on_refine, css_classes=["wv-refine"],
                                        description="SLSQP polish of the best design on sm-mbe autograd gradients")
        self.apply = pn.widgets.Button(label="Apply best to layout", on_click=self._on_apply, css_classes=["wv-apply"])
        self.check = pn.widgets.Button(label="Apply + MS check", on_click=self._on_check, css_classes=["wv-check"])
        self._sync_buttons()
        self.status = html(self._status_html(), css_classes=["wv-ga-status"], sizing_mode="stretch_width")
        self.refine_md = html(self._refine_html(), css_classes=["wv-refine-status"], sizing_mode="stretch_width")
        self.check_md = html("", css_classes=["wv-check-status"], sizing_mode="stretch_width")
        self.pipe = hv.streams.Pipe(data=history_frame(ga))
        self.plot = pn.pane.HoloViews(hv.DynamicMap(convergence, streams=[self.pipe]), sizing_mode="stretch_width",
                                      height=330, css_classes=["wv-convergence"])
        self._best_pipe: hv.streams.Pipe | None = None
        self._best_n: int | None = None
        self.best = pn.pane.HoloViews(self._best_placeholder(), sizing_mode="fixed", css_classes=["wv-best-map"])
        self.best_md = html(self._best_html(), sizing_mode="stretch_width")
        ga.param.watch(self._on_ga, ["history", "status", "best_design", "running"])
        model.result_handlers[REFINE_KEY] = self._on_refined
        model.param.watch(self._on_model, ["design", "exact", "exact_status", "message", "evaluating"])
        ga.param.watch(self._show_uses, list(MOTION_LIMITS))
        ga.param.watch(self._on_ga_number, list(NUMBER_SETTINGS))

    # ------------------------------------------------------------ state
    def chosen_design(self) -> Any:
        """The refined design when the current best was refined, else the GA's best (or None)."""
        r = self.refined
        return r.refined_design if r is not None else self.ga.best_design

    def _sync_buttons(self) -> None:
        """Enable only what can run now: one GA or one refinement at a time, per session."""
        busy = self.ga.running or self.refining
        none = self.ga.best_design is None
        self.start.disabled = busy
        self.stop.disabled = not self.ga.running
        self.refine.disabled = busy or none
        self.apply.disabled = self.check.disabled = none or self.refining

    def _on_number(self, name: str, value: Any) -> None:
        """A typed GA number: taken when inside its bounds, else refused with the bounds and the box reset."""
        if value == getattr(self.ga, name):
            return
        error = setting_error(self.ga, name, value)
        if error is None:
            setattr(self.ga, name, value)
            self.settings_msg.object = ""
        else:
            self.settings_msg.object = f'<div class="wv-alert">{escape(error)}</div>'
            self.numbers[name].value = getattr(self.ga, name)

    def _on_ga_number(self, *events: Any) -> None:
        """Show GA numbers set elsewhere (scripts, tests) in their boxes."""
        for e in events:
            self.numbers[e.name].value = e.new

    def _uses_html(self) -> str:
        """The n, beta and motion limits the next run takes (n and beta from the Layout tab's design)."""
        d = self.model.design
        if d is None:
            farm = "the Layout tab's design (none valid yet)"
        else:
            farm = (f"n = <b>{len(d.x)}</b> WECs, waves towards β = <b>{math.degrees(d.beta):.0f}°</b> "
                    "(from the Layout tab's design)")
        limits = [text.format(f"<b>{value:g}</b>") for text, value in (
            ("heave limit max H<sub>s</sub>-amplitude / D ≤ {}", self.ga.heave_limit),
            ("relative-heave limit max significant relative heave / D ≤ {}", self.ga.relative_heave_limit),
            ("PTO stroke limit max significant stroke ≤ {} m", self.ga.stroke_limit_m)) if value is not None]
        motion = ("no heave limit, no relative-heave limit, no stroke limit" if not limits else
                  f"{', '.join(limits)} (constraints of the GA)")
        return f'<div class="wv-help">The GA optimises {farm}; {motion}.</div>'

    def _show_uses(self, *_: Any) -> None:
        self.defer.set(self.uses, self._uses_html(), TAB)

    # ------------------------------------------------------------ actions
    def _on_start(self, _: Any = None) -> None:
        self.ga.start()

    def _apply(self, verify: bool) -> None:
        d = self.chosen_design()
        if d is None:
            return
        self._checking = d if verify else None
        self.model.apply_design(d, verify=verify, site=self.run_settings["site"],
                                scenario=self.run_settings["scenario"])
        self._show_check()

    def _on_apply(self, _: Any = None) -> None:
        self._apply(verify=False)

    def _on_check(self, _: Any = None) -> None:
        self._apply(verify=True)

    def _on_refine(self, _: Any = None) -> None:
        """Start the gradient refinement of the best design in the session's worker."""
        d = self.ga.best_design
        if d is None or self.ga.running or self.refining:
            return
        s = self.run_settings
        try:
            evaluator = self.model.evaluator(s["method"], s["site"], s["scenario"])
            problem = make_problem(evaluator, s["study"], baseline=d, **{k: s[k] for k in MOTION_LIMITS})
            if not problem.supports_autograd():
                raise ValueError(f"method: refinement needs sm-mbe autograd gradients, this GA ran with {s['method']}; "
                                 "run the GA with SM-MBE to refine")
        except Exception as exc:  # shown in the page
            self.refine_error = f"Cannot refine: {exc}"
            self._show_refine()
            return
        self.refining, self.refine_error, self.refined = True, "", None
        self._refining_from = d
        self.model.jobs.submit(REFINE_KEY, polish, problem, d, REFINE_MAXITER, "autograd", heavy=False)
        self._sync_buttons()
        self._show_refine()

    def _on_refined(self, res: JobResult) -> None:
        """A finished refinement (event loop, via FarmModel.pump)."""
        self.refining = False
        if res.error:
            self.refine_error = f"Refinement failed: {res.error}"
        elif self._refining_from == self.ga.best_design:
            self.refined = res.value
        else:
            self.refine_error = "The best design changed during the refinement; result dropped."
        self._sync_buttons()
        self._show_refine()

    # ------------------------------------------------------------ views
    def _refine_html(self) -> str:
        if self.refine_error:
            return f'<div class="wv-alert">{escape(self.refine_error)}</div>'
        if self.refining:
            return (f'<div class="wv-status wv-running">Refining the best design (SLSQP, autograd through sm-mbe, '
                    f"up to {REFINE_MAXITER} iterations)…</div>")
        r = self.refined
        if r is None:
            return ""
        gain = 100.0 * (r.p_v_refined - r.p_v_ga) / r.p_v_ga if r.p_v_ga else float("nan")
        verdict = (f"improved by {gain:+.2f}%" if r.improved else "no better feasible design found: the GA's design is kept")
        capped = (f' <span class="wv-warn">Stopped at the {REFINE_MAXITER}-iteration cap before SLSQP converged '
                  f"({escape(r.message)}); the design may improve further.</span>" if r.n_iter >= REFINE_MAXITER else "")
        return (f'<div class="wv-best wv-refined">Refined ({r.method}): p<sub>v</sub> before '
                f'<b class="before">{r.p_v_ga:.4g}</b> → after <b class="after">{r.p_v_refined:.4g}</b> kW/m³, '
                f'{verdict} · {"feasible" if r.feasible else "infeasible"} · {r.n_iter} SLSQP iterations, '
                f"{r.n_evaluations} evaluations, {r.elapsed_s:.1f} s. Apply uses the refined design.{capped}</div>")

    def _show_refine(self) -> None:
        self.defer.set(self.refine_md, self._refine_html(), TAB)

    def _check_html(self) -> str:
        """State of the exact check of the design applied with "Apply + MS check" (empty once the layout moved on)."""
        m, d = self.model, self._checking
        if d is None:
            return ""
        if m.evaluating:
            return f'<div class="wv-status wv-running">Evaluating the applied design with {m.method}…</div>'
        if m.design is None or not same_design(m.design, d):
            return f'<div class="wv-alert">Not applied: {escape(m.message)}</div>' if m.message else ""
        st = m.exact_status
        if m.method == backend.EXACT_METHOD:
            return '<div class="wv-status">The layout evaluates with exact MS already.</div>'
        if st == "running":
            return '<div class="wv-status wv-running">Exact MS check of the applied design running…</div>'
        s = m.summary()
        if st.startswith("done") and "p_v_exact" in s:
            diff = 100.0 * (s["p_v"] - s["p_v_exact"]) / s["p_v_exact"] if s["p_v_exact"] else float("nan")
            return (f'<div class="wv-best wv-checked">Exact MS check ({st}): p<sub>v</sub> = '
                    f'<b class="exact">{s["p_v_exact"]:.4g}</b> kW/m³; {m.method}: {s["p_v"]:.4g} kW/m³ '
                    f"(Δ {diff:+.2f}%).</div>")
        return f'<div class="wv-alert">Exact MS check {escape(st)}</div>' if st else ""

    def _show_check(self) -> None:
        self.defer.set(self.check_md, self._check_html(), TAB)

    def _on_model(self, *events: Any) -> None:
        if any(e.name == "design" for e in events):
            self._show_uses()
        if self._checking:
            self._show_check()

    def _status_html(self) -> str:
        cls = "wv-running" if self.ga.running else "wv-idle"
        return f'<div class="wv-status {cls}"><span class="gen">{escape(self.ga.status)}</span></div>'

    def _best_html(self) -> str:
        d = self.ga.best_design
        if d is None:
            return '<div class="wv-help">No best design yet.</div>'
        b = np.asarray(d.pto_damping) / 1e3
        k = np.asarray(d.pto_stiffness) / 1e3
        ctrl = (f"B = {b[0]:.1f} kN s/m, K = {k[0]:.2f} kN/m" if np.ptp(b) == 0 and np.ptp(k) == 0 else
                f"B = {b.min():.1f}–{b.max():.1f} kN s/m, K = {k.min():.2f}–{k.max():.2f} kN/m (per device)")
        return (f'<div class="wv-best">Best so far: <b>p<sub>v</sub> = {self.ga.best_p_v:.4g} kW/m³</b> · '
                f'R = {d.radius:.2f} m, AR = {d.aspect_ratio:.2f} (D = {d.draft:.3f} m) · {ctrl}</div>')

    @staticmethod
    def _best_placeholder() -> hv.Element:
        return hv.Points([], ["x", "y"]).opts(title="Best layout so far (m): none yet", xlabel="x (m)", ylabel="y (m)",
                                              frame_width=BEST_FRAME_PX, frame_height=BEST_FRAME_PX, toolbar=None)

    def _show_best(self) -> None:
        """Show the GA's best layout: a new map when the number of WECs changes, else patch the shown one.

        Patching (``Pipe.send``) keeps the figure and sends only its data; a new figure per
        generation made the browser send its layout back each time, and the server queued the
        page's Stop click behind those messages until the run ended.
        """
        d = self.ga.best_design
        if d is None:
            self._best_pipe, self._best_n = None, None
            self.defer.set(self.best, self._best_placeholder(), TAB)
        elif self._best_pipe is not None and self._best_n == len(d.x):
            self._best_pipe.send(d)
        else:
            self._best_pipe, self._best_n = hv.streams.Pipe(data=d), len(d.x)
            self.defer.set(self.best, hv.DynamicMap(lambda data: layout_thumbnail(data, BEST_TITLE, BEST_FRAME_PX),
                                                    streams=[self._best_pipe]), TAB)

    def _on_ga(self, *events: Any) -> None:
        names = {e.name for e in events}
        if "running" in names and self.ga.running:
            self.run_settings = {k: getattr(self.ga, k) for k in RUN_SETTINGS}
        if "best_design" in names and self.refined is not None and self._refining_from != self.ga.best_design:
            self.refined = None
            self._show_refine()
        self._sync_buttons()
        with pn.io.hold():
            if "history" in names:
                self.pipe.send(history_frame(self.ga))
            if "best_design" in names:
                self._show_best()
                self.defer.set(self.best_md, self._best_html(), TAB)
            self.defer.set(self.status, self._status_html(), TAB)

    def __panel__(self) -> pn.viewable.Viewable:
        """The tab's layout."""
        buttons = pn.Row(self.start, self.stop, self.refine, self.apply, self.check, sizing_mode="stretch_width")
        left = pn.Column(html('<div class="wv-section">GA settings</div>'), self.settings, self.settings_msg,
                         width=320, sizing_mode="fixed")
        right = pn.Column(buttons, self.uses, self.status, self.refine_md, self.check_md, self.plot, self.best_md, self.best,
                          sizing_mode="stretch_width")
        return pn.Row(left, right, sizing_mode="stretch_width")
