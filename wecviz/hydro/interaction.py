"""Multiple scattering between identical heaving cylinders (Kagemoto & Yue interaction method).

Each body's field is expanded in its own partial waves (angular orders -M..M, the
propagating mode and N_int evanescent modes, normalised as in
:mod:`wecviz.hydro.cylinder`). Graf's addition theorem (:mod:`wecviz.hydro.graf`) maps the
waves scattered by body q onto the incident waves of body p; the array system
``(I - B T) a_S = rhs`` is solved for every radiation and diffraction right-hand side with one
dense LU per frequency (the reference) or, for large arrays, by GMRES
(:mod:`wecviz.hydro.krylov`). For the power of a given design, :func:`solve_array_motion`
eliminates the bodies' heave inside the system and solves one right-hand side per wave
direction. Conventions: :mod:`wecviz.conventions`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wecviz.conventions import Environment, convention_attrs
from wecviz.files import atomic_path
from wecviz.hydro._bessel import evanescent_norms, hankel_orders, kve_orders, propagating_factors
from wecviz.hydro._threads import FrequencyProgress, blas_threads, parallel_map
from wecviz.hydro.cylinder import (
    SingleBodyOperators,
    Truncation,
    _validate_body,
    _validate_omega,
    single_body_operators,
)
from wecviz.hydro.graf import pair_transfer
from wecviz.hydro.krylov import GMRES_TOL, iterative_forces
from wecviz.waves import wavenumber

_CHUNK_BYTES = 4 * 2**20  # memory budget of one batch of system matrices (cache-sized)
ITERATIVE_MIN_BODIES = 10
"""``solver="auto"`` uses GMRES from this many bodies (faster from about here; docs/benchmarks.md)."""


@dataclass(frozen=True, eq=False)
class HydroCoefficients:
    """Heave hydrodynamic coefficients of an array (SI units, conventions of wecviz.conventions).

    Attributes:
        omega: (nw,) rad/s.
        added_mass: (nw, n, n) kg.
        radiation_damping: (nw, n, n) N s/m.
        excitation_force: complex N per m of wave amplitude, phase at the global origin;
            (nw, n) when ``beta`` is a float, (nw, nb, n) when ``beta`` is a 1-D array.
        beta: wave direction(s) (rad), float or (nb,) array.
        x, y: (n,) body centres (m).  radius, draft: (m).  depth, rho, g: environment.
        iterations: (nw,) GMRES products with the system matrix per frequency (iterative
            solver), ``None`` for the direct solve.
    """

    omega: NDArray
    added_mass: NDArray
    radiation_damping: NDArray
    excitation_force: NDArray
    beta: float | NDArray
    x: NDArray | None = None
    y: NDArray | None = None
    radius: float | None = None
    draft: float | None = None
    env: Environment = Environment()
    iterations: NDArray | None = None

    def to_xarray(self):
        """Capytaine-layout :class:`xarray.Dataset`.

        Dims ``omega``, ``wave_direction``, ``radiating_dof``, ``influenced_dof``; the
        complex excitation force is split on a ``complex`` dim with coords ['re', 'im'] (as
        Capytaine's ``separate_complex_values`` does for NetCDF export).
        """
        import xarray as xr

        n = self.added_mass.shape[-1]
        dofs = [f"wec{i}__Heave" for i in range(n)]
        betas = np.atleast_1d(np.asarray(self.beta, dtype=float))
        fe = self.excitation_force.reshape(self.omega.size, betas.size, n)
        fe_split = np.stack([fe.real, fe.imag], axis=-1)
        coords = {
            "omega": ("omega", self.omega),
            "wave_direction": ("wave_direction", betas),
            "radiating_dof": ("radiating_dof", dofs),
            "influenced_dof": ("influenced_dof", dofs),
            "complex": ("complex", ["re", "im"]),
            "wavenumber": ("omega", wavenumber(self.omega, self.env.depth, self.env.g)),
            "period": ("omega", 2.0 * np.pi / self.omega),
            "rho": self.env.rho,
            "g": self.env.g,
            "water_depth": self.env.depth,
        }
        data = {
            "added_mass": (("omega", "radiating_dof", "influenced_dof"), self.added_mass),
            "radiation_damping": (("omega", "radiating_dof", "influenced_dof"), self.radiation_damping),
            "excitation_force": (("omega", "wave_direction", "influenced_dof", "complex"), fe_split),
        }
        if self.x is not None:
            data["body_x"] = (("influenced_dof",), np.asarray(self.x, dtype=float))
            data["body_y"] = (("influenced_dof",), np.asarray(self.y, dtype=float))
        attrs = convention_attrs()
        attrs.update(method="ms", radius=float(self.radius or np.nan), draft=float(self.draft or np.nan))
        return xr.Dataset(data, coords=coords, attrs=attrs)


# --- validation ---------------------------------------------------------------------------


def smallest_gap(radius: float, dist: NDArray) -> float | None:
    """The smallest wall-to-wall gap (m) between bodies of radius ``radius`` with centre distances ``dist``
    ((n, n), m); None for a single body. It sets the automatic truncation's exchange orders."""
    n = dist.shape[0]
    return float(np.min(dist[np.triu_indices(n, 1)]) - 2 * radius) if n > 1 else None


def _validate_layout(radius: float, x: ArrayLike, y: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
    xa = np.atleast_1d(np.asarray(x, dtype=float))
    ya = np.atleast_1d(np.asarray(y, dtype=float))
    if xa.ndim != 1 or ya.ndim != 1 or xa.size == 0:
        raise ValueError("x and y must be non-empty 1-D sequences of body centres (m)")
    if xa.size != ya.size:
        raise ValueError(f"x and y must have the same length, got {xa.size} and {ya.size}")
    if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(ya))):
        raise ValueError("x and y must be finite (m)")
    dist = np.hypot(xa[:, None] - xa[None, :], ya[:, None] - ya[None, :])
    iu = np.triu_indices(xa.size, 1)
    if iu[0].size and np.min(dist[iu]) <= 2.0 * radius:
        k = int(np.argmin(dist[iu]))
        i, j = iu[0][k], iu[1][k]
        raise ValueError(
            f"x, y: cylinders {i} and {j} overlap or touch (centre distance {dist[i, j]:.6g} m <= 2 radius = "
            f"{2 * radius:.6g} m)"
        )
    return xa, ya, dist


