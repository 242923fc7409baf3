"""Batched farm evaluator: designs in, lifetime power metrics out (the GA's and dashboard's hot path).

Pipeline for P designs at once (every step vectorised over designs, frequencies
and sea states): hydrodynamics provider (``ms``, ``ms-mbe``, ``sm-mbe``) ->
coupled equation of motion (one batched complex LU per design and frequency,
:mod:`wecviz.dynamics`) -> absorbed power and heave per frequency -> sea-state
means, power limit, per-year and lifetime means, efficiencies, p_v, q-factor,
worst significant heave / draft (:mod:`wecviz.metrics`).

A single design is a population of one through the same code, so batched and
single results agree to round-off. The core (:func:`population_metrics`) runs
on numpy arrays or torch tensors; :meth:`FarmEvaluator.evaluate_tensors` keeps
torch end to end so that p_v can be differentiated through torch surrogate
terms (sm-mbe).

Regular-wave mode (:meth:`FarmEvaluator.evaluate_regular`): a unit-amplitude
regular wave of frequency omega is a "climate" of one sea state with one
spectral line of weight a^2 = 1 m^2 and probability 1, so the same code gives
the absorbed power per device (W), q-factor and heave; AEP is not reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from wecviz.bookkeeping import PHYSICAL, Bookkeeping, BookkeptClimate, bookkept_objective, get_bookkeeping
from wecviz.conventions import HOURS_PER_YEAR, Environment, default_omega
from wecviz.design import PAPER_BOUNDS, DesignBounds, FarmDesign, Violation
from wecviz.dynamics import (
    absorbed_power,
    array_namespace,
    as_array,
    body_mass,
    hydrostatic_stiffness,
    isolated_motion,
    solve_motion,
    to_numpy,
)
from wecviz.hydro.providers import BatchCoefficients, HydroProvider, get_provider
from wecviz.metrics import (
    Efficiencies,
    annual_energy_mwh,
    limit_power,
    power_per_volume_kw,
    q_factor,
    sea_state_power,
    significant_heave,
    yearly_mean_power,
)
from wecviz.waves import frequency_weights

Array = Any


# ----------------------------------------------------------------------------- climate
@dataclass(frozen=True)
class ClimateGrid:
    """A site climate discretised on a frequency grid.

    Attributes:
        omega: (nw,) rad/s.
        spectral_weights: (ns, nw) m^2, W_s(omega_j) = 2 S_s(omega_j) d omega_j.
        probability: (n_years, ns) sea-state probabilities of each year (rows sum to 1).
        hs, tp: (ns,) significant wave height (m) and peak period (s) of each sea state.
        years: (n_years,) year labels.
        label: site / scenario text.
        regular: True for the regular-wave pseudo-climate.
        heave_min_probability: sea states whose lifetime probability is below this are left
            out of the worst-heave metric (default one hour per year, 1/8760), so that the
            near-empty corners of the kernel-density grid do not set it.
    """

    omega: np.ndarray
    spectral_weights: np.ndarray
    probability: np.ndarray
    hs: np.ndarray
    tp: np.ndarray
    years: np.ndarray
    label: str = ""
    regular: bool = False
    heave_min_probability: float = 1.0 / HOURS_PER_YEAR

    def __post_init__(self) -> None:
        ns, nw = self.spectral_weights.shape
        if self.omega.shape != (nw,) or self.probability.shape[1:] != (ns,):
            raise ValueError(f"ClimateGrid shapes: omega {self.omega.shape}, spectral_weights "
                             f"{self.spectral_weights.shape}, probability {self.probability.shape}")

    @property
    def lifetime_probability(self) -> np.ndarray:
        """(ns,) mean over years of the sea-state probabilities."""
        return self.probability.mean(axis=0)

    @property
    def heave_mask(self) -> np.ndarray:
        """(ns,) 1.0 for the sea states that count in the worst-heave metric, else 0.0."""
        return (self.lifetime_probability >= self.heave_min_probability).astype(float)

    @property
    def lifetime_weights(self) -> np.ndarray:
        """(nw,) m^2: lifetime mean power = sum_j p(omega_j) W(omega_j) (without a power limit)."""
        return self.lifetime_probability @ self.spectral_weights

    @cached_property
    def yearly_weights(self) -> np.ndarray:
        """(n_years, nw) m^2: year y's mean power = sum_j p(omega_j) W_y(omega_j) (without a power limit)."""
        return self.probability @ self.spectral_weights

    @cached_property
    def heave_weights(self) -> np.ndarray:
        """(n_active, nw) m^2: the spectral weights of the sea states counted in the worst-heave metric."""
        return self.spectral_weights[self.heave_mask > 0]

    @classmethod
    def regular_wave(cls, omega: float) -> ClimateGrid:
        """One unit-amplitude regular wave of frequency ``omega`` (rad/s)."""
        if not (math.isfinite(omega) and omega > 0):
            raise ValueError(f"regular: omega must be a positive frequency in rad/s, got {omega!r}")
        return cls(np.array([float(omega)]), np.ones((1, 1)), np.ones((1, 1)), np.array([math.nan]),
                   np.array([2 * math.pi / omega]), np.array([0]), f"regular wave omega = {omega:g} rad/s",
                   regular=True)

    @classmethod
    def from_site(cls, site: Any, omega: np.ndarray) -> ClimateGrid:
        """Discretise a :class:`wecviz.sites.SiteClimate` on ``omega`` (its own sea-state weights)."""
        omega = np.asarray(omega, dtype=float)
        weights = np.asarray(site.sea_state_weights(omega), dtype=float)  # (ns, nw) m^2
        ss = site.sea_states
        prob = np.atleast_2d(np.asarray(ss.probability, dtype=float))
        years = np.asarray(getattr(site, "year_labels", range(prob.shape[0])))
        label = f"{getattr(site, 'site', 'site')} {getattr(site, 'scenario', '')} {getattr(site, 'method', '')}"
        return cls(omega, weights, prob, np.asarray(ss.hs, float), np.asarray(ss.tp, float), years, label.strip())


