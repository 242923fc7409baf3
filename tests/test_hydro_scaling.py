"""Iterative MS solver (GMRES, wecviz.hydro.krylov) against the dense direct solve."""

import numpy as np
import pytest
from scipy import sparse

from wecviz.hydro import krylov
from wecviz.hydro.cylinder import single_body_operators
from wecviz.hydro.graf import pair_transfer
from wecviz.hydro.interaction import ITERATIVE_MIN_BODIES, _validate_layout, solve_array

OMEGA = np.array([0.45, 1.1, 1.9])


def random_farm(n: int, radius: float, rng: np.random.Generator, min_gap: float = 8.0) -> tuple:
    """n centres in a square of about 12 m per body side, every gap >= min_gap (m)."""
    side = 12.0 * np.sqrt(n) + 4 * radius
    pts: list = []
    while len(pts) < n:
        p = rng.uniform(0.0, side, 2)
        if all(np.hypot(*(p - q)) >= 2 * radius + min_gap for q in pts):
            pts.append(p)
    pts = np.array(pts)
    return pts[:, 0], pts[:, 1]


def max_relative(new: np.ndarray, ref: np.ndarray) -> float:
    """max over omega of max-entry |new - ref| / max-entry |ref|."""
    axes = tuple(range(1, ref.ndim))
    return float(np.max(np.max(np.abs(new - ref), axis=axes) / np.max(np.abs(ref), axis=axes)))


@pytest.mark.parametrize("n, seed", [(5, 1), (10, 2), (20, 3)])
def test_iterative_equals_dense_on_random_farms(n, seed):
    rng = np.random.default_rng(seed)
    radius, draft = rng.uniform(1.5, 4.0), rng.uniform(0.5, 3.0)
    x, y = random_farm(n, radius, rng)
    beta = rng.uniform(-np.pi, np.pi)
    dense = solve_array(radius, draft, x, y, OMEGA, beta, solver="direct")
    fast = solve_array(radius, draft, x, y, OMEGA, beta, solver="iterative")
    assert dense.iterations is None and fast.iterations.shape == OMEGA.shape
    for name in ("added_mass", "radiation_damping", "excitation_force"):
        assert max_relative(getattr(fast, name), getattr(dense, name)) < 1e-3, name
    # the diagonal (the entries the dynamics leans on) entry-wise too
    diag = np.arange(n)
    rel = np.abs(fast.added_mass[:, diag, diag] / dense.added_mass[:, diag, diag] - 1.0)
    assert np.max(rel) < 1e-3
    assert np.max(np.abs(fast.excitation_force / dense.excitation_force - 1.0)) < 1e-3


def test_tolerance_controls_the_error_and_the_iterations():
    rng = np.random.default_rng(7)
    x, y = random_farm(10, 3.0, rng)
    dense = solve_array(3.0, 1.0, x, y, OMEGA, 0.4, solver="direct")
    errors, counts = [], []
    for tol in (1e-2, 1e-4, 1e-7):
        fast = solve_array(3.0, 1.0, x, y, OMEGA, 0.4, solver="iterative", tol=tol)
        errors.append(max(max_relative(getattr(fast, k), getattr(dense, k))
                          for k in ("added_mass", "radiation_damping", "excitation_force")))
        counts.append(int(fast.iterations.sum()))
        assert errors[-1] < 30 * tol  # the system is well conditioned (docs/hydrodynamics.md)
    assert errors[0] > errors[1] > errors[2]
    assert counts[0] < counts[1] < counts[2]


def test_auto_keeps_the_direct_solve_for_small_farms():
    x, y = np.array([0.0, 20.0, 40.0, 10.0, 30.0]), np.array([0.0, 0.0, 0.0, 18.0, 18.0])
    auto = solve_array(3.0, 0.5, x, y, OMEGA, 0.3)
    direct = solve_array(3.0, 0.5, x, y, OMEGA, 0.3, solver="direct")
    assert auto.iterations is None
    for name in ("added_mass", "radiation_damping", "excitation_force"):
        assert np.array_equal(getattr(auto, name), getattr(direct, name))
    n = ITERATIVE_MIN_BODIES
    big = solve_array(3.0, 0.5, 20.0 * np.arange(n), np.zeros(n), OMEGA[:1], 0.3)
    assert big.iterations is not None and big.iterations[0] > 0


