"""Linear water waves: the finite-depth dispersion relation, group velocity and the incident wave.

This is the project's single dispersion solver (used by the site climate, the
spectra and the hydrodynamics). Conventions: see :mod:`wecviz.conventions`.

* Propagating root k0 > 0:  omega^2 = g k0 tanh(k0 h).
* Evanescent roots k_n > 0, n = 1, 2, ...:  omega^2 = -g k_n tan(k_n h), with
  k_n h in ((n - 1/2) pi, n pi).

Both are solved by a bracketed (safeguarded) Newton iteration, vectorised over
any array shape, iterated until converged to machine precision; a failure to
converge raises instead of returning an inaccurate root.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wecviz.arrays import Array, array_namespace, as_array
from wecviz.conventions import DEPTH, GRAVITY, RHO

_MAX_ITERATIONS = 200
_RTOL = 4.0 * np.finfo(float).eps


def _bracketed_newton(
    func: Callable[[NDArray], tuple[NDArray, NDArray]],
    lo: NDArray,
    hi: NDArray,
    x0: NDArray,
) -> NDArray:
    """Find the root of an increasing function on [lo, hi] (elementwise).

    ``func(x)`` returns ``(f, df/dx)``. Newton steps that leave the current
    bracket are replaced by bisection, so the iteration always converges.
    """
    lo, hi = lo.copy(), hi.copy()
    x = np.clip(x0, lo, hi)
    for _ in range(_MAX_ITERATIONS):
        f, df = func(x)
        lo = np.where(f < 0, x, lo)
        hi = np.where(f > 0, x, hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = f / df
        x_new = x - step
        outside = ~np.isfinite(x_new) | (x_new <= lo) | (x_new >= hi)
        x_new = np.where(outside, 0.5 * (lo + hi), x_new)
        done = (np.abs(x_new - x) <= _RTOL * np.abs(x_new)) | (f == 0)
        x = np.where(f == 0, x, x_new)
        if np.all(done):
            return x
    raise RuntimeError("dispersion relation did not converge; please report the omega/depth inputs")


def _validate(omega: ArrayLike, depth: ArrayLike, g: float) -> tuple[NDArray, NDArray]:
    omega_arr = np.asarray(omega, dtype=float)
    depth_arr = np.asarray(depth, dtype=float)
    if not np.all(np.isfinite(omega_arr)) or np.any(omega_arr <= 0):
        raise ValueError("omega must be finite and > 0 rad/s")
    if not np.all(np.isfinite(depth_arr)) or np.any(depth_arr <= 0):
        raise ValueError("depth must be finite and > 0 m")
    if not (np.isfinite(g) and g > 0):
        raise ValueError("g must be finite and > 0 m/s^2")
    return np.broadcast_arrays(omega_arr, depth_arr)


def wavenumber(omega: ArrayLike, depth: ArrayLike, g: float = GRAVITY) -> NDArray:
    """Propagating wavenumber k0 (rad/m) solving omega^2 = g k0 tanh(k0 h).

    Args:
        omega: angular frequency (rad/s), any shape, > 0.
        depth: water depth h (m), broadcastable with ``omega``; ``np.inf`` is not
            accepted (use a large depth: deep water is reached to round-off for
            k0 h > 20).
        g: gravitational acceleration (m/s^2).
    """
    omega_arr, depth_arr = _validate(omega, depth, g)
    if omega_arr.ndim == 1 and depth_arr.ndim == 1 and omega_arr.size <= _GRID_CACHE_SIZE_LIMIT \
            and np.all(depth_arr == depth_arr[0]):
        # a frequency grid at one depth (the evaluators' hot path asks for the same grids over and over)
        return _grid_wavenumber(omega_arr.tobytes(), float(depth_arr[0]), float(g)).copy()
    return _solve_wavenumber(omega_arr, depth_arr, g)


_GRID_CACHE_SIZE_LIMIT = 4096
"""Longest 1-D frequency grid whose wavenumbers :func:`wavenumber` keeps (in :func:`_grid_wavenumber`)."""


@functools.lru_cache(maxsize=64)
def _grid_wavenumber(omega_bytes: bytes, depth: float, g: float) -> NDArray:
    """k0 of a 1-D grid (its float64 bytes) at one depth, cached: the result is never handed out itself."""
    omega = np.frombuffer(omega_bytes, dtype=float)
    return _solve_wavenumber(omega, np.full_like(omega, depth), g)


def _solve_wavenumber(omega_arr: NDArray, depth_arr: NDArray, g: float) -> NDArray:
    """The Newton solve of :func:`wavenumber` on validated, broadcast arrays."""
    y = omega_arr**2 * depth_arr / g  # nu h

    def func(x: NDArray) -> tuple[NDArray, NDArray]:
        t = np.tanh(x)
        return x * t - y, t + x * (1.0 - t * t)

    # x tanh x = y implies x >= max(y, sqrt(y)); x = y + sqrt(y) already gives x tanh x >= y.
    lo = np.maximum(y, np.sqrt(y))
    hi = y + np.sqrt(y)
    guess = y / np.sqrt(-np.expm1(-(y ** 1.25))) ** 0.8  # Guo (2002) explicit approximation
    x = _bracketed_newton(func, lo * (1 - 1e-15), hi * (1 + 1e-15), guess)
    return x / depth_arr


def incident_elevation(omega: ArrayLike, x: Array, y: Array, beta: float | Array = 0.0, depth: float = DEPTH,
                       g: float = GRAVITY, dtype: type | None = None) -> Array:
    """Complex elevation of the unit-amplitude incident wave at points (x, y), phased at the origin.

    eta_I = exp(i k0 (x cos beta + y sin beta)) (m per m of wave amplitude; docs/conventions.md).
    numpy or torch: the array library is taken from ``x``, ``y`` and ``beta``.

    Args:
        omega: (nw,) rad/s.
        x, y: (P, n) point coordinates (m), e.g. the device centres of P layouts.
        beta: wave direction (rad), scalar or (P,).
        depth: water depth (m); g: gravity (m/s^2).
        dtype: numpy only: ``numpy.complex64`` for single precision (the phase k0 x is formed and
            reduced modulo 2 pi in float64, its cosine and sine taken in float32: within 1e-6 of
            complex128, several times faster), else complex128.

    Returns:
        (P, nw, n) complex.
    """
    xp = array_namespace(x, y, beta)
    k = as_array(xp, wavenumber(omega, depth, g))
    x, y, beta = as_array(xp, x), as_array(xp, y), as_array(xp, beta)
    cb, sb = xp.cos(beta), xp.sin(beta)
    if beta.ndim:
        cb, sb = cb[:, None], sb[:, None]
    travel = x * cb + y * sb  # (P, n) distance along the direction of travel
    # formed (P, n, nw), frequencies innermost (the long axis in every pass), returned as a (P, nw, n) view
    phase = travel[..., None] * k
    if xp is not np:
        return xp.swapaxes(xp.exp(1j * phase), -1, -2)
    single = np.dtype(dtype or np.complex128) == np.complex64
    if single:  # reduced to [-pi, pi] in float64 first, so that float32 keeps 5e-7 rad at any distance
        turns = np.rint(phase * (0.5 / np.pi))
        turns *= 2.0 * np.pi
        phase = np.subtract(phase, turns, out=phase).astype(np.float32)
    out = np.empty(phase.shape, dtype=np.complex64 if single else np.complex128)
    np.cos(phase, out=out.real)
    np.sin(phase, out=out.imag)
    return np.swapaxes(out, -1, -2)


def evanescent_wavenumbers(omega: ArrayLike, depth: float, n_modes: int, g: float = GRAVITY) -> NDArray:
    """Evanescent wavenumbers k_n (rad/m), n = 1..n_modes, of omega^2 = -g k_n tan(k_n h).

    Args:
        omega: angular frequency (rad/s), any shape, > 0.
        depth: water depth h (m), scalar.
        n_modes: number of evanescent roots (>= 0).
        g: gravitational acceleration (m/s^2).

    Returns:
        Array of shape ``omega.shape + (n_modes,)``, increasing along the last axis.
    """
    if n_modes < 0:
        raise ValueError("n_modes must be >= 0")
    omega_arr, depth_arr = _validate(omega, depth, g)
    if depth_arr.ndim and not np.all(depth_arr == depth_arr.flat[0]):
        raise ValueError("evanescent_wavenumbers takes a scalar depth")
    h = float(np.asarray(depth).ravel()[0])
    y = (omega_arr**2 * h / g)[..., None]
    npi = np.pi * np.arange(1, n_modes + 1, dtype=float)
    y, npi = np.broadcast_arrays(y, npi)
    # k_n h = n pi - u with u in (0, pi/2): solve phi(u) = u - arctan(y / (n pi - u)) = 0, increasing in u.

    def func(u: NDArray) -> tuple[NDArray, NDArray]:
        a = npi - u
        return u - np.arctan2(y, a), 1.0 - y / (a * a + y * y)

    lo = np.zeros_like(y)
    hi = np.full_like(y, 0.5 * np.pi)
    guess = np.arctan2(y, npi)
    u = _bracketed_newton(func, lo, hi, guess)
    return (npi - u) / h


def group_velocity(omega: ArrayLike, depth: ArrayLike, g: float = GRAVITY) -> NDArray:
    """Finite-depth group velocity c_g = (omega / 2k)(1 + 2kh / sinh 2kh) (m/s)."""
    omega_arr, depth_arr = _validate(omega, depth, g)
    k = wavenumber(omega_arr, depth_arr, g)
    two_kh = 2.0 * k * depth_arr
    # 2kh / sinh(2kh) underflows gracefully to 0 in deep water; guard the overflow warning.
    with np.errstate(over="ignore"):
        ratio = np.where(two_kh > 700.0, 0.0, two_kh / np.sinh(np.minimum(two_kh, 700.0)))
    return 0.5 * omega_arr / k * (1.0 + ratio)


# ---------------------------------------------------------------------------
# Spectra: JONSWAP (IEC TS 62600-2 Annex C.2), spectral moments, energy flux
# ---------------------------------------------------------------------------
#
# JONSWAP in angular frequency (m^2 s/rad), the form of MHKiT's
# ``mhkit.wave.resource.jonswap_spectrum`` converted from Hz (S_w = S_f / 2 pi):
#
#   S(w) = C(gamma) * (5/16) Hs^2 wp^4 w^-5 exp(-5/4 (wp/w)^4) * gamma^r,
#   r = exp(-(w - wp)^2 / (2 sigma^2 wp^2)), sigma = 0.07 (w <= wp), 0.09 (w > wp),
#   C(gamma) = 1 - 0.287 ln(gamma), wp = 2 pi / Tp.
#
# The Pierson-Moskowitz part has m0 = Hs^2/16 exactly; C(gamma) makes the
# JONSWAP m0 only approximately Hs^2/16 (within 1% for gamma in [1, 5]);
# ``normalise=True`` rescales to m0 = Hs^2/16 exactly.
#
# In the scaled frequency x = w / wp the shape S(w) dw / Hs^2 depends on gamma
# only; the accurate integrals below use fixed composite Gauss-Legendre nodes in
# log x on [0.3, 100] (panels split at the peak, where sigma switches) plus the
# exact Pierson-Moskowitz tail beyond x = 100 (gamma^r = 1 there to round-off;
# below x = 0.3 the density is below exp(-154)).

GAMMA_MIN: float = 1.0
GAMMA_MAX: float = 10.0
_SIGMA_LOW, _SIGMA_HIGH = 0.07, 0.09
_X_HIGH = 100.0
_X_BREAKS = (0.3, 0.6, 0.8, 0.9, 1.0, 1.1, 1.25, 1.6, 2.5, 5.0, 12.0, _X_HIGH)


def jonswap_gamma(hs: ArrayLike, tp: ArrayLike) -> NDArray:
    """Peak-enhancement factor from the IEC TS 62600-2 / MHKiT rule on Tp / sqrt(Hs).

    gamma = 5 for Tp/sqrt(Hs) <= 3.6, 1 for Tp/sqrt(Hs) > 5, exp(5.75 - 1.15 Tp/sqrt(Hs)) between
    (Hs in m, Tp in s).
    """
    hs_arr, tp_arr = _validate_sea_state(hs, tp)
    ratio = tp_arr / np.sqrt(hs_arr)
    return np.where(ratio <= 3.6, 5.0, np.where(ratio > 5.0, 1.0, np.exp(5.75 - 1.15 * ratio)))


def _validate_sea_state(hs: ArrayLike, tp: ArrayLike) -> tuple[NDArray, NDArray]:
    hs_arr = np.asarray(hs, dtype=float)
    tp_arr = np.asarray(tp, dtype=float)
    if not np.all(np.isfinite(hs_arr)) or np.any(hs_arr <= 0):
        raise ValueError("hs (significant wave height) must be finite and > 0 m")
    if not np.all(np.isfinite(tp_arr)) or np.any(tp_arr <= 0):
        raise ValueError("tp (peak period) must be finite and > 0 s")
    return np.broadcast_arrays(hs_arr, tp_arr)


def _resolve_gamma(hs: NDArray, tp: NDArray, gamma: ArrayLike | None) -> NDArray:
    if gamma is None:
        return jonswap_gamma(hs, tp)
    gamma_arr = np.asarray(gamma, dtype=float)
    if not np.all(np.isfinite(gamma_arr)) or np.any(gamma_arr < GAMMA_MIN) or np.any(gamma_arr > GAMMA_MAX):
        raise ValueError(f"gamma must be in [{GAMMA_MIN:g}, {GAMMA_MAX:g}] (or None for the Tp/sqrt(Hs) rule)")
    return np.broadcast_to(gamma_arr, hs.shape).astype(float)


def _peak_factor_exponent(x: NDArray) -> NDArray:
    """r(x) = exp(-(x - 1)^2 / (2 sigma^2)) with the IEC sigma switch at the peak (x = w/wp <= 1)."""
    sigma = np.where(x <= 1.0, _SIGMA_LOW, _SIGMA_HIGH)
    return np.exp(-((x - 1.0) ** 2) / (2.0 * sigma**2))


def _pm_unit_density(x: NDArray) -> NDArray:
    """Pierson-Moskowitz shape in x = w/wp per unit Hs^2: (5/16) x^-5 exp(-5/4 x^-4); integrates to 1/16."""
    return (5.0 / 16.0) * x**-5 * np.exp(-1.25 * x**-4)


_X_NODES: tuple[NDArray, NDArray, NDArray] | None = None


def _x_quadrature() -> tuple[NDArray, NDArray, NDArray]:
    """Nodes x, weights (of dx, times the PM unit density) and r(x) for the accurate integrals.

    12-point Gauss-Legendre in log x on panels refined around the peak (x = 1, where sigma
    switches): 132 nodes, relative error ~5e-11 for the m0 and J integrals (checked against
    a 1152-node rule).
    """
    global _X_NODES
    if _X_NODES is None:
        t, wt = np.polynomial.legendre.leggauss(12)
        xs, ws = [], []
        for a, b in itertools.pairwise(_X_BREAKS):
            lo, hi = np.log(a), np.log(b)
            u = 0.5 * (hi - lo) * t + 0.5 * (hi + lo)
            xs.append(np.exp(u))
            ws.append(0.5 * (hi - lo) * wt * np.exp(u))  # dx = x du
        x = np.concatenate(xs)
        w = np.concatenate(ws) * _pm_unit_density(x)
        _X_NODES = (x, w, _peak_factor_exponent(x))
    return _X_NODES


def jonswap_m0_ratio(gamma: ArrayLike) -> NDArray:
    """Exact m0 / (Hs^2/16) of the (unnormalised) IEC JONSWAP form, over 0 < w < inf.

    Independent of Tp. (4 sqrt(m0) / Hs is its square root.) Equals 1 for gamma = 1.
    """
    gamma_arr = np.asarray(gamma, dtype=float)
    if not np.all(np.isfinite(gamma_arr)) or np.any(gamma_arr < GAMMA_MIN) or np.any(gamma_arr > GAMMA_MAX):
        raise ValueError(f"gamma must be in [{GAMMA_MIN:g}, {GAMMA_MAX:g}]")
    _, w, r = _x_quadrature()
    log_g = np.log(gamma_arr)[..., None]
    # PM part exactly (1/16) plus the peak enhancement, which vanishes away from the peak
    integral = 1.0 / 16.0 + np.sum(w * np.expm1(r * log_g), axis=-1)
    return 16.0 * (1.0 - 0.287 * np.log(gamma_arr)) * integral


def jonswap_spectrum(
    omega: ArrayLike,
    hs: ArrayLike,
    tp: ArrayLike,
    gamma: ArrayLike | None = None,
    normalise: bool = False,
) -> NDArray:
    """JONSWAP spectral density S(omega | Hs, Tp, gamma) (m^2 s/rad), IEC TS 62600-2 Annex C.2 form.

    Args:
        omega: angular frequencies (rad/s), > 0, any shape.
        hs: significant wave height (m), > 0.
        tp: peak period (s), > 0, broadcastable with ``hs``.
        gamma: peak-enhancement factor in [1, 10], broadcastable with ``hs``; None uses
            :func:`jonswap_gamma` (the Tp/sqrt(Hs) rule).
        normalise: rescale so that m0 = Hs^2/16 exactly (the IEC form is approximate).

    Returns:
        Array of shape ``broadcast(hs, tp).shape + omega.shape``.
    """
    omega_arr = np.asarray(omega, dtype=float)
    if not np.all(np.isfinite(omega_arr)) or np.any(omega_arr <= 0):
        raise ValueError("omega must be finite and > 0 rad/s")
    hs_arr, tp_arr = _validate_sea_state(hs, tp)
    gamma_arr = _resolve_gamma(hs_arr, tp_arr, gamma)
    expand = (...,) + (None,) * omega_arr.ndim
    wp = (2.0 * np.pi / tp_arr)[expand]
    x = omega_arr / wp
    scale = (1.0 - 0.287 * np.log(gamma_arr)) * hs_arr**2
    if normalise:
        scale = scale / jonswap_m0_ratio(gamma_arr)
    return scale[expand] * _pm_unit_density(x) / wp * gamma_arr[expand] ** _peak_factor_exponent(x)


def frequency_weights(omega: ArrayLike) -> NDArray:
    """Quadrature widths d_omega (rad/s) of a grid: the trapezoid rule over [omega[0], omega[-1]].

    d_omega_i = (omega_{i+1} - omega_{i-1}) / 2 inside, half a step at the two ends, so that
    ``sum(f * d_omega)`` is the trapezoid integral of f. ``omega`` must be 1-D, strictly increasing,
    with at least 2 points.
    """
    omega_arr = np.asarray(omega, dtype=float)
    if omega_arr.ndim != 1 or omega_arr.size < 2:
        raise ValueError("omega must be a 1-D grid of at least 2 frequencies")
    steps = np.diff(omega_arr)
    if not np.all(np.isfinite(omega_arr)) or np.any(steps <= 0):
        raise ValueError("omega must be finite and strictly increasing")
    widths = np.empty_like(omega_arr)
    widths[0] = 0.5 * steps[0]
    widths[-1] = 0.5 * steps[-1]
    widths[1:-1] = 0.5 * (steps[:-1] + steps[1:])
    return widths


def placed_grid(omega: ArrayLike, weights: ArrayLike, n: int, exponent: float = 0.5, floor: float = 0.5) -> NDArray:
    """``n`` frequencies (rad/s) on [omega[0], omega[-1]] placed where the lifetime weights are large.

    The node density is proportional to (w / max w)^exponent + floor, with w = ``weights`` / d_omega
    the weight density (m^2 s/rad) on the fine grid ``omega``: nodes sit at equal steps of its
    cumulative integral (trapezoid, linear interpolation), the two ends included. ``floor`` keeps
    a minimum density where the sea carries little energy but a device may resonate; ``exponent``
    < 1 spreads the nodes beyond the spectral peak. Quadrature: the trapezoid widths of the new
    grid (:func:`frequency_weights`), as for any grid.

    Args:
        omega: (nf,) fine grid, strictly increasing (rad/s).
        weights: (nf,) lifetime weights W(omega) (m^2) on that grid, >= 0 and not all zero.
        n: number of nodes, >= 2.
        exponent, floor: density shape, exponent > 0, floor > 0 (so the nodes strictly increase).
    """
    omega_arr = np.asarray(omega, dtype=float)
    widths = frequency_weights(omega_arr)
    w = np.asarray(weights, dtype=float)
    if w.shape != omega_arr.shape or not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
        raise ValueError(f"weights: must be finite, >= 0, not all zero and shaped like omega {omega_arr.shape}")
    if int(n) != n or n < 2:
        raise ValueError(f"n: the number of nodes must be an integer >= 2, got {n!r}")
    if not (np.isfinite(exponent) and exponent > 0 and np.isfinite(floor) and floor > 0):
        raise ValueError(f"exponent and floor must be > 0, got exponent={exponent!r}, floor={floor!r}")
    density = w / widths
    density = (density / density.max()) ** exponent + floor
    cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(omega_arr))])
    nodes = np.interp(np.linspace(0.0, cumulative[-1], int(n)), cumulative, omega_arr)
    nodes[0], nodes[-1] = omega_arr[0], omega_arr[-1]
    return nodes


def spectral_moment(omega: ArrayLike, spectrum: ArrayLike, n: int = 0) -> NDArray:
    """Spectral moment m_n = integral of omega^n S(omega) d omega on the grid (trapezoid weights).

    Units: m^2 (rad/s)^n for S in m^2 s/rad. ``spectrum`` has the grid as its last axis.
    """
    omega_arr = np.asarray(omega, dtype=float)
    return np.sum(np.asarray(spectrum, dtype=float) * omega_arr**n * frequency_weights(omega_arr), axis=-1)


def energy_period(omega: ArrayLike, weights: ArrayLike) -> float:
    """Energy period Te = 2 pi m_-1 / m_0 (s) of lifetime weights W(omega) (m^2) on a grid (rad/s).

    W_j = 2 S(omega_j) d omega_j (the sites' ``lifetime_weights``), so the spectral moments are
    m_n = sum_j omega_j^n W_j / 2 and the factor 1/2 cancels in the ratio.
    """
    w = np.asarray(weights, dtype=float)
    om = np.asarray(omega, dtype=float)
    if w.shape != om.shape or not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
        raise ValueError("weights: need finite, non-negative W(omega) with a positive sum on the omega grid")
    if not np.all(np.isfinite(om)) or np.any(om <= 0):
        raise ValueError("omega: need finite frequencies > 0 rad/s")
    return float(2.0 * np.pi * np.sum(w / om) / np.sum(w))


def energy_flux(
    omega: ArrayLike, spectrum: ArrayLike, depth: float, rho: float | None = None, g: float = GRAVITY
) -> NDArray:
    """Omnidirectional wave energy flux J = rho g sum_w c_g(w) S(w) d_omega (W/m) on a grid.

    Args:
        omega: 1-D increasing grid (rad/s); quadrature by :func:`frequency_weights`.
        spectrum: S (m^2 s/rad) with the grid as its last axis.
        depth: water depth (m), finite (finite-depth group velocity).
        rho: water density (kg/m^3), default :data:`wecviz.conventions.RHO`.
        g: gravitational acceleration (m/s^2).
    """
    rho = RHO if rho is None else rho
    omega_arr = np.asarray(omega, dtype=float)
    cg = group_velocity(omega_arr, depth, g)
    return rho * g * np.sum(np.asarray(spectrum, dtype=float) * cg * frequency_weights(omega_arr), axis=-1)


def _unique_tp_gamma(tp: NDArray, gamma: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Distinct (Tp, gamma) pairs of flattened inputs: (tp_pairs, gamma_pairs, inverse index).

    gamma is either fixed or a function of (Hs, Tp), so equal pairs are bit-identical; the pairs
    are found through integer codes (much faster than ``np.unique(..., axis=0)``).
    """
    tp_u, tp_i = np.unique(tp.ravel(), return_inverse=True)
    gamma_u, gamma_i = np.unique(gamma.ravel(), return_inverse=True)
    codes, inverse = np.unique(tp_i.ravel().astype(np.int64) * len(gamma_u) + gamma_i.ravel(), return_inverse=True)
    return tp_u[codes // len(gamma_u)], gamma_u[codes % len(gamma_u)], inverse.ravel()


def jonswap_energy_flux(
    hs: ArrayLike,
    tp: ArrayLike,
    gamma: ArrayLike | None = None,
    depth: float = 50.0,
    normalise: bool = False,
    rho: float | None = None,
    g: float = GRAVITY,
    chunk: int = 16384,
) -> NDArray:
    """Energy flux J (W/m) of full JONSWAP sea states (not truncated to any model grid).

    Integrates rho g c_g(w) S(w) over 0 < w < inf with fixed Gauss-Legendre nodes in
    x = w/wp (relative accuracy ~1e-10) plus the analytic deep-water tail. Vectorised:
    J = Hs^2 F(Tp, gamma), so the group velocity is evaluated once per distinct Tp and the
    peak factor once per distinct (Tp, gamma) pair, which makes 10^5-10^6 hourly records cheap.

    Args:
        hs, tp: significant wave height (m) and peak period (s), broadcastable, > 0.
        gamma: fixed peak-enhancement factor, or None for :func:`jonswap_gamma`.
        depth: water depth (m), finite.
        normalise: use the spectrum renormalised to m0 = Hs^2/16.
        rho, g: density (default :data:`wecviz.conventions.RHO`) and gravity.
        chunk: rows per vectorised block (memory bound only).

    Returns:
        J with shape ``broadcast(hs, tp).shape``.
    """
    rho = RHO if rho is None else rho
    hs_arr, tp_arr = _validate_sea_state(hs, tp)
    gamma_arr = _resolve_gamma(hs_arr, tp_arr, gamma)
    shape = hs_arr.shape
    hs_f, tp_f, gamma_f = hs_arr.ravel(), tp_arr.ravel(), gamma_arr.ravel()
    x, w, r = _x_quadrature()
    pair_tp_value, pair_gamma, pair_idx = _unique_tp_gamma(tp_f, gamma_f)
    tp_u, pair_tp = np.unique(pair_tp_value, return_inverse=True)
    wp_u = 2.0 * np.pi / tp_u
    cg = group_velocity(wp_u[:, None] * x[None, :], depth, g)  # (n_tp, nx): once per distinct Tp
    flux = np.empty(len(pair_gamma))
    for start in range(0, len(pair_gamma), chunk):
        sl = slice(start, start + chunk)
        peak = np.exp(np.log(pair_gamma[sl])[:, None] * r[None, :])
        flux[sl] = np.sum(w * cg[pair_tp[sl]] * peak, axis=1)
    # deep-water PM tail beyond x = X: c_g = g / (2 w), integral of (5/16) x^-6 / (2 wp) dx ~ X^-5 / (32 wp)
    flux += g / (32.0 * wp_u[pair_tp]) * _X_HIGH**-5
    flux *= 1.0 - 0.287 * np.log(pair_gamma)
    if normalise:
        flux /= jonswap_m0_ratio(pair_gamma)
    return (rho * g * hs_f**2 * flux[pair_idx]).reshape(shape)


def jonswap_in_grid_fraction(
    omega: ArrayLike, hs: ArrayLike, tp: ArrayLike, gamma: ArrayLike | None = None, chunk: int = 8192
) -> NDArray:
    """Fraction of each sea state's m0 captured by a frequency grid (trapezoid rule on the grid).

    m0 on ``omega`` (see :func:`frequency_weights`) divided by the exact m0 over 0 < w < inf
    (:func:`jonswap_m0_ratio`); independent of ``normalise`` and of Hs except through the gamma rule.
    Returns an array of shape ``broadcast(hs, tp).shape``.
    """
    omega_arr = np.asarray(omega, dtype=float)
    hs_arr, tp_arr = _validate_sea_state(hs, tp)
    gamma_arr = _resolve_gamma(hs_arr, tp_arr, gamma)
    tp_p, gamma_p, inverse = _unique_tp_gamma(tp_arr, gamma_arr)
    weights = frequency_weights(omega_arr)
    out = np.empty(len(tp_p))
    for start in range(0, len(tp_p), chunk):
        sl = slice(start, start + chunk)
        spectra = jonswap_spectrum(omega_arr, 1.0, tp_p[sl], gamma_p[sl], normalise=True)
        out[sl] = 16.0 * (spectra @ weights)  # normalised exact m0 = 1/16 per unit Hs^2
    return out[inverse].reshape(hs_arr.shape)
