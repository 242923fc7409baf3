"""Isolated heaving truncated vertical cylinder by eigenfunction matching.

Garrett (1971) diffraction and Yeung (1981) radiation, in the Galerkin pairing of
the project brief (potential continuity projected on the interior modes, radial
velocity on the exterior modes). Geometry: radius ``a`` (m), draft ``d`` (m),
depth ``h`` (m), gap under the body ``b = h - d``. Conventions: those of
:mod:`wecviz.conventions` (Capytaine's, ``exp(-i omega t)``).

Bases (angular order m, factor ``exp(i m theta)`` dropped):

* exterior depth modes ``Z_0 = cosh k0(z+h)/sqrt(N_0)``, ``Z_n = cos k_n(z+h)/sqrt(N_n)``
  with ``(1/h) int Z_n Z_l dz = delta_nl``;
* scattered (outgoing) radial functions normalised at ``r = a``:
  ``H_m(k0 r)/H_m(k0 a)`` and ``K_m(k_n r)/K_m(k_n a)``;
* incident (regular) radial functions: ``J_m(k0 r)`` (unnormalised; it has zeros) and
  ``I_m(k_n r)/I_m(k_n a)``.

The interior coefficients are eliminated, leaving one ``(N+1) x (N+1)`` complex
system per (omega, m), solved batched over the frequency grid.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import special

from wecviz.conventions import Environment
from wecviz.hydro._bessel import (
    derivative_j,
    evanescent_norms,
    log_derivative_h,
    log_derivative_i,
    propagating_factors,
)
from wecviz.hydro._threads import blas_threads, parallel_map
from wecviz.waves import evanescent_wavenumbers, wavenumber

# --- truncation ---------------------------------------------------------------------------

N_MODES_PER_DEPTH_RATIO = 8.0
N_MODES_OFFSET = 50
"""Single-body exterior modes N = ceil(8 h/a) + 50, clipped to [200, 1200]; docs/hydrodynamics.md."""
N_MODES_MIN = 200
N_MODES_MAX = 1200
HIGH_ORDER_MODES = 200
"""Orders m >= 1 use min(N, max(N/4, 200)) vertical modes (J scaled alike): they enter only
through the exchange; the change is < 1e-5 relative (docs/hydrodynamics.md)."""
ANGULAR_TOL = 1e-4
"""M: the smallest order >= 3 with |J_{M+1}'(k0 a) / H_{M+1}'(k0 a)| |H_{M+1}(k0 L_min)| < ANGULAR_TOL."""
N_ANGULAR_MIN = 3
N_ANGULAR_MAX = 30
ANGULAR_MARGIN = 4
"""Without a neighbour (isolated body) M = ceil(k0 a) + ANGULAR_MARGIN."""
EXCHANGE_DECAY = 5.5
"""N_int = ceil(EXCHANGE_DECAY h / (pi gap)): mode N_int decays by exp(-5.5) across the gap."""
N_EXCHANGE_MIN = 4
N_EXCHANGE_MAX = 24


def angular_order(radius: float, k0: ArrayLike, min_distance: float | None) -> int:
    """Angular truncation M for bodies of radius a (m) at centre distance >= min_distance (m).

    The importance of order m in the exchange is estimated by the bottom-mounted
    cylinder's scattering |J_m'(k0 a)/H_m'(k0 a)| times the Graf factor |H_m(k0 L_min)|.
    """
    k = np.atleast_1d(np.asarray(k0, dtype=float))
    if min_distance is None or not np.isfinite(min_distance):
        return math.ceil(float(np.max(k)) * radius) + ANGULAR_MARGIN
    for m in range(N_ANGULAR_MIN, N_ANGULAR_MAX):
        nxt = m + 1
        est = np.abs(special.jvp(nxt, k * radius) / special.h1vp(nxt, k * radius)) * np.abs(
            special.hankel1(nxt, k * min_distance)
        )
        if np.all(est < ANGULAR_TOL):
            return m
    return N_ANGULAR_MAX


@dataclass(frozen=True)
class Truncation:
    """Truncation orders; ``None`` means "chosen automatically" (see :func:`resolve_truncation`).

    Attributes:
        n_modes: N, exterior vertical modes of the single-body solve (evanescent count).
        n_interior: J, interior vertical modes under the body (default N (h - d)/h).
        n_angular: M, angular orders -M..M kept in the array exchange.
        n_exchange: N_int, evanescent modes kept in the exchange between bodies.
    """

    n_modes: int | None = None
    n_interior: int | None = None
    n_angular: int | None = None
    n_exchange: int | None = None

    def __post_init__(self) -> None:
        for name in ("n_modes", "n_interior", "n_angular", "n_exchange"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, (int, np.integer)) or value < 0):
                raise ValueError(f"Truncation.{name} must be a non-negative integer or None, got {value!r}")

    def doubled(self, resolved: Truncation) -> Truncation:
        """Every order of ``resolved`` (a fully specified truncation) doubled."""
        return Truncation(
            2 * resolved.n_modes, 2 * resolved.n_interior, 2 * resolved.n_angular, 2 * resolved.n_exchange
        )


def resolve_truncation(
    radius: float,
    draft: float,
    omega: ArrayLike,
    env: Environment = Environment(),
    truncation: Truncation | None = None,
    min_gap: float | None = None,
) -> Truncation:
    """Fill the ``None`` orders of ``truncation`` by the rule documented in docs/hydrodynamics.md.

    * N = clip(ceil(8 h / a) + 50, 200, 1200): the corner singularity makes the convergence
      algebraic with a rate set by h/a (brief §1.8);
    * J = max(ceil(N (h - d)/h), 8): matched vertical wavelengths;
    * M from :func:`angular_order` (the smallest order whose next order's estimated exchange
      weight is < 1e-4 over the grid; ceil(k0 a) + 4 for an isolated body);
    * N_int = ceil(5.5 h / (pi gap)), 4 <= N_int <= 24, with ``min_gap`` the smallest
      surface-to-surface distance L - 2a (m); 4 when there is no neighbour.
    """
    t = truncation or Truncation()
    h = env.depth
    n_modes = t.n_modes
    if n_modes is None:
        n_modes = math.ceil(N_MODES_PER_DEPTH_RATIO * h / radius) + N_MODES_OFFSET
        n_modes = int(np.clip(n_modes, N_MODES_MIN, N_MODES_MAX))
    n_interior = t.n_interior
    if n_interior is None:
        n_interior = max(math.ceil(n_modes * (h - draft) / h), 8)
    n_angular = t.n_angular
    if n_angular is None:
        k0 = wavenumber(np.asarray(omega, dtype=float), h, env.g)
        n_angular = angular_order(radius, k0, None if min_gap is None else min_gap + 2.0 * radius)
    n_exchange = t.n_exchange
    if n_exchange is None:
        if min_gap is None or not np.isfinite(min_gap):
            n_exchange = N_EXCHANGE_MIN
        else:
            n_exchange = math.ceil(EXCHANGE_DECAY * h / (np.pi * max(min_gap, 1e-6)))
            n_exchange = int(np.clip(n_exchange, N_EXCHANGE_MIN, N_EXCHANGE_MAX))
    n_exchange = min(n_exchange, n_modes)
    return Truncation(n_modes, n_interior, n_angular, n_exchange)


# --- single-body operators ----------------------------------------------------------------


def _freeze(*arrays: NDArray) -> None:
    for a in arrays:
        a.setflags(write=False)


@dataclass(frozen=True, eq=False)
class SingleBodyOperators:
    """Single-cylinder operators on a frequency grid (all arrays read-only).

    Index conventions: ``w`` frequency, ``m`` angular order 0..M (order -m follows from
    :meth:`diffraction_block`), ``n`` scattered vertical mode, ``l`` incident vertical mode
    (0 = propagating, 1.. = evanescent). Normalised bases as in the module docstring.

    Attributes:
        radius, draft: geometry (m).
        env: fluid and depth.
        truncation: the resolved orders (N, J, M, N_int).
        omega: (nw,) rad/s.  k0: (nw,) rad/m.  kn: (nw, N) evanescent wavenumbers (rad/m).
        scattered: (nw, M+1, N+1, N_int+1) complex: normalised scattered coefficients A_n
            for a unit incident partial wave (m, l); rows n <= N_int form the diffraction
            transfer matrix of the exchange.
        radiation: (nw, N+1) complex: normalised outgoing coefficients of the heave
            radiation potential for unit velocity (order m = 0).
        force: (nw, N_int+1) complex: heave force (N) per unit coefficient of the incident
            partial wave (0, l) (direct route).
        added_mass: (nw,) kg.  radiation_damping: (nw,) N s/m.
        excitation_force: (nw,) complex N/m, unit wave, phase at the body centre.
        wave_coefficient: (nw,) complex: alpha_0' = -i g sqrt(N_0)/(omega cosh k0 h), the
            J_0 Z_0 coefficient of a unit plane wave.
    """

    radius: float
    draft: float
    env: Environment
    truncation: Truncation
    omega: NDArray
    k0: NDArray
    kn: NDArray
    scattered: NDArray
    radiation: NDArray
    force: NDArray
    added_mass: NDArray
    radiation_damping: NDArray
    excitation_force: NDArray
    wave_coefficient: NDArray

    @property
    def diffraction(self) -> NDArray:
        """(nw, M+1, N_int+1, N_int+1) diffraction transfer matrix blocks, m = 0..M."""
        n = self.truncation.n_exchange + 1
        return self.scattered[:, :, :n, :]

    def diffraction_block(self, m: int) -> NDArray:
        """(nw, N_int+1, N_int+1) block of order m (negative allowed: J_{-m} = (-1)^m J_m)."""
        block = self.diffraction[:, abs(m)]
        if m < 0 and abs(m) % 2 == 1:
            block = block.copy()
            block[:, :, 0] *= -1.0
        return block

    @property
    def unnormalised_diffraction_00(self) -> NDArray:
        """(nw, M+1) propagating-propagating entry B_00^(m) in unnormalised coefficients."""
        m = np.arange(self.truncation.n_angular + 1)
        h = special.hankel1(m[None, :], (self.k0 * self.radius)[:, None])
        return self.scattered[:, :, 0, 0] / h


def _validate_body(radius: float, draft: float, env: Environment) -> None:
    if not (np.isfinite(radius) and radius > 0):
        raise ValueError(f"radius must be a finite number > 0 m, got {radius!r}")
    if not (np.isfinite(draft) and 0 < draft < env.depth):
        raise ValueError(f"draft must be in (0, depth={env.depth}) m, got {draft!r}")


def _validate_omega(omega: ArrayLike) -> NDArray:
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ValueError("omega must be a non-empty 1-D array of finite values > 0 rad/s")
    return w


def _compute_operators(
    radius: float, draft: float, omega: NDArray, env: Environment, trunc: Truncation, orders: int | None
) -> SingleBodyOperators:
    a, d, h = float(radius), float(draft), env.depth
    rho, g = env.rho, env.g
    b = h - d
    n_ev, n_in, n_x = trunc.n_modes, trunc.n_interior, trunc.n_exchange
    m_max = trunc.n_angular if orders is None else orders
    nw = omega.size

    k0 = wavenumber(omega, h, g)  # (nw,)
    kn = evanescent_wavenumbers(omega, h, n_ev, g)  # (nw, N)
    lam = np.arange(n_in + 1) * np.pi / b  # (J+1,)
    eps = np.where(np.arange(n_in + 1) == 0, 1.0, 0.5)
    sign_j = (-1.0) ** np.arange(n_in + 1)

    # Coupling integrals L_{jn} = int_gap cos(lam_j s) Z_n ds, (nw, J+1, N+1).
    sq_over_cosh, sq_scaled = propagating_factors(k0, h)
    # sinh(k0 b)/sqrt(N_0) = (exp(k0 (b - h)) - exp(-k0 (b + h))) / (2 sqrt(N_0) exp(-k0 h))
    sinh_b = 0.5 * (np.exp(k0 * (b - h)) - np.exp(-k0 * (b + h))) / sq_scaled  # (nw,)
    sqrt_nn = evanescent_norms(kn, h)  # (nw, N)
    # Cauchy structure: L_jn = (-1)^j v_n / (kappa_n - lam_j^2) with kappa_0 = -k0^2, kappa_n = k_n^2,
    # v_0 = -k0 sinh(k0 b)/sqrt(N_0), v_n = k_n sin(k_n b)/sqrt(N_n); then W = L^T D L follows
    # from partial fractions in O(N J) work instead of O(N^2 J).
    kappa = np.concatenate([-(k0**2)[:, None], kn**2], axis=1)  # (nw, N+1)
    vfac = np.concatenate([(-k0 * sinh_b)[:, None], kn * np.sin(kn * b) / sqrt_nn], axis=1)
    cauchy = 1.0 / (kappa[:, None, :] - (lam**2)[None, :, None])  # (nw, J+1, N+1)
    L = cauchy * vfac[:, None, :]
    L[:, 1::2, :] *= -1.0
    # k_n = lam_j (measure zero) makes v_n and the denominator vanish together: there use the
    # exact form k b sinc((k - lam) b)/((k + lam) sqrt(N)) and the direct product for W.
    jstar = np.clip(np.rint(kn * b / np.pi), 0, n_in).astype(int)
    near_degenerate = np.any(np.abs(kn - lam[jstar]) * b < 1e-6, axis=1)
    if np.any(near_degenerate):
        kk = kn[near_degenerate][:, None, :]
        ll = lam[None, :, None]
        L[near_degenerate, :, 1:] = kk * b * np.sinc((kk - ll) * b / np.pi) / (
            (kk + ll) * sqrt_nn[near_degenerate][:, None, :]
        )

    # Particular solution terms (heave radiation, m = 0).
    P = np.empty(n_in + 1)
    P[0] = b * b / 6.0 - a * a / 4.0
    P[1:] = sign_j[1:] * b * b / (np.arange(1, n_in + 1) * np.pi) ** 2
    int_z = np.empty((nw, n_ev + 1))
    int_z[:, 0] = sinh_b / k0
    int_z[:, 1:] = np.sin(kn * b) / (kn * sqrt_nn)
    S = -(a / (2.0 * b)) * int_z  # (nw, N+1)
    Q = np.empty(n_in + 1)
    Q[0] = a * a / 2.0
    x_l = lam[1:] * a
    Q[1:] = a * special.ive(1, x_l) / (lam[1:] * special.ive(0, x_l))
    wq = sign_j * Q / (b * eps)  # weights turning (L A + s_pot) into sum_j (-1)^j Q_j C_j

    scattered = np.zeros((nw, m_max + 1, n_ev + 1, n_x + 1), dtype=complex)
    force = np.empty((nw, n_x + 1), dtype=complex)
    radiation = np.empty((nw, n_ev + 1), dtype=complex)
    c_rad = np.empty(nw, dtype=complex)
    k0a = k0 * a
    lrange = np.arange(n_x + 1)
    # Orders m >= 1 enter only through the exchange between bodies: they are solved with a
    # fraction of the vertical modes (same J/N ratio), checked by the doubling study.
    n_ev_hi = max(math.ceil(0.25 * n_ev), HIGH_ORDER_MODES, n_x)
    n_in_hi = math.ceil(n_in * n_ev_hi / n_ev)
    cauchy_sq = cauchy * cauchy
    P_full = _cauchy_factors(kappa, vfac)
    k_ratio = special.k1e(kn * a) / special.k0e(kn * a)  # K_{m+1}/K_m at m = 0, (nw, N)
    for m in range(m_max + 1):
        ne, ni = (n_ev, n_in) if m == 0 else (min(n_ev_hi, n_ev), min(n_in_hi, n_in))
        Lm = L[:, : ni + 1, : ne + 1]
        knm = kn[:, :ne]
        rho_int = np.empty(ni + 1)
        rho_int[0] = m / a
        rho_int[1:] = lam[1 : ni + 1] * log_derivative_i(m, x_l[:ni])
        dvec = rho_int / (b * eps[: ni + 1])
        if ne == n_ev and ni == n_in:
            mat = _cauchy_gram(cauchy, cauchy_sq, P_full, vfac, dvec)
        else:
            mat = _cauchy_gram(cauchy[:, : ni + 1, : ne + 1], cauchy_sq[:, : ni + 1, : ne + 1],
                             P_full[:, : ne + 1, : ne + 1], vfac[:, : ne + 1], dvec)
        if np.any(near_degenerate):
            sel = near_degenerate
            mat[sel] = -np.matmul(Lm[sel].transpose(0, 2, 1) * dvec, Lm[sel])  # -L^T D L, real
        diag0 = h * k0 * log_derivative_h(m, k0a)  # the only complex entry of the matrix
        w_cols = -mat[:, :, : n_x + 1]  # W[:, :, l] for the incident right-hand sides
        idx = np.arange(1, ne + 1)
        mat[:, idx, idx] += h * knm * (m / (knm * a) - k_ratio[:, :ne])  # k K_m'/K_m
        k_ratio = 1.0 / k_ratio + 2.0 * (m + 1) / (kn * a)  # K_{m+2}/K_{m+1} (upward, stable)
        mat[:, 0, 0] += diag0.real
        # Incident partial waves l = 0..N_int: R(a) and R'(a) (real).
        r_a = np.ones((nw, n_x + 1))
        r_da = np.empty((nw, n_x + 1))
        r_a[:, 0] = special.jv(m, k0a)
        r_da[:, 0] = k0 * derivative_j(m, k0a)
        r_da[:, 1:] = kn[:, :n_x] * log_derivative_i(m, kn[:, :n_x] * a)
        cols = [w_cols * r_a[:, None, :]]
        if m == 0:
            cols.append((S - np.matmul(dvec * P, Lm))[:, :, None])
        e0 = np.zeros((nw, ne + 1, 1))
        e0[:, 0] = 1.0
        rhs = np.concatenate(cols + [e0], axis=2)
        rhs[:, lrange, lrange] -= h * r_da
        sol = _solve_rank_one(mat, rhs, 1j * diag0.imag)
        scattered[:, m, : ne + 1] = sol[:, :, : n_x + 1]
        if m == 0:
            # G_l = 2 pi i omega rho sum_j (-1)^j Q_j C_j, C = (L A + R(a) L[:, l]) / (b eps)
            la = np.matmul(L, sol[:, :, : n_x + 1])
            la += L[:, :, : n_x + 1] * r_a[:, None, :]
            force[:] = 2j * np.pi * omega[:, None] * rho * np.einsum("j,wjl->wl", wq, la)
            radiation[:] = sol[:, :, -1]
            lar = np.matmul(L, radiation[:, :, None])[..., 0] - P[None, :]
            c_rad[:] = np.einsum("j,wj->w", wq, lar)

    cp = 2.0 * np.pi * rho * (a * a * b / 4.0 - a**4 / (16.0 * b) + c_rad)  # A + i B / omega
    added_mass = cp.real.copy()
    damping = omega * cp.imag
    alpha0 = -1j * g * sq_over_cosh / omega
    excitation = alpha0 * force[:, 0]
    ops = SingleBodyOperators(
        radius=a,
        draft=d,
        env=env,
        truncation=Truncation(n_ev, n_in, m_max, n_x),
        omega=omega.copy(),
        k0=k0,
        kn=kn,
        scattered=scattered,
        radiation=radiation,
        force=force,
        added_mass=added_mass,
        radiation_damping=damping,
        excitation_force=excitation,
        wave_coefficient=alpha0,
    )
    _freeze(ops.omega, k0, kn, scattered, radiation, force, added_mass, damping, excitation, alpha0)
    return ops


def _cauchy_factors(kappa: NDArray, v: NDArray) -> NDArray:
    """P[n, l] = v_n v_l / (kappa_l - kappa_n) (zero on the diagonal), m-independent part of W."""
    dk = kappa[:, None, :] - kappa[:, :, None]
    n = kappa.shape[1]
    idx = np.arange(n)
    dk[:, idx, idx] = np.inf
    P = v[:, :, None] * v[:, None, :]
    P /= dk
    return P


def _cauchy_gram(cauchy: NDArray, cauchy_sq: NDArray, P: NDArray, v: NDArray, dvec: NDArray) -> NDArray:
    """-W (negated: ready for the system matrix), W = L^T diag(dvec) L.

    L_jn = s_j v_n cauchy_jn with cauchy_jn = 1/(kappa_n - mu_j) and s_j = +-1.

    Off-diagonal: v_n v_l (g_n - g_l)/(kappa_l - kappa_n) with g_n = sum_j dvec_j cauchy_jn;
    diagonal: v_n^2 sum_j dvec_j cauchy_jn^2 (partial fractions: O(N J) work, not O(N^2 J)).
    """
    g = np.matmul(dvec, cauchy)  # (nw, N+1)
    neg = g[:, None, :] - g[:, :, None]  # -(g_n - g_l) at [n, l]
    neg *= P
    n = v.shape[1]
    idx = np.arange(n)
    neg[:, idx, idx] = -np.matmul(dvec, cauchy_sq) * v * v
    return neg


_CHUNK_ELEMENTS = 2**20  # frequencies per chunk chosen so that (chunk, N+1, N+1) stays cache-sized


def _compute_operators_chunked(
    radius: float, draft: float, omega: NDArray, env: Environment, trunc: Truncation, orders: int | None
) -> SingleBodyOperators:
    """:func:`_compute_operators` over cache-sized blocks of frequencies, merged."""
    chunk = max(1, _CHUNK_ELEMENTS // (trunc.n_modes + 1) ** 2)
    if omega.size <= chunk:
        return _compute_operators(radius, draft, omega, env, trunc, orders)
    parts = parallel_map(lambda s: _compute_operators(radius, draft, omega[s : s + chunk], env, trunc, orders),
                         range(0, omega.size, chunk))
    first = parts[0]
    fields = {}
    for name in ("omega", "k0", "kn", "scattered", "radiation", "force", "added_mass", "radiation_damping",
                 "excitation_force", "wave_coefficient"):
        arr = np.concatenate([getattr(p, name) for p in parts], axis=0)
        arr.setflags(write=False)
        fields[name] = arr
    return SingleBodyOperators(radius=first.radius, draft=first.draft, env=env, truncation=first.truncation,
                               **fields)


def _solve_rank_one(mat: NDArray, rhs: NDArray, delta: NDArray) -> NDArray:
    """Solve (mat + delta e0 e0^T) x = rhs[..., :-1] batched, with mat, rhs real and delta complex.

    ``rhs``'s last column must be e0. One real LU per matrix (Sherman-Morrison); matrices
    whose real part is nearly singular are re-solved in complex arithmetic.
    """
    y = np.linalg.solve(mat, rhs)
    z = y[:, :, -1]
    y = y[:, :, :-1]
    denom = 1.0 + delta * z[:, 0]
    x = y - z[:, :, None] * (delta[:, None] * y[:, 0, :] / denom[:, None])[:, None, :]
    bad = ~np.isfinite(x).all(axis=(1, 2)) | (np.abs(delta * z[:, 0]) > 1e6) | (np.abs(denom) < 1e-6)
    if np.any(bad):
        full = mat[bad].astype(complex)
        full[:, 0, 0] += delta[bad]
        x[bad] = np.linalg.solve(full, rhs[bad][:, :, :-1].astype(complex))
    return x


_CACHE: OrderedDict = OrderedDict()
_CACHE_SIZE = 8


def single_body_operators(
    radius: float,
    draft: float,
    omega: ArrayLike,
    env: Environment = Environment(),
    truncation: Truncation | None = None,
    min_gap: float | None = None,
) -> SingleBodyOperators:
    """Single-body operators on a frequency grid, cached (LRU of 8) per geometry/grid/orders.

    Args:
        radius: a (m), > 0.  draft: d (m), 0 < d < depth.  omega: (nw,) rad/s.
        env: fluid and depth.  truncation: orders (``None`` entries automatic).
        min_gap: smallest surface-to-surface distance to a neighbour (m), sets N_int.
    """
    _validate_body(radius, draft, env)
    w = _validate_omega(omega)
    trunc = resolve_truncation(radius, draft, w, env, truncation, min_gap)
    key = (float(radius), float(draft), env, w.tobytes(), trunc)
    ops = _CACHE.get(key)
    if ops is not None:
        _CACHE.move_to_end(key)
        return ops
    with blas_threads():
        ops = _compute_operators_chunked(float(radius), float(draft), w, env, trunc, None)
    _CACHE[key] = ops
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return ops


def clear_cache() -> None:
    """Empty the single-body operator cache."""
    _CACHE.clear()


def isolated_coefficients(
    radius: float,
    draft: float,
    omega: ArrayLike,
    env: Environment = Environment(),
    truncation: Truncation | None = None,
) -> tuple[NDArray, NDArray, NDArray]:
    """Heave added mass (kg), radiation damping (N s/m) and excitation force (complex N/m).

    One isolated cylinder centred at the origin, unit-amplitude incident wave (the force
    is the same for every wave direction). Arrays of shape (nw,).
    """
    _validate_body(radius, draft, env)
    w = _validate_omega(omega)
    trunc = resolve_truncation(radius, draft, w, env, truncation)
    trunc = Truncation(trunc.n_modes, trunc.n_interior, 0, 0)
    key = (float(radius), float(draft), env, w.tobytes(), trunc)
    ops = _CACHE.get(key)
    if ops is None:
        with blas_threads():
            ops = _compute_operators_chunked(float(radius), float(draft), w, env, trunc, 0)
        _CACHE[key] = ops
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return ops.added_mass.copy(), ops.radiation_damping.copy(), ops.excitation_force.copy()


def froude_krylov_force(radius: float, draft: float, omega: ArrayLike, env: Environment = Environment()) -> NDArray:
    """Closed-form Froude-Krylov heave force (N/m), phase at the body centre:
    2 pi rho g a J_1(k0 a) cosh(k0 (h - d)) / (k0 cosh(k0 h))."""
    _validate_body(radius, draft, env)
    w = _validate_omega(omega)
    h = env.depth
    k0 = wavenumber(w, h, env.g)
    ratio = np.exp(-k0 * draft) * (1.0 + np.exp(-2.0 * k0 * (h - draft))) / (1.0 + np.exp(-2.0 * k0 * h))
    return 2.0 * np.pi * env.rho * env.g * radius * special.j1(k0 * radius) * ratio / k0