def test_single_body_iterative_is_the_isolated_solution():
    one = solve_array(2.0, 1.0, [5.0], [1.0], OMEGA, 0.2, solver="iterative")
    ref = solve_array(2.0, 1.0, [5.0], [1.0], OMEGA, 0.2, solver="direct")
    assert np.array_equal(one.added_mass, ref.added_mass)


def test_far_pairs_drop_their_evanescent_exchange():
    n = 8
    x, y = 80.0 * np.arange(n), np.zeros(n)
    xa, ya, dist = _validate_layout(3.0, x, y)
    ops = single_body_operators(3.0, 0.5, OMEGA, min_gap=74.0)
    orders = np.arange(-ops.truncation.n_angular, ops.truncation.n_angular + 1)
    bd = ops.diffraction[1][np.abs(orders)]
    exch = krylov._exchange(ops, 1, bd, xa, ya, dist)
    last = exch.modes[-1]
    assert sparse.issparse(last)
    assert last.nnz < 2 * (n - 1) * orders.size**2  # at most nearest neighbours kept
    dense = solve_array(3.0, 0.5, x, y, OMEGA, 0.0, solver="direct")
    fast = solve_array(3.0, 0.5, x, y, OMEGA, 0.0, solver="iterative")
    assert max_relative(fast.radiation_damping, dense.radiation_damping) < 1e-4


def test_exchange_keeps_each_pair_block_exactly_up_to_its_reach():
    rng = np.random.default_rng(11)
    x, y = random_farm(12, 3.0, rng, min_gap=4.0)
    xa, ya, dist = _validate_layout(3.0, x, y)
    ops = single_body_operators(3.0, 0.5, OMEGA, min_gap=10.0)
    mmax, nx = ops.truncation.n_angular, ops.truncation.n_exchange
    nm = 2 * mmax + 1
    bd = ops.diffraction[2][np.abs(np.arange(-mmax, mmax + 1))]
    exch = krylov._exchange(ops, 2, bd, xa, ya, dist)
    p, q = np.triu_indices(xa.size, 1)
    full = pair_transfer(ops.k0[2:3], ops.kn[2:3, :nx], 3.0, mmax, dist[p, q],
                         np.arctan2(ya[p] - ya[q], xa[p] - xa[q]))[0]  # every mode of every pair
    counts = []
    for n, mode in enumerate(exch.modes):
        mat = (mode.toarray() if sparse.issparse(mode) else mode).reshape(xa.size, nm, xa.size, nm)
        blocks = mat[p, :, q, :]  # (pair, l, m)
        kept = np.abs(blocks).max(axis=(1, 2)) > 0
        assert np.array_equal(blocks[kept], full[kept, :, :, n])  # a kept block is the whole transfer matrix
        counts.append(int(kept.sum()))
    assert counts[0] == p.size and counts[-1] < counts[1] <= p.size  # far pairs drop the high modes


def test_batched_gmres_solves_each_system_and_reports_failure():
    rng = np.random.default_rng(3)
    n, r = 60, 4
    k = 0.3 * (rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))) / np.sqrt(n)
    b = rng.standard_normal((r, n)) + 1j * rng.standard_normal((r, n))
    x, products = krylov.batched_gmres(lambda v: v @ k.T, b, tol=1e-10)
    assert products < n
    assert np.allclose(x, np.linalg.solve(np.eye(n) - k, b.T).T, rtol=0, atol=1e-8)
    with pytest.raises(krylov.GmresNotConverged, match="residual"):
        krylov.batched_gmres(lambda v: v @ k.T, b, tol=1e-12, restart=2, max_restarts=2)


