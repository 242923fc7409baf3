"""Wave-field map of the Layout tab: the free-surface elevation around the farm in one regular wave.

:func:`compute_field` is pure (no Panel objects) and runs in the session's worker. It solves the
exact multiple-scattering (MS) problem of the design at one frequency (``solve_array``), the
coupled heave motions with the design's PTO control (``solve_motion``), then the elevation
(``wave_field``) on a grid, all with one explicit truncation so that the motions and the field
come from the same MS solution.

:class:`WaveFieldView` holds the controls and the map. It computes nothing while hidden. While
shown, each newly accepted design (a drop, a table edit, a slider release) marks the map stale
and recomputes it in the background; a newer request supersedes an older one, and hiding the
map cancels the pending one.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import panel as pn

from wecviz.conventions import OMEGA_MAX, OMEGA_MIN, Environment, default_omega
from wecviz.dashboard.jobs import JobResult
from wecviz.dashboard.model import FarmModel
from wecviz.dashboard.plots import wave_field_map
from wecviz.dashboard.style import html
from wecviz.dashboard.tabs import TabDeferrer

GRID_POINTS = 80
"""Points along the longer side of the field grid (the shorter side keeps the same spacing)."""
MIN_PAD = 30.0
"""Smallest margin (m) of the grid around the outermost bodies; it is half a wavelength when longer."""
JOB_KEY = "wavefield"
PERIOD_RANGE = (math.ceil(20 * math.pi / OMEGA_MAX) / 10, math.floor(20 * math.pi / OMEGA_MIN) / 10)
"""Wave periods offered (s): the evaluators' frequency grid [OMEGA_MIN, OMEGA_MAX] rad/s, to 0.1 s."""
QUANTITIES = {"|η|/A (amplitude)": "abs", "Re(η)/A (snapshot at t = 0)": "real"}
"""Select label -> shown part of the elevation per unit incident amplitude."""


@dataclass(frozen=True)
class WaveField:
    """Elevation per unit incident amplitude on a grid around one design.

    Attributes:
        design: the FarmDesign it belongs to.  omega: rad/s.
        x: (nx,) m.  y: (ny,) m.
        eta: (ny, nx) complex, m per m of incident amplitude (e^{-i omega t}); NaN inside the bodies.
        motions: (n,) complex heave amplitudes (m per m of incident amplitude).
        elapsed_s: wall time of the computation (s).
    """

    design: Any
    omega: float
    x: np.ndarray
    y: np.ndarray
    eta: np.ndarray
    motions: np.ndarray
    elapsed_s: float

    def values(self, quantity: str) -> np.ndarray:
        """|eta|/A (``"abs"``) or Re(eta)/A (``"real"``), (ny, nx), NaN inside the bodies."""
        if quantity not in ("abs", "real"):
            raise ValueError(f"quantity must be 'abs' or 'real', got {quantity!r}")
        return np.abs(self.eta) if quantity == "abs" else self.eta.real


def energy_period(omega: np.ndarray, weights: np.ndarray) -> float:
    """Energy period Te = 2 pi m_-1 / m_0 (s) of lifetime weights W(omega) (m^2) on a grid (rad/s).

    W_j = 2 S(omega_j) d omega_j, so the spectral moments are m_n = sum_j omega_j^n W_j / 2.
    """
    w = np.asarray(weights, dtype=float)
    om = np.asarray(omega, dtype=float)
    if w.shape != om.shape or not np.all(np.isfinite(w)) or w.sum() <= 0:
        raise ValueError("weights: need finite, non-negative W(omega) with a positive sum on the omega grid")
    return float(2.0 * math.pi * np.sum(w / om) / np.sum(w))


def check_omega(omega: float) -> float:
    """``omega`` (rad/s) if it lies in the solver grid's range, else a ValueError naming the period."""
    lo, hi = 2 * math.pi / PERIOD_RANGE[1], 2 * math.pi / PERIOD_RANGE[0]
    if not (math.isfinite(omega) and lo <= omega <= hi):
        period = 2 * math.pi / omega if omega else float("inf")
        raise ValueError(f"wave period: T = {period:.3g} s is outside [{PERIOD_RANGE[0]}, {PERIOD_RANGE[1]}] s")
    return float(omega)


