"""Coupled equation of motion and absorbed power: analytical limits, batching, torch twin."""

import math

import numpy as np
import pytest
import torch

from wecviz.conventions import Environment
from wecviz.dynamics import (
    absorbed_power,
    body_mass,
    heave_impedance,
    hydrostatic_stiffness,
    impedance_matrix,
    isolated_motion,
    optimal_control,
    solve_motion,
)
from wecviz.waves import group_velocity, wavenumber

ENV = Environment()


def haskind_single(radius=3.0, draft=2.0, nw=7, seed=0):
    """Synthetic single-body coefficients consistent with Haskind: B = k |F|^2 / (4 rho g c_g)."""
    rng = np.random.default_rng(seed)
    omega = np.linspace(0.4, 1.8, nw)
    F = (1e5 * (1 + rng.random(nw))) * np.exp(1j * rng.uniform(-np.pi, np.pi, nw))
    k, cg = wavenumber(omega, ENV.depth), group_velocity(omega, ENV.depth)
    B = k * np.abs(F) ** 2 / (4 * ENV.rho * ENV.g * cg)
    A = 0.7 * ENV.rho * math.pi * radius**3 * np.ones(nw)
    return omega, A, B, F


def random_array(P=3, nw=4, n=5, seed=1):
    rng = np.random.default_rng(seed)
    A = rng.random((P, nw, n, n)) * 1e4
    A = A + A.swapaxes(-1, -2) + np.eye(n) * 1e5
    L = rng.random((P, nw, n, n)) * 1e2
    B = L @ L.swapaxes(-1, -2)
    F = (rng.random((P, nw, n)) + 1j * rng.random((P, nw, n))) * 1e5
    return np.linspace(0.5, 1.5, nw), A, B, F, rng.random((P, n)) * 1e5, (rng.random((P, n)) - 0.5) * 1e4


def test_impedance_signs_match_the_convention():
    omega = np.array([1.3])
    A = np.full((1, 1, 1), 2.0e4)
    B = np.full((1, 1, 1), 3.0e3)
    Z = impedance_matrix(omega, 5.0e4, 7.0e5, A, B, np.array([1.0e4]), np.array([-2.0e3]))
    expected = -(1.3**2) * (5.0e4 + 2.0e4) - 1j * 1.3 * (3.0e3 + 1.0e4) + (7.0e5 - 2.0e3)
    assert Z[0, 0, 0] == pytest.approx(expected, rel=1e-15)
    assert body_mass(3.0, 0.5) == pytest.approx(1025 * math.pi * 9 * 0.5)  # not twice
    assert hydrostatic_stiffness(3.0) == pytest.approx(1025 * 9.81 * math.pi * 9)


def test_complex_conjugate_control_gives_the_maximum_and_nothing_exceeds_it():
    R, D = 3.0, 2.0
    omega, A, B, F = haskind_single(R, D)
    M, G = body_mass(R, D), hydrostatic_stiffness(R)
    bopt, kopt = optimal_control(omega, M, G, A, B)
    p_max = np.abs(F) ** 2 / (8 * B)
    p_opt = np.array([
        absorbed_power(omega[i:i + 1], [bopt[i]],
                       solve_motion(omega[i:i + 1], M, G, A[i].reshape(1, 1, 1), B[i].reshape(1, 1, 1),
                                    F[i].reshape(1, 1), [bopt[i]], [kopt[i]]))[0, 0]
        for i in range(len(omega))])
    np.testing.assert_allclose(p_opt, p_max, rtol=1e-12)
    # the maximum is the capture width lambda / (2 pi) times the energy flux J = 1/2 rho g c_g
    J = 0.5 * ENV.rho * ENV.g * group_velocity(omega, ENV.depth)
    np.testing.assert_allclose(p_max, J / wavenumber(omega, ENV.depth), rtol=1e-12)
    # random passive and reactive controls never exceed it
    rng = np.random.default_rng(3)
    bp = rng.uniform(0, 5e5, (400, 1))
    kp = rng.uniform(-5e5, 5e5, (400, 1))
    xi = isolated_motion(omega, M, G, A, B, F, bp, kp)
    p = absorbed_power(omega, bp, xi)[..., 0]
    assert np.all(p <= p_max * (1 + 1e-12))
    # controls sampled around the optimum come close to the bound at every frequency
    near_b = bopt * rng.uniform(0.5, 1.5, (400, 1))
    near_k = kopt + rng.uniform(-0.2, 0.2, (400, 1)) * np.abs(kopt)
    p_near = np.stack([absorbed_power(omega[i:i + 1], near_b[:, i:i + 1],
                                      isolated_motion(omega[i:i + 1], M, G, A[i:i + 1], B[i:i + 1], F[i:i + 1],
                                                      near_b[:, i:i + 1], near_k[:, i:i + 1]))[:, 0, 0]
                       for i in range(len(omega))], axis=-1)
    assert np.all(p_near <= p_max * (1 + 1e-12))
    assert np.all(p_near.max(axis=0) / p_max > 0.95)