def _validate_solver(solver: str, tol: float, n_body: int) -> str:
    """The solver to run ("direct" or "iterative") for ``solver`` in direct | iterative | auto."""
    if solver not in ("direct", "iterative", "auto"):
        raise ValueError(f"solver must be 'direct', 'iterative' or 'auto', got {solver!r}")
    if not (isinstance(tol, (float, int)) and 0.0 < tol < 1.0):
        raise ValueError(f"tol must be a float with 0 < tol < 1 (relative GMRES residual), got {tol!r}")
    if solver == "auto":
        return "iterative" if n_body >= ITERATIVE_MIN_BODIES else "direct"
    return solver


def _validate_beta(beta: float | ArrayLike) -> tuple[NDArray, bool]:
    arr = np.asarray(beta, dtype=float)
    if arr.ndim > 1 or not np.all(np.isfinite(arr)) or arr.size == 0:
        raise ValueError("beta must be a finite float or a non-empty 1-D array (rad)")
    return np.atleast_1d(arr), arr.ndim == 1


# --- array solve --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _ArraySolution:
    ops: SingleBodyOperators
    a_scat_diff: NDArray  # (nw, nb_dirs, n, 2M+1, N_int+1)
    a_scat_rad: NDArray  # (nw, n_rad, n, 2M+1, N_int+1), radiating body index first
    a_inc_diff: NDArray  # (nw, nbeta, n, 2M+1, N_int+1) total incident coefficients
    a_inc_rad: NDArray  # (nw, n_rad, n, 2M+1, N_int+1) incident part (from the others)
    added_mass: NDArray
    radiation_damping: NDArray
    excitation_force: NDArray  # (nw, nbeta, n)
    iterations: NDArray | None = None  # (nw,) GMRES products per frequency (iterative solver)