def field_grid(design: Any, omega: float, n_points: int = GRID_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Grid axes x (nx,), y (ny,) in m with equal spacing: the bodies' extent plus a margin.

    The margin is half a wavelength at ``omega`` (at least :data:`MIN_PAD`); the longer side has
    ``n_points`` points.
    """
    from wecviz.waves import wavenumber

    if n_points < 2:
        raise ValueError(f"n_points must be >= 2, got {n_points}")
    wavelength = 2 * math.pi / float(wavenumber(omega, design.depth))
    pad = max(MIN_PAD, 0.5 * wavelength) + design.radius
    x, y = np.asarray(design.x, float), np.asarray(design.y, float)
    (x0, x1), (y0, y1) = (x.min() - pad, x.max() + pad), (y.min() - pad, y.max() + pad)
    step = max(x1 - x0, y1 - y0) / (n_points - 1)
    nx, ny = (round((hi - lo) / step) + 1 for lo, hi in ((x0, x1), (y0, y1)))
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    return cx + step * (np.arange(nx) - 0.5 * (nx - 1)), cy + step * (np.arange(ny) - 0.5 * (ny - 1))


def device_motions(design: Any, omega: float, env: Environment, truncation: Any) -> np.ndarray:
    """Coupled complex heave amplitudes (n,) in m per m of wave amplitude (MS, the design's PTO)."""
    from wecviz.dynamics import body_mass, hydrostatic_stiffness, solve_motion
    from wecviz.hydro.interaction import solve_array

    hc = solve_array(design.radius, design.draft, design.x, design.y, [omega], design.beta, env, truncation)
    xi = solve_motion(hc.omega, body_mass(design.radius, design.draft, env), hydrostatic_stiffness(design.radius, env),
                      hc.added_mass, hc.radiation_damping, hc.excitation_force,
                      np.asarray(design.pto_damping, float), np.asarray(design.pto_stiffness, float))
    return np.asarray(xi)[0]


def compute_field(design: Any, omega: float, n_points: int = GRID_POINTS) -> WaveField:
    """The total elevation (incident + scattered + radiated) of ``design`` at ``omega`` (rad/s)."""
    from wecviz.hydro.interaction import wave_field
    from wecviz.hydro.providers import MSProvider

    t0 = time.perf_counter()
    omega = check_omega(float(omega))
    env = Environment(depth=design.depth)
    x, y = np.asarray(design.x, float), np.asarray(design.y, float)
    truncation = MSProvider(env).layout_truncation(design.radius, design.draft, x, y, np.array([omega]))
    motions = device_motions(design, omega, env, truncation)
    gx, gy = field_grid(design, omega, n_points)
    eta = wave_field(design.radius, design.draft, x, y, omega, design.beta, motions, gx[None, :], gy[:, None],
                     env, truncation)
    return WaveField(design, omega, gx, gy, eta, motions, time.perf_counter() - t0)


class WaveFieldView:
    """Toggle, period, quantity, status and the field map of one session's FarmModel."""

    def __init__(self, model: FarmModel, defer: TabDeferrer | None = None, tab: int = 0,
                 n_points: int = GRID_POINTS) -> None:
        self.model, self.defer, self.tab, self.n_points = model, defer or TabDeferrer(), tab, n_points
        self.field: WaveField | None = None
        self._requested: tuple[Any, float] | None = None
        self.show = pn.widgets.Toggle(label="Show wave field", value=False, color="primary",
                                      width=160, sizing_mode="fixed", css_classes=["wv-field-toggle"])
        start, end = PERIOD_RANGE
        self.period = pn.widgets.FloatSlider(label="Wave period T (s)", start=start, end=end, step=0.1,
                                             value=self._default_period(), sizing_mode="stretch_width")
        self.quantity = pn.widgets.Select(label="Show", options=QUANTITIES, value="abs", sizing_mode="stretch_width")
        self.status = html(self._status_html(""), sizing_mode="stretch_width", css_classes=["wv-field-status"])
        self.map = pn.pane.HoloViews(None, visible=False, sizing_mode="fixed", css_classes=["wv-field-map"])
        model.result_handlers[JOB_KEY] = self._on_result
        self.show.param.watch(self._on_show, "value")
        self.period.param.watch(lambda _: self.request(), "value_throttled")
        self.quantity.param.watch(lambda _: self._render(), "value")
        model.param.watch(lambda _: self.request(), ["design"])
        model.param.watch(lambda _: self._refresh_status(), ["site", "scenario"])

    # ------------------------------------------------------------ state
    @property
    def omega(self) -> float:
        """The chosen frequency (rad/s)."""
        return 2 * math.pi / float(self.period.value)

    @property
    def computing(self) -> bool:
        """A field request is in flight."""
        return self._requested is not None

    @property
    def stale(self) -> bool:
        """The shown field is not that of the current design and period."""
        f = self.field
        return f is None or f.design != self.model.design or not math.isclose(f.omega, self.omega)

    def _default_period(self) -> float:
        """The site's energy period (s), clipped to :data:`PERIOD_RANGE`; 10 s if the site fails to load."""
        try:
            omega = default_omega()
            te = energy_period(omega, self.model.site_climate().lifetime_weights(omega))
        except Exception:  # the site failed to load: the Sites tab says why
            te = 10.0
        return round(min(max(te, PERIOD_RANGE[0]), PERIOD_RANGE[1]), 1)

    # ------------------------------------------------------------ events
    def _on_show(self, event: Any) -> None:
        self.map.visible = bool(event.new)
        if event.new:
            self.request()
        else:
            self.model.jobs.cancel(JOB_KEY)
            self._requested = None
            self._refresh_status()

    def request(self) -> None:
        """Compute the field of the current design and period in the background, if shown and stale."""
        design = self.model.design
        if not self.show.value:
            return
        if design is None:
            self._refresh_status()
            return
        key = (design, self.omega)
        if not self.stale:
            self.model.jobs.cancel(JOB_KEY)  # back to the shown field: drop a newer pending request
            self._requested = None
            self._render()
        elif key != self._requested:
            self._requested = key
            self.model.jobs.submit(JOB_KEY, compute_field, design, self.omega, self.n_points, heavy=False)
        self._refresh_status()

    def _on_result(self, res: JobResult) -> None:
        """A finished field (event loop, via FarmModel.pump)."""
        self._requested = None
        if res.error:
            self._refresh_status(f"Wave field failed: {res.error}. Showing the last field.")
            return
        self.field = res.value
        self._render()
        self._refresh_status()

    # ------------------------------------------------------------ views
    def _render(self) -> None:
        f = self.field
        if f is None or not self.show.value:
            return
        self.defer.set(self.map, wave_field_map(f.x, f.y, f.values(self.quantity.value), self.quantity.value,
                                                f.design, f.omega), self.tab)

    def _refresh_status(self, error: str = "") -> None:
        self.defer.set(self.status, self._status_html(error), self.tab)

    def _status_html(self, error: str) -> str:
        te = self._default_period()
        bits = [f'<div class="wv-alert">{error}</div>'] if error else []
        if not self.show.value:
            text, cls = f"Wave field off (site energy period Te = {te:.1f} s).", ""
        elif self.model.design is None:
            text, cls = "No valid design to show.", ""
        elif self.computing:
            what = "Design or period changed: recomputing" if self.field is not None else "Computing"
            text, cls = f"{what} the wave field (MS, T = {self.period.value:.1f} s)…", " wv-running"
        elif self.stale:
            text, cls = "Wave field is stale.", " wv-running"
        else:
            f = self.field
            text, cls = (f"T = {2 * math.pi / f.omega:.1f} s (ω = {f.omega:.3f} rad/s) · {f.eta.shape[1]} × "
                         f"{f.eta.shape[0]} points · computed in {f.elapsed_s:.2f} s · site Te = {te:.1f} s"), ""
        bits.append(f'<div class="wv-status{cls}">{text}</div>')
        return "".join(bits)

    def panel(self) -> pn.viewable.Viewable:
        """Controls and map."""
        controls = pn.Column(
            self.show, self.period, self.quantity, self.status,
            html('<div class="wv-help">Free-surface elevation of one regular wave of unit amplitude A around '
                 "the shown design (exact MS: incident + scattered + radiated, with the devices' PTO). While "
                 "shown it follows each accepted design; white: inside the bodies.</div>"),
            width=320, sizing_mode="fixed")
        return pn.Row(controls, self.map, sizing_mode="stretch_width")
