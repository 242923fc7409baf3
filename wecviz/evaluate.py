"""Batched farm evaluator: designs in, lifetime power metrics out (the GA's and dashboard's hot path).

Pipeline for P designs at once (every step vectorised over designs, frequencies
and sea states): hydrodynamics provider (``ms``, ``ms-mbe``, ``sm-mbe``) ->
coupled equation of motion (one batched complex LU per design and frequency,
:mod:`wecviz.dynamics`) -> absorbed power and heave per frequency -> sea-state
means, power limit, per-year and lifetime means, efficiencies, p_v, q-factor,
worst significant heave, relative heave (to the incident wave at the device) / draft and
PTO stroke (:mod:`wecviz.metrics`). The metrics start from the heave (:func:`motion_metrics`), so
``ms`` can give one large farm's heave directly (:data:`MOTION_MIN_BODIES`), without its coefficients.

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

import json
import math
from dataclasses import dataclass, field, make_dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from wecviz.arrays import array_namespace, as_array, to_numpy
from wecviz.bookkeeping import PHYSICAL, Bookkeeping, BookkeptClimate, bookkept_objective, get_bookkeeping
from wecviz.conventions import HOURS_PER_YEAR, Environment, convention_attrs, default_omega
from wecviz.design import PAPER_BOUNDS, DesignBounds, FarmDesign, Violation
from wecviz.dynamics import (
    absorbed_power,
    body_mass,
    heave_impedance,
    hydrostatic_stiffness,
    isolated_motion,
    solve_motion,
)
from wecviz.files import atomic_path
from wecviz.hydro.interaction import wave_field
from wecviz.hydro.mbe import POPULATION_CHUNK_BYTES, population_chunk
from wecviz.hydro.providers import BatchCoefficients, HydroProvider, MSProvider, Progress, get_provider, overlapping
from wecviz.metrics import (
    Efficiencies,
    annual_energy_mwh,
    interannual_std,
    limit_power,
    power_per_volume_kw,
    q_factor,
    sea_state_power,
    significant_heave,
    worst_significant_heave,
    yearly_mean_power,
)
from wecviz.schema import DIMENSIONS, METRICS, Metric, get_metric, population_metrics_names
from wecviz.waves import frequency_weights, incident_elevation, placed_grid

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
        yearly_weights: (n_years, nw) m^2, year y's mean power = sum_j p(omega_j) W_y(omega_j)
            without a power limit (the site's :meth:`~wecviz.sites.SiteClimate.yearly_weights`).
        lifetime_weights: (nw,) m^2, lifetime mean power = sum_j p(omega_j) W(omega_j) without a
            power limit (the site's :meth:`~wecviz.sites.SiteClimate.lifetime_weights`).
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
    yearly_weights: np.ndarray
    lifetime_weights: np.ndarray
    label: str = ""
    regular: bool = False
    heave_min_probability: float = 1.0 / HOURS_PER_YEAR

    def __post_init__(self) -> None:
        ns, nw = self.spectral_weights.shape
        ny = self.probability.shape[0]
        if (self.omega.shape != (nw,) or self.probability.shape[1:] != (ns,)
                or self.yearly_weights.shape != (ny, nw) or self.lifetime_weights.shape != (nw,)):
            raise ValueError(f"ClimateGrid shapes: omega {self.omega.shape}, spectral_weights "
                             f"{self.spectral_weights.shape}, probability {self.probability.shape}, yearly_weights "
                             f"{self.yearly_weights.shape}, lifetime_weights {self.lifetime_weights.shape}")

    @property
    def lifetime_probability(self) -> np.ndarray:
        """(ns,) mean over years of the sea-state probabilities."""
        return self.probability.mean(axis=0)

    @property
    def heave_mask(self) -> np.ndarray:
        """(ns,) 1.0 for the sea states that count in the worst-heave metric, else 0.0."""
        return (self.lifetime_probability >= self.heave_min_probability).astype(float)

    @cached_property
    def heave_weights(self) -> np.ndarray:
        """(n_active, nw) m^2: the spectral weights of the sea states counted in the worst-heave metric."""
        return self.spectral_weights[self.heave_mask > 0]

    @cached_property
    def worst_heave_weights(self) -> np.ndarray:
        """(n_envelope, nw) m^2: the rows of :attr:`heave_weights` that can set the worst heave.

        A sea state whose weights are nowhere above another counted sea state's (W_s <= W_t at every
        frequency) has the smaller heave variance sum_j W_sj |xi_j|^2 / 2 whatever the motion, so
        it never sets the maximum and is left out (of identical rows the first is kept); the
        maximum over the rest is the maximum over all (e.g. 6 of N46229's 92 counted sea states).
        """
        W = self.heave_weights
        below = np.all(W[:, None, :] <= W[None, :, :], axis=-1)  # below[s, t]: W_s <= W_t everywhere
        equal = np.all(W[:, None, :] == W[None, :, :], axis=-1)
        earlier = np.tri(len(W), k=-1, dtype=bool)  # earlier[s, t]: t < s
        dominated = (below & ~equal | equal & earlier).any(axis=1)
        return W[~dominated]

    @classmethod
    def regular_wave(cls, omega: float) -> ClimateGrid:
        """One unit-amplitude regular wave of frequency ``omega`` (rad/s)."""
        if not (math.isfinite(omega) and omega > 0):
            raise ValueError(f"regular: omega must be a positive frequency in rad/s, got {omega!r}")
        return cls(np.array([float(omega)]), np.ones((1, 1)), np.ones((1, 1)), np.array([math.nan]),
                   np.array([2 * math.pi / omega]), np.array([0]), np.ones((1, 1)), np.ones(1),
                   f"regular wave omega = {omega:g} rad/s", regular=True)

    @classmethod
    def from_site(cls, site: Any, omega: np.ndarray) -> ClimateGrid:
        """Discretise a :class:`wecviz.sites.SiteClimate` on ``omega`` (its own, cached, weights)."""
        omega = np.asarray(omega, dtype=float)
        weights = np.asarray(site.sea_state_weights(omega), dtype=float)  # (ns, nw) m^2
        ss = site.sea_states
        prob = np.atleast_2d(np.asarray(ss.probability, dtype=float))
        years = np.asarray(getattr(site, "year_labels", range(prob.shape[0])))
        label = f"{getattr(site, 'site', 'site')} {getattr(site, 'scenario', '')} {getattr(site, 'method', '')}"
        return cls(omega, weights, prob, np.asarray(ss.hs, float), np.asarray(ss.tp, float), years,
                   np.asarray(site.yearly_weights(omega), dtype=float),
                   np.asarray(site.lifetime_weights(omega), dtype=float), label.strip())


ADAPTIVE_NODES: int = 80
"""Nodes of the ``omega="adaptive"`` grid (accuracy against the 200-point grid: docs/validation.md)."""


def adaptive_omega(site: Any, n: int = ADAPTIVE_NODES, exponent: float = 0.5, floor: float = 0.5) -> np.ndarray:
    """A frequency grid (rad/s) on the default range placed by the site's lifetime weights W(omega).

    :func:`wecviz.waves.placed_grid` of the site's
    :meth:`~wecviz.sites.SiteClimate.lifetime_weights` on a 2001-point uniform grid: denser where
    the sea carries energy, never sparser than ``floor`` allows (device resonances away from the peak).
    """
    lifetime_weights = getattr(site, "lifetime_weights", None)
    if lifetime_weights is None:
        raise ValueError("omega: the 'adaptive' grid needs a site climate (SiteClimate) to place its nodes")
    fine = default_omega(2001)
    return placed_grid(fine, lifetime_weights(fine), n, exponent, floor)


# ----------------------------------------------------------------------------- results
class _PopulationMetricsAPI:
    """Methods of :class:`PopulationMetrics` (its fields come from :data:`wecviz.schema.METRICS`)."""

    def __len__(self) -> int:
        return int(np.shape(self.p_v_kw_per_m3)[0])

    def to_xarray(self) -> Any:
        """xarray Dataset with dims ``design`` and ``device``; units and descriptions in ``attrs``."""
        values = {name: getattr(self, name) for name in population_metrics_names()}
        return metrics_dataset(values, {}, batch=True)


class _FarmMetricsAPI:
    """Methods of :class:`FarmMetrics` (its fields come from :data:`wecviz.schema.METRICS`)."""

    def metric_values(self) -> dict[str, Any]:
        """``{metric name: value}`` for every quantity of the schema (SI units)."""
        return {m.name: getattr(self, m.name) for m in METRICS}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict; keys from the schema (units in the names, docs/dynamics.md); nan -> null."""
        out: dict[str, Any] = {"method": self.method, "mode": self.mode, "climate": self.climate,
                               "n_devices": self.n_devices}
        out.update({m.json_key: json_value(m, getattr(self, m.name)) for m in METRICS
                    if not (m.on_request and getattr(self, m.name) is None)})
        out["violations"] = [v.to_dict() for v in self.violations]
        if self.design is not None:
            out["design"] = self.design.to_dict()
        return _json_safe(out)

    def _attrs(self) -> dict[str, Any]:
        return {"method": self.method, "mode": self.mode, "climate": self.climate}

    def to_xarray(self) -> Any:
        """xarray Dataset with dims ``device``, ``year``, ``omega``, ``sea_state``.

        Every variable carries ``units``, ``long_name`` and ``description``; the dataset's
        ``attrs`` hold the method, mode, climate, the design (JSON), its violations (JSON)
        and the conventions block.
        """
        attrs = self._attrs() | {"n_devices": self.n_devices,
                                 "violations": json.dumps([v.to_dict() for v in self.violations])}
        if self.design is not None:
            attrs["design"] = self.design.to_json()
        return metrics_dataset(self.metric_values(), attrs, batch=False)


def _metric_field(metric: Metric, population: bool) -> tuple[str, Any, Any]:
    kind: Any = np.ndarray if population or metric.dims else float
    if metric.optional:
        return metric.name, kind | None, field(default=None)
    return metric.name, kind, field()


PopulationMetrics = make_dataclass(
    "PopulationMetrics",
    [_metric_field(get_metric(name), population=True) for name in population_metrics_names()],
    bases=(_PopulationMetricsAPI,), kw_only=True,
    namespace={"__module__": __name__,
               "__doc__": """Metrics of P designs (numpy arrays, leading dim P; the GA's results).

    Fields: the metrics of :data:`wecviz.schema.METRICS` marked ``population`` (name, unit,
    dims, description there); optional ones (``p_v_std_kw_per_m3``: sm-mbe only) may be None.
    ``aep_mwh`` and ``aep_mwh_std`` are nan in regular mode.
    """})

FarmMetrics = make_dataclass(
    "FarmMetrics",
    [("method", str, field()), ("mode", str, field()), ("climate", str, field()), ("n_devices", int, field()),
     *(_metric_field(m, population=False) for m in METRICS),
     ("violations", list[Violation], field(default_factory=list)),
     ("design", FarmDesign | None, field(default=None))],
    bases=(_FarmMetricsAPI,), kw_only=True,
    namespace={"__module__": __name__,
               "__doc__": """All metrics of one design (SI units; :meth:`to_dict` gives the documented JSON).

    Fields: ``method``, ``mode`` (``"lifetime"`` or ``"regular"``), ``climate`` (text),
    ``n_devices``, then every quantity of :data:`wecviz.schema.METRICS` (name, unit, dims,
    description there), then ``violations`` and ``design``. A regular wave has no years
    and no sea states: those dimensions are empty and the AEP is None.
    """})


def json_value(metric: Metric, value: Any) -> Any:
    """A quantity's value as JSON (floats, lists of floats, nested lists; None stays None)."""
    if value is None:
        return None
    if metric.integer:
        return [int(v) for v in np.asarray(value).ravel()]
    if not metric.dims:
        return float(value)
    array = np.asarray(value, dtype=float)
    return [float(v) for v in array] if array.ndim == 1 else array.tolist()


def _stack(arrays: list[np.ndarray]) -> np.ndarray:
    """Stack per-design arrays on a new leading axis, padding with nan (designs with fewer devices)."""
    shape = tuple(max(s) for s in zip(*(np.shape(a) for a in arrays)))
    out = np.full((len(arrays), *shape), np.nan)
    for i, a in enumerate(arrays):
        out[(i, *(slice(0, k) for k in np.shape(a)))] = a
    return out


def metrics_dataset(values: dict[str, Any], attrs: dict[str, Any], batch: bool) -> Any:
    """xarray Dataset of schema quantities ``{name: value}`` (a leading ``design`` dim when ``batch``).

    Coordinates (frequency grid, years, sea states) become the coordinates of their
    dimension; None values are left out. ``attrs`` plus the conventions block go to the
    dataset's attrs.
    """
    import xarray as xr  # deferred: xarray (with pandas) doubles the import time of the GA's workers

    lead = ("design",) if batch else ()
    data: dict[str, Any] = {}
    coords: dict[str, Any] = {}
    for name, value in values.items():
        metric = get_metric(name)
        if value is None:
            continue
        if batch and not metric.dims and np.ndim(value) == 0:
            value = np.asarray([value])
        var_attrs = {"units": metric.unit, "long_name": metric.label, "description": metric.description}
        if metric.role == "coordinate":
            coords[metric.variable_name] = (metric.dims, np.asarray(value), var_attrs)
        else:
            data[name] = (lead + metric.dims, np.asarray(value, dtype=float), var_attrs)
    n_device = max((v[1].shape[len(lead) + get_metric(k).dims.index("device")] for k, v in data.items()
                    if "device" in get_metric(k).dims), default=0)
    coords["device"] = ("device", np.arange(n_device), {"long_name": "device", "description": DIMENSIONS["device"]})
    if batch:
        size = max((v[1].shape[0] for v in data.values()), default=0)
        coords["design"] = ("design", np.arange(size), {"long_name": "design", "description": DIMENSIONS["design"]})
    netcdf_attrs = {k: v for k, v in attrs.items() if v is not None}
    return xr.Dataset(data, coords=coords, attrs=netcdf_attrs | convention_attrs())


def batch_to_xarray(results: list[FarmMetrics]) -> Any:
    """One Dataset of a batch of evaluations (:meth:`FarmEvaluator.evaluate_designs`), dim ``design`` first.

    The results share the climate and frequency grid (one evaluator); designs with fewer
    devices are padded with nan along ``device`` (``n_devices`` says how many are real).
    Each design and its violations are in the JSON text variables ``design_json`` and ``violations_json``.
    """
    if not results:
        raise ValueError("results: the batch is empty")
    first = results[0]
    values: dict[str, Any] = {}
    for metric in METRICS:
        if metric.role == "coordinate":
            values[metric.name] = getattr(first, metric.name)
            continue
        per_design = [getattr(r, metric.name) for r in results]
        if all(v is None for v in per_design):
            continue
        values[metric.name] = _stack([np.nan if v is None else np.asarray(v, dtype=float) for v in per_design])
    ds = metrics_dataset(values, first._attrs(), batch=True)
    ds["n_devices"] = ("design", np.array([r.n_devices for r in results]), {"units": "1", "long_name": "devices"})
    ds["design_json"] = ("design", [r.design.to_json() if r.design is not None else "" for r in results],
                    {"description": "the design (FarmDesign JSON)"})
    ds["violations_json"] = ("design", [json.dumps([v.to_dict() for v in r.violations]) for r in results],
                        {"description": "the design's bound violations (JSON list)"})
    return ds


def write_netcdf(dataset: Any, path: str | Path) -> Path:
    """Write ``dataset`` to NetCDF (h5netcdf) atomically (:func:`wecviz.files.atomic_path`)."""
    with atomic_path(path, mkdir=False) as tmp:
        dataset.to_netcdf(tmp, engine="h5netcdf")
    return Path(path)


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

    Solves the coupled and the isolated motions (:mod:`wecviz.dynamics`), then :func:`motion_metrics`.

    Args:
        coeffs: batched coefficients (P designs, n devices) on ``climate.omega``.
        radius, draft: (P,) m.  pto_damping, pto_stiffness: (P, n) N s/m, N/m.
        climate: the discretised climate (or the regular-wave pseudo-climate).
        efficiencies: power-chain efficiencies.  env: fluid (mass and hydrostatics).
        power_limit_w: optional per-device limit on each sea state's mean absorbed power (W).
        detail: as :func:`motion_metrics`.

    The relative heave takes the incident wave at each device centre from
    ``coeffs.incident_elevation`` (attached by :meth:`FarmEvaluator.hydrodynamics`).

    Returns:
        the dict of :func:`motion_metrics`.
    """
    A, B, F = coeffs.added_mass, coeffs.radiation_damping, coeffs.excitation_force
    if coeffs.incident_elevation is None:
        raise ValueError("coeffs: incident_elevation is missing (the relative heave needs the incident wave at "
                         "the bodies); build the coefficients with FarmEvaluator.hydrodynamics or "
                         "BatchCoefficients.with_incident_elevation")
    xp = array_namespace(A, F, radius, draft, pto_damping, pto_stiffness)
    radius, draft = as_array(xp, radius), as_array(xp, draft)
    bpto, kpto = as_array(xp, pto_damping), as_array(xp, pto_stiffness)
    M = body_mass(radius, draft, env)
    G = hydrostatic_stiffness(radius, env)
    xi = solve_motion(climate.omega, M, G, A, B, F, bpto, kpto)
    xi_iso = isolated_motion(climate.omega, M, G, coeffs.isolated_added_mass, coeffs.isolated_damping,
                             coeffs.isolated_force, bpto, kpto)
    return motion_metrics(xi, xi_iso, coeffs.incident_elevation, radius, draft, bpto, climate, efficiencies,
                          power_limit_w, detail)


def motion_metrics(xi: Array, isolated_xi: Array, incident_elevation: Array, radius: Array, draft: Array,
                   pto_damping: Array, climate: ClimateGrid, efficiencies: Efficiencies = Efficiencies(),
                   power_limit_w: float | None = None, detail: bool = True) -> dict[str, Array]:
    """Every metric of P designs from their heave motions (numpy or torch, same namespace out).

    Args:
        xi: (P, nw, n) complex heave amplitudes of the coupled farm (m per m of wave amplitude) on
            ``climate.omega``.  isolated_xi: (P, nw, n) those of each device alone (q-factor).
        incident_elevation: (P, nw, n) complex unit-amplitude incident wave at each device centre
            (:func:`wecviz.waves.incident_elevation`, same phase reference as ``xi``).
        radius, draft: (P,) m.  pto_damping: (P, n) N s/m.
        climate, efficiencies, power_limit_w: as :func:`population_metrics`.
        detail: also return the per-sea-state arrays ``sea_state_power_w``, ``significant_heave_m``
            and ``significant_relative_heave_m``. Without them (the GA's hot path) the yearly means
            use the yearly weights directly when there is no power limit (the same sums,
            reassociated) and the worst heave is taken over the counted sea states only.

    The relative heave is xi - eta_I with eta_I the incident wave at each device centre; the PTO
    stroke is that of a heave PTO against a fixed (sea-bed) reference, i.e. the heave itself.

    Returns:
        dict of arrays: ``xi`` (P, nw, n), ``power_unit`` (P, nw, n) W/m^2, ``device_power_w`` (P, n),
        ``device_power_delivered_w`` (P, n), ``isolated_device_power_w`` (P, n),
        ``device_power_by_year_w`` (P, ny, n), ``farm_power_w`` (P,), ``farm_power_delivered_w``, ``p_v_kw_per_m3``, ``q_factor`` (P,), ``device_q_factor`` (P, n),
        ``aep_mwh`` (P,), ``aep_mwh_by_year`` (P, ny), ``sea_state_power_w`` (P, ns, n) (absorbed, after
        the limit), ``significant_heave_m`` and ``significant_relative_heave_m`` (P, ns, n),
        ``device_max_significant_heave_m`` (P, n), ``max_significant_heave_over_draft`` (P,),
        ``device_max_significant_relative_heave_m`` (P, n), ``max_significant_relative_heave_over_draft`` (P,),
        ``max_significant_pto_stroke_m`` (P,),
        ``power_spectrum_w`` (P, nw, n) (lifetime power density per frequency bin, before any limit).
    """
    omega = climate.omega
    xp = array_namespace(xi, isolated_xi, radius, draft, pto_damping)
    radius, draft, bpto = as_array(xp, radius), as_array(xp, draft), as_array(xp, pto_damping)
    n = bpto.shape[-1]
    p_unit = absorbed_power(omega, bpto, xi)
    p_unit_iso = absorbed_power(omega, bpto, isolated_xi)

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

    def worst_motion(motion: Array) -> tuple[Array | None, Array]:
        """Significant height per sea state (detail only, (P, ns, n)) and its worst over the counted ones (P, n)."""
        if detail:
            height = significant_heave(motion, W)
            return height, xp.amax(height * as_array(xp, climate.heave_mask)[:, None], -2)
        return None, worst_significant_heave(motion, climate.worst_heave_weights)

    heave, device_heave = worst_motion(xi)
    relative, device_relative = worst_motion(xi - as_array(xp, incident_elevation))
    farm_by_year = xp.sum(device_by_year, -1)
    details = {"sea_state_power_w": per_state, "significant_heave_m": heave,
               "significant_relative_heave_m": relative} if detail else {}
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
        "device_max_significant_relative_heave_m": device_relative,
        "max_significant_relative_heave_over_draft": xp.amax(device_relative, -1) / draft,
        "max_significant_pto_stroke_m": xp.amax(device_heave, -1),  # fixed reference: stroke = heave
        "power_spectrum_w": p_unit * as_array(xp, climate.lifetime_weights)[:, None],
    }


# ----------------------------------------------------------------------------- the evaluator
MOTION_MIN_BODIES: int = 20
"""``method="ms"`` evaluates one design of this many devices or more by the motion path
(:meth:`wecviz.hydro.providers.MSProvider.motion`: one GMRES right-hand side per frequency) instead of
coefficients + dynamics: 2.3x faster at N = 20, 3.6x at N = 40, 5.4x at N = 100, no faster at N = 10
(docs/benchmarks.md, "MS cost versus N"). Smaller farms keep the coefficients (and their cache across controls)."""


class FarmEvaluator:
    """Evaluate farm designs at a site with one hydrodynamics provider.

    Args:
        site: a :class:`wecviz.sites.SiteClimate` (or a :class:`ClimateGrid`), or None for
            regular-wave use only.
        method: ``"ms"``, ``"ms-mbe"`` or ``"sm-mbe"`` (ignored when ``provider`` is given). With ``"ms"``,
            one design of :data:`MOTION_MIN_BODIES` devices or more is solved for its heave directly
            (:meth:`~wecviz.hydro.providers.MSProvider.motion`), without the coefficients.
        omega: frequency grid (rad/s), default 200 points in [0.3, 2.0]; ``"adaptive"``:
            :func:`adaptive_omega` of the site (fewer nodes, placed by its lifetime weights).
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

    def __init__(self, site: Any = None, method: str = "sm-mbe", omega: Array | str | None = None,
                 efficiencies: Efficiencies = Efficiencies(), env: Environment = Environment(),
                 power_limit_w: float | None = None, beta: float = 0.0, provider: HydroProvider | None = None,
                 bounds: DesignBounds = PAPER_BOUNDS, bookkeeping: str | Bookkeeping = "physical"):
        if isinstance(omega, str):
            if omega != "adaptive":
                raise ValueError(f"omega: a named grid must be 'adaptive', got {omega!r}")
            omega = adaptive_omega(site)
        self.omega = default_omega() if omega is None else np.asarray(omega, dtype=float)
        frequency_weights(self.omega)  # validates the grid
        self.efficiencies = efficiencies
        self.env = env
        self.power_limit_w = power_limit_w
        limit_power(np.zeros(1), power_limit_w)  # validates the limit
        self.beta = float(beta)
        self.bounds = bounds
        self.chunk_size = 512
        self.memory_bytes = POPULATION_CHUNK_BYTES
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
                      omega: Array | None = None, progress: Progress | None = None) -> BatchCoefficients:
        """Batched coefficients of P layouts from the provider, with the incident wave at the bodies.

        ``progress(done, total)``: frequencies solved, passed to the provider (:class:`HydroProvider`).
        A provider that attaches the incident wave itself (the MBE providers: they need it for the
        phase of F) in this evaluator's environment is trusted with it.
        """
        omega = self.omega if omega is None else omega
        beta = self.beta if beta is None else beta
        coeffs = self.provider.batch(radius, draft, x, y, omega, beta, progress=progress)
        if coeffs.incident_elevation is not None and getattr(self.provider, "env", None) == self.env:
            return coeffs
        if array_namespace(x, y) is np:
            x, y = np.atleast_2d(np.asarray(x, dtype=float)), np.atleast_2d(np.asarray(y, dtype=float))
        return coeffs.with_incident_elevation(incident_elevation(omega, x, y, beta, self.env.depth, self.env.g))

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
        values = {name: to_numpy(core[name]) for name in population_metrics_names() if name in core}
        values["aep_mwh_std"] = interannual_std(to_numpy(core["aep_mwh_by_year"]))
        if c.regular:
            values["aep_mwh"] = values["aep_mwh_std"] = np.full(len(values["p_v_kw_per_m3"]), np.nan)
        else:
            values |= self._booked(coeffs, radius, draft, pto_damping, pto_stiffness)
        return PopulationMetrics(**values, p_v_std_kw_per_m3=pv_std)

    def _booked(self, coeffs: BatchCoefficients, radius: Array, draft: Array, pto_damping: Array,
                pto_stiffness: Array) -> dict[str, np.ndarray]:
        """``objective_toolbox_mw`` and ``p_v_toolbox_kw_per_m3`` (P,) as booked; empty when physical."""
        if self.bookkept_climate is None:
            return {}
        booked = bookkept_objective(coeffs, radius, draft, pto_damping, pto_stiffness, self.bookkept_climate,
                                    self.bookkeeping, self.efficiencies, self.env, self.power_limit_w)
        return {"objective_toolbox_mw": booked["objective_toolbox_mw"],
                "p_v_toolbox_kw_per_m3": booked["p_v_kw_per_m3"]}

    def evaluate_population(self, radius: Array, draft: Array, x: Array, y: Array, pto_damping: Array,
                            pto_stiffness: Array, beta: float | Array | None = None) -> PopulationMetrics:
        """Metrics of P designs: radius, draft (P,) m; x, y, pto_damping, pto_stiffness (P, n).

        numpy in, numpy out. Bounds are not checked here (the optimiser does it).
        Large populations are evaluated in chunks of at most ``self.chunk_size`` designs, fewer
        for large farms (:func:`wecviz.hydro.mbe.population_chunk` within ``self.memory_bytes``,
        default 0.5 GB).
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
        chunk = min(self.chunk_size, population_chunk(n, self.omega.size, self._coefficient_sets(), self.memory_bytes))
        for lo in range(0, P, chunk):
            sl = slice(lo, min(P, lo + chunk))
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

    def _coefficient_sets(self) -> int:
        """Coefficient sets the provider assembles per design: 1, plus the committee members with spread."""
        members = getattr(getattr(self.provider, "terms", None), "members", None)
        return 1 + (len(members()) if getattr(self.provider, "spread", False) and callable(members) else 0)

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

    def _farm_metrics(self, designs: list[FarmDesign], climate: ClimateGrid, omega: np.ndarray,
                      progress: Progress | None = None) -> list[FarmMetrics]:
        """Designs with the same number of devices, evaluated as one population."""
        for d in designs:
            self._check_design(d)
        radius = np.array([d.radius for d in designs])
        draft = np.array([d.draft for d in designs])
        x, y = np.array([d.x for d in designs]), np.array([d.y for d in designs])
        bpto = np.array([d.pto_damping for d in designs])
        kpto = np.array([d.pto_stiffness for d in designs])
        beta = np.array([d.beta for d in designs])
        if self._by_motion(designs, climate):
            core = self._motion_metrics(designs[0], climate, omega, progress)
            pop, booked = None, {}
        else:
            coeffs = self.hydrodynamics(radius, draft, x, y, beta if np.any(beta != beta[0]) else float(beta[0]),
                                        omega, progress).as_double()  # reported numbers: double precision throughout
            core = {k: to_numpy(v) for k, v in population_metrics(coeffs, radius, draft, bpto, kpto, climate,
                                                                 self.efficiencies, self.env,
                                                                 self.power_limit_w).items()}
            pop = self.metrics_from_coefficients(coeffs, radius, draft, bpto, kpto, climate) if coeffs.members else None
            booked = {} if climate.regular else self._booked(coeffs, radius, draft, bpto, kpto)
        regular = climate.regular
        settings = {"efficiency": self.efficiencies.total, "power_limit_w": self.power_limit_w,
                    "regular_omega": float(omega[0]) if regular else None}
        coordinates = {"omega": omega, "years": climate.years, "sea_state_hs_m": climate.hs,
                       "sea_state_tp_s": climate.tp, "sea_state_probability": climate.lifetime_probability}
        out = []
        for p, design in enumerate(designs):
            values = {m.name: core[m.name][p] for m in METRICS if m.name in core} | settings | coordinates
            values["volume_m3"] = design.volume
            values["aep_mwh_std"] = interannual_std(values["aep_mwh_by_year"])
            values["p_v_std_kw_per_m3"] = None if pop is None else pop.p_v_std_kw_per_m3[p]
            values |= {name: booked[name][p] if name in booked else None
                       for name in ("objective_toolbox_mw", "p_v_toolbox_kw_per_m3")}
            if regular:  # one spectral line, no years and no sea states
                values |= {"aep_mwh": None, "aep_mwh_std": None}
                values |= {m.name: np.zeros([0 if d in ("year", "sea_state") else np.shape(values[m.name])[i]
                                             for i, d in enumerate(m.dims)], dtype=np.asarray(values[m.name]).dtype)
                           for m in METRICS if {"year", "sea_state"} & set(m.dims)}
            values = {name: v if v is None or get_metric(name).dims else float(v) for name, v in values.items()}
            out.append(FarmMetrics(method=self.method, mode="regular" if regular else "lifetime",
                                   climate=climate.label, n_devices=design.n, violations=design.violations(self.bounds),
                                   design=design, **values))
        return out

    def _by_motion(self, designs: list[FarmDesign], climate: ClimateGrid) -> bool:
        """Whether these designs take the motion path: one design of at least :data:`MOTION_MIN_BODIES` devices,
        no overlap, the local ``ms`` provider, and no bookkeeping that needs the coefficients."""
        design = designs[0]
        return (len(designs) == 1 and design.n >= MOTION_MIN_BODIES and isinstance(self.provider, MSProvider)
                and self.provider.client is None and (climate.regular or self.bookkept_climate is None)
                and not overlapping(np.array([design.radius]), np.array([design.x]), np.array([design.y]))[0])

    def _motion_metrics(self, design: FarmDesign, climate: ClimateGrid, omega: np.ndarray,
                        progress: Progress | None) -> dict[str, np.ndarray]:
        """:func:`motion_metrics` of one design from its MS heave (:meth:`MSProvider.motion`), as a population of one."""
        radius, draft = np.array([design.radius]), np.array([design.draft])
        x, y = np.array([design.x], dtype=float), np.array([design.y], dtype=float)
        bpto, kpto = np.array([design.pto_damping], dtype=float), np.array([design.pto_stiffness], dtype=float)
        M, G = body_mass(radius, draft, self.env), hydrostatic_stiffness(radius, self.env)
        z_mech = heave_impedance(omega[:, None], M, G, 0.0, 0.0, bpto, kpto)  # (nw, n): no hydrodynamic terms
        provider: MSProvider = self.provider  # type: ignore[assignment]
        xi = provider.motion(design.radius, design.draft, x[0], y[0], omega, design.beta, z_mech, progress)
        iso = provider.isolated(design.radius, design.draft,
                                provider.layout_truncation(design.radius, design.draft, x[0], y[0], omega), omega)
        xi_iso = isolated_motion(omega, M, G, *(term[None] for term in iso), bpto, kpto)
        eta = incident_elevation(omega, x, y, design.beta, self.env.depth, self.env.g)
        return motion_metrics(xi[None], xi_iso, eta, radius, draft, bpto, climate, self.efficiencies,
                              self.power_limit_w)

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

    def evaluate(self, design: FarmDesign, progress: Progress | None = None) -> FarmMetrics:
        """All lifetime metrics of one design at the evaluator's site (violations reported, not raised).

        ``progress(done, total)``: optional, called as the provider solves the frequencies (from its
        worker threads; for ``ms`` after each frequency or chunk); raising in it stops the evaluation.
        """
        return self._farm_metrics([design], self._climate(None), self.omega, progress)[0]

    def evaluate_regular(self, design: FarmDesign, omega: float) -> FarmMetrics:
        """Metrics for a unit-amplitude regular wave of frequency ``omega`` (rad/s).

        ``device_power_w`` is the absorbed mechanical power per device (W) for a
        1 m amplitude wave; the heave metric uses m0 = |xi|^2 / 2.
        """
        climate = ClimateGrid.regular_wave(omega)
        return self._farm_metrics([design], climate, climate.omega)[0]

    def wall_relative_heave(self, design: FarmDesign, climate: ClimateGrid | None = None,
                            n_points: int = 36) -> np.ndarray:
        """Exact check of the relative-heave metric: eta is the MS free surface on each device's wall.

        The metric (``device_max_significant_relative_heave_m``) takes the incident wave at the
        device centre; here eta = incident + scattered + radiated (:func:`wecviz.hydro.interaction.wave_field`,
        one MS solve per frequency, the coupled motions of the evaluator's provider) at ``n_points``
        points just outside each wall. Returns (n,) m: the worst significant relative heave height
        over the counted sea states and the wall points of each device. Seconds to minutes: a check
        of a chosen design, not for the GA.
        """
        self._check_design(design)
        c = self._climate(climate)
        n = design.n
        coeffs = self.hydrodynamics([design.radius], [design.draft], [design.x], [design.y], design.beta, c.omega)
        xi = population_metrics(coeffs, np.array([design.radius]), np.array([design.draft]),
                                np.array([design.pto_damping]), np.array([design.pto_stiffness]), c,
                                self.efficiencies, self.env, detail=False)["xi"][0]  # (nw, n)
        theta = np.linspace(0.0, 2.0 * math.pi, n_points, endpoint=False)
        r = design.radius * (1.0 + 1e-6)  # wave_field is NaN on and inside the footprint
        gx = (np.asarray(design.x)[:, None] + r * np.cos(theta)).ravel()
        gy = (np.asarray(design.y)[:, None] + r * np.sin(theta)).ravel()
        wall = np.stack([wave_field(design.radius, design.draft, design.x, design.y, float(w), design.beta, xi[j],
                                    gx, gy, env=self.env) for j, w in enumerate(c.omega)])  # (nw, n * points)
        relative = np.repeat(xi, n_points, axis=1) - wall
        height = significant_heave(relative, c.heave_weights)  # (counted sea states, n * points)
        return height.reshape(-1, n, n_points).max(axis=(0, 2))


__all__ = ["ADAPTIVE_NODES", "MOTION_MIN_BODIES", "ClimateGrid", "FarmEvaluator", "FarmMetrics", "PopulationMetrics",
           "adaptive_omega", "batch_to_xarray", "json_value", "metrics_dataset", "motion_metrics", "population_metrics",
           "write_netcdf"]

