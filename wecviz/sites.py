"""Site wave climates: the four USGS sites, per-year sea-state probabilities, lifetime weights.

A :class:`SiteClimate` holds a site's hourly (Hs, Tp) records split into years and
builds from them

* ``sea_states``: nodes (Hs, Tp) and per-year probabilities (each row sums to 1), by
  ``gauss-kde`` (the seed paper's way) or ``scatter`` (IEC TS 62600-101 style);
* ``lifetime_weights(omega)``: W (m^2) such that, for a linear farm model, the lifetime
  mean power is ``sum_w P_unit(w) W(w)`` with P_unit the power for unit wave amplitude;
* ``sea_state_spectra`` / ``sea_state_weights`` for non-linear paths (power and motion
  limits) that cannot collapse onto W.

Data: the package reads only its own ``data/sites/`` (written by :mod:`wecviz.site_archive`),
never the external source folder. Years are consecutive blocks of 8760 hours; the
partial last block is dropped. Bring-your-own data: :func:`load_csv_site`.

Probability methods (see ``docs/sites.md``):

``gauss-kde``
    Per year, a bivariate Gaussian product-kernel density of (Hs, Tp) with MATLAB
    ``ksdensity``'s normal-reference bandwidth per axis, h = sigma n^(-1/6) with
    sigma = MAD / 0.6745 (MAD: median absolute deviation from the median), evaluated at
    the tensor Legendre-Gauss nodes (n_gq per axis) over the data range of all years
    padded by 0.5 (m, s) on each side (the lower ends clipped at 0), times the tensor
    quadrature weights, then **normalised so that each year's probabilities sum to 1**.
    The reference toolbox does not normalise and later integrates the weighted values a
    second time with ``trapz``; we do not copy this.
``scatter``
    Per year, hour counts in bins [i dHs, (i+1) dHs) x [j dTp, (j+1) dTp) (default
    0.5 m x 1 s) divided by the year's hours; nodes at the bin centres.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
from dataclasses import dataclass, field
from functools import cache, cached_property, lru_cache
from os import PathLike
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wecviz import site_archive
from wecviz.conventions import HOURS_PER_YEAR, Environment, default_omega
from wecviz.resources import data_path
from wecviz.waves import (
    frequency_weights,
    jonswap_energy_flux,
    jonswap_gamma,
    jonswap_in_grid_fraction,
    jonswap_m0_ratio,
    jonswap_spectrum,
)

DATA_DIR: Path = data_path("sites")
"""The package's site data folder (``data/sites``, see :mod:`wecviz.resources`)."""

SITE_IDS: tuple[str, ...] = tuple(site_archive.SITES)
"""The four sites of the seed paper (their regions: :data:`wecviz.site_archive.SITES`)."""
SCENARIOS: tuple[str, ...] = tuple(site_archive.SCENARIOS)
METHODS: tuple[str, ...] = ("gauss-kde", "scatter")
KDE_PADDING: tuple[float, float] = (0.5, 0.5)
"""Padding of the data range (Hs in m, Tp in s) for the Legendre-Gauss nodes."""
CSV_TP_RANGE: tuple[float, float] = (1.0, 30.0)
"""Open interval (s) accepted for Tp in user CSV files."""
CSV_HS_MAX: float = 30.0
"""Largest Hs (m) accepted in user CSV files: 1.5 x the largest buoy-measured Hs (about 19 m); above is a unit error."""
CSV_MIN_RECORDS: int = 24
_HOURS = int(HOURS_PER_YEAR)


class SiteDataError(ValueError):
    """Bad site data (user CSV or corrupted package data); the message names the line/field."""


