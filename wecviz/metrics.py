"""Farm performance metrics from per-frequency power and motions (numpy or torch).

Irregular seas are linear superpositions: a sea state s with one-sided
amplitude spectrum S_s(omega) (m^2 s/rad) gives each frequency bin a component
of amplitude^2 = 2 S_s(omega_j) d omega_j, so with the *spectral weights*
``W_s(omega_j) = 2 S_s(omega_j) d omega_j`` (m^2; trapezoid widths d omega_j from
:func:`wecviz.waves.frequency_weights`, as returned by
:meth:`wecviz.sites.SiteClimate.sea_state_weights`)

    mean power of device i in sea state s   P_is = sum_j p_i(omega_j) W_s(omega_j)    (the paper's Eq. 5)
    heave variance                           m0_is = sum_j 1/2 |xi_i(omega_j)|^2 W_s(omega_j)
    significant heave (height)               H_is = 4 sqrt(m0_is)                       (m)
    relative heave                           the same with xi_i - eta_I,i (eta_I: incident wave at the device)

Year y has sea-state probabilities p_ys (each year summing to 1); the
mean power of year y is sum_s p_ys min(P_is, P_limit) and the lifetime mean is
the mean over years (the paper's p_a before efficiencies). ``P_limit`` is the
optional per-device power limit per sea state (the reference toolbox's
PowerBound: a rated power that clips each sea state's mean power).

Delivered power multiplies by eta_pcc eta_oa eta_t (:class:`Efficiencies`);
the paper's objective is p_v = p_a / (n pi R^2 D) with p_a the *delivered*
lifetime mean power; it is reported in kW/m^3. AEP is the delivered mean power
times 8760 h (MWh/yr). The q-factor is the farm's absorbed power over the sum
of the same devices' power in isolation with the same control.

All functions take leading batch dimensions and work on numpy arrays or torch
tensors (see :func:`wecviz.arrays.array_namespace`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wecviz.arrays import array_namespace, as_array
from wecviz.conventions import HOURS_PER_YEAR

Array = Any


@dataclass(frozen=True)
class Efficiencies:
    """Power-chain efficiencies (the seed paper's Table 1), each in (0, 1].

    Attributes:
        pcc: power conversion chain eta_pcc.
        oa: operational availability eta_oa.
        t: transmission eta_t.
    """

    pcc: float = 0.8
    oa: float = 0.95
    t: float = 0.98

    def __post_init__(self) -> None:
        for name in ("pcc", "oa", "t"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0 < value <= 1):
                raise ValueError(f"Efficiencies.{name} must be in (0, 1], got {value!r}")

    @property
    def total(self) -> float:
        """eta_pcc eta_oa eta_t (0.7448 by default)."""
        return self.pcc * self.oa * self.t


def sea_state_power(power_unit: Array, spectral_weights: Array) -> Array:
    """Mean power per sea state P_is = sum_j p_i(omega_j) W_s(omega_j).

    Args:
        power_unit: (..., nw, n) W per m^2 of wave amplitude.
        spectral_weights: (ns, nw) m^2.

    Returns:
        (..., ns, n) W.
    """
    return _frequency_sums(power_unit, spectral_weights).swapaxes(-1, -2)


def _frequency_sums(values: Array, weights: Array) -> Array:
    """sum_j values[..., j, i] weights[s, j] as (..., n, ns), for values (..., nw, n) and weights (ns, nw).

    numpy: one GEMM of every (design, device) row, frequencies contiguous, against weights^T
    (a batched matmul of (nw, n) blocks makes one small product per design: 2x slower at 200 designs).
    """
    xp = array_namespace(values, weights)
    W = as_array(xp, weights)
    if xp is not np:
        return xp.swapaxes(values, -1, -2) @ xp.swapaxes(W, -1, -2)
    rows = np.ascontiguousarray(np.swapaxes(values, -1, -2))  # (..., n, nw)
    return (rows.reshape(-1, rows.shape[-1]) @ W.T).reshape(*rows.shape[:-1], W.shape[0])


def significant_heave(xi: Array, spectral_weights: Array) -> Array:
    """Significant heave height 4 sqrt(m0) per sea state and device (m).

    Args:
        xi: (..., nw, n) complex heave per m of wave amplitude.
        spectral_weights: (ns, nw) m^2.

    Returns:
        (..., ns, n) m.
    """
    xp = array_namespace(xi, spectral_weights)
    return _height(xp, _heave_variance(xp, xi, spectral_weights, sea_states_last=False))


def worst_significant_heave(xi: Array, spectral_weights: Array) -> Array:
    """The largest significant heave height over the sea states, per device (m).

    The same numbers as ``significant_heave(xi, W).max(-2)`` without forming the heights: the
    variances m0 are formed sea states last (a contiguous maximum) and the square root taken of
    the largest only. Args as :func:`significant_heave`; returns (..., n) m.
    """
    xp = array_namespace(xi, spectral_weights)
    return _height(xp, xp.amax(_heave_variance(xp, xi, spectral_weights, sea_states_last=True), -1))


def _heave_variance(xp: Any, xi: Array, spectral_weights: Array, sea_states_last: bool) -> Array:
    """m0 = 1/2 sum_j W_sj |xi_j|^2 (m^2): (..., ns, n), or (..., n, ns) with ``sea_states_last``."""
    squared = xp.abs(xi) ** 2
    if sea_states_last:
        return 0.5 * _frequency_sums(squared, spectral_weights)
    return 0.5 * (as_array(xp, spectral_weights) @ squared)


def _height(xp: Any, m0: Array) -> Array:
    """4 sqrt(m0) (m) of heave variances m0 (m^2)."""
    # a floor far below any physical variance keeps the torch gradient of sqrt finite at m0 = 0
    floor = 1e-300
    m0 = np.maximum(m0, floor) if xp is np else xp.clamp(m0, min=floor)
    return 4.0 * xp.sqrt(m0)


RELATIVE_HEAVE_LIMIT: float = 1.0
"""Plausibility limit on the worst significant relative heave height over the draft (-): at 1 the
bottom of the float leaves the water in exp(-8) = 3.4e-4 of the wave cycles
(:func:`emergence_probability`) of the worst counted sea state; above it linear theory fails."""


def emergence_probability(relative_heave_over_draft: Array) -> Array:
    """Share of wave cycles whose relative-motion crest exceeds the draft (the bottom emerges).

    For a narrow-band Gaussian relative motion of variance m0 the crests are Rayleigh-distributed,
    P(crest > D) = exp(-D^2 / (2 m0)); with the significant height H = 4 sqrt(m0) and L = H / D this
    is exp(-8 / L^2) (0 for L = 0). The same share submerges a top with freeboard equal to the draft.
    """
    xp = array_namespace(relative_heave_over_draft)
    ratio = as_array(xp, relative_heave_over_draft)
    with np.errstate(divide="ignore"):
        return xp.exp(-8.0 / ratio**2)


def limit_power(sea_state_power_w: Array, limit_w: float | None) -> Array:
    """Clip each sea state's mean power at the per-device limit (W); ``None`` = no limit."""
    if limit_w is None:
        return sea_state_power_w
    if not (math.isfinite(limit_w) and limit_w > 0):
        raise ValueError(f"power limit must be a finite positive power in W, got {limit_w!r}")
    xp = array_namespace(sea_state_power_w)
    if xp is np:
        return np.minimum(sea_state_power_w, limit_w)
    return xp.clamp(sea_state_power_w, max=limit_w)


def yearly_mean_power(sea_state_power_w: Array, probability: Array) -> Array:
    """Mean power of each year, sum_s p_ys P_is.

    Args:
        sea_state_power_w: (..., ns, n) W.
        probability: (n_years, ns), each row summing to 1.

    Returns:
        (..., n_years, n) W.
    """
    xp = array_namespace(sea_state_power_w, probability)
    return as_array(xp, probability) @ sea_state_power_w


def q_factor(device_power_w: Array, isolated_power_w: Array) -> tuple[Array, Array]:
    """Farm and per-device q-factors.

    Args:
        device_power_w: (..., n) power of each device in the farm (W).
        isolated_power_w: (..., n) power of each device alone with the same control (W).

    Returns:
        (q (...), q_device (..., n)): sum(device) / sum(isolated) and the ratios per device;
        nan where the isolated power is zero (no PTO damping).
    """
    xp = array_namespace(device_power_w, isolated_power_w)
    total_iso = xp.sum(isolated_power_w, -1)
    # no power in isolation (B_pto = 0): q is undefined -> nan, without a division warning
    q = xp.where(total_iso > 0, xp.sum(device_power_w, -1) / xp.where(total_iso > 0, total_iso, 1.0), math.nan)
    q_dev = xp.where(isolated_power_w > 0,
                     device_power_w / xp.where(isolated_power_w > 0, isolated_power_w, 1.0), math.nan)
    return q, q_dev


def power_per_volume_kw(power_w: Array, n: int, radius: Array, draft: Array) -> Array:
    """p_v = P / (n pi R^2 D) in kW/m^3 (P in W, R and D in m)."""
    return power_w / (n * math.pi * radius**2 * draft) / 1000.0


def annual_energy_mwh(power_w: Array) -> Array:
    """Annual energy (MWh/yr) of a mean power (W): P * 8760 h / 1e6."""
    return power_w * (HOURS_PER_YEAR / 1.0e6)


def interannual_std(by_year: np.ndarray) -> np.ndarray:
    """Standard deviation over the last axis (years) of a yearly quantity, e.g. the AEP (MWh/yr)."""
    return np.std(by_year, axis=-1)


__all__ = [
    "RELATIVE_HEAVE_LIMIT",
    "Efficiencies",
    "annual_energy_mwh",
    "emergence_probability",
    "interannual_std",
    "limit_power",
    "power_per_volume_kw",
    "q_factor",
    "sea_state_power",
    "significant_heave",
    "worst_significant_heave",
    "yearly_mean_power",
]
