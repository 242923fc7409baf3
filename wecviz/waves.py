"""Linear water waves: the finite-depth dispersion relation and group velocity.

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

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wecviz.conventions import GRAVITY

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