# ----------------------------------------------------------------------------- results
@dataclass
class PopulationMetrics:
    """Metrics of P designs (numpy arrays; SI units in the names).

    Attributes (shape):
        p_v_kw_per_m3 (P,): delivered lifetime mean power per submerged volume, the paper's p_v.
        farm_power_w (P,): lifetime mean absorbed power of the farm, before efficiencies.
        farm_power_delivered_w (P,): after eta_pcc eta_oa eta_t.
        device_power_w (P, n): absorbed, per device.  device_power_delivered_w (P, n).
        q_factor (P,), device_q_factor (P, n).
        aep_mwh (P,): delivered annual energy, lifetime mean (MWh/yr); nan in regular mode.
        aep_mwh_std (P,): inter-annual standard deviation of the AEP (MWh/yr).
        max_significant_heave_over_draft (P,): worst 4 sqrt(m0) of heave over the sea states
            (lifetime probability >= 1 h/yr) and devices, divided by the draft.
        p_v_std_kw_per_m3 (P,) or None: committee spread of p_v (sm-mbe only).
    """

    p_v_kw_per_m3: np.ndarray
    farm_power_w: np.ndarray
    farm_power_delivered_w: np.ndarray
    device_power_w: np.ndarray
    device_power_delivered_w: np.ndarray
    q_factor: np.ndarray
    device_q_factor: np.ndarray
    aep_mwh: np.ndarray
    aep_mwh_std: np.ndarray
    max_significant_heave_over_draft: np.ndarray
    p_v_std_kw_per_m3: np.ndarray | None = None

    def __len__(self) -> int:
        return int(np.shape(self.p_v_kw_per_m3)[0])


