"""Overflow-safe Bessel-function ratios and depth-mode factors used by the MS solver.

All functions are vectorised numpy helpers. Orders ``m`` are integers >= 0 unless
stated; arguments are real and > 0 (the ``H`` helpers take real k0 r).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import special


def log_derivative_i(m: NDArray, x: NDArray) -> NDArray:
    """I_m'(x) / I_m(x) = I_{m+1}(x)/I_m(x) + m/x, with scaled Bessels (no overflow)."""
    return special.ive(m + 1, x) / special.ive(m, x) + m / x


def log_derivative_h(m: NDArray, x: NDArray) -> NDArray:
    """H_m'(x) / H_m(x) for the Hankel function of the first kind (complex)."""
    return m / x - special.hankel1e(m + 1, x) / special.hankel1e(m, x)


def derivative_j(m: NDArray, x: NDArray) -> NDArray:
    """J_m'(x) = (m/x) J_m(x) - J_{m+1}(x)."""
    return m / x * special.jv(m, x) - special.jv(m + 1, x)


def propagating_factors(k0: NDArray, depth: float) -> tuple[NDArray, NDArray]:
    """Overflow-safe factors of the propagating depth mode Z_0 = cosh k0(z+h)/sqrt(N_0).

    Returns:
        ``(sqrtN0_over_cosh, sqrtN0_scaled)`` where ``sqrtN0_over_cosh = sqrt(N_0)/cosh(k0 h)``
        and ``sqrtN0_scaled = sqrt(N_0) exp(-k0 h)``; N_0 = (1 + sinh(2 k0 h)/(2 k0 h))/2.
    """
    kh = k0 * depth
    e2 = np.exp(-2.0 * kh)
    # N_0 exp(-2 k0 h) = (exp(-2kh) + (1 - exp(-4kh)) / (4 kh)) / 2
    n0_scaled = 0.5 * (e2 + (-np.expm1(-4.0 * kh)) / (4.0 * kh))
    sqrt_scaled = np.sqrt(n0_scaled)
    return sqrt_scaled * 2.0 / (1.0 + e2), sqrt_scaled


def propagating_profile(k0: NDArray, depth: float, s: NDArray) -> NDArray:
    """Z_0 at height s = z + h above the bed: cosh(k0 s)/sqrt(N_0), overflow-safe.

    ``s`` broadcasts against ``k0``; 0 <= s <= depth.
    """
    _, sqrt_scaled = propagating_factors(k0, depth)
    # cosh(k0 s) exp(-k0 h) = (exp(k0 (s - h)) + exp(-k0 (s + h))) / 2
    return 0.5 * (np.exp(k0 * (s - depth)) + np.exp(-k0 * (s + depth))) / sqrt_scaled


def evanescent_norms(kn: NDArray, depth: float) -> NDArray:
    """sqrt(N_n) with N_n = (1 + sin(2 k_n h)/(2 k_n h))/2 (evanescent depth modes)."""
    return np.sqrt(0.5 * (1.0 + np.sin(2.0 * kn * depth) / (2.0 * kn * depth)))


def kve_orders(m_max: int, x: NDArray) -> NDArray:
    """Scaled K_m(x) e^x for m = 0..m_max, shape (m_max+1,) + x.shape (upward recurrence, stable for K)."""
    out = np.empty((m_max + 1,) + x.shape)
    out[0] = special.k0e(x)
    if m_max >= 1:
        out[1] = special.k1e(x)
    for m in range(1, m_max):
        out[m + 1] = out[m - 1] + (2.0 * m / x) * out[m]
    return out


def hankel_orders(m_max: int, x: NDArray) -> NDArray:
    """H_m^(1)(x) for m = 0..m_max (upward recurrence: H is the dominant solution)."""
    out = np.empty((m_max + 1,) + x.shape, dtype=complex)
    out[0] = special.j0(x) + 1j * special.y0(x)
    if m_max >= 1:
        out[1] = special.j1(x) + 1j * special.y1(x)
    for m in range(1, m_max):
        out[m + 1] = (2.0 * m / x) * out[m] - out[m - 1]
    return out