def test_single_precision_sweeps_refined_in_double_reach_the_tolerance():
    rng = np.random.default_rng(4)
    n, r = 80, 5
    k = 0.3 * (rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))) / np.sqrt(n)
    k32 = k.astype(np.complex64)
    b = rng.standard_normal((r, n)) + 1j * rng.standard_normal((r, n))
    b[2] *= 1e6  # residuals are relative per system
    # one complex64 sweep stops at single precision's reach, far above 1e-10
    with pytest.raises(krylov.GmresNotConverged):
        krylov.batched_gmres(lambda v: v @ k32.T, b.astype(np.complex64), tol=1e-10)
    x, products = krylov.refined_gmres(lambda v: v @ k.T, lambda v: v @ k32.T, b, tol=1e-10)
    assert x.dtype == np.complex128 and products < 3 * n
    res = np.linalg.norm(b - x + x @ k.T, axis=1) / np.linalg.norm(b, axis=1)
    assert np.all(res <= 1e-10)
    with pytest.raises(krylov.GmresNotConverged, match="refinement"):
        krylov.refined_gmres(lambda v: v @ k.T, lambda v: v @ k32.T, b, tol=1e-10, max_sweeps=1)


def test_right_preconditioner_keeps_the_solution_and_cuts_the_products():
    rng = np.random.default_rng(6)
    n, r = 120, 3
    strong = 0.7 * (rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))) / np.sqrt(n)
    weak = 0.05 * (rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))) / np.sqrt(n)
    k = strong + weak
    k32 = k.astype(np.complex64)
    inverse = np.linalg.inv(np.eye(n) - strong).astype(np.complex64)  # M^-1 = (I - K_strong)^-1
    b = rng.standard_normal((r, n)) + 1j * rng.standard_normal((r, n))
    plain, plain_products = krylov.refined_gmres(lambda v: v @ k.T, lambda v: v @ k32.T, b, tol=1e-9)
    weak32 = weak.astype(np.complex64)  # the rest K - K_strong: the part M inverts is never applied
    fast, fast_products = krylov.refined_gmres(lambda v: v @ k.T, lambda v: v @ weak32.T, b, tol=1e-9,
                                               precondition=lambda v: v @ inverse.T)
    exact = np.linalg.solve(np.eye(n) - k, b.T).T
    for x in (plain, fast):
        assert np.max(np.abs(x - exact)) < 1e-8 * np.max(np.abs(exact))
    assert 3 * fast_products < plain_products


def test_converged_systems_stop_advancing():
    rng = np.random.default_rng(5)
    n = 50
    k = 0.3 * (rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))) / np.sqrt(n)
    b = rng.standard_normal((3, n)) + 0j
    rows = []
    x, products = krylov.batched_gmres(lambda v: rows.append(v.shape[0]) or v @ k.T, b,
                                       tol=np.array([1e-10, 0.5, 1e-10]))
    assert products == len(rows) and rows[0] == 3 and min(rows) == 2  # the loose system drops out
    res = np.linalg.norm(b - x + x @ k.T, axis=1) / np.linalg.norm(b, axis=1)
    assert res[0] <= 1e-10 and res[1] <= 0.5 and res[2] <= 1e-10


@pytest.mark.parametrize("kwargs, field", [({"solver": "lu"}, "solver"), ({"tol": 0.0}, "tol"),
                                           ({"tol": 1.5}, "tol")])
def test_bad_solver_arguments_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        solve_array(2.0, 1.0, [0.0, 10.0], [0.0, 0.0], [1.0], **kwargs)


def test_scaling_benchmark_rows():
    from wecviz.bench.scaling import PITCH, cost_benchmark
    from wecviz.learn.truncation import grid_layout

    x, y = grid_layout(5, PITCH)
    assert np.allclose(x, [0, 20, 40, 0, 20]) and np.allclose(y, [0, 0, 0, 20, 20])
    seen = []
    rows, _ = cost_benchmark(ns=(2, 3, 4), n_omega=2, dense_max=3, paths=("direct", "iterative", "motion"),
                             progress=seen.append)
    assert seen == rows and all(set(r) == {"name", "value", "unit", "note"} for r in rows)
    names = {r["name"]: r["value"] for r in rows}
    assert names["iterative vs dense, N = 3: max deviation"] < 1e-3
    assert 0 < names["motion vs dense, N = 3: max deviation"] < 1e-3
    assert 0 < names["motion vs GMRES, N = 4: max deviation"] < 1e-3
    assert "MS direct, N = 4, 2 omega: wall" not in names and "MS direct, N = 4: extrapolated wall" in names
    assert np.isfinite(names["MS iterative: fitted exponent p (CPU = c N^p)"])