def _operators(radius: float, draft: float, x: NDArray, y: NDArray, dist: NDArray, omega: NDArray, betas: NDArray,
               env: Environment, truncation: Truncation | None) -> tuple[SingleBodyOperators, NDArray, NDArray]:
    """Single-body operators, diffraction blocks (nw, 2M+1, N_int+1, N_int+1) for orders -M..M and the
    ambient-wave incident coefficients (nw, nbeta, n, 2M+1) of the propagating mode at each body."""
    ops = single_body_operators(radius, draft, omega, env, truncation, smallest_gap(radius, dist))
    mmax = ops.truncation.n_angular
    orders = np.arange(-mmax, mmax + 1)
    bdiag = ops.diffraction[:, np.abs(orders)].copy()
    odd_neg = (orders < 0) & (np.abs(orders) % 2 == 1)
    bdiag[:, odd_neg, :, 0] *= -1.0
    ph = np.exp(1j * ops.k0[:, None, None] * (x[None, None, :] * np.cos(betas)[None, :, None]
                                              + y[None, None, :] * np.sin(betas)[None, :, None]))
    ang = (1j ** orders)[None, :] * np.exp(-1j * orders[None, :] * betas[:, None])  # (nbeta, m)
    amb = ops.wave_coefficient[:, None, None, None] * ph[..., None] * ang[None, :, None, :]  # (nw,nb,n,m)
    return ops, bdiag, amb