def test_zero_damping_gives_zero_power_and_positive_damping_positive_power():
    omega, A, B, F, bp, kp = random_array()
    M, G = body_mass(2.0, 1.0), hydrostatic_stiffness(2.0)
    xi0 = solve_motion(omega, M, G, A, B, F, np.zeros_like(bp), kp)
    assert np.all(np.abs(xi0) > 0)
    assert np.all(absorbed_power(omega, np.zeros_like(bp), xi0) == 0)
    p = absorbed_power(omega, bp, solve_motion(omega, M, G, A, B, F, bp, kp))
    assert np.all(p > 0)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_impedance_diagonal_is_the_heave_impedance_of_each_body(dtype):
    """The filled diagonal (real and imaginary parts added separately) is heave_impedance, bit for bit."""
    omega, A, B, _, bp, kp = random_array()
    A, B = A.astype(dtype), B.astype(dtype)
    M, G = body_mass(2.0, 1.0), hydrostatic_stiffness(2.0)
    Z = impedance_matrix(omega, M, G, A, B, bp, kp, out=np.empty(A.shape, np.complex64 if dtype == np.float32
                                                                  else complex))
    w = omega.astype(dtype)[:, None]
    interaction = (-(w * w)[..., None] * A - 1j * (w[..., None] * B)).astype(Z.dtype)
    body = heave_impedance(w, dtype(M), dtype(G), 0.0, 0.0, bp.astype(dtype)[:, None, :], kp.astype(dtype)[:, None, :])
    np.testing.assert_array_equal(np.diagonal(Z, 0, -2, -1), np.diagonal(interaction, 0, -2, -1) + body)
    off = ~np.eye(5, dtype=bool)
    np.testing.assert_array_equal(Z[..., off], interaction[..., off])

def test_coupled_solve_satisfies_the_equation_and_differs_from_row_sums():
    omega, A, B, F, bp, kp = random_array()
    M, G = body_mass(2.0, 1.0), hydrostatic_stiffness(2.0)
    xi = solve_motion(omega, M, G, A, B, F, bp, kp)
    Z = impedance_matrix(omega, M, G, A, B, bp, kp)
    residual = np.einsum("...ij,...j->...i", Z, xi) - F
    assert np.abs(residual).max() < 1e-9 * np.abs(F).max()
    # the toolbox's row-sum shortcut gives a different answer
    row = isolated_motion(omega, M, G, A.sum(-1)[..., 0] * 0 + A.sum(-1).mean(-1), B.sum(-1).mean(-1),
                          F.mean(-1), bp, kp)
    assert not np.allclose(row, xi, rtol=1e-3)


def test_batched_equals_single_and_torch_equals_numpy():
    omega, A, B, F, bp, kp = random_array(P=4)
    R = np.array([1.0, 2.0, 3.0, 4.0])
    M, G = body_mass(R, 1.0), hydrostatic_stiffness(R)
    xi = solve_motion(omega, M, G, A, B, F, bp, kp)
    for p in range(4):
        single = solve_motion(omega, M[p], G[p], A[p], B[p], F[p], bp[p], kp[p])
        np.testing.assert_allclose(xi[p], single, rtol=1e-12)
    t = torch.as_tensor
    Rt = t(R).requires_grad_(True)
    xit = solve_motion(t(omega), body_mass(Rt, 1.0), hydrostatic_stiffness(Rt), t(A), t(B), t(F), t(bp), t(kp))
    np.testing.assert_allclose(xit.detach().numpy(), xi, rtol=1e-12)
    power = absorbed_power(t(omega), t(bp), xit).sum()
    power.backward()
    assert Rt.grad is not None and torch.all(torch.isfinite(Rt.grad)) and torch.any(Rt.grad != 0)