@dataclass
class FarmMetrics:
    """All metrics of one design (SI units; :meth:`to_dict` gives the documented JSON)."""

    method: str
    mode: str  # "lifetime" or "regular"
    climate: str
    n_devices: int
    volume_m3: float
    p_v_kw_per_m3: float
    farm_power_w: float
    farm_power_delivered_w: float
    device_power_w: np.ndarray
    device_power_delivered_w: np.ndarray
    isolated_device_power_w: np.ndarray
    q_factor: float
    device_q_factor: np.ndarray
    aep_mwh: float | None
    aep_mwh_std: float | None
    aep_mwh_by_year: np.ndarray
    years: np.ndarray
    max_significant_heave_over_draft: float
    device_max_significant_heave_m: np.ndarray
    power_spectrum_w: np.ndarray
    omega: np.ndarray
    efficiency: float
    sea_state_hs_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sea_state_tp_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sea_state_probability: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sea_state_power_w: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    significant_heave_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    power_limit_w: float | None = None
    regular_omega: float | None = None
    p_v_std_kw_per_m3: float | None = None
    violations: list[Violation] = field(default_factory=list)
    design: FarmDesign | None = None
    objective_toolbox_mw: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict; field names carry their SI units (see docs/dynamics.md); nan -> null."""

        def lst(a: Any) -> list:
            return [float(v) for v in np.asarray(a).ravel()] if np.ndim(a) == 1 else np.asarray(a).tolist()

        out: dict[str, Any] = {
            "method": self.method,
            "mode": self.mode,
            "climate": self.climate,
            "n_devices": self.n_devices,
            "volume_m3": self.volume_m3,
            "p_v_kw_per_m3": self.p_v_kw_per_m3,
            "p_v_std_kw_per_m3": self.p_v_std_kw_per_m3,
            "farm_power_w": self.farm_power_w,
            "farm_power_delivered_w": self.farm_power_delivered_w,
            "device_power_w": lst(self.device_power_w),
            "device_power_delivered_w": lst(self.device_power_delivered_w),
            "isolated_device_power_w": lst(self.isolated_device_power_w),
            "q_factor": self.q_factor,
            "device_q_factor": lst(self.device_q_factor),
            "aep_mwh": self.aep_mwh,
            "aep_mwh_std": self.aep_mwh_std,
            "aep_mwh_by_year": lst(self.aep_mwh_by_year),
            "years": [int(v) for v in np.asarray(self.years).ravel()] if self.mode == "lifetime" else [],
            "max_significant_heave_over_draft": self.max_significant_heave_over_draft,
            "device_max_significant_heave_m": lst(self.device_max_significant_heave_m),
            "efficiency": self.efficiency,
            "power_limit_w": self.power_limit_w,
            "regular_omega_rad_per_s": self.regular_omega,
            "omega_rad_per_s": lst(self.omega),
            "power_spectrum_w": np.asarray(self.power_spectrum_w).tolist(),
            "sea_state_hs_m": lst(self.sea_state_hs_m),
            "sea_state_tp_s": lst(self.sea_state_tp_s),
            "sea_state_probability": lst(self.sea_state_probability),
            "sea_state_power_w": np.asarray(self.sea_state_power_w).tolist(),
            "significant_heave_m": np.asarray(self.significant_heave_m).tolist(),
            "violations": [v.to_dict() for v in self.violations],
        }
        if self.design is not None:
            out["design"] = self.design.to_dict()
        if self.objective_toolbox_mw is not None:
            out["objective_toolbox_mw"] = self.objective_toolbox_mw
        return _json_safe(out)


def _json_safe(value: Any) -> Any:
    """Replace non-finite floats (e.g. q without PTO damping) by None so the JSON stays standard."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_json_safe(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


