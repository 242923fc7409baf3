"""Iterative MS solve for large arrays: GMRES on the Kagemoto-Yue system, matrix-free per mode.

The array system ``(I - B T) a_S = rhs`` (scattered coefficients, normalised bases of
:mod:`wecviz.hydro.cylinder`) is already preconditioned by the isolated-body diffraction
operators ``B`` (block diagonal). The long-ranged part of the coupling, the exchange of the
propagating mode ``K_0 = B P_0 T_0``, is inverted exactly as a right preconditioner (one LU of
the (n_body (2M+1))-square matrix ``I - B_00 T_0`` per frequency); what GMRES still sees is the
short-ranged evanescent exchange, so it converges in about 4 products whatever the number of
bodies and the frequency (docs/hydrodynamics.md, "Iterative solver"). Since
``(I - K) M^-1 = I - (K - K_0) M^-1``, a preconditioned step applies only the evanescent rest
``B T_ev`` after ``M^-1`` (whose ``T_0 u_0`` is the only propagating product of the step).

Per frequency the operator is applied without assembling ``B T``:

* the Graf matrices ``T_pq`` are diagonal in the vertical mode n, so ``T`` is applied as one
  (n_body (2M+1))-square product per exchanged mode, on all right-hand sides at once;
* evanescent mode n of a pair is dropped where ``max|B[:, n]| max|t_pq[:, :, n]| <
  EVANESCENT_CUTOFF`` (``t`` decays like K_nu(k_n L)), and is not computed; the modes kept
  for few pairs are sparse (CSR) products;
* ``B`` is applied per angular order as an (N_int+1)-square product.

The diffraction and the n_body radiation problems are one block of right-hand sides (one
Krylov space per column, advanced together so that every step is a matrix-matrix product; a
converged column stops advancing). The Krylov sweeps run in single precision (complex64
products and basis: half the memory traffic) and are refined in double precision
(:func:`refined_gmres`: residuals, tolerance and the returned solution are complex128). The
forces take ``T a_S`` from the last double-precision residual, that of the returned solution.
Frequencies run on worker threads (:func:`wecviz.hydro._threads.parallel_map`).

For the motion of a given design (``iterative_forces(..., response=...)``) the bodies' heave is
eliminated into a rank-one change of B on angular order 0 per body, and only the wave directions
are solved: one right-hand side per direction instead of n_body + n_beta.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import linalg, sparse

from wecviz.hydro._threads import parallel_map
from wecviz.hydro.cylinder import SingleBodyOperators
from wecviz.hydro.graf import pair_transfer

GMRES_TOL = 1e-5
"""Default relative residual ||b - A x|| / ||b|| per right-hand side."""
GMRES_RESTART = 40
GMRES_MAX_RESTARTS = 10
EVANESCENT_CUTOFF = 1e-6
"""An exchanged evanescent mode n of a pair is dropped where every entry of its block of B T is
below this; each dropped entry is below it, so the dropped operator has an infinity norm below
EVANESCENT_CUTOFF (2M+1) N_int n_body (docs/hydrodynamics.md)."""
DENSE_FRACTION = 0.2
"""A mode whose kept pairs exceed this fraction of all pairs is applied as a dense product, the others
as CSR products (measured crossover about 0.18 for complex64 on the 100-body grid; scipy's BSR
product is 2x slower than CSR on the same blocks)."""
REORTHOGONALISE = 0.7
"""A second Gram-Schmidt pass runs when the projection removed more than 30 % of the norm."""
SINGLE_TOL = 1e-5
"""Smallest relative residual asked of one single-precision (complex64) GMRES sweep."""
REFINEMENT_SWEEPS = 4
"""Double-precision refinement sweeps of :func:`refined_gmres` before it gives up."""
BASIS_BYTES = 64 * 2**20
"""Memory of one Krylov basis, (restart+1) x unknowns x right-hand sides per block (complex64)."""
_REACH_POINTS = 64


class GmresNotConverged(RuntimeError):
    """Raised when GMRES does not reach its tolerance within its restarts."""


def batched_gmres(
    apply_k: Callable[[NDArray], NDArray],
    b: NDArray,
    tol: float | NDArray = GMRES_TOL,
    restart: int = GMRES_RESTART,
    max_restarts: int = GMRES_MAX_RESTARTS,
) -> tuple[NDArray, int]:
    """Solve ``(I - K) x_i = b_i`` for every row b_i of b (r, n) by restarted GMRES.

    Each system has its own Krylov space; they advance together, so ``apply_k`` (K applied to
    every row, (r, n) -> (r, n)) is called once per step and the Gram-Schmidt projections
    (classical, with a second pass where needed) are batched products. The Arnoldi process
    runs on K (the same Krylov space as I - K; the Hessenberg matrix of I - K is [I; 0] - H_K),
    so the projections do not cancel the identity part. A system whose residual estimate has
    reached its tolerance stops advancing (K is applied to the active rows only) until the next
    restart. Stops when every relative residual ``||b_i - (I - K) x_i|| / ||b_i||`` is <=
    ``tol`` (a float or one per system, (r,)). Works in the precision of ``b`` (complex128 or
    complex64). Returns (x, number of calls of ``apply_k``).

    Raises:
        GmresNotConverged: a residual still exceeds ``tol`` after the restarts.
    """
    r, n = b.shape
    x = np.zeros_like(b)
    b_norm = np.linalg.norm(b, axis=1)
    target = np.asarray(tol) * np.where(b_norm > 0, b_norm, 1.0)
    products = 0
    for cycle in range(max_restarts):
        res = b - x + apply_k(x) if cycle else b.copy()
        products += bool(cycle)
        beta = np.linalg.norm(res, axis=1)
        if np.all(beta <= target):
            return x, products
        active = beta > target
        basis = np.zeros((r, restart + 1, n), dtype=b.dtype)
        basis[:, 0] = res / np.where(beta > 0, beta, 1.0)[:, None]
        hess = np.zeros((r, restart + 1, restart), dtype=complex)
        cos = np.zeros((r, restart), dtype=complex)
        sin = np.zeros((r, restart), dtype=complex)
        g = np.zeros((r, restart + 1), dtype=complex)
        g[:, 0] = beta
        steps = restart
        for j in range(restart):
            act = np.flatnonzero(active)
            w = np.zeros_like(b)
            w[act] = apply_k(basis[act, j]) if act.size < r else apply_k(basis[:, j])
            products += 1
            v = basis[:, : j + 1]  # (r, j+1, n), orthonormal per system
            w_norm = np.linalg.norm(w, axis=1)
            for _ in range(2):  # classical Gram-Schmidt h = V^H w, w -= V h; repeated if w shrank
                h = np.matmul(v, w.conj()[:, :, None])[:, :, 0].conj()
                w -= np.matmul(h[:, None, :], v)[:, 0]
                hess[:, : j + 1, j] -= h
                h_next = np.linalg.norm(w, axis=1)
                if np.all((h_next > REORTHOGONALISE * w_norm) | ~active):  # "twice is enough" (Kahan-Parlett)
                    break
                w_norm = h_next
            hess[:, j, j] += active  # I - K on the active systems; a locked one gets a zero column
            hess[:, j + 1, j] = -h_next
            basis[:, j + 1] = w / np.where(h_next > 0, h_next, 1.0)[:, None]
            for i in range(j):  # previous Givens rotations on the new column
                hi, hk = hess[:, i, j].copy(), hess[:, i + 1, j].copy()
                hess[:, i, j] = cos[:, i].conj() * hi + sin[:, i].conj() * hk
                hess[:, i + 1, j] = -sin[:, i] * hi + cos[:, i] * hk
            diag, below = hess[:, j, j].copy(), hess[:, j + 1, j].copy()
            denom = np.sqrt(np.abs(diag) ** 2 + np.abs(below) ** 2)
            safe = np.where(denom > 0, denom, 1.0)
            cos[:, j] = np.where(denom > 0, diag / safe, 1.0)
            sin[:, j] = below / safe
            hess[:, j, j] = denom
            hess[:, j + 1, j] = 0.0
            g[:, j + 1] = -sin[:, j] * g[:, j]
            g[:, j] = cos[:, j].conj() * g[:, j]
            active &= np.abs(g[:, j + 1]) > target
            if not active.any():
                steps = j + 1
                break
        y = np.zeros((r, steps), dtype=complex)  # back substitution, every system at once (locked: y = 0 past its step)
        for i in range(steps - 1, -1, -1):
            acc = g[:, i] - np.einsum("rk,rk->r", hess[:, i, i + 1 : steps], y[:, i + 1 : steps])
            diag = hess[:, i, i]
            y[:, i] = np.where(diag != 0, acc / np.where(diag != 0, diag, 1.0), 0.0)
        x = x + np.matmul(y[:, None, :].astype(b.dtype), basis[:, :steps])[:, 0]
    res = np.linalg.norm(b - x + apply_k(x), axis=1)
    if np.all(res <= target):
        return x, products + 1
    raise GmresNotConverged(
        f"GMRES: relative residual {float(np.max(res / np.where(b_norm > 0, b_norm, 1.0))):.3g} > tol = {float(np.min(tol)):.3g} "
        f"after {max_restarts} restarts of {restart} steps"
    )


def refined_gmres(
    apply_k: Callable[[NDArray], NDArray],
    apply_rest_single: Callable[[NDArray], NDArray],
    b: NDArray,
    tol: float = GMRES_TOL,
    max_sweeps: int = REFINEMENT_SWEEPS,
    precondition: Callable[[NDArray], NDArray] | None = None,
) -> tuple[NDArray, int]:
    """Solve ``(I - K) x_i = b_i`` (rows of b, complex128) by GMRES in single precision, refined in double.

    Each sweep computes the residual with ``apply_k`` (double), solves for the correction with
    :func:`batched_gmres` in single precision (complex64) to the residual still missing (at most
    a factor ``SINGLE_TOL`` per sweep, the reach of single precision) and adds it. Stops when
    every relative residual ``||b_i - (I - K) x_i|| / ||b_i||`` (in double) is <= ``tol``.
    Without ``precondition``, ``apply_rest_single`` is K (complex64 rows -> rows). With
    ``precondition`` (M^-1 for M = I - K_M, complex64 rows -> rows), ``apply_rest_single`` is
    the rest K - K_M: the sweeps solve ``(I - K) M^-1 z = z - (K - K_M) M^-1 z = res`` and add
    ``M^-1 z`` (right preconditioning: the residual is the true one; the part of K that M
    inverts is never applied). Returns (x, number of calls of ``apply_k`` and
    ``apply_rest_single``).

    Raises:
        GmresNotConverged: a residual still exceeds ``tol`` after ``max_sweeps`` sweeps.
    """
    x = np.zeros_like(b)
    b_norm = np.linalg.norm(b, axis=1)
    target = tol * np.where(b_norm > 0, b_norm, 1.0)
    products = 0
    for sweep in range(max_sweeps + 1):
        res = b - x + apply_k(x) if sweep else b
        products += bool(sweep)
        res_norm = np.linalg.norm(res, axis=1)
        if np.all(res_norm <= target):
            return x, products
        if sweep == max_sweeps:
            break
        inner_tol = np.clip(target / np.where(res_norm > 0, res_norm, 1.0), SINGLE_TOL, 1.0)
        if precondition is None:
            correction, count = batched_gmres(apply_rest_single, res.astype(np.complex64), inner_tol)
        else:  # right preconditioning: (I - K) M^-1 z = res, correction M^-1 z (same residual norm)
            z, count = batched_gmres(lambda v: apply_rest_single(precondition(v)), res.astype(np.complex64), inner_tol)
            correction = precondition(z)
        x = x + correction
        products += count
    raise GmresNotConverged(
        f"GMRES: relative residual {float(np.max(res_norm / np.where(b_norm > 0, b_norm, 1.0))):.3g} > tol = "
        f"{tol:.3g} after {max_sweeps} single-precision sweeps with double-precision refinement"
    )


@dataclass(frozen=True)
class _Exchange:
    """The Graf operator T of one frequency, per exchanged vertical mode: (n_body (2M+1))-square."""

    modes: list  # per mode n: dense ndarray or scipy CSR matrix
    n_body: int
    n_orders: int

    def single(self) -> _Exchange:
        """The same operator in single precision (complex64), for the inner Krylov products."""
        return _Exchange([mat.astype(np.complex64) for mat in self.modes], self.n_body, self.n_orders)

    def evanescent(self) -> _Exchange:
        """The exchange of the evanescent modes only (mode 0 applied as zero): T - P_0 T_0."""
        n = self.modes[0].shape[0]
        return _Exchange([sparse.csr_matrix((n, n), dtype=self.modes[0].dtype), *self.modes[1:]],
                         self.n_body, self.n_orders)

    def apply(self, coeff: NDArray) -> NDArray:
        """(T a) for a of shape (nv, n_body (2M+1), r): incident coefficients from the other bodies."""
        out = np.empty_like(coeff)
        for n, mat in enumerate(self.modes):
            out[n] = mat @ coeff[n]
        return out


def _exchange(
    ops: SingleBodyOperators, w: int, bdiag: NDArray, x: NDArray, y: NDArray, dist: NDArray
) -> _Exchange:
    """Build T at frequency index ``w``, dropping the negligible evanescent pair blocks."""
    n_body = x.size
    mmax, nx = ops.truncation.n_angular, ops.truncation.n_exchange
    nm = 2 * mmax + 1
    k0, kn = ops.k0[w : w + 1], ops.kn[w : w + 1, :nx]
    p_idx, q_idx = np.triu_indices(n_body, 1)
    pair_dist = dist[p_idx, q_idx]
    angle = np.arctan2(y[p_idx] - y[q_idx], x[p_idx] - x[q_idx])
    orders = np.arange(-mmax, mmax + 1)
    parity = (-1.0) ** np.abs(orders[None, :] - orders[:, None])  # (l, m): t_qp = parity t_pq

    # reach of each evanescent mode: |t| decreases with L (K_nu is decreasing), so sample it
    grid = np.geomspace(pair_dist.min(), max(pair_dist.max(), pair_dist.min() * 1.001), _REACH_POINTS)
    tau = np.abs(pair_transfer(k0, kn, ops.radius, mmax, grid, np.zeros_like(grid))[0, ..., 1:]).max(axis=(1, 2))
    weight = np.abs(bdiag[:, :, 1:]).max(axis=(0, 1))  # (nx,): largest response to mode n
    small = weight[None, :] * tau < EVANESCENT_CUTOFF  # (grid, nx), monotone in the grid
    reach = np.where(small.any(axis=0), grid[np.argmax(small, axis=0)], np.inf)  # keep L < reach
    reach = np.where(small[0], 0.0, reach)

    kept = pair_dist[:, None] < reach[None, :]  # (npair, nx): mode n + 1 of the pair is exchanged
    n_kept = np.max(np.where(kept, np.arange(1, nx + 1), 0), axis=1, initial=0)  # highest exchanged mode

    prop = np.zeros((n_body, nm, n_body, nm), dtype=complex)
    no_pairs = (np.zeros(0, int), np.zeros(0, int), np.zeros((0, nm, nm), complex))
    pieces = [[no_pairs] for _ in range(nx)]  # per evanescent mode: (p, q, blocks) of its kept pairs
    for top in np.unique(n_kept):  # transfer matrices up to the highest mode each pair exchanges
        sel = np.flatnonzero(n_kept == top)
        t = pair_transfer(k0, kn[:, :top], ops.radius, mmax, pair_dist[sel], angle[sel])[0]  # (np, l, m, top + 1)
        prop[p_idx[sel], :, q_idx[sel], :] = t[..., 0]
        prop[q_idx[sel], :, p_idx[sel], :] = t[..., 0] * parity
        for n in range(1, top + 1):
            keep = kept[sel, n - 1]
            pieces[n - 1].append((p_idx[sel][keep], q_idx[sel][keep], t[keep, :, :, n]))
    modes: list = [prop.reshape(n_body * nm, n_body * nm)]
    for n in range(1, nx + 1):
        p_keep, q_keep, blocks = (np.concatenate(part) for part in zip(*pieces[n - 1], strict=True))
        rows = np.concatenate([p_keep, q_keep])
        cols = np.concatenate([q_keep, p_keep])
        data = np.concatenate([blocks, blocks * parity])
        if p_keep.size > DENSE_FRACTION * p_idx.size:
            dense = np.zeros((n_body, nm, n_body, nm), dtype=complex)
            dense[rows, :, cols, :] = data
            modes.append(dense.reshape(n_body * nm, n_body * nm))
        else:
            order = np.lexsort((cols, rows))
            indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n_body))])
            modes.append(sparse.bsr_matrix((data[order], cols[order], indptr), shape=(n_body * nm, n_body * nm),
                                           blocksize=(nm, nm)).tocsr())
    return _Exchange(modes=modes, n_body=n_body, n_orders=nm)


def iterative_forces(
    ops: SingleBodyOperators,
    bdiag: NDArray,
    amb: NDArray,
    x: NDArray,
    y: NDArray,
    dist: NDArray,
    tol: float = GMRES_TOL,
    solved: Callable[[int], None] | None = None,
    response: NDArray | None = None,
) -> tuple[NDArray, NDArray]:
    """Forces from the incident waves of every diffraction and radiation problem, by GMRES.

    With ``response`` (the bodies move with the waves, docs/hydrodynamics.md, "Power of a given
    design") only the diffraction problems are solved: each body's heave velocity
    u_i = response_i (G . a_I,i) is eliminated, so its scattered coefficients are
    ``a_S = B a_I + R u = B_eff a_I`` with ``B_eff = B + R G^T response_i`` on angular order 0
    (a rank-one change per body), and the same system ``(I - B_eff T) a_S = B_eff a_amb`` has
    one right-hand side per direction.

    Args:
        ops: single-body operators on the frequency grid.
        bdiag: (nw, 2M+1, N_int+1, N_int+1) diffraction blocks for orders -M..M.
        amb: (nw, nbeta, n_body, 2M+1) ambient-wave incident coefficients (propagating mode).
        x, y: (n_body,) centres (m), n_body >= 2.  dist: (n_body, n_body) centre distances (m).
        tol: GMRES relative residual per right-hand side.
        solved: optional ``solved(1)`` after each frequency (progress; may raise to stop the solve).
        response: optional (nw, n_body) complex heave velocity per unit force of the incident
            waves, 1 / Z_v (m/s per N): the bodies respond and only the directions are solved.

    Returns:
        f_all: (nw, nbeta + n_body, n_body) complex: G . a_I at each body, problems in the order
            of :func:`wecviz.hydro.interaction._solve` (directions, then radiating body q;
            the radiation part excludes the isolated-body force); with ``response``
            (nw, nbeta, n_body): G . a_I of the responding bodies, directions only.
        iterations: (nw,) products with the system matrix (preconditioned GMRES steps and
            double-precision residuals, all blocks of right-hand sides).
    """
    n_body = x.size
    mmax, nx = ops.truncation.n_angular, ops.truncation.n_exchange
    nm, nv = 2 * mmax + 1, nx + 1
    nw, nbeta = amb.shape[0], amb.shape[1]
    n_rhs = nbeta + (n_body if response is None else 0)
    f_all = np.empty((nw, n_rhs, n_body), dtype=complex)
    iterations = np.zeros(nw, dtype=int)

    def one_frequency(w: int) -> None:
        bd = bdiag[w]  # (m, n, l)
        exch = _exchange(ops, w, bd, x, y, dist)

        # responding bodies: (R, G, response) of the rank-one term R G^T response_i of B_eff (order 0)
        body = None if response is None else (ops.radiation[w, :nv], ops.force[w], response[w])

        def b_times(coeff: NDArray, blocks: NDArray = bd, body: tuple | None = body) -> NDArray:
            """(nv, n_body, nm, r) -> same: B (B_eff with ``body``) per order."""
            r = coeff.shape[-1]
            by_order = coeff.transpose(2, 0, 1, 3).reshape(nm, nv, n_body * r)
            out = np.matmul(blocks, by_order).reshape(nm, nv, n_body, r).transpose(1, 2, 0, 3)
            if body is not None:  # radiated wave of the velocity u_i = response_i (G . a_I,i)
                rad, force, resp = body
                out[:, :, mmax] += rad[:, None, None] * (resp[:, None] * np.tensordot(force, coeff[:, :, mmax], 1))
            return out

        def coupling_with(t: _Exchange, blocks: NDArray, body: tuple | None,
                          seen: dict | None = None) -> Callable[[NDArray], NDArray]:
            def coupling(rows: NDArray) -> NDArray:  # B T on rows flattened as (nv, n_body, nm)
                vec = rows.T
                r = vec.shape[-1]
                incident = t.apply(vec.reshape(nv, n_body * nm, r)).reshape(nv, n_body, nm, r)
                if seen is not None:  # the last T a, for the forces when a is the returned solution
                    seen["rows"], seen["incident"] = rows, incident
                return b_times(incident, blocks, body).reshape(vec.shape).T
            return coupling

        seen: dict = {}
        coupling = coupling_with(exch, bd, body, seen)  # K = B T, double precision
        exch32 = exch.single()
        bd32 = bd.astype(np.complex64)
        body32 = None if body is None else tuple(v.astype(np.complex64) for v in body)
        coupling_rest = coupling_with(exch32.evanescent(), bd32, body32)  # K - K_0 = B T_ev, what M leaves
        prop32 = exch32.modes[0]
        b_00 = np.tile(bd32[:, 0, 0], (n_body, 1))  # (n_body, nm): response of mode 0 to mode 0
        b_e0 = np.tile(bd32[:, 1:, 0].T[:, None, :, None], (1, n_body, 1, 1))  # (nv-1, n_body, nm, 1): mode n to 0
        if body32 is not None:
            rad, force, resp = body32
            b_00[:, mmax] += rad[0] * force[0] * resp
            b_e0[:, :, mmax, 0] += rad[1:, None] * force[0] * resp[None, :]
        lu = linalg.lu_factor(np.eye(prop32.shape[0], dtype=np.complex64) - b_00.reshape(-1, 1) * prop32,
                              check_finite=False)

        def propagating_inverse(rows: NDArray) -> NDArray:  # M^-1 = (I - B P_0 T_0)^-1 on rows (nv, n_body, nm)
            vec = rows.T
            r = vec.shape[-1]
            z = vec.reshape(nv, n_body * nm, r)
            u = np.empty_like(z)
            u[0] = linalg.lu_solve(lu, z[0], check_finite=False)
            t0u0 = (prop32 @ u[0]).reshape(1, n_body, nm, r)
            u[1:] = z[1:] + (b_e0 * t0u0).reshape(nv - 1, n_body * nm, r)
            return u.reshape(vec.shape).T

        rhs = np.zeros((nv, n_body, nm, n_rhs), dtype=complex)
        rhs[0, :, :, :nbeta] = np.moveaxis(amb[w], 0, -1)  # ambient incident waves, B applied below
        rhs[:, :, :, :nbeta] = b_times(rhs[:, :, :, :nbeta])
        if response is None:
            rhs[:, np.arange(n_body), mmax, nbeta + np.arange(n_body)] = ops.radiation[w, :nv][:, None]
        rhs = rhs.reshape(nv * n_body * nm, n_rhs)
        incident = np.empty((nv, n_body, n_rhs), dtype=complex)  # (T a_S) at order 0 of every body
        per_block = max(1, BASIS_BYTES // (8 * (GMRES_RESTART + 1) * rhs.shape[0]))  # complex64 basis
        n_blocks = -(-n_rhs // per_block)
        bounds = np.linspace(0, n_rhs, n_blocks + 1).round().astype(int)
        for start, stop in itertools.pairwise(bounds):
            cols = slice(start, stop)
            solution, count = refined_gmres(coupling, coupling_rest, np.ascontiguousarray(rhs[:, cols].T), tol,
                                            precondition=propagating_inverse)
            if seen.get("rows") is not solution:  # the last residual was not of the returned solution
                coupling(solution)
            incident[:, :, cols] = seen["incident"][:, :, mmax]
            iterations[w] += count
        incident[0, :, :nbeta] += amb[w][:, :, mmax].T
        f_all[w] = np.einsum("n,npr->rp", ops.force[w], incident)
        if solved is not None:
            solved(1)

    parallel_map(one_frequency, range(nw))
    return f_all, iterations