def test_elimination_matches_lapack_and_falls_back_on_a_vanishing_pivot(monkeypatch):
    from wecviz import dynamics

    monkeypatch.setattr(dynamics, "ELIMINATION_MIN_SYSTEMS", 0)  # the elimination even for this small batch
    omega, A, B, F, bp, kp = random_array(P=3)
    M, G = body_mass(2.0, 1.0), hydrostatic_stiffness(2.0)
    bp[:] = 0.0  # no PTO damping: only the radiation damping keeps the pivots away from zero
    Z = impedance_matrix(omega, M, G, A, B, bp, kp)
    np.testing.assert_allclose(solve_motion(omega, M, G, A, B, F, bp, kp),
                               np.linalg.solve(Z, F[..., None])[..., 0], rtol=1e-10)
    # a non-physical system with Z_00 = 0 exactly at omega = 0.5: elimination breaks down, LAPACK pivots
    assert omega[0] == 0.5
    M0, G0 = 1000.0, 2000.0
    A0, B0, kp0 = A.copy(), B.copy(), kp.copy()
    A0[0, 0, 0, 0], B0[0, 0, 0, 0], kp0[0, 0] = 7000.0, 0.0, 0.0  # -0.25 (1000 + 7000) + 2000 = 0
    Z0 = impedance_matrix(omega, M0, G0, A0, B0, bp, kp0)
    assert Z0[0, 0, 0, 0] == 0
    xi = solve_motion(omega, M0, G0, A0, B0, F, bp, kp0)
    assert np.isfinite(xi).all()
    np.testing.assert_allclose(xi, np.linalg.solve(Z0, F[..., None])[..., 0], rtol=1e-10)


def test_one_body_impedance_matrix_is_the_heave_impedance():
    from wecviz.dynamics import heave_impedance, impedance_matrix

    omega = np.array([0.5, 1.0, 1.5])
    A, B = np.array([2.0e4, 1.5e4, 1.0e4]), np.array([3.0e3, 5.0e3, 2.0e3])
    Z = impedance_matrix(omega, 1.4e4, 2.8e5, A[:, None, None], B[:, None, None], np.array([5e5]), np.array([-5e3]))
    z = heave_impedance(omega, 1.4e4, 2.8e5, A, B, 5e5, -5e3)
    np.testing.assert_allclose(Z[:, 0, 0], z, rtol=1e-15)
    assert z[1] == pytest.approx(-(1.0**2) * (1.4e4 + 1.5e4) - 1j * 1.0 * (5e3 + 5e5) + (2.8e5 - 5e3), rel=1e-15)


def test_few_systems_go_to_lapack_and_agree_with_the_elimination(monkeypatch):
    from wecviz import dynamics

    omega, A, B, F, bp, kp = random_array(P=2)
    A32, B32 = A.astype(np.float32), B.astype(np.float32)
    M, G = body_mass(2.0, 1.0), hydrostatic_stiffness(2.0)
    assert omega.size * 2 < dynamics.ELIMINATION_MIN_SYSTEMS
    calls = []
    real = np.linalg.solve
    monkeypatch.setattr(np.linalg, "solve", lambda *a: calls.append(a[0].dtype) or real(*a))
    direct = solve_motion(omega, M, G, A32, B32, F, bp, kp)
    assert calls == [np.complex64] and direct.dtype == np.complex64  # single-precision coefficients stay single
    monkeypatch.setattr(dynamics, "ELIMINATION_MIN_SYSTEMS", 0)
    eliminated = solve_motion(omega, M, G, A32, B32, F, bp, kp)
    assert len(calls) == 1
    np.testing.assert_allclose(direct, eliminated, rtol=1e-4, atol=1e-6 * float(np.abs(eliminated).max()))


def test_single_precision_impedance_and_isolated_motion_match_double_to_1e_6():
    omega, A, B, F, bp, kp = random_array(P=4, nw=6)
    M, G = body_mass(2.0, 1.0), hydrostatic_stiffness(2.0)
    Z64 = impedance_matrix(omega, M, G, A, B, bp, kp)
    Z32 = np.empty(Z64.shape, dtype=np.complex64)
    assert impedance_matrix(omega, M, G, A.astype(np.float32), B.astype(np.float32), bp, kp, out=Z32) is Z32
    np.testing.assert_allclose(Z32, Z64, rtol=1e-6, atol=1e-6 * np.abs(Z64).max())
    a, b, f = A[..., 0, 0], B[..., 0, 0], F[..., 0]
    iso64 = isolated_motion(omega, M, G, a, b, f, bp, kp)
    iso32 = isolated_motion(omega, M, G, a.astype(np.float32), b.astype(np.float32), f.astype(np.complex64), bp, kp)
    assert iso64.dtype == np.complex128 and iso32.dtype == np.complex64
    np.testing.assert_allclose(iso32, iso64, rtol=1e-5)