# ----------------------------------------------------------------------------- the core
def population_metrics(coeffs: BatchCoefficients, radius: Array, draft: Array, pto_damping: Array,
                       pto_stiffness: Array, climate: ClimateGrid, efficiencies: Efficiencies = Efficiencies(),
                       env: Environment = Environment(), power_limit_w: float | None = None,
                       detail: bool = True) -> dict[str, Array]:
    """Every metric of P designs from their coefficients (numpy or torch, same namespace out).

    Args:
        coeffs: batched coefficients (P designs, n devices) on ``climate.omega``.
        radius, draft: (P,) m.  pto_damping, pto_stiffness: (P, n) N s/m, N/m.
        climate: the discretised climate (or the regular-wave pseudo-climate).
        efficiencies: power-chain efficiencies.  env: fluid (mass and hydrostatics).
        power_limit_w: optional per-device limit on each sea state's mean absorbed power (W).
        detail: also return the per-sea-state arrays ``sea_state_power_w`` and
            ``significant_heave_m``. Without them (the GA's hot path) the yearly means
            use the yearly weights directly when there is no power limit (the same sums,
            reassociated) and the worst heave is taken over the counted sea states only.

    Returns:
        dict of arrays: ``xi`` (P, nw, n), ``power_unit`` (P, nw, n) W/m^2, ``device_power_w`` (P, n),
        ``device_power_delivered_w`` (P, n), ``isolated_device_power_w`` (P, n),
        ``device_power_by_year_w`` (P, ny, n), ``farm_power_w`` (P,), ``farm_power_delivered_w``, ``p_v_kw_per_m3``, ``q_factor`` (P,), ``device_q_factor`` (P, n),
        ``aep_mwh`` (P,), ``aep_mwh_by_year`` (P, ny), ``sea_state_power_w`` (P, ns, n) (absorbed, after
        the limit), ``significant_heave_m`` (P, ns, n),
        ``device_max_significant_heave_m`` (P, n), ``max_significant_heave_over_draft`` (P,),
        ``power_spectrum_w`` (P, nw, n) (lifetime power density per frequency bin, before any limit).
    """
    omega = climate.omega
    A, B, F = coeffs.added_mass, coeffs.radiation_damping, coeffs.excitation_force
    xp = array_namespace(A, F, radius, draft, pto_damping, pto_stiffness)
    radius, draft = as_array(xp, radius), as_array(xp, draft)
    bpto, kpto = as_array(xp, pto_damping), as_array(xp, pto_stiffness)
    n = bpto.shape[-1]
    M = body_mass(radius, draft, env)
    G = hydrostatic_stiffness(radius, env)
    xi = solve_motion(omega, M, G, A, B, F, bpto, kpto)
    p_unit = absorbed_power(omega, bpto, xi)
    xi_iso = isolated_motion(omega, M, G, coeffs.isolated_added_mass, coeffs.isolated_damping,
                             coeffs.isolated_force, bpto, kpto)
    p_unit_iso = absorbed_power(omega, bpto, xi_iso)

    W = climate.spectral_weights
    prob = climate.probability
    per_sea_state = detail or power_limit_w is not None

    def device_means(power_unit: Array) -> tuple[Array, Array, Array | None]:
        if per_sea_state:
            per_state = limit_power(sea_state_power(power_unit, W), power_limit_w)  # (P, ns, n)
            by_year = yearly_mean_power(per_state, prob)  # (P, ny, n)
        else:  # linear: sum_s p_ys sum_j p_j W_sj = sum_j p_j W_yj
            per_state, by_year = None, sea_state_power(power_unit, climate.yearly_weights)
        return xp.mean(by_year, -2), by_year, per_state

    device, device_by_year, per_state = device_means(p_unit)
    device_iso, _, _ = device_means(p_unit_iso)
    farm = xp.sum(device, -1)
    eta = efficiencies.total
    q, q_dev = q_factor(device, device_iso)
    if detail:
        heave = significant_heave(xi, W)  # (P, ns, n)
        device_heave = xp.amax(heave * as_array(xp, climate.heave_mask)[:, None], -2)
    else:
        device_heave = xp.amax(significant_heave(xi, climate.heave_weights), -2)
    farm_by_year = xp.sum(device_by_year, -1)
    details = {"sea_state_power_w": per_state, "significant_heave_m": heave} if detail else {}
    return details | {
        "xi": xi,
        "power_unit": p_unit,
        "device_power_w": device,
        "device_power_delivered_w": eta * device,
        "isolated_device_power_w": device_iso,
        "device_power_by_year_w": device_by_year,
        "farm_power_w": farm,
        "farm_power_delivered_w": eta * farm,
        "p_v_kw_per_m3": power_per_volume_kw(eta * farm, n, radius, draft),
        "q_factor": q,
        "device_q_factor": q_dev,
        "aep_mwh": annual_energy_mwh(eta * farm),
        "aep_mwh_by_year": annual_energy_mwh(eta * farm_by_year),
        "device_max_significant_heave_m": device_heave,
        "max_significant_heave_over_draft": xp.amax(device_heave, -1) / draft,
        "power_spectrum_w": p_unit * as_array(xp, climate.lifetime_weights)[:, None],
    }


