"""The reference toolbox's bookkeeping of the objective, one documented switch per deviation.

The seed paper's numbers (Tables 2-4) come from its MATLAB toolbox, whose objective
differs from the physics of :mod:`wecviz.metrics` in the ways below. Each is a switch of
:class:`Bookkeeping`; all off (:data:`PHYSICAL`) gives our physical lifetime mean, all on
(:data:`TOOLBOX`) the toolbox's objective as coded. Derivations and the measured effect
of each switch: docs/optimization.md, "Reproducing the paper's numbers".

With S(omega) our JONSWAP density (m^2 s/rad), d omega_j the frequency widths, p_i(omega)
the absorbed power per unit amplitude^2 (:func:`wecviz.dynamics.absorbed_power`) and
eta the efficiency product, the mean power of device i in sea state s is

    P_is = sum_j p_i(omega_j) a_sj^2 w_sj,   a_sj^2 = 2 c S_s(omega_j) d omega_j,

with c = 1 (physical) or (2 pi)^2 (``spectrum_2pi``: the toolbox takes S(omega) = 2 pi S(f)
where S(f) / 2 pi is right) and w_sj = 1 (physical) or c S_s(omega_j) d omega_j
(``spectrum_squared``: the spectrum weights the power a second time). Year y's farm power is
sum_s p_ys sum_i eta P_is with normalised probabilities, or (``probability_twice``) the
trapezoid integral over the (Hs, Tp) nodes of the unnormalised ksdensity x Gauss-weight
products times eta P_is. The objective is the mean over years, or (``sum_over_years``) the
sum, in MW; p_v divides by n pi R^2 D, or by n pi R^2 2D (``volume_double_draft``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from wecviz.conventions import Environment
from wecviz.dynamics import absorbed_power, body_mass, hydrostatic_stiffness, solve_motion
from wecviz.hydro.providers import BatchCoefficients
from wecviz.metrics import Efficiencies, limit_power, power_per_volume_kw, sea_state_power, yearly_mean_power
from wecviz.sites import SiteClimate, gauss_kde_probabilities
from wecviz.waves import frequency_weights, jonswap_gamma, jonswap_spectrum

Array = Any


@dataclass(frozen=True)
class Bookkeeping:
    """How the objective is booked; every switch False is the physics (:data:`PHYSICAL`).

    Attributes:
        spectrum_2pi: S(omega) = 2 pi S(f) (the toolbox's ``WaveSpectrum``) instead of S(f) / 2 pi,
            i.e. the spectrum times (2 pi)^2.
        spectrum_squared: amplitudes sqrt(2 S d omega) on the forces and then the power weighted
            by S d omega again (the toolbox's ``FD_Model``), instead of once (the paper's Eq. 5).
        uniform_dw: d omega = (omega_max - omega_min) / (n - 1) at every frequency, the ends
            included (the toolbox), instead of trapezoid widths (half a step at the ends).
        probability_twice: ksdensity x Gauss weights left unnormalised and integrated again with
            the trapezoid rule over the nodes (the toolbox's ``joint_prob_dist`` and ``WEC_Dyn``),
            instead of normalised probabilities summed once.
        unclipped_padding: the padded (Hs, Tp) ranges are not clipped at 0 (the toolbox); nodes
            below Hs = 0 are evaluated at |Hs|.
        mass_double_draft: body mass rho pi R^2 2D (the toolbox's ``HydroDyn_Interp``) instead of
            rho pi R^2 D.
        volume_double_draft: p_v divides by n pi R^2 2D (the toolbox's ``OBJ_Calculations``).
        sum_over_years: the objective sums the yearly mean farm powers (the paper's P) instead of
            averaging them.
        row_sum_interactions: added mass and damping row-summed, sum_j A_ij, each device solved
            alone (the toolbox's ``FD_Model``), instead of the coupled N x N solve.
        n_gq: Gauss-Legendre nodes (n_hs, n_tp); the toolbox codes (25, 20), the paper states 20.
    """

    spectrum_2pi: bool = False
    spectrum_squared: bool = False
    uniform_dw: bool = False
    probability_twice: bool = False
    unclipped_padding: bool = False
    mass_double_draft: bool = False
    volume_double_draft: bool = False
    sum_over_years: bool = False
    row_sum_interactions: bool = False
    n_gq: tuple[int, int] = (20, 20)

    def __post_init__(self) -> None:
        n_gq = tuple(int(v) for v in self.n_gq)
        if len(n_gq) != 2 or min(n_gq) < 2:
            raise ValueError(f"Bookkeeping.n_gq must be two node counts >= 2 (n_hs, n_tp), got {self.n_gq!r}")
        object.__setattr__(self, "n_gq", n_gq)

    @classmethod
    def switch_names(cls) -> tuple[str, ...]:
        """The boolean switches, in declaration order."""
        return tuple(f.name for f in fields(cls) if f.type in (bool, "bool"))

    def only(self, name: str) -> Bookkeeping:
        """The physical bookkeeping with just the switch ``name`` taken from ``self``."""
        if name not in (*self.switch_names(), "n_gq"):
            raise ValueError(f"bookkeeping switch: unknown {name!r}; choose one of "
                             f"{', '.join((*self.switch_names(), 'n_gq'))}")
        return replace(PHYSICAL, **{name: getattr(self, name)})


PHYSICAL = Bookkeeping()
"""The physics: our documented metrics (docs/dynamics.md)."""

TOOLBOX = Bookkeeping(**{name: True for name in Bookkeeping.switch_names()}, n_gq=(25, 20))
"""The reference toolbox's objective as coded."""

BOOKKEEPINGS: dict[str, Bookkeeping] = {"physical": PHYSICAL, "toolbox": TOOLBOX}
"""Named bookkeepings accepted by :func:`get_bookkeeping` (and ``--bookkeeping``)."""


def get_bookkeeping(value: str | Bookkeeping) -> Bookkeeping:
    """A :class:`Bookkeeping` from itself or its name (``physical``, ``toolbox``)."""
    if isinstance(value, Bookkeeping):
        return value
    if value not in BOOKKEEPINGS:
        raise ValueError(f"bookkeeping: must be one of {', '.join(BOOKKEEPINGS)}, got {value!r}")
    return BOOKKEEPINGS[value]


@dataclass(frozen=True)
class BookkeptClimate:
    """A site's sea states and per-state weights booked as :class:`Bookkeeping` says.

    Attributes:
        omega: (nw,) rad/s.
        hs_axis, tp_axis: (n_hs,), (n_tp,) node coordinates (m, s), ascending.
        probability: (n_years, n_hs * n_tp), Hs-major; normalised unless ``probability_twice``.
        weights: (n_hs * n_tp, nw): mean power in a sea state = sum_j p(omega_j) weights[s, j]
            (m^2, or m^4 s/rad with ``spectrum_squared``).
        probability_twice: integrate the products over the nodes with the trapezoid rule.
    """

    omega: np.ndarray
    hs_axis: np.ndarray
    tp_axis: np.ndarray
    probability: np.ndarray
    weights: np.ndarray
    probability_twice: bool

    @classmethod
    def from_site(cls, site: SiteClimate, omega: np.ndarray, bookkeeping: Bookkeeping = PHYSICAL) -> BookkeptClimate:
        """Sea states from the site's hourly records (Gauss-KDE) and the booked spectral weights."""
        omega = np.asarray(omega, dtype=float)
        ss = gauss_kde_probabilities(site.hs_hourly, site.tp_hourly, site.year_offsets, bookkeeping.n_gq,
                                     normalise=not bookkeeping.probability_twice,
                                     clip_at_zero=not bookkeeping.unclipped_padding)
        hs = np.abs(ss.hs)
        gamma = jonswap_gamma(hs, ss.tp) if site.gamma is None else np.full(hs.shape, float(site.gamma))
        spectrum = jonswap_spectrum(omega, hs, ss.tp, gamma, site.normalise)  # (ns, nw) m^2 s/rad
        if bookkeeping.spectrum_2pi:
            spectrum = (2 * math.pi) ** 2 * spectrum
        widths = frequency_weights(omega)
        if bookkeeping.uniform_dw:
            steps = np.diff(omega)
            if not np.allclose(steps, steps[0], rtol=1e-9, atol=0.0):
                raise ValueError("omega: uniform_dw bookkeeping needs a uniform frequency grid")
            widths = np.full(omega.shape, (omega[-1] - omega[0]) / (omega.size - 1))
        weights = 2.0 * spectrum * widths
        if bookkeeping.spectrum_squared:
            weights = weights * spectrum * widths
        return cls(omega, ss.hs_axis, ss.tp_axis, ss.probability, weights, bookkeeping.probability_twice)

    def yearly_power(self, sea_state_power_w: np.ndarray) -> np.ndarray:
        """(..., n_years, n) W: each year's booked mean of per-sea-state powers (..., ns, n)."""
        if not self.probability_twice:
            return yearly_mean_power(sea_state_power_w, self.probability)
        n_hs, n_tp = self.hs_axis.size, self.tp_axis.size
        product = self.probability.reshape(-1, n_hs, n_tp, 1) * sea_state_power_w.reshape(
            sea_state_power_w.shape[:-2] + (1, n_hs, n_tp, sea_state_power_w.shape[-1]))
        return np.trapezoid(np.trapezoid(product, self.hs_axis, axis=-3), self.tp_axis, axis=-2)


def bookkept_objective(coeffs: BatchCoefficients, radius: Array, draft: Array, pto_damping: Array,
                       pto_stiffness: Array, climate: BookkeptClimate, bookkeeping: Bookkeeping = PHYSICAL,
                       efficiencies: Efficiencies = Efficiencies(), env: Environment = Environment(),
                       power_limit_w: float | None = None) -> dict[str, np.ndarray]:
    """The objective of P designs booked as ``bookkeeping`` says (numpy).

    Args:
        coeffs: coefficients of P designs with n devices on ``climate.omega``.
        radius, draft: (P,) m.  pto_damping, pto_stiffness: (P, n) N s/m, N/m.
        climate: :meth:`BookkeptClimate.from_site` with the same ``bookkeeping``.
        power_limit_w: optional per-device limit on each sea state's mean absorbed power (W),
            the toolbox's PowerBound.

    Returns:
        ``farm_power_by_year_w`` (P, n_years): delivered yearly farm power as booked (W);
        ``objective_toolbox_mw`` (P,): their sum (``sum_over_years``) or mean, in MW;
        ``p_v_kw_per_m3`` (P,): the same power in kW over the booked volume.
    """
    radius, draft = np.asarray(radius, dtype=float), np.asarray(draft, dtype=float)
    bpto = np.asarray(pto_damping, dtype=float)
    n = bpto.shape[-1]
    mass = body_mass(radius, 2 * draft if bookkeeping.mass_double_draft else draft, env)
    A, B = coeffs.added_mass, coeffs.radiation_damping
    if bookkeeping.row_sum_interactions:
        eye = np.eye(n)
        A, B = A.sum(-1)[..., None] * eye, B.sum(-1)[..., None] * eye
    xi = solve_motion(climate.omega, mass, hydrostatic_stiffness(radius, env), A, B, coeffs.excitation_force,
                      bpto, pto_stiffness)
    per_state = limit_power(sea_state_power(absorbed_power(climate.omega, bpto, xi), climate.weights), power_limit_w)
    farm_by_year = efficiencies.total * climate.yearly_power(per_state).sum(-1)  # (P, n_years) W
    power_w = farm_by_year.sum(-1) if bookkeeping.sum_over_years else farm_by_year.mean(-1)
    volume_draft = 2 * draft if bookkeeping.volume_double_draft else draft
    return {"farm_power_by_year_w": farm_by_year, "objective_toolbox_mw": power_w / 1e6,
            "p_v_kw_per_m3": power_per_volume_kw(power_w, n, radius, volume_draft)}


__all__ = [
    "BOOKKEEPINGS",
    "PHYSICAL",
    "TOOLBOX",
    "Bookkeeping",
    "BookkeptClimate",
    "bookkept_objective",
    "get_bookkeeping",
]
