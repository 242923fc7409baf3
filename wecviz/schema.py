"""The results schema: every reported quantity of a farm evaluation, declared once.

Each :class:`Metric` names one field of :class:`wecviz.evaluate.FarmMetrics` (and,
where ``population`` is set, of :class:`wecviz.evaluate.PopulationMetrics`): its
SI unit, its dimensions for one design, a description, and the text a table or a
dashboard card shows (``label``, ``display_unit``, ``display_scale``). The
dataclass fields, ``to_dict``/JSON, the CLI table, the study records
(``study`` set) and the xarray/NetCDF export are all derived from :data:`METRICS`;
adding a metric means adding one entry here and computing it in
:func:`wecviz.evaluate.population_metrics`.

Dimensions (one design): ``device`` (n), ``year`` (the site's years), ``omega``
(the frequency grid), ``sea_state`` (the climate's sea states). A population or a
batch adds a leading ``design`` dimension.

Roles: ``metric`` (a computed result), ``coordinate`` (the labels of a dimension:
frequencies, years, sea states) and ``setting`` (an input echoed in the result,
such as the power limit).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DIMENSIONS", "METRICS", "Metric", "get_metric", "population_metrics_names", "study_metric_names"]

DIMENSIONS: dict[str, str] = {
    "design": "index of the design in a population or batch",
    "device": "index of the device (WEC) in the design",
    "year": "year label of the site climate",
    "omega": "wave frequency (rad/s)",
    "sea_state": "index of the sea state (Hs, Tp) of the site climate",
}
"""Every dimension a metric may have, with its meaning."""

ROLES = ("metric", "coordinate", "setting")


@dataclass(frozen=True)
class Metric:
    """One reported quantity.

    Attributes:
        name: attribute name on FarmMetrics / PopulationMetrics.
        unit: SI unit text (``"1"`` for dimensionless).
        dims: dimensions for one design (a subset of :data:`DIMENSIONS`, without ``design``).
        description: one sentence, the definition.
        label: short display text (CLI table rows, dashboard cards).
        display_unit: unit of the displayed value (``unit`` when empty).
        display_scale: displayed value = SI value * display_scale (e.g. 1e-3 for W -> kW).
        key: JSON key (``name`` when empty).
        role: ``metric``, ``coordinate`` or ``setting``.
        optional: the value may be None (absent, e.g. no AEP for a regular wave).
        population: also a field of PopulationMetrics (the optimiser's per-design results).
        study: kept in the metrics of study result records.
        integer: integer values (JSON ints).
        index: a coordinate that labels its (single) dimension: exported under the dimension's name.
        on_request: computed only when asked for (e.g. ``bookkeeping="toolbox"``); its JSON key is
            left out, rather than null, when it was not asked for.
    """

    name: str
    unit: str
    dims: tuple[str, ...]
    description: str
    label: str
    display_unit: str = ""
    display_scale: float = 1.0
    key: str = ""
    role: str = "metric"
    optional: bool = False
    population: bool = False
    study: bool = False
    integer: bool = False
    index: bool = False
    on_request: bool = False

    def __post_init__(self) -> None:
        unknown = [d for d in self.dims if d not in DIMENSIONS or d == "design"]
        if unknown:
            raise ValueError(f"Metric {self.name}: dims {unknown} not in {sorted(set(DIMENSIONS) - {'design'})}")
        if self.role not in ROLES:
            raise ValueError(f"Metric {self.name}: role must be one of {ROLES}, got {self.role!r}")
        if self.on_request and not self.optional:
            raise ValueError(f"Metric {self.name}: an on_request metric must be optional")
        if self.index and (self.role != "coordinate" or len(self.dims) != 1):
            raise ValueError(f"Metric {self.name}: an index must be a coordinate with one dimension")

    @property
    def variable_name(self) -> str:
        """The name of this quantity in an xarray Dataset (the dimension's name for an index)."""
        return self.dims[0] if self.index else self.name

    @property
    def json_key(self) -> str:
        """The key of this quantity in the JSON of an evaluation."""
        return self.key or self.name

    @property
    def shown_unit(self) -> str:
        """The unit of the displayed value ('' for dimensionless quantities)."""
        unit = self.display_unit or self.unit
        return "" if unit == "1" else unit

    def display(self, value: float) -> float:
        """The SI ``value`` in the display unit."""
        return value * self.display_scale


METRICS: tuple[Metric, ...] = (
    Metric("volume_m3", "m^3", (), "submerged volume of the farm, n pi R^2 D", "submerged volume"),
    Metric("p_v_kw_per_m3", "kW/m^3", (), "delivered lifetime mean power per submerged volume (the paper's p_v)",
           "p_v (delivered)", population=True, study=True),
    Metric("p_v_std_kw_per_m3", "kW/m^3", (), "committee standard deviation of p_v (sm-mbe only)",
           "p_v committee std", optional=True, population=True, study=True),
    Metric("farm_power_w", "W", (), "lifetime mean absorbed power of the farm, before efficiencies",
           "farm power absorbed", "kW", 1e-3, population=True, study=True),
    Metric("farm_power_delivered_w", "W", (), "lifetime mean power delivered, after eta_pcc eta_oa eta_t",
           "farm power delivered", "kW", 1e-3, population=True, study=True),
    Metric("device_power_w", "W", ("device",), "lifetime mean absorbed power of each device",
           "power absorbed", "kW", 1e-3, population=True, study=True),
    Metric("device_power_delivered_w", "W", ("device",), "lifetime mean delivered power of each device",
           "power delivered", "kW", 1e-3, population=True),
    Metric("isolated_device_power_w", "W", ("device",),
           "lifetime mean absorbed power of each device alone with the same control", "power in isolation", "kW",
           1e-3),
    Metric("q_factor", "1", (), "farm absorbed power over the sum of the devices' power in isolation",
           "q-factor", population=True, study=True),
    Metric("device_q_factor", "1", ("device",), "each device's absorbed power over its power in isolation",
           "q", population=True, study=True),
    Metric("aep_mwh", "MWh/yr", (), "delivered annual energy, lifetime mean (absent for a regular wave)",
           "AEP", optional=True, population=True, study=True),
    Metric("aep_mwh_std", "MWh/yr", (), "inter-annual standard deviation of the delivered annual energy",
           "AEP inter-annual std", optional=True, population=True),
    Metric("aep_mwh_by_year", "MWh/yr", ("year",), "delivered annual energy of each year", "AEP by year"),
    Metric("years", "1", ("year",), "year labels of the site climate", "year", role="coordinate", integer=True,
           index=True),
    Metric("max_significant_heave_over_draft", "1", (),
           "worst significant heave height 4 sqrt(m0) over the devices and the sea states of lifetime probability "
           ">= 1 h/yr, over the draft", "worst significant heave/D", population=True, study=True),
    Metric("device_max_significant_heave_m", "m", ("device",),
           "worst significant heave height of each device over the counted sea states", "max Hs heave"),
    Metric("max_significant_relative_heave_over_draft", "1", (),
           "worst significant height 4 sqrt(m0) of the heave relative to the incident wave at the device centre, "
           "xi - eta_I, over the devices and the counted sea states, over the draft",
           "worst relative heave/D", population=True, study=True),
    Metric("device_max_significant_relative_heave_m", "m", ("device",),
           "worst significant relative heave height (xi - eta_I) of each device over the counted sea states",
           "max Hs rel. heave"),
    Metric("max_significant_pto_stroke_m", "m", (),
           "worst significant PTO stroke 4 sqrt(m0) (crest-to-trough travel of a heave PTO against a fixed "
           "reference, equal to the heave) over the devices and the counted sea states", "worst significant stroke",
           population=True, study=True),
    Metric("objective_toolbox_mw", "MW", (),
           "the paper's objective P as the reference toolbox books it: the sum over the years of the yearly mean "
           "delivered farm power (docs/optimization.md, 'Reproducing the paper's numbers')", "objective (toolbox P)",
           optional=True, on_request=True, population=True, study=True),
    Metric("p_v_toolbox_kw_per_m3", "kW/m^3", (),
           "the paper's p_v as the reference toolbox books it: objective_toolbox_mw over the booked volume "
           "(n pi R^2 2D)", "p_v (toolbox)", optional=True, on_request=True, population=True, study=True),
    Metric("efficiency", "1", (), "power-chain efficiency eta_pcc eta_oa eta_t", "efficiency", role="setting"),
    Metric("power_limit_w", "W", (), "per-device limit on each sea state's mean absorbed power",
           "power limit", "kW", 1e-3, role="setting", optional=True),
    Metric("regular_omega", "rad/s", (), "frequency of the unit-amplitude regular wave (regular mode only)",
           "regular wave frequency", key="regular_omega_rad_per_s", role="setting", optional=True),
    Metric("omega", "rad/s", ("omega",), "the frequency grid", "omega", key="omega_rad_per_s", role="coordinate",
           index=True),
    Metric("power_spectrum_w", "W", ("omega", "device"),
           "lifetime absorbed power of each frequency bin and device, before any power limit", "power spectrum",
           "kW", 1e-3),
    Metric("sea_state_hs_m", "m", ("sea_state",), "significant wave height of each sea state", "Hs",
           role="coordinate"),
    Metric("sea_state_tp_s", "s", ("sea_state",), "peak period of each sea state", "Tp", role="coordinate"),
    Metric("sea_state_probability", "1", ("sea_state",), "lifetime probability of each sea state", "probability",
           role="coordinate"),
    Metric("sea_state_power_w", "W", ("sea_state", "device"),
           "mean absorbed power of each device in each sea state, after the power limit", "sea-state power", "kW",
           1e-3),
    Metric("significant_heave_m", "m", ("sea_state", "device"),
           "significant heave height 4 sqrt(m0) of each device in each sea state", "significant heave"),
    Metric("significant_relative_heave_m", "m", ("sea_state", "device"),
           "significant height 4 sqrt(m0) of the relative heave xi - eta_I of each device in each sea state",
           "significant relative heave"),
)
"""Every quantity of an evaluation, in the order of its JSON."""

_BY_NAME = {m.name: m for m in METRICS}
if len(_BY_NAME) != len(METRICS):
    raise RuntimeError("wecviz.schema: duplicate metric names")


def get_metric(name: str) -> Metric:
    """The declaration of the quantity called ``name``."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(f"metric: {name!r} is not one of {', '.join(_BY_NAME)}") from None


def population_metrics_names() -> tuple[str, ...]:
    """Fields of PopulationMetrics, in schema order."""
    return tuple(m.name for m in METRICS if m.population)


def study_metric_names() -> tuple[str, ...]:
    """Metrics kept in study result records (the spectra are left out to keep files small)."""
    return tuple(m.name for m in METRICS if m.study)