# ----------------------------------------------------------------------------- the evaluator
class FarmEvaluator:
    """Evaluate farm designs at a site with one hydrodynamics provider.

    Args:
        site: a :class:`wecviz.sites.SiteClimate` (or a :class:`ClimateGrid`), or None for
            regular-wave use only.
        method: ``"ms"``, ``"ms-mbe"`` or ``"sm-mbe"`` (ignored when ``provider`` is given).
        omega: frequency grid (rad/s), default 200 points in [0.3, 2.0].
        efficiencies: power-chain efficiencies (paper: 0.8, 0.95, 0.98).
        env: fluid and depth (the designs' depth must match it).
        power_limit_w: optional per-device power limit per sea state (W).
        beta: wave direction (rad) used by :meth:`evaluate_population`.
        provider: an explicit provider (e.g. a test double or a Capytaine wrapper).
        bounds: design bounds for the violations reported by :meth:`evaluate`.
        bookkeeping: ``"physical"`` (default: the metrics only) or ``"toolbox"`` (or a
            :class:`wecviz.bookkeeping.Bookkeeping`): :meth:`evaluate` also reports
            ``objective_toolbox_mw`` booked that way; needs a :class:`wecviz.sites.SiteClimate`.
    """

    def __init__(self, site: Any = None, method: str = "sm-mbe", omega: Array | None = None,
                 efficiencies: Efficiencies = Efficiencies(), env: Environment = Environment(),
                 power_limit_w: float | None = None, beta: float = 0.0, provider: HydroProvider | None = None,
                 bounds: DesignBounds = PAPER_BOUNDS, bookkeeping: str | Bookkeeping = "physical"):
        self.omega = default_omega() if omega is None else np.asarray(omega, dtype=float)
        frequency_weights(self.omega)  # validates the grid
        self.efficiencies = efficiencies
        self.env = env
        self.power_limit_w = power_limit_w
        limit_power(np.zeros(1), power_limit_w)  # validates the limit
        self.beta = float(beta)
        self.bounds = bounds
        self.chunk_size = 512
        self.provider: HydroProvider = provider if provider is not None else get_provider(method, env)
        self.method = getattr(self.provider, "name", method)
        if site is None:
            self.climate = None
        elif isinstance(site, ClimateGrid):
            self.climate = site
        else:
            self.climate = ClimateGrid.from_site(site, self.omega)
        if self.climate is not None and not self.climate.regular and not np.array_equal(self.climate.omega,
                                                                                          self.omega):
            raise ValueError("site: the ClimateGrid's omega differs from the evaluator's omega grid")
        self.bookkeeping = get_bookkeeping(bookkeeping)
        self.bookkept_climate: BookkeptClimate | None = None
        if self.bookkeeping != PHYSICAL and site is not None:
            if isinstance(site, ClimateGrid):
                raise ValueError("bookkeeping: a non-physical bookkeeping needs a SiteClimate (hourly records), "
                                 "not a ClimateGrid")
            self.bookkept_climate = BookkeptClimate.from_site(site, self.omega, self.bookkeeping)

    # ------------------------------------------------------------------ hydrodynamics
    def hydrodynamics(self, radius: Array, draft: Array, x: Array, y: Array, beta: float | Array | None = None,
                      omega: Array | None = None) -> BatchCoefficients:
        """Batched coefficients of P layouts from the provider."""
        return self.provider.batch(radius, draft, x, y, self.omega if omega is None else omega,
                                   self.beta if beta is None else beta)

    def _climate(self, climate: ClimateGrid | None) -> ClimateGrid:
        c = climate or self.climate
        if c is None:
            raise ValueError("site: this evaluator has no site climate; pass site=... or use evaluate_regular")
        return c

    # ------------------------------------------------------------------ populations
    def metrics_from_coefficients(self, coeffs: BatchCoefficients, radius: Array, draft: Array, pto_damping: Array,
                                  pto_stiffness: Array, climate: ClimateGrid | None = None) -> PopulationMetrics:
        """PopulationMetrics from precomputed coefficients (e.g. to vary the control only)."""
        c = self._climate(climate)
        core = population_metrics(coeffs, radius, draft, pto_damping, pto_stiffness, c, self.efficiencies,
                                  self.env, self.power_limit_w, detail=False)
        pv_std = None
        if coeffs.members:
            pv = np.stack([to_numpy(population_metrics(m, radius, draft, pto_damping, pto_stiffness, c,
                                                     self.efficiencies, self.env,
                                                     self.power_limit_w, detail=False)["p_v_kw_per_m3"])
                           for m in coeffs.members])
            pv_std = pv.std(axis=0)
        aep_by_year = to_numpy(core["aep_mwh_by_year"])
        nan = np.full(aep_by_year.shape[0], np.nan)
        return PopulationMetrics(
            p_v_kw_per_m3=to_numpy(core["p_v_kw_per_m3"]),
            farm_power_w=to_numpy(core["farm_power_w"]),
            farm_power_delivered_w=to_numpy(core["farm_power_delivered_w"]),
            device_power_w=to_numpy(core["device_power_w"]),
            device_power_delivered_w=self.efficiencies.total * to_numpy(core["device_power_w"]),
            q_factor=to_numpy(core["q_factor"]),
            device_q_factor=to_numpy(core["device_q_factor"]),
            aep_mwh=nan if c.regular else to_numpy(core["aep_mwh"]),
            aep_mwh_std=nan if c.regular else aep_by_year.std(axis=-1),
            max_significant_heave_over_draft=to_numpy(core["max_significant_heave_over_draft"]),
            p_v_std_kw_per_m3=pv_std,
        )

    def evaluate_population(self, radius: Array, draft: Array, x: Array, y: Array, pto_damping: Array,
                            pto_stiffness: Array, beta: float | Array | None = None) -> PopulationMetrics:
        """Metrics of P designs: radius, draft (P,) m; x, y, pto_damping, pto_stiffness (P, n).

        numpy in, numpy out. Bounds are not checked here (the optimiser does it).
        Large populations are evaluated in chunks of ``self.chunk_size`` designs to
        bound memory (about 1 MB per design on a 200-frequency grid).
        """
        radius = np.atleast_1d(np.asarray(radius, dtype=float))
        draft = np.atleast_1d(np.asarray(draft, dtype=float))
        x, y = np.atleast_2d(np.asarray(x, dtype=float)), np.atleast_2d(np.asarray(y, dtype=float))
        bpto = np.atleast_2d(np.asarray(pto_damping, dtype=float))
        kpto = np.atleast_2d(np.asarray(pto_stiffness, dtype=float))
        P, n = x.shape
        for name, arr, shape in (("radius", radius, (P,)), ("draft", draft, (P,)), ("y", y, (P, n)),
                                 ("pto_damping", bpto, (P, n)), ("pto_stiffness", kpto, (P, n))):
            if arr.shape != shape:
                raise ValueError(f"{name}: expected shape {shape} (x is {x.shape}), got {arr.shape}")
        betas = None if beta is None or np.ndim(beta) == 0 else np.asarray(beta, dtype=float)
        parts = []
        for lo in range(0, P, self.chunk_size):
            sl = slice(lo, min(P, lo + self.chunk_size))
            b = beta if betas is None else betas[sl]
            coeffs = self.hydrodynamics(radius[sl], draft[sl], x[sl], y[sl], b)
            parts.append(self.metrics_from_coefficients(coeffs, radius[sl], draft[sl], bpto[sl], kpto[sl]))
        if len(parts) == 1:
            return parts[0]
        fields = {}
        for name in PopulationMetrics.__dataclass_fields__:
            values = [getattr(part, name) for part in parts]
            fields[name] = None if values[0] is None else np.concatenate(values)
        return PopulationMetrics(**fields)

    def evaluate_tensors(self, radius: Any, draft: Any, x: Any, y: Any, pto_damping: Any, pto_stiffness: Any,
                         beta: float | None = None) -> dict[str, Any]:
        """The core metrics as torch tensors (autograd through torch-capable providers, e.g. sm-mbe).

        Inputs are torch tensors (float64): radius, draft (P,), x, y, pto_damping,
        pto_stiffness (P, n). Returns the dict of :func:`population_metrics`.
        Gradients w.r.t. the control always flow; w.r.t. the plant and layout only
        through providers whose terms are torch functions (``ms`` and ``ms-mbe`` are numpy).
        """
        coeffs = self.hydrodynamics(radius, draft, x, y, beta)
        return population_metrics(coeffs, radius, draft, pto_damping, pto_stiffness, self._climate(None),
                                  self.efficiencies, self.env, self.power_limit_w, detail=False)

    # ------------------------------------------------------------------ single designs
    def _check_design(self, design: FarmDesign) -> None:
        if not math.isclose(design.depth, self.env.depth, rel_tol=1e-12):
            raise ValueError(f"depth: the design's depth {design.depth:g} m differs from the evaluator's "
                             f"{self.env.depth:g} m; build FarmEvaluator(env=Environment(depth=...))")

    def _farm_metrics(self, designs: list[FarmDesign], climate: ClimateGrid, omega: np.ndarray) -> list[FarmMetrics]:
        """Designs with the same number of devices, evaluated as one population."""
        for d in designs:
            self._check_design(d)
        radius = np.array([d.radius for d in designs])
        draft = np.array([d.draft for d in designs])
        x, y = np.array([d.x for d in designs]), np.array([d.y for d in designs])
        bpto = np.array([d.pto_damping for d in designs])
        kpto = np.array([d.pto_stiffness for d in designs])
        beta = np.array([d.beta for d in designs])
        coeffs = self.hydrodynamics(radius, draft, x, y, beta if np.any(beta != beta[0]) else float(beta[0]), omega)
        core = {k: to_numpy(v) for k, v in population_metrics(coeffs, radius, draft, bpto, kpto, climate,
                                                             self.efficiencies, self.env,
                                                             self.power_limit_w).items()}
        pop = self.metrics_from_coefficients(coeffs, radius, draft, bpto, kpto, climate) if coeffs.members else None
        booked = None
        if self.bookkept_climate is not None and not climate.regular:
            booked = bookkept_objective(coeffs, radius, draft, bpto, kpto, self.bookkept_climate, self.bookkeeping,
                                        self.efficiencies, self.env, self.power_limit_w)["objective_toolbox_mw"]
        eta = self.efficiencies.total
        regular = climate.regular
        out = []
        for p, design in enumerate(designs):
            c = {k: v[p] for k, v in core.items()}
            out.append(FarmMetrics(
                method=self.method,
                mode="regular" if regular else "lifetime",
                climate=climate.label,
                n_devices=design.n,
                volume_m3=design.volume,
                p_v_kw_per_m3=float(c["p_v_kw_per_m3"]),
                farm_power_w=float(c["farm_power_w"]),
                farm_power_delivered_w=float(c["farm_power_delivered_w"]),
                device_power_w=c["device_power_w"],
                device_power_delivered_w=eta * c["device_power_w"],
                isolated_device_power_w=c["isolated_device_power_w"],
                q_factor=float(c["q_factor"]),
                device_q_factor=c["device_q_factor"],
                aep_mwh=None if regular else float(c["aep_mwh"]),
                aep_mwh_std=None if regular else float(np.std(c["aep_mwh_by_year"])),
                aep_mwh_by_year=np.zeros(0) if regular else c["aep_mwh_by_year"],
                years=climate.years,
                max_significant_heave_over_draft=float(c["max_significant_heave_over_draft"]),
                device_max_significant_heave_m=c["device_max_significant_heave_m"],
                power_spectrum_w=c["power_spectrum_w"],
                omega=omega,
                efficiency=eta,
                power_limit_w=self.power_limit_w,
                regular_omega=float(omega[0]) if regular else None,
                p_v_std_kw_per_m3=None if pop is None else float(pop.p_v_std_kw_per_m3[p]),
                violations=design.violations(self.bounds),
                design=design,
                sea_state_hs_m=np.zeros(0) if regular else climate.hs,
                sea_state_tp_s=np.zeros(0) if regular else climate.tp,
                sea_state_probability=np.zeros(0) if regular else climate.lifetime_probability,
                sea_state_power_w=np.zeros((0, design.n)) if regular else c["sea_state_power_w"],
                significant_heave_m=np.zeros((0, design.n)) if regular else c["significant_heave_m"],
                objective_toolbox_mw=None if booked is None else float(booked[p]),
            ))
        return out

    def evaluate_designs(self, designs: list[FarmDesign]) -> list[FarmMetrics]:
        """Many designs, batched per device count (one provider call and one solve per group)."""
        results: list[FarmMetrics | None] = [None] * len(designs)
        groups: dict[int, list[int]] = {}
        for i, d in enumerate(designs):
            groups.setdefault(d.n, []).append(i)
        climate = self._climate(None)
        for idx in groups.values():
            for i, m in zip(idx, self._farm_metrics([designs[i] for i in idx], climate, self.omega)):
                results[i] = m
        return results  # type: ignore[return-value]

    def evaluate(self, design: FarmDesign) -> FarmMetrics:
        """All lifetime metrics of one design at the evaluator's site (violations reported, not raised)."""
        return self._farm_metrics([design], self._climate(None), self.omega)[0]

    def evaluate_regular(self, design: FarmDesign, omega: float) -> FarmMetrics:
        """Metrics for a unit-amplitude regular wave of frequency ``omega`` (rad/s).

        ``device_power_w`` is the absorbed mechanical power per device (W) for a
        1 m amplitude wave; the heave metric uses m0 = |xi|^2 / 2.
        """
        climate = ClimateGrid.regular_wave(omega)
        return self._farm_metrics([design], climate, climate.omega)[0]