# ---------------------------------------------------------------------------
# Sea states and probabilities
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SeaStates:
    """Sea-state nodes and per-year probabilities.

    The nodes are the tensor product of ``hs_axis`` (n_h,) and ``tp_axis`` (n_t,), flattened
    Hs-major: ``hs[i * n_t + j] = hs_axis[i]``, ``tp[i * n_t + j] = tp_axis[j]``.

    Attributes:
        method: ``gauss-kde`` or ``scatter``.
        hs_axis, tp_axis: node coordinates along each axis (m, s).
        hs, tp: (ns,) node coordinates (m, s), ns = n_h * n_t.
        probability: (n_years, ns), each row sums to 1 (unless built with ``normalise=False``).
        hs_edges, tp_edges: bin edges (scatter) or integration limits (gauss-kde), m and s.
        bandwidth: (n_years, 2) kernel bandwidths (m, s) for gauss-kde, None for scatter.
    """

    method: str
    hs_axis: NDArray
    tp_axis: NDArray
    probability: NDArray
    hs_edges: NDArray
    tp_edges: NDArray
    bandwidth: NDArray | None = None

    @property
    def hs(self) -> NDArray:
        return np.repeat(self.hs_axis, len(self.tp_axis))

    @property
    def tp(self) -> NDArray:
        return np.tile(self.tp_axis, len(self.hs_axis))

    @property
    def occupied(self) -> NDArray:
        """(ns,) True where some year has a non-zero probability (empty scatter bins are False)."""
        return np.any(self.probability > 0, axis=0)

    @property
    def n_years(self) -> int:
        return self.probability.shape[0]

    def matrix(self, year: int | None = None) -> NDArray:
        """Probability matrix (n_h, n_t) of one year (0-based), or the mean over years if None."""
        p = self.probability.mean(axis=0) if year is None else self.probability[year]
        return p.reshape(len(self.hs_axis), len(self.tp_axis))


def _robust_sigma(values: NDArray, resolution: float) -> float:
    """MATLAB ksdensity's scale estimate MAD/0.6745; falls back to the std, then the data resolution."""
    sigma = float(np.median(np.abs(values - np.median(values)))) / 0.6745
    if sigma <= 0:
        sigma = float(np.std(values))
    return sigma if sigma > 0 else resolution


def _legendre_nodes(lo: float, hi: float, n: int) -> tuple[NDArray, NDArray]:
    t, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (hi - lo) * t + 0.5 * (hi + lo), 0.5 * (hi - lo) * w


def gauss_kde_probabilities(
    hs: NDArray, tp: NDArray, year_offsets: NDArray, n_gq: int | tuple[int, int] = 20,
    padding: tuple[float, float] = KDE_PADDING, *, normalise: bool = True, clip_at_zero: bool = True
) -> SeaStates:
    """Per-year Gauss-KDE probabilities at tensor Legendre-Gauss nodes (see module docstring).

    The product Gaussian kernel is separable, so each year's density on the n_hs x n_tp
    nodes is one matrix product ``K_hs @ K_tp.T / n`` (O(n_gq n) work per year).

    Args:
        n_gq: nodes per axis, or (n_hs, n_tp) (the reference toolbox uses (25, 20)).
        normalise: divide each year's density x quadrature weights by its sum (rows sum to 1).
            False keeps the raw products, as the reference toolbox does
            (:mod:`wecviz.bookkeeping`); they are then not probabilities.
        clip_at_zero: clip the padded lower ends of the ranges at 0 (the toolbox does not).
    """
    n_hs, n_tp = (n_gq, n_gq) if isinstance(n_gq, int) else (int(n_gq[0]), int(n_gq[1]))
    floor = 0.0 if clip_at_zero else -math.inf
    lo_h, hi_h = max(float(hs.min()) - padding[0], floor), float(hs.max()) + padding[0]
    lo_t, hi_t = max(float(tp.min()) - padding[1], floor), float(tp.max()) + padding[1]
    h_nodes, h_w = _legendre_nodes(lo_h, hi_h, n_hs)
    t_nodes, t_w = _legendre_nodes(lo_t, hi_t, n_tp)
    n_years = len(year_offsets) - 1
    prob = np.empty((n_years, n_hs * n_tp))
    bandwidth = np.empty((n_years, 2))
    quad = np.outer(h_w, t_w)
    for y in range(n_years):
        sl = slice(year_offsets[y], year_offsets[y + 1])
        hy, ty = hs[sl], tp[sl]
        n = hy.size
        bh = _robust_sigma(hy, 0.01) * n ** (-1.0 / 6.0)
        bt = _robust_sigma(ty, 0.1) * n ** (-1.0 / 6.0)
        bandwidth[y] = (bh, bt)
        kh = np.exp(-0.5 * ((h_nodes[:, None] - hy[None, :]) / bh) ** 2) / (bh * math.sqrt(2 * math.pi))
        kt = np.exp(-0.5 * ((t_nodes[:, None] - ty[None, :]) / bt) ** 2) / (bt * math.sqrt(2 * math.pi))
        density = kh @ kt.T / n  # (n_hs, n_tp), 1/(m s)
        weighted = density * quad
        prob[y] = (weighted / weighted.sum() if normalise else weighted).ravel()
    return SeaStates(
        method="gauss-kde",
        hs_axis=h_nodes,
        tp_axis=t_nodes,
        probability=prob,
        hs_edges=np.array([lo_h, hi_h]),
        tp_edges=np.array([lo_t, hi_t]),
        bandwidth=bandwidth,
    )