def _solve(
    radius: float,
    draft: float,
    x: NDArray,
    y: NDArray,
    dist: NDArray,
    omega: NDArray,
    betas: NDArray,
    env: Environment,
    truncation: Truncation | None,
    keep_fields: bool = False,
    solver: str = "direct",
    tol: float = GMRES_TOL,
    solved: Callable[[int], None] | None = None,
) -> _ArraySolution:
    """Array solution by the dense LU (``solver="direct"``) or GMRES (``"iterative"``; forces only).

    ``solved(count)`` is called (from the worker threads) as each chunk of ``count`` frequencies is solved.
    """
    solved = solved or (lambda count: None)
    n = x.size
    iu = np.triu_indices(n, 1)
    ops, bdiag, amb = _operators(radius, draft, x, y, dist, omega, betas, env, truncation)
    mmax, nx = ops.truncation.n_angular, ops.truncation.n_exchange
    nm, nv = 2 * mmax + 1, nx + 1
    kb = nm * nv
    nw = omega.size
    orders = np.arange(-mmax, mmax + 1)
    nbeta = betas.size
    if solver == "iterative" and n > 1 and not keep_fields:
        f_all, iterations = iterative_forces(ops, bdiag, amb, x, y, dist, tol, solved=solved)
        return _array_coefficients(ops, omega, f_all, nbeta, iterations=iterations)

    # transfer matrices for p < q (receiver p, emitter q) and the reverse by symmetry
    if n > 1:
        p_idx, q_idx = iu
        angle = np.arctan2(y[p_idx] - y[q_idx], x[p_idx] - x[q_idx])
        t_pq = pair_transfer(ops.k0, ops.kn[:, :nx], ops.radius, mmax, dist[p_idx, q_idx], angle)  # (nw, npair, l, m, n)
        parity = (-1.0) ** np.abs(orders[None, :] - orders[:, None])  # (l, m)
        t_qp = t_pq * parity[None, None, :, :, None]
    a_scat = np.zeros((nw, nbeta + n, n, nm, nv), dtype=complex)
    a_inc = np.zeros_like(a_scat)
    a_inc[:, :nbeta, :, :, 0] = amb
    rhs = np.zeros_like(a_scat)
    # diffraction rhs: B a_amb
    rhs[:, :nbeta] = np.einsum("wmnl,wbpml->wbpmn", bdiag[:, :, :, :1], amb[..., None])
    for q in range(n):
        rhs[:, nbeta + q, q, mmax, :] = ops.radiation[:, :nv]

    if n > 1:
        chunk = max(1, int(_CHUNK_BYTES // (16 * (n * kb) ** 2)))
        diag_idx = np.arange(n * kb)
        def solve_chunk(s: int) -> None:
            sl = slice(s, min(s + chunk, nw))
            nwc = sl.stop - sl.start
            sysm = np.zeros((nwc, n, nm, nv, n, nm, nv), dtype=complex)
            bd = bdiag[sl]  # (w, m, n, n')
            for k, (p, q) in enumerate(zip(p_idx, q_idx)):
                # (B T_pq)[(m,n),(m',n')] = B[m][n,n'] t_pq[m, m', n']
                sysm[:, p, :, :, q] = -bd[:, :, :, None, :] * t_pq[sl, k][:, :, None, :, :]
                sysm[:, q, :, :, p] = -bd[:, :, :, None, :] * t_qp[sl, k][:, :, None, :, :]
            sysm = sysm.reshape(nwc, n * kb, n * kb)
            sysm[:, diag_idx, diag_idx] += 1.0
            b = rhs[sl].reshape(nwc, nbeta + n, n * kb).transpose(0, 2, 1)
            sol = np.linalg.solve(sysm, b)
            a_scat[sl] = sol.transpose(0, 2, 1).reshape(nwc, nbeta + n, n, nm, nv)
            solved(nwc)

        parallel_map(solve_chunk, range(0, nw, chunk))
        # incident from the other bodies: (T a_S)_p[(l, n)] = sum_q sum_m t_pq[l, m, n] a_S,q[(m, n)]
        for k, (p, q) in enumerate(zip(p_idx, q_idx)):
            a_inc[:, :, p] += np.einsum("wlmn,wrmn->wrln", t_pq[:, k], a_scat[:, :, q])
            a_inc[:, :, q] += np.einsum("wlmn,wrmn->wrln", t_qp[:, k], a_scat[:, :, p])
    else:
        a_scat[:] = rhs
        solved(nw)

    g_vec = ops.force  # (nw, nv), order m = 0
    f_all = np.einsum("wn,wrpn->wrp", g_vec, a_inc[:, :, :, mmax, :])  # (nw, nbeta+n, n)
    if not keep_fields:
        return _array_coefficients(ops, omega, f_all, nbeta)
    return _array_coefficients(ops, omega, f_all, nbeta, a_scat[:, :nbeta], a_scat[:, nbeta:], a_inc[:, :nbeta],
                               a_inc[:, nbeta:])


def _array_coefficients(ops: SingleBodyOperators, omega: NDArray, f_all: NDArray, nbeta: int, *fields: NDArray,
                        iterations: NDArray | None = None) -> _ArraySolution:
    """A, B, F from the forces f_all (nw, nbeta + n, n) of the incident waves (G . a_I at each body)."""
    n = f_all.shape[-1]
    exc = f_all[:, :nbeta]
    f_rad = f_all[:, nbeta:].copy()  # (nw, q, p): force on p due to q
    f_iso = 1j * omega * ops.added_mass - ops.radiation_damping
    f_rad[:, np.arange(n), np.arange(n)] += f_iso[:, None]
    f_rad = np.swapaxes(f_rad, 1, 2)  # (nw, p, q)
    added = f_rad.imag / omega[:, None, None]
    damping = -f_rad.real
    a_scat_diff, a_scat_rad, a_inc_diff, a_inc_rad = fields or (None,) * 4
    return _ArraySolution(
        ops=ops,
        a_scat_diff=a_scat_diff,
        a_scat_rad=a_scat_rad,
        a_inc_diff=a_inc_diff,
        a_inc_rad=a_inc_rad,
        added_mass=added,
        radiation_damping=damping,
        excitation_force=exc,
        iterations=iterations,
    )


def solve_array(
    radius: float,
    draft: float,
    x: ArrayLike,
    y: ArrayLike,
    omega: ArrayLike,
    beta: float | ArrayLike = 0.0,
    env: Environment = Environment(),
    truncation: Truncation | None = None,
    solver: str = "auto",
    tol: float = GMRES_TOL,
    progress: Callable[[int, int], object] | None = None,
) -> HydroCoefficients:
    """Heave A (kg), B (N s/m) and excitation forces (N/m, phase at the global origin) of an array.

    Args:
        radius: cylinder radius a (m), > 0.  draft: d (m), 0 < d < depth.
        x, y: (n,) centres (m); centre distances must exceed 2a.
        omega: (nw,) rad/s.  beta: wave direction (rad), float or 1-D array.
        env: fluid and depth.  truncation: orders (automatic where ``None``).
        solver: "direct" (dense LU per frequency, the reference), "iterative" (GMRES,
            :mod:`wecviz.hydro.krylov`) or "auto" (iterative from ``ITERATIVE_MIN_BODIES`` bodies).
        tol: GMRES relative residual per right-hand side, 0 < tol < 1 (iterative solver only).
        progress: optional ``progress(done, total)``, called with the number of frequencies solved
            so far as each frequency (GMRES) or chunk of frequencies (LU) is done, from whichever
            worker thread solved it; calls are serialised and monotone and the last is
            ``(total, total)``. It must be cheap; the results do not depend on it. If it raises, the
            solve stops (chunks not started are dropped) and the exception propagates: the way to
            cancel a running solve (:class:`wecviz.hydro._threads.FrequencyProgress`).
    """
    _validate_body(radius, draft, env)
    w = _validate_omega(omega)
    xa, ya, dist = _validate_layout(radius, x, y)
    betas, is_array = _validate_beta(beta)
    method = _validate_solver(solver, tol, xa.size)
    counter = FrequencyProgress(progress, w.size)
    with blas_threads():
        sol = _solve(float(radius), float(draft), xa, ya, dist, w, betas, env, truncation, solver=method, tol=tol,
                     solved=counter.advance)
    exc = sol.excitation_force if is_array else sol.excitation_force[:, 0]
    return HydroCoefficients(
        omega=w.copy(),
        added_mass=sol.added_mass,
        radiation_damping=sol.radiation_damping,
        excitation_force=exc,
        beta=betas.copy() if is_array else float(betas[0]),
        x=xa.copy(),
        y=ya.copy(),
        radius=float(radius),
        draft=float(draft),
        env=env,
        iterations=sol.iterations,
    )


def solve_array_motion(
    radius: float,
    draft: float,
    x: ArrayLike,
    y: ArrayLike,
    omega: ArrayLike,
    beta: float | ArrayLike,
    mechanical_impedance: ArrayLike,
    env: Environment = Environment(),
    truncation: Truncation | None = None,
    tol: float = GMRES_TOL,
    progress: Callable[[int, int], object] | None = None,
) -> NDArray:
    """Heave amplitudes xi (m per m of wave amplitude, phase at the global origin) of an array of given control.

    The bodies' motion is eliminated inside the multiple-scattering system, so GMRES solves one
    right-hand side per wave direction instead of n + n_beta (docs/hydrodynamics.md, "Power of
    a given design"): the same xi as :func:`solve_array` followed by
    :func:`wecviz.dynamics.solve_motion`, to the GMRES tolerance, at about N^2 cost instead of N^3.

    Args:
        radius, draft, x, y, omega, beta, env, truncation, tol, progress: as :func:`solve_array`
            (always the iterative solver; one body is solved exactly).
        mechanical_impedance: (nw, n) complex Z_mech = -omega^2 M - i omega B_pto + G + K_pto (N/m)
            of each body without its hydrodynamic added mass and damping
            (:func:`wecviz.dynamics.heave_impedance` with both zero); finite, with imaginary part
            -omega B_pto <= 0 (passive PTO).

    Returns:
        (nw, n) complex when ``beta`` is a float, (nw, nb, n) when it is a 1-D array.
    """
    _validate_body(radius, draft, env)
    w = _validate_omega(omega)
    xa, ya, dist = _validate_layout(radius, x, y)
    betas, is_array = _validate_beta(beta)
    _validate_solver("iterative", tol, xa.size)
    z_mech = np.asarray(mechanical_impedance, dtype=complex)
    if z_mech.shape != (w.size, xa.size):
        raise ValueError(f"mechanical_impedance must have shape (nw, n) = ({w.size}, {xa.size}), got {z_mech.shape}")
    if not np.all(np.isfinite(z_mech)):
        raise ValueError("mechanical_impedance must be finite (N/m)")
    if np.any(z_mech.imag > 0):
        raise ValueError("mechanical_impedance: the imaginary part -omega B_pto must be <= 0 (B_pto >= 0, N s/m)")
    counter = FrequencyProgress(progress, w.size)
    with blas_threads():
        ops, bdiag, amb = _operators(float(radius), float(draft), xa, ya, dist, w, betas, env, truncation)
        # u_i = (G . a_I,i) / Z_v,i, Z_v = (i / omega) Z_mech - f_iso, f_iso = i omega A_iso - B_iso (per unit velocity)
        f_iso = 1j * w * ops.added_mass - ops.radiation_damping
        response = 1.0 / (1j / w[:, None] * z_mech - f_iso[:, None])
        if xa.size > 1:
            force, _ = iterative_forces(ops, bdiag, amb, xa, ya, dist, tol, solved=counter.advance, response=response)
        else:  # one body: the incident wave is the ambient one
            force = ops.force[:, None, None, 0] * amb[..., ops.truncation.n_angular]
            counter.advance(w.size)
    xi = 1j * response[:, None, :] * force / w[:, None, None]  # xi = i u / omega
    return xi if is_array else xi[:, 0]


# --- free-surface elevation ---------------------------------------------------------------


def wave_field(
    radius: float,
    draft: float,
    x: ArrayLike,
    y: ArrayLike,
    omega: float,
    beta: float,
    motions: ArrayLike,
    grid_x: ArrayLike,
    grid_y: ArrayLike,
    env: Environment = Environment(),
    truncation: Truncation | None = None,
    parts: str = "total",
) -> NDArray:
    """Complex free-surface elevation (m per m of wave amplitude) on a grid.

    eta = incident + scattered + radiated (for complex heave displacements ``motions`` (n,)
    in m per m of wave amplitude); NaN inside the cylinder footprints. ``grid_x`` and
    ``grid_y`` broadcast together (m). ``parts`` selects "total", "incident",
    "diffracted" (incident + scattered), or "radiated".
    """
    _validate_body(radius, draft, env)
    w = _validate_omega(omega)
    if w.size != 1:
        raise ValueError("omega must be a single frequency (rad/s) for wave_field")
    xa, ya, dist = _validate_layout(radius, x, y)
    betas, _ = _validate_beta(beta)
    if betas.size != 1:
        raise ValueError("beta must be a single direction (rad) for wave_field")
    xi = np.atleast_1d(np.asarray(motions, dtype=complex))
    if xi.shape != xa.shape:
        raise ValueError(f"motions must have shape ({xa.size},), got {xi.shape}")
    if parts not in ("total", "incident", "diffracted", "radiated"):
        raise ValueError(f"parts must be total, incident, diffracted or radiated, got {parts!r}")
    gx, gy = np.broadcast_arrays(np.asarray(grid_x, dtype=float), np.asarray(grid_y, dtype=float))
    with blas_threads():
        sol = _solve(float(radius), float(draft), xa, ya, dist, w, betas, env, truncation, keep_fields=True)
    ops = sol.ops
    om = float(w[0])
    k0 = float(ops.k0[0])
    mmax, nx = ops.truncation.n_angular, ops.truncation.n_exchange
    orders = np.arange(-mmax, mmax + 1)
    n_body = xa.size
    velocity = -1j * om * xi  # U = -i omega X

    # full-depth scattered coefficients per body (all N vertical modes): a_S = B_full a_I (+ R)
    scat_full = ops.scattered[0]  # (M+1, N+1, nv)
    coef = np.zeros((n_body, orders.size, ops.truncation.n_modes + 1), dtype=complex)
    if parts != "incident":
        for p in range(n_body):
            a_i = np.zeros((orders.size, nx + 1), dtype=complex)
            if parts in ("total", "diffracted"):
                a_i += sol.a_inc_diff[0, 0, p]
            if parts in ("total", "radiated"):
                a_i += np.einsum("q,qmn->mn", velocity, sol.a_inc_rad[0, :, p])
            for mi, m in enumerate(orders):
                col = a_i[mi].copy()
                if m < 0 and abs(m) % 2 == 1:
                    col[0] = -col[0]
                coef[p, mi] = scat_full[abs(m)] @ col
            if parts in ("total", "radiated"):
                coef[p, mmax] += velocity[p] * ops.radiation[0]

    eta = np.zeros(gx.shape, dtype=complex)
    if parts in ("total", "incident", "diffracted"):
        eta += np.exp(1j * k0 * (gx * np.cos(betas[0]) + gy * np.sin(betas[0])))
    h = env.depth
    sq_over_cosh, _ = propagating_factors(np.array([k0]), h)
    z0_surface = 1.0 / float(sq_over_cosh[0])  # Z_0(0) = cosh(k0 h)/sqrt(N_0)
    kn = ops.kn[0]
    zn_surface = np.cos(kn * h) / evanescent_norms(kn, h)
    factor = 1j * om / env.g  # eta = (i omega / g) phi(z = 0)
    inside = np.zeros(gx.shape, dtype=bool)
    for p in range(n_body):
        dx, dy = gx - xa[p], gy - ya[p]
        r = np.hypot(dx, dy)
        theta = np.arctan2(dy, dx)
        inside |= r <= radius
        if parts == "incident":
            continue
        out = r > radius
        ro, th = r[out], theta[out]
        phi = np.zeros(ro.shape, dtype=complex)
        arg = (ro[:, None] - radius) * kn[None, :]  # (npts, N) evanescent decay exponents
        # keep terms whose size |c_mj Z_j(0)| exp(-arg) can exceed 1e-10 (eta is O(1))
        weight = np.max(np.abs(coef[p, :, 1:]), axis=0) * np.abs(zn_surface) * abs(factor)
        with np.errstate(divide="ignore"):
            limit = np.log(np.maximum(weight, 1e-300) * 1e10)
        rows, cols = np.nonzero(arg < limit[None, :])
        decay = np.exp(-arg[rows, cols])
        kr_near = kn[cols] * ro[rows]
        h_all = hankel_orders(mmax, k0 * ro)
        h_a = hankel_orders(mmax, np.array([k0 * radius]))[:, 0]
        k_all = kve_orders(mmax, kr_near)
        k_a = kve_orders(mmax, kn * radius)
        for am in range(mmax + 1):
            hr = h_all[am] / h_a[am]
            kval = k_all[am] / k_a[am][cols] * decay
            for m in {am, -am}:
                mi = m + mmax
                c = coef[p, mi]
                radial = c[0] * z0_surface * hr
                radial = radial + np.bincount(rows, weights=(kval * (c[1:] * zn_surface)[cols]).real,
                                              minlength=ro.size)
                radial = radial + 1j * np.bincount(rows, weights=(kval * (c[1:] * zn_surface)[cols]).imag,
                                                   minlength=ro.size)
                phi += radial * np.exp(1j * m * th)
        contrib = np.zeros(gx.shape, dtype=complex)
        contrib[out] = factor * phi
        eta += contrib
    eta[inside] = np.nan
    return eta


def export_netcdf(coefficients: HydroCoefficients, path: str) -> None:
    """Write ``coefficients.to_xarray()`` to a NetCDF file (h5netcdf engine, atomic replace)."""
    with atomic_path(path, mkdir=False) as tmp:
        coefficients.to_xarray().to_netcdf(tmp, engine="h5netcdf")