__all__ = ["ClimateGrid", "FarmEvaluator", "FarmMetrics", "PopulationMetrics", "population_metrics"]


# ----------------------------------------------------------------------------- benchmark
def benchmark(site_id: str = "NAWC24", n_omega: int = 200, population: int = 200,
              layout: str = "near-symmetrical", radius: float = 3.0, draft: float = 0.5) -> list[dict[str, Any]]:
    """Timings of the evaluator (``wecviz bench evaluate``): rows {name, value, unit, note}.

    * MS, one 5-WEC design, ``n_omega`` frequencies, the full site climate (cold caches);
    * MS-MBE, the same design, cold cache (new terms, single-body operators recomputed), warm cache
      (the same layout again) and one device moved (4 new pairs);
    * the batched metrics of ``population`` designs from precomputed hydrodynamics.
    """
    import time

    from wecviz.hydro import cylinder
    from wecviz.hydro.mbe import MSTerms
    from wecviz.hydro.providers import MBEProvider, MSProvider
    from wecviz.sites import load_site

    site = load_site(site_id)
    omega = default_omega(n_omega)
    design = FarmDesign.from_layout(layout, radius=radius, draft=draft)
    climate = ClimateGrid.from_site(site, omega)
    rows: list[dict[str, Any]] = []

    def timed(name: str, fn: Any, note: str = "") -> Any:
        t0 = time.perf_counter()
        value = fn()
        rows.append({"name": name, "value": time.perf_counter() - t0, "unit": "s", "note": note})
        return value

    label = f"{design.n} WECs {layout} R={radius:g} m D={draft:g} m, {n_omega} freqs, {site_id} hist"
    cylinder.clear_cache()
    ms = FarmEvaluator(climate, omega=omega, provider=MSProvider())
    m_ms = timed("MS single design (cold)", lambda: ms.evaluate(design), label)
    cylinder.clear_cache()
    mbe = FarmEvaluator(climate, omega=omega, provider=MBEProvider(MSTerms(), "ms-mbe"))
    m_mbe = timed("MS-MBE single design, cold cache", lambda: mbe.evaluate(design), label)
    timed("MS-MBE single design, warm cache", lambda: mbe.evaluate(design), "same layout again")
    moved = design.replace(x=(design.x[0], design.x[1] + 7.0) + design.x[2:])
    timed("MS-MBE single design, one device moved", lambda: mbe.evaluate(moved), "4 new pairs, rest cached")
    rng = np.random.default_rng(0)
    coeffs = ms.hydrodynamics([radius], [draft], [design.x], [design.y])
    tile = BatchCoefficients(
        omega, *(np.repeat(a, population, axis=0) for a in (coeffs.added_mass, coeffs.radiation_damping,
                                                             coeffs.excitation_force, coeffs.isolated_added_mass,
                                                             coeffs.isolated_damping, coeffs.isolated_force)))
    r = np.full(population, radius)
    d = np.full(population, draft)
    b = rng.uniform(0, 5e5, (population, design.n))
    k = rng.uniform(-5e5, 5e5, (population, design.n))
    timed(f"batched metrics, {population} designs, precomputed hydrodynamics",
          lambda: ms.metrics_from_coefficients(tile, r, d, b, k),
          f"{population} x {n_omega} coupled {design.n}x{design.n} solves + {climate.spectral_weights.shape[0]} "
          f"sea states x {climate.probability.shape[0]} years")
    solve_rows(rows, tile, r, d, b, k)
    rows.append({"name": "MS-MBE vs MS: relative p_v difference", "unit": "-",
                 "value": (m_mbe.p_v_kw_per_m3 - m_ms.p_v_kw_per_m3) / m_ms.p_v_kw_per_m3,
                 "note": f"p_v MS {m_ms.p_v_kw_per_m3:.4g} kW/m^3"})
    return rows