def _bin_index(values: NDArray, width: float) -> NDArray:
    # rounding guards values that sit on an edge (e.g. 0.3 / 0.1 = 2.9999999999999996)
    return np.floor(np.round(values / width, 9)).astype(np.int64)


def scatter_probabilities(hs: NDArray, tp: NDArray, year_offsets: NDArray, bins: tuple[float, float]) -> SeaStates:
    """Per-year scatter-diagram probabilities (hour counts / hours), nodes at the bin centres."""
    dh, dt = bins
    ih, it = _bin_index(hs, dh), _bin_index(tp, dt)
    h0, t0 = int(ih.min()), int(it.min())
    nh, nt = int(ih.max()) - h0 + 1, int(it.max()) - t0 + 1
    flat = (ih - h0) * nt + (it - t0)
    n_years = len(year_offsets) - 1
    prob = np.empty((n_years, nh * nt))
    for y in range(n_years):
        sl = slice(year_offsets[y], year_offsets[y + 1])
        counts = np.bincount(flat[sl], minlength=nh * nt)
        prob[y] = counts / counts.sum()
    return SeaStates(
        method="scatter",
        hs_axis=(h0 + np.arange(nh) + 0.5) * dh,
        tp_axis=(t0 + np.arange(nt) + 0.5) * dt,
        probability=prob,
        hs_edges=(h0 + np.arange(nh + 1)) * dh,
        tp_edges=(t0 + np.arange(nt + 1)) * dt,
    )


# ---------------------------------------------------------------------------
# Site climate
# ---------------------------------------------------------------------------


def _grid_key(omega: NDArray) -> bytes:
    return omega.tobytes()


