"""Coupled heave equation of motion of a WEC farm and the absorbed power.

For unit-amplitude waves of frequency omega (e^{-i omega t} convention, see
:mod:`wecviz.conventions`) the complex heave amplitudes xi (m per m of wave
amplitude) of n coupled bodies solve the full N x N system

    [-omega^2 (M + A(omega)) - i omega (B(omega) + B_pto) + (G + K_pto)] xi = F_e(omega)

with M = rho pi R^2 D (floating equilibrium), G = rho g pi R^2, B_pto = diag(B_i),
K_pto = diag(K_i). The time-averaged power absorbed by device i is

    p_i(omega) = 1/2 omega^2 B_i |xi_i|^2        (W per m^2 of wave amplitude squared).

Every function here is written once for both numpy arrays and torch tensors
(complex128), so the optimiser can differentiate p_v through the surrogate path;
the array library is taken from the inputs (:func:`wecviz.arrays.array_namespace`). All
functions broadcast over leading batch dimensions (designs, committee members).
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import Any

import numpy as np

from wecviz.arrays import Array, array_namespace, as_array
from wecviz.conventions import Environment


def body_mass(radius: Any, draft: Any, env: Environment = Environment()) -> Array:
    """Mass of a freely floating cylinder in equilibrium, M = rho pi R^2 D (kg).

    (The reference toolbox uses twice this; the displaced mass is the physical one.)
    """
    return env.rho * math.pi * radius**2 * draft


def hydrostatic_stiffness(radius: Any, env: Environment = Environment()) -> Array:
    """Heave hydrostatic stiffness G = rho g pi R^2 (N/m)."""
    return env.rho * env.g * math.pi * radius**2


def heave_impedance(omega: Array, mass: Array, hydrostatic: Array, added_mass: Array, damping: Array,
                    pto_damping: Array, pto_stiffness: Array) -> Array:
    """Heave impedance of one body, z = -omega^2 (M + A) - i omega (B + B_pto) + (G + K_pto) (N/m).

    Element-wise: the arguments broadcast against each other (``omega`` included). This is the
    one statement of the equation of motion; :func:`impedance_matrix` adds the interaction
    matrices to it and :func:`isolated_motion` divides the isolated force by it.
    """
    return -(omega**2) * (mass + added_mass) - 1j * omega * (damping + pto_damping) + (hydrostatic + pto_stiffness)


def impedance_matrix(omega: Array, mass: Array, hydrostatic: Array, added_mass: Array,
                     radiation_damping: Array, pto_damping: Array, pto_stiffness: Array,
                     out: np.ndarray | None = None) -> Array:
    """The system matrix Z = -omega^2 (M + A) - i omega (B + B_pto) + (G + K_pto).

    Args:
        omega: (nw,) rad/s.
        mass, hydrostatic: (...) or (..., n) body mass (kg) and hydrostatic stiffness (N/m);
            a trailing device axis is optional (identical bodies).
        added_mass, radiation_damping: (..., nw, n, n) kg and N s/m.
        pto_damping, pto_stiffness: (..., n) N s/m and N/m.
        out: numpy only: a complex array (or view) of the broadcast shape to fill.

    Returns:
        (..., nw, n, n) complex, N/m (``out`` when given).
    """
    xp = array_namespace(omega, mass, hydrostatic, added_mass, radiation_damping, pto_damping, pto_stiffness)
    omega = as_array(xp, omega)
    A = as_array(xp, added_mass)
    B = as_array(xp, radiation_damping)
    n = A.shape[-1]
    mass = as_array(xp, mass)
    hydro = as_array(xp, hydrostatic)
    bpto = as_array(xp, pto_damping)
    kpto = as_array(xp, pto_stiffness)
    # identical bodies: a per-design scalar gets a device axis; (..., n) is per device already
    mass = mass if mass.ndim == bpto.ndim else mass[..., None]
    hydro = hydro if hydro.ndim == bpto.ndim else hydro[..., None]
    if xp is np:  # filled in place in the precision of Z: the hot path of the batched evaluator
        shape = np.broadcast_shapes(A.shape, B.shape, bpto.shape[:-1] + (omega.size, n, n))
        Z = np.empty(shape, dtype=complex) if out is None else out
        real = Z.real.dtype  # float32 for a complex64 Z: no float64 temporaries of the (..., nw, n, n) system
        w = omega.astype(real)[:, None]
        # the frequency factors materialised over the leading axes, (..., nw, 1, 1): the products then run
        # over designs and frequencies together in the systems' memory order, not one frequency row at a time
        lead = shape[:-2] + (1, 1)
        np.multiply(A, np.ascontiguousarray(np.broadcast_to(-(w * w)[:, :, None], lead)), out=Z.real)
        np.multiply(B, np.ascontiguousarray(np.broadcast_to(-w[:, :, None], lead)), out=Z.imag)
        # the diagonal: inertia, PTO and hydrostatics of each body, as real and imaginary parts formed
        # (..., n, nw), frequencies innermost (no complex temporaries; the same numbers as adding
        # heave_impedance(w, M, G, 0, 0, B_pto, K_pto))
        m, g, b, k = (v.astype(real)[..., None] for v in (mass, hydro, bpto, kpto))
        wn = w[:, 0]
        diag_re, diag_im = -(wn * wn) * m + (g + k), -(wn * b)
        for i in range(n):
            Z.real[..., i, i] += diag_re[..., i, :]
            Z.imag[..., i, i] += diag_im[..., i, :]
        return Z
    w = omega[:, None]  # (nw, 1)
    # diagonal (..., nw, n): inertia, PTO and hydrostatics of each body (A and B are added below)
    diag = heave_impedance(w, mass[..., None, :], hydro[..., None, :], 0.0, 0.0, bpto[..., None, :],
                           kpto[..., None, :])
    w3 = omega[:, None, None]
    return -(w3**2) * A - 1j * (w3 * B) + xp.diag_embed(diag)


def solve_motion(omega: Array, mass: Array, hydrostatic: Array, added_mass: Array, radiation_damping: Array,
                 excitation_force: Array, pto_damping: Array, pto_stiffness: Array) -> Array:
    """Complex heave amplitudes xi (m per m of wave amplitude) of the coupled system.

    Shapes as in :func:`impedance_matrix`; ``excitation_force`` is (..., nw, n)
    complex (N per m). Returns (..., nw, n) complex. numpy inputs are solved by batched
    Gaussian elimination (:func:`_solve_motion_numpy`; complex64 when A and B are float32, as the
    surrogates' are, else complex128), torch inputs by ``torch.linalg.solve`` (differentiable).
    """
    xp = array_namespace(omega, added_mass, excitation_force, pto_damping, pto_stiffness)
    if xp is np:
        return _solve_motion_numpy(omega, mass, hydrostatic, added_mass, radiation_damping, excitation_force,
                                   pto_damping, pto_stiffness)
    Z = impedance_matrix(omega, mass, hydrostatic, added_mass, radiation_damping, pto_damping, pto_stiffness)
    Z, F = _broadcast_system(xp, Z.to(xp.complex128), as_array(xp, excitation_force).to(xp.complex128))
    return xp.linalg.solve(Z, F[..., None])[..., 0]


ELIMINATION_MIN_SYSTEMS = 2000
"""Fewest systems (designs x frequencies) solved by the vectorised elimination; fewer go to LAPACK.

The elimination makes about n^3/3 numpy calls whatever the batch, so it pays off only over many systems
(a GA population); LAPACK's per-system cost is lower for one design. Measured here (2 cores, loaded):
one design of 50 bodies at 80 frequencies 274 ms by elimination, 26 ms by ``numpy.linalg.solve``
(20 bodies at 200: 23 ms vs 6 ms); 200 designs x 80 frequencies of 5, 20 and 50 bodies: the elimination
1.3-2.7x faster in complex64."""


def _solve_motion_numpy(omega: Array, mass: Array, hydrostatic: Array, added_mass: Array, radiation_damping: Array,
                        excitation_force: Array, pto_damping: Array, pto_stiffness: Array) -> np.ndarray:
    """:func:`solve_motion` for numpy inputs: Gaussian elimination vectorised over the batch.

    The system is stored batch-last, (n, n, ...), so every elimination step is one
    contiguous vector operation over all designs and frequencies (faster than
    ``numpy.linalg.solve`` on many small systems: ``wecviz bench evaluate``). No pivoting is
    needed: the imaginary part -omega (B + B_pto) of Z is negative definite for a physical
    array (B positive semi-definite, B_pto >= 0, B_ii > 0), so every leading block is
    non-singular and the Schur complements keep that property. If a pivot still vanishes (non-physical input),
    the batch falls back to ``numpy.linalg.solve``, which also solves batches of fewer than
    :data:`ELIMINATION_MIN_SYSTEMS` systems (one design: the dashboard's cards).
    """
    omega = np.asarray(omega, dtype=float)
    A, B, F = np.asarray(added_mass), np.asarray(radiation_damping), np.asarray(excitation_force)
    bpto = np.asarray(pto_damping, dtype=float)
    n = A.shape[-1]
    lead = np.broadcast_shapes(A.shape[:-2], B.shape[:-2], F.shape[:-1], bpto.shape[:-1] + omega.shape)
    # single-precision coefficients (the surrogates' float32 / complex64) are solved in complex64: half the
    # memory traffic, and round-off (1e-6) far below the networks' error; anything else in complex128
    single = A.dtype == B.dtype == np.float32
    dtype = np.complex64 if single else complex
    if math.prod(lead) < ELIMINATION_MIN_SYSTEMS:
        return _lapack_solve(omega, mass, hydrostatic, A, B, F, bpto, pto_stiffness, dtype)
    # Z and F batch-last: (n, n, *lead) and (n, *lead); Z is filled through a (*lead, n, n) view
    Z = np.empty((n, n) + lead, dtype=dtype)
    impedance_matrix(omega, mass, hydrostatic, A, B, bpto, pto_stiffness, out=np.moveaxis(Z, (0, 1), (-2, -1)))
    rhs = np.array(np.moveaxis(np.broadcast_to(F, lead + (n,)), -1, 0), dtype=dtype)
    product = np.empty(lead, dtype=dtype)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for k in range(n - 1):
            inverse_pivot = 1.0 / Z[k, k]
            for i in range(k + 1, n):
                factor = Z[i, k] * inverse_pivot
                for j in range(k + 1, n):
                    Z[i, j] -= np.multiply(factor, Z[k, j], out=product)
                rhs[i] -= np.multiply(factor, rhs[k], out=product)
        xi = rhs  # back substitution in place: row k of rhs is final once rows > k are
        for k in range(n - 1, -1, -1):
            for j in range(k + 1, n):
                xi[k] -= np.multiply(Z[k, j], xi[j], out=product)
            xi[k] /= Z[k, k]
    if not np.isfinite(xi).all():
        return _lapack_solve(omega, mass, hydrostatic, A, B, F, bpto, pto_stiffness)
    return np.moveaxis(xi, 0, -1)


def _lapack_solve(omega: np.ndarray, mass: Array, hydrostatic: Array, A: np.ndarray, B: np.ndarray, F: np.ndarray,
                  bpto: np.ndarray, pto_stiffness: Array, dtype: Any = None) -> np.ndarray:
    """``numpy.linalg.solve`` (LAPACK, partial pivoting) of the stacked systems Z xi = F, in ``dtype``
    (None: the precision of Z and F)."""
    Z, F = _broadcast_system(np, impedance_matrix(omega, mass, hydrostatic, A, B, bpto, pto_stiffness), F)
    if dtype is not None:
        Z, F = Z.astype(dtype, copy=False), F.astype(dtype, copy=False)
    return np.linalg.solve(Z, F[..., None])[..., 0]


def _broadcast_system(xp: ModuleType, Z: Array, F: Array) -> tuple[Array, Array]:
    """Broadcast Z (..., n, n) and F (..., n) to common leading dimensions."""
    lead = np.broadcast_shapes(tuple(Z.shape[:-2]), tuple(F.shape[:-1]))
    n = Z.shape[-1]
    if xp is np:
        return np.broadcast_to(Z, lead + (n, n)), np.broadcast_to(F, lead + (n,))
    return Z.expand(*lead, n, n), F.expand(*lead, n)


def absorbed_power(omega: Array, pto_damping: Array, xi: Array) -> Array:
    """Time-averaged absorbed power p_i = 1/2 omega^2 B_pto,i |xi_i|^2.

    Args:
        omega: (nw,) rad/s.
        pto_damping: (..., n) N s/m.
        xi: (..., nw, n) complex heave amplitude per m of wave amplitude.

    Returns:
        (..., nw, n) W per m^2 of wave amplitude squared.
    """
    xp = array_namespace(omega, pto_damping, xi)
    omega = as_array(xp, omega)
    bpto = as_array(xp, pto_damping)
    # 1/2 omega^2 B_pto formed (..., n, nw), the frequency axis innermost in the broadcast, then viewed (..., nw, n)
    return xp.swapaxes(0.5 * omega**2 * bpto[..., None], -1, -2) * xp.abs(xi) ** 2


def isolated_motion(omega: Array, mass: Array, hydrostatic: Array, added_mass: Array, radiation_damping: Array,
                    excitation_force: Array, pto_damping: Array, pto_stiffness: Array) -> Array:
    """Heave amplitude of each device alone (no neighbours) with its own control.

    Args:
        omega: (nw,) rad/s.
        mass, hydrostatic: (...) kg and N/m.
        added_mass, radiation_damping, excitation_force: (..., nw) isolated A33 (kg),
            B33 (N s/m) and F3 (N per m, complex).
        pto_damping, pto_stiffness: (..., n) per-device control.

    Returns:
        (..., nw, n) complex: xi_i = F3 / Z_i(omega).
    """
    xp = array_namespace(omega, mass, added_mass, excitation_force, pto_damping, pto_stiffness)
    omega = as_array(xp, omega)
    mass = as_array(xp, mass)
    hydro = as_array(xp, hydrostatic)
    # computed devices first, frequencies last (..., n, nw), so that every broadcast runs along the long
    # frequency axis, and returned as a (..., nw, n) view
    a = as_array(xp, added_mass)[..., None, :]
    b = as_array(xp, radiation_damping)[..., None, :]
    f = as_array(xp, excitation_force)[..., None, :]
    bpto = as_array(xp, pto_damping)
    kpto = as_array(xp, pto_stiffness)
    if xp is np and a.dtype == b.dtype == np.float32:  # single-precision terms: solved in complex64 (as solve_motion)
        omega, mass, hydro, bpto, kpto = (v.astype(np.float32) for v in (omega, mass, hydro, bpto, kpto))
    xi = f / heave_impedance(omega, mass[..., None, None], hydro[..., None, None], a, b, bpto[..., None],
                             kpto[..., None])
    return xp.swapaxes(xi, -1, -2)


def optimal_control(omega: Array, mass: Array, hydrostatic: Array, added_mass: Array,
                    radiation_damping: Array) -> tuple[Array, Array]:
    """Complex-conjugate (reactive) control of an isolated body at each frequency.

    B_pto = B33 and K_pto = omega^2 (M + A33) - G cancel the body's reactance and
    match its resistance, giving the theoretical maximum power |F3|^2 / (8 B33).
    Returns (B_pto, K_pto) with the shape of ``added_mass`` (N s/m, N/m).
    """
    return radiation_damping, omega**2 * (mass + added_mass) - hydrostatic


__all__ = [
    "absorbed_power",
    "array_namespace",
    "as_array",
    "body_mass",
    "heave_impedance",
    "hydrostatic_stiffness",
    "impedance_matrix",
    "isolated_motion",
    "optimal_control",
    "solve_motion",
]