def solve_rows(rows: list[dict[str, Any]], coeffs: BatchCoefficients, radius: np.ndarray, draft: np.ndarray,
               pto_damping: np.ndarray, pto_stiffness: np.ndarray, env: Environment = Environment()) -> None:
    """Append side-by-side timings (best of 5) of the batch's coupled solve: ours vs LAPACK."""
    import time

    from wecviz.dynamics import impedance_matrix

    omega = coeffs.omega
    M, G = body_mass(radius, draft, env), hydrostatic_stiffness(radius, env)
    args = (omega, M, G, coeffs.added_mass, coeffs.radiation_damping)

    def ours() -> np.ndarray:
        return solve_motion(*args, coeffs.excitation_force, pto_damping, pto_stiffness)

    def lapack() -> np.ndarray:
        Z = impedance_matrix(*args, pto_damping, pto_stiffness)
        return np.linalg.solve(Z, coeffs.excitation_force[..., None])[..., 0]

    best = {}
    for name, fn in (("ours", ours), ("lapack", lapack)):
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        best[name] = min(times)
    dev = float(np.max(np.abs(ours() - lapack())) / np.max(np.abs(lapack())))
    n_sys = int(np.prod(coeffs.excitation_force.shape[:-1]))
    rows.append({"name": "coupled solve of the batch: vectorised elimination", "value": best["ours"], "unit": "s",
                 "note": f"{n_sys} systems, building Z included (`dynamics.solve_motion`, best of 5)"})
    rows.append({"name": "coupled solve of the batch: numpy.linalg.solve (LAPACK)", "value": best["lapack"],
                 "unit": "s", "note": f"same systems, same run; max relative difference {dev:.1e}"})


def register_benchmark() -> None:
    """Register :func:`benchmark` as the ``evaluate`` section of ``wecviz bench``."""
    from wecviz.bench import SECTIONS, register

    if "evaluate" in SECTIONS:
        return

    @register("evaluate", "Farm evaluator (dynamics and metrics)")
    def bench_evaluate() -> dict:
        """MS and MS-MBE single designs (5 WECs, 200 omega, NAWC24) and 200 designs batched."""
        import os

        threads = os.environ.get("OPENBLAS_NUM_THREADS", "unset")
        return {"rows": benchmark(),
                "text": "Cold = every cache empty (single-body operators, pair solves); warm = the same layout "
                        "again; batched = `metrics_from_coefficients` on 200 designs sharing precomputed MS "
                        f"coefficients with random controls. OPENBLAS_NUM_THREADS={threads} (on this shared "
                        "2-core machine multi-threaded OpenBLAS was 5-20x slower under load). Physics and the "
                        "MBE accuracy: docs/dynamics.md."}