def _readonly(a: NDArray) -> NDArray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class SiteClimate:
    """A site's wave climate for one scenario and one probability method.

    Attributes:
        site: site id (e.g. ``NAWC24``) or the user name of a CSV site.
        scenario: ``hist``, ``rcp45``, ``rcp85`` or ``csv``.
        region: region name.
        method: ``gauss-kde`` or ``scatter``.
        hs_hourly, tp_hourly: records of the whole years used (m, s), hourly for USGS data.
        year_offsets: (n_years + 1,) start index of each year in the records, last = len.
        year_labels: label of each year (1-based block number, or calendar year for CSV).
        n_gq, bins: method parameters.
        gamma: fixed JONSWAP peak factor, or None for the Tp/sqrt(Hs) rule.
        normalise: JONSWAP renormalised to m0 = Hs^2/16 exactly.
        hours_in_source: records in the source series (including a dropped partial year).
        record_hours: sampling interval (h).
        citation: data source.
        dropped_years: labels of partial calendar years left out of a CSV site (never counted as years).
    """

    site: str
    scenario: str
    region: str
    method: str
    hs_hourly: NDArray
    tp_hourly: NDArray
    year_offsets: NDArray
    year_labels: tuple[int, ...]
    n_gq: int = 20
    bins: tuple[float, float] = (0.5, 1.0)
    gamma: float | None = None
    normalise: bool = False
    hours_in_source: int = 0
    record_hours: float = 1.0
    citation: str = ""
    dropped_years: tuple[int, ...] = ()
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def years(self) -> int:
        """Number of years."""
        return len(self.year_offsets) - 1

    def year_slice(self, year: int) -> slice:
        """Records of one year (0-based)."""
        return slice(int(self.year_offsets[year]), int(self.year_offsets[year + 1]))

    @cached_property
    def sea_states(self) -> SeaStates:
        """Sea-state nodes and per-year probabilities (computed once; non-finite ones raise SiteDataError)."""
        if self.method == "gauss-kde":
            ss = gauss_kde_probabilities(self.hs_hourly, self.tp_hourly, self.year_offsets, self.n_gq)
        else:
            ss = scatter_probabilities(self.hs_hourly, self.tp_hourly, self.year_offsets, self.bins)
        bad = ~np.isfinite(ss.probability).all(axis=1)
        if bad.any():
            year = self.year_labels[int(np.argmax(bad))]
            raise SiteDataError(f"{self.site}: year {year}: the {self.method} probabilities are not finite "
                                "(records too extreme or too few for the kernel)")
        return ss

    @cached_property
    def sea_state_gamma(self) -> NDArray:
        """JONSWAP peak factor at each sea-state node (ns,)."""
        ss = self.sea_states
        if self.gamma is None:
            return jonswap_gamma(ss.hs, ss.tp)
        return np.full(ss.hs.shape, float(self.gamma))

    # -- spectra and weights -------------------------------------------------

    def _omega(self, omega: ArrayLike | None) -> NDArray:
        return default_omega() if omega is None else np.asarray(omega, dtype=float)

    def sea_state_spectra(self, omega: ArrayLike | None = None) -> NDArray:
        """JONSWAP S(omega | node) (ns, nw) in m^2 s/rad at every sea-state node (cached per grid)."""
        om = self._omega(omega)
        key = ("spectra", _grid_key(om))
        if key not in self._cache:
            ss = self.sea_states
            self._cache[key] = _readonly(jonswap_spectrum(om, ss.hs, ss.tp, self.sea_state_gamma, self.normalise))
        return self._cache[key]

    def sea_state_weights(self, omega: ArrayLike | None = None) -> NDArray:
        """Per-sea-state weights 2 S(omega) d_omega (ns, nw) in m^2 (trapezoid widths, cached).

        Mean power in sea state s = ``sum_w P_unit(w) * weights[s, w]``, P_unit per unit amplitude^2.
        """
        om = self._omega(omega)
        key = ("weights", _grid_key(om))
        if key not in self._cache:
            self._cache[key] = _readonly(2.0 * self.sea_state_spectra(om) * frequency_weights(om))
        return self._cache[key]

    def yearly_weights(self, omega: ArrayLike | None = None) -> NDArray:
        """W_y(omega) = sum_s p_y(s) 2 S(omega|s) d_omega (n_years, nw) in m^2 (cached)."""
        om = self._omega(omega)
        key = ("yearly", _grid_key(om))
        if key not in self._cache:
            self._cache[key] = _readonly(self.sea_states.probability @ self.sea_state_weights(om))
        return self._cache[key]

    def lifetime_weights(self, omega: ArrayLike | None = None) -> NDArray:
        """W(omega) (nw,) in m^2: mean over years of ``yearly_weights``; mean power = sum P_unit W (cached)."""
        om = self._omega(omega)
        key = ("lifetime", _grid_key(om))
        if key not in self._cache:
            self._cache[key] = _readonly(self.yearly_weights(om).mean(axis=0))
        return self._cache[key]

    def sea_state_in_grid_fraction(self, omega: ArrayLike | None = None) -> NDArray:
        """Fraction of each node's m0 inside the grid (ns,)."""
        ss = self.sea_states
        return jonswap_in_grid_fraction(self._omega(omega), ss.hs, ss.tp, self.sea_state_gamma)

    # -- hourly statistics ---------------------------------------------------

    def hourly_gamma(self) -> NDArray:
        """JONSWAP peak factor per record."""
        if self.gamma is None:
            return jonswap_gamma(self.hs_hourly, self.tp_hourly)
        return np.full(self.hs_hourly.shape, float(self.gamma))

    def hourly_energy_flux(self, env: Environment | None = None) -> NDArray:
        """Energy flux J (W/m) of each record's full JONSWAP spectrum at ``env.depth`` (cached)."""
        env = Environment() if env is None else env
        key = ("flux", env)
        if key not in self._cache:
            self._cache[key] = _readonly(
                jonswap_energy_flux(
                    self.hs_hourly, self.tp_hourly, self.hourly_gamma(), env.depth, self.normalise, env.rho, env.g
                )
            )
        return self._cache[key]

    def summary(self, env: Environment | None = None, omega: ArrayLike | None = None) -> dict[str, Any]:
        """JSON-ready statistics (the ``wecviz sites`` record); field names in ``docs/sites.md``."""
        env = Environment() if env is None else env
        om = self._omega(omega)
        flux = self.hourly_energy_flux(env)
        by_year = [float(flux[self.year_slice(y)].mean()) / 1e3 for y in range(self.years)]
        gamma = self.hourly_gamma()
        gamma_u, gamma_i = np.unique(gamma, return_inverse=True)
        ratio_u = np.ones_like(gamma_u) if self.normalise else jonswap_m0_ratio(gamma_u)
        m0 = self.hs_hourly**2 / 16.0 * ratio_u[gamma_i.ravel()]  # exact m0 of each record's spectrum
        fraction = jonswap_in_grid_fraction(om, self.hs_hourly, self.tp_hourly, gamma)
        hm0_ratio = np.sqrt(ratio_u)  # 4 sqrt(m0) / Hs over the records' gamma values
        return {
            "site": self.site,
            "region": self.region,
            "scenario": self.scenario,
            "years": self.years,
            "hours": int(self.hs_hourly.size),
            "hours_in_source": int(self.hours_in_source),
            "mean_hs_m": float(self.hs_hourly.mean()),
            "mean_tp_s": float(self.tp_hourly.mean()),
            "mean_energy_flux_kw_per_m": float(flux.mean()) / 1e3,
            "energy_flux_kw_per_m_by_year": by_year,
            "energy_flux_kw_per_m_min_year": min(by_year),
            "energy_flux_kw_per_m_max_year": max(by_year),
            "in_grid_energy_fraction": float(np.sum(fraction * m0) / np.sum(m0)),
            "hm0_over_hs_min": float(hm0_ratio.min()),
            "hm0_over_hs_max": float(hm0_ratio.max()),
            "depth_m": env.depth,
            "omega_grid_rad_per_s": [float(om[0]), float(om[-1]), int(om.size)],
            "gamma": "rule" if self.gamma is None else float(self.gamma),
            "normalised_spectrum": self.normalise,
        }

    def probability_record(self) -> dict[str, Any]:
        """JSON-ready nodes and per-year probabilities (the ``wecviz site --json`` record)."""
        ss = self.sea_states
        return {
            "site": self.site,
            "region": self.region,
            "scenario": self.scenario,
            "method": self.method,
            "years": self.years,
            "year_labels": list(self.year_labels),
            "hs_nodes_m": ss.hs_axis.tolist(),
            "tp_nodes_s": ss.tp_axis.tolist(),
            "hs_edges_m": ss.hs_edges.tolist(),
            "tp_edges_s": ss.tp_edges.tolist(),
            "probability_layout": "probability[year][i_hs][j_tp]",
            "probability": [ss.matrix(y).tolist() for y in range(self.years)],
            "bandwidth_hs_m_tp_s": None if ss.bandwidth is None else ss.bandwidth.tolist(),
            "n_gq": self.n_gq if self.method == "gauss-kde" else None,
            "bins_hs_m_tp_s": list(self.bins) if self.method == "scatter" else None,
            "dropped_partial_years": list(self.dropped_years),
        }


# ---------------------------------------------------------------------------
# Package data
# ---------------------------------------------------------------------------


@lru_cache(maxsize=1)
def _metadata() -> dict:
    path = DATA_DIR / "sites.json"
    if not path.exists():
        raise SiteDataError(f"site data missing: {path} (build it with `python -m wecviz.site_archive build --from DIR`)")
    meta = json.loads(path.read_text())
    npz = DATA_DIR / meta["npz"]
    digest = hashlib.sha256(npz.read_bytes()).hexdigest()
    if digest != meta["npz_sha256"]:
        raise SiteDataError(f"{npz}: sha256 {digest} does not match sites.json; rebuild the site data")
    return meta


@cache
def _series(site: str, scenario: str) -> tuple[NDArray, NDArray]:
    """Full hourly (hs, tp) of one stored series, float64 m and s (read-only)."""
    meta = _metadata()
    enc = meta["encoding"]
    with np.load(DATA_DIR / meta["npz"]) as z:
        hs = site_archive.decode(z[site_archive.series_key(site, scenario, "hs")], enc["hs"]["scale"])
        tp = site_archive.decode(z[site_archive.series_key(site, scenario, "tp")], enc["tp"]["scale"])
    return _readonly(hs), _readonly(tp)


def list_sites() -> list[dict[str, Any]]:
    """Sites and their series as stored: [{site, region, scenario, hours, years}, ...]."""
    meta = _metadata()
    regions = {s["site"]: s["region"] for s in meta["sites"]}
    return [
        {
            "site": s["site"],
            "region": regions[s["site"]],
            "scenario": s["scenario"],
            "hours": s["hours"],
            "years": s["years"],
        }
        for s in meta["series"]
    ]


def _check_method(method: str, n_gq: int, bins: tuple[float, float]) -> tuple[int, tuple[float, float]]:
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}; got {method!r}")
    if isinstance(n_gq, bool) or int(n_gq) != n_gq or not 2 <= int(n_gq) <= 200:
        raise ValueError(f"n_gq must be an integer in [2, 200]; got {n_gq!r}")
    try:
        b = (float(bins[0]), float(bins[1]))
        if len(bins) != 2:
            raise TypeError
    except (TypeError, IndexError, ValueError):
        raise ValueError(f"bins must be two bin widths (Hs in m, Tp in s); got {bins!r}") from None
    if not all(np.isfinite(v) and v > 0 for v in b):
        raise ValueError(f"bins widths must be finite and > 0 (Hs m, Tp s); got {bins!r}")
    return int(n_gq), b


def load_site(
    site_id: str,
    scenario: str = "hist",
    method: str = "gauss-kde",
    n_gq: int = 20,
    bins: tuple[float, float] = (0.5, 1.0),
    *,
    gamma: float | None = None,
    normalise: bool = False,
) -> SiteClimate:
    """Load a packaged USGS site climate (cached: the same arguments return the same object).

    Args:
        site_id: ``NAWC24``, ``NAEC8``, ``PI14`` or ``N46229``.
        scenario: ``hist`` (30 years), ``rcp45`` or ``rcp85`` (12 years each).
        method: ``gauss-kde`` or ``scatter``.
        n_gq: Legendre-Gauss nodes per axis (gauss-kde), 2..200.
        bins: scatter bin widths (Hs m, Tp s).
        gamma: fixed JONSWAP peak factor in [1, 10], or None for the Tp/sqrt(Hs) rule.
        normalise: renormalise each spectrum to m0 = Hs^2/16.
    """
    if site_id not in SITE_IDS:
        raise ValueError(f"site_id must be one of {', '.join(SITE_IDS)}; got {site_id!r}")
    if scenario not in SCENARIOS:
        raise ValueError(f"scenario must be one of {', '.join(SCENARIOS)}; got {scenario!r}")
    n_gq, b = _check_method(method, n_gq, bins)
    if gamma is not None:
        jonswap_m0_ratio(gamma)  # validates the range
        gamma = float(gamma)
    return _load_site_cached(site_id, scenario, method, n_gq, b, gamma, bool(normalise))


@lru_cache(maxsize=64)
def _load_site_cached(
    site_id: str, scenario: str, method: str, n_gq: int, bins: tuple[float, float], gamma: float | None, normalise: bool
) -> SiteClimate:
    meta = _metadata()
    hs, tp = _series(site_id, scenario)
    years = hs.size // _HOURS
    if years < 1:
        raise SiteDataError(f"{site_id} {scenario}: fewer than {_HOURS} hours")
    used = years * _HOURS
    region = {s["site"]: s["region"] for s in meta["sites"]}[site_id]
    return SiteClimate(
        site=site_id,
        scenario=scenario,
        region=region,
        method=method,
        hs_hourly=hs[:used],
        tp_hourly=tp[:used],
        year_offsets=np.arange(years + 1) * _HOURS,
        year_labels=tuple(range(1, years + 1)),
        n_gq=n_gq,
        bins=bins,
        gamma=gamma,
        normalise=normalise,
        hours_in_source=int(hs.size),
        record_hours=1.0,
        citation=meta["citation"],
    )


# ---------------------------------------------------------------------------
# Bring your own site (CSV)
# ---------------------------------------------------------------------------


def _read_text(path_or_buffer: str | PathLike | IO) -> str:
    if hasattr(path_or_buffer, "read"):
        content = path_or_buffer.read()
        return content.decode("utf-8-sig") if isinstance(content, bytes) else content
    try:
        return Path(path_or_buffer).read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise SiteDataError(f"cannot read {path_or_buffer}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise SiteDataError(f"{path_or_buffer}: not a UTF-8 text file") from None


def _parse_value(raw: str, column: str, line: int) -> float:
    text = raw.strip()
    if text == "" or text.lower() in ("nan", "na", "n/a", "null", "none"):
        raise SiteDataError(f"line {line}: {column} is NaN or empty")
    try:
        value = float(text)
    except ValueError:
        raise SiteDataError(f"line {line}: {column} value {text!r} is not a number") from None
    if math.isnan(value):
        raise SiteDataError(f"line {line}: {column} is NaN or empty")
    if not math.isfinite(value):
        raise SiteDataError(f"line {line}: {column} value {text!r} is not finite")
    return value


def _parse_csv(text: str) -> tuple[NDArray, NDArray, NDArray | None, list[int]]:
    """Validate and parse; returns hs, tp, times (datetime64[s] or None), file line of each record."""
    reader = csv.reader(io.StringIO(text))
    try:
        rows = [(i + 1, row) for i, row in enumerate(reader)]
    except csv.Error as exc:  # a stray carriage return, a field over the csv module's size limit
        raise SiteDataError(f"line {reader.line_num}: not a readable CSV row ({exc})") from None
    rows = [(n, r) for n, r in rows if any(cell.strip() for cell in r)]
    if not rows:
        raise SiteDataError("line 1: the file is empty; expected a header with columns Hs and Tp")
    header_line, header = rows[0]
    names = [h.strip() for h in header]
    index: dict[str, int] = {}
    for want in ("Hs", "Tp"):
        matches = [i for i, h in enumerate(names) if h in (want, want.lower())]
        if not matches:
            raise SiteDataError(
                f"line {header_line}: missing column '{want}' (header must name Hs and Tp, or hs and tp; "
                f"found: {', '.join(repr(n) for n in names)})"
            )
        index[want] = matches[0]
    time_cols = [i for i, h in enumerate(names) if h.lower() == "time"]
    time_col = time_cols[0] if time_cols else None
    hs, tp, lines, stamps = [], [], [], []
    lo_tp, hi_tp = CSV_TP_RANGE
    for line, row in rows[1:]:
        if len(row) < len(names):
            raise SiteDataError(f"line {line}: expected {len(names)} fields, found {len(row)}")
        h = _parse_value(row[index["Hs"]], "Hs", line)
        t = _parse_value(row[index["Tp"]], "Tp", line)
        if not 0 < h <= CSV_HS_MAX:
            raise SiteDataError(f"line {line}: Hs = {h:g} m is outside (0, {CSV_HS_MAX:g}] m")
        if not lo_tp < t < hi_tp:
            raise SiteDataError(f"line {line}: Tp = {t:g} s is outside ({lo_tp:g}, {hi_tp:g}) s")
        if time_col is not None:
            raw = row[time_col].strip()
            try:
                stamp = np.datetime64(raw.replace(" ", "T").rstrip("Z"), "s")
            except ValueError:
                stamp = np.datetime64("NaT")
            if np.isnat(stamp):
                raise SiteDataError(f"line {line}: time value {raw!r} is not an ISO date/time (e.g. 2020-01-01T00:00)")
            stamps.append(stamp)
        hs.append(h)
        tp.append(t)
        lines.append(line)
    if len(hs) < CSV_MIN_RECORDS:
        last = lines[-1] if lines else header_line
        raise SiteDataError(f"line {last}: only {len(hs)} records; at least {CSV_MIN_RECORDS} are needed")
    times = None
    if time_col is not None:
        times = np.array(stamps, dtype="datetime64[s]")
        steps = np.diff(times).astype(np.int64)
        if steps[0] <= 0:
            raise SiteDataError(f"line {lines[1]}: time does not increase ({times[1]} after {times[0]})")
        bad = np.nonzero(steps != steps[0])[0]
        if bad.size:
            k = int(bad[0]) + 1
            raise SiteDataError(
                f"line {lines[k]}: irregular time step of {steps[k - 1] / 3600:g} h "
                f"(the first step is {steps[0] / 3600:g} h; sampling must be regular)"
            )
    return np.array(hs), np.array(tp), times, lines


def load_csv_site(
    path_or_buffer: str | PathLike | IO,
    name: str = "custom",
    method: str = "gauss-kde",
    n_gq: int = 20,
    bins: tuple[float, float] = (0.5, 1.0),
    *,
    region: str = "user data",
    gamma: float | None = None,
    normalise: bool = False,
) -> SiteClimate:
    """A site from a CSV of Hs (m) and Tp (s): columns ``Hs``/``Tp`` or ``hs``/``tp``, optional ``time``.

    Records must be regularly sampled. With a ``time`` column (ISO 8601) the years are the complete
    calendar years (each normalised on its own records; a partial first or last calendar year is
    dropped and listed in ``dropped_years``; a record shorter than one calendar year is one year); without one the
    records are taken as hourly and split into consecutive 8760-record years (the partial last
    block dropped, unless the file is shorter than a year, when it is one year).

    Raises:
        SiteDataError: one message naming the line and the problem (missing column, non-numeric
            value, NaN, Hs outside (0, 30] m, Tp outside (1, 30) s, fewer than 24 records, irregular time steps).
            Nothing is loaded unless the whole file is valid.
    """
    n_gq, b = _check_method(method, n_gq, bins)
    if gamma is not None:
        jonswap_m0_ratio(gamma)
        gamma = float(gamma)
    hs, tp, times, _ = _parse_csv(_read_text(path_or_buffer))
    dropped: tuple[int, ...] = ()
    first = 0
    if times is not None:
        record_hours = float((times[1] - times[0]).astype(np.int64)) / 3600.0
        calendar = times.astype("datetime64[Y]").astype(np.int64) + 1970
        labels, starts, counts = np.unique(calendar, return_index=True, return_counts=True)
        year_hours = np.array([366 * 24 if _is_leap(int(y)) else 365 * 24 for y in labels])
        full = counts * record_hours >= year_hours
        if full.any():  # regular sampling: only the first and last calendar years can be partial
            dropped = tuple(int(v) for v in labels[~full])
            labels, starts, counts = labels[full], starts[full], counts[full]
        else:  # shorter than one calendar year: one year of record
            labels, starts, counts = labels[:1], starts[:1], np.array([hs.size])
        first = int(starts[0])
        offsets = np.append(starts, starts[-1] + counts[-1]) - first
        used = first + int(offsets[-1])
        year_labels = tuple(int(v) for v in labels)
    else:
        record_hours = 1.0
        years = max(hs.size // _HOURS, 1)
        used = min(years * _HOURS, hs.size)
        offsets = np.append(np.arange(years) * _HOURS, used)
        year_labels = tuple(range(1, years + 1))
    return SiteClimate(
        site=name,
        scenario="csv",
        region=region,
        method=method,
        hs_hourly=_readonly(hs[first:used]),
        tp_hourly=_readonly(tp[first:used]),
        year_offsets=offsets,
        year_labels=year_labels,
        n_gq=n_gq,
        bins=b,
        gamma=gamma,
        normalise=bool(normalise),
        hours_in_source=int(hs.size),
        record_hours=record_hours,
        citation=f"user CSV ({name})",
        dropped_years=dropped,
    )


def _is_leap(year: int) -> bool:
    return year % 4 == 0 and (year % 100 != 0 or year % 400 == 0)
