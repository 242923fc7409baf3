"""Isolated truncated cylinder: reference numbers, exact identities, limits, truncation."""

import numpy as np
import pytest
from scipy import special

from wecviz.conventions import Environment
from wecviz.hydro.cylinder import (
    Truncation,
    froude_krylov_force,
    isolated_coefficients,
    resolve_truncation,
    single_body_operators,
)
from wecviz.waves import group_velocity, wavenumber

ENV1000 = Environment(rho=1000.0)  # the brief's reference tables use rho = 1000

# Brief §4 (N = 800, h = 50, rho = 1000): a, d, omega, A33, B33, F3.
REFERENCE = [
    (5, 2, 0.5, 2.97581e5, 2.71948e4, 6.58568e5 - 1.36245e4j),
    (5, 2, 0.8, 2.66463e5, 7.03383e4, 5.09441e5 - 5.68702e4j),
    (5, 2, 1.5, 1.85836e5, 8.87140e4, 1.68499e5 - 1.45737e5j),
    (5, 2, 2.0, 1.80857e5, 4.75062e4, 9.65034e3 - 1.05448e5j),
    (1, 0.5, 1.0, 2.43508e3, 3.82410e2, 2.68764e4 - 3.832e2j),
    (1, 0.5, 2.0, 1.95636e3, 1.37336e3, 1.77797e4 - 2.83235e3j),
    (10, 0.5, 0.5, 2.43298e6, 3.66868e5, 2.41255e6 - 1.81748e5j),
    (10, 0.5, 1.0, 1.74847e6, 9.55008e5, 1.04598e6 - 8.42754e5j),
    (0.5, 0.5, 3.0, 2.22616e2, 1.66226e2, 3.35910e3 - 5.83886e2j),
    (5, 10, 1.0, 2.23467e5, 1.87924e4, 1.85360e5 - 3.38577e4j),
]


def _brief_tolerance(a: float) -> float:
    # The brief states its N = 800 values to +-1e-4 (a >= 5), +-0.1 % (a = 1), +-0.3 % (a = 0.5);
    # its printed values carry 6 significant digits.
    return 2e-4 if a >= 5 else (1e-3 if a >= 1 else 3e-3)


@pytest.mark.parametrize("a,d,omega,A,B,F", REFERENCE)
def test_reference_table(a, d, omega, A, B, F):
    a33, b33, f3 = isolated_coefficients(a, d, [omega], ENV1000, Truncation(n_modes=800))
    tol = _brief_tolerance(a)
    assert a33[0] == pytest.approx(A, rel=tol)
    assert b33[0] == pytest.approx(B, rel=tol)
    assert abs(f3[0] - F) <= tol * abs(F)


def test_default_truncation_close_to_reference():
    # The automatic orders (no override) reach the brief's converged numbers to 0.15 % (measured 0.09 %).
    for a, d, omega, A, B, F in REFERENCE[:4] + REFERENCE[6:8]:
        a33, b33, f3 = isolated_coefficients(a, d, [omega], ENV1000)
        assert abs(a33[0] / A - 1) < 1.5e-3 and abs(b33[0] / B - 1) < 1.5e-3 and abs(f3[0] / F - 1) < 1.5e-3


def test_haskind_single_body():
    omega = np.linspace(0.3, 2.0, 9)
    env = Environment()
    for a, d in [(2.85, 0.5), (1.0, 5.0), (10.0, 20.0)]:
        _, b33, f3 = isolated_coefficients(a, d, omega, env, Truncation(n_modes=80))
        k0 = wavenumber(omega, env.depth)
        cg = group_velocity(omega, env.depth)
        np.testing.assert_allclose(b33, k0 * np.abs(f3) ** 2 / (4 * env.rho * env.g * cg), rtol=1e-6)


def test_force_vector_generalised_haskind_and_energy_identities():
    env = Environment()
    omega = np.array([0.4, 1.0, 1.7])
    ops = single_body_operators(2.85, 0.5, omega, env, Truncation(60, None, 5, 6))
    a, h = ops.radius, env.depth
    k0, kn = ops.k0, ops.kn[:, :6]
    ar0 = ops.radiation[:, 0] / special.hankel1(0, k0 * a)
    g0 = 4 * omega * env.rho * h * ar0
    np.testing.assert_allclose(ops.force[:, 0], g0, rtol=1e-8)
    # normalised incident basis I_0(k_l r)/I_0(k_l a): G_l = 2 pi i omega rho h A_l / (I_0 K_0)(k_l a)
    gl = 2j * np.pi * omega[:, None] * env.rho * h * ops.radiation[:, 1:7] / (
        special.ive(0, kn * a) * special.kve(0, kn * a)
    )
    np.testing.assert_allclose(ops.force[:, 1:], gl, rtol=1e-7)
    b00 = ops.unnormalised_diffraction_00  # (nw, M+1)
    np.testing.assert_allclose(np.abs(1 + 2 * b00), 1.0, atol=1e-10)
    np.testing.assert_allclose(1 + 2 * b00[:, 0], -ar0 / np.conj(ar0), atol=1e-10)


def test_low_frequency_limits():
    env = Environment()
    a, d = 5.0, 2.0
    omega = np.array([0.005, 0.01])
    _, b33, f3 = isolated_coefficients(a, d, omega, env, Truncation(n_modes=80))
    f_static = env.rho * env.g * np.pi * a**2
    np.testing.assert_allclose(f3.real, f_static, rtol=2e-3)
    assert np.all(np.abs(f3.imag) < 1e-3 * f_static)
    # the error shrinks as omega -> 0
    assert abs(f3[0] / f_static - 1) < abs(f3[1] / f_static - 1)
    np.testing.assert_allclose(b33 / omega, env.rho * np.pi**2 * a**4 / (4 * env.depth), rtol=1e-3)


def test_froude_krylov_dominates_at_low_frequency():
    omega = np.array([0.02, 0.05, 0.1])
    _, _, f3 = isolated_coefficients(2.85, 0.5, omega, truncation=Truncation(n_modes=80))
    fk = froude_krylov_force(2.85, 0.5, omega)
    err = np.abs(f3 - fk) / np.abs(fk)
    assert err[0] < 1e-3
    assert np.all(np.diff(err) > 0)  # diffraction correction grows with frequency
    # closed form vs direct quadrature of the incident pressure over the bottom face
    env = Environment()
    k0 = wavenumber(omega, env.depth)
    r = np.linspace(0.0, 2.85, 4001)
    integrand = special.j0(k0[:, None] * r[None, :]) * r[None, :]
    quad = 2 * np.pi * env.rho * env.g * np.cosh(k0 * (env.depth - 0.5)) / np.cosh(k0 * env.depth)
    quad = quad * np.trapezoid(integrand, r, axis=1)
    np.testing.assert_allclose(fk, quad, rtol=1e-6)


def test_high_frequency_decay():
    _, b33, f3 = isolated_coefficients(2.85, 2.0, np.array([1.0, 3.0, 5.0]))
    assert b33[2] < b33[1] < b33[0] and abs(f3[2]) < abs(f3[1]) < abs(f3[0])


def test_truncation_rule_and_doubling():
    omega = np.array([0.3, 1.0, 2.0])
    auto = resolve_truncation(2.85, 0.5, omega)
    assert auto.n_interior == int(np.ceil(auto.n_modes * 49.5 / 50))
    assert auto.n_angular == int(np.ceil(wavenumber(2.0, 50.0) * 2.85)) + 4
    base = isolated_coefficients(2.85, 0.5, omega, truncation=auto)
    fine = isolated_coefficients(2.85, 0.5, omega, truncation=auto.doubled(auto))
    for q0, q1 in zip(base, fine):
        assert np.max(np.abs(q1 / q0 - 1)) < 1e-3


def test_bad_inputs_name_the_argument():
    with pytest.raises(ValueError, match="radius"):
        isolated_coefficients(-1.0, 1.0, [1.0])
    with pytest.raises(ValueError, match="draft"):
        isolated_coefficients(1.0, 50.0, [1.0])
    with pytest.raises(ValueError, match="omega"):
        isolated_coefficients(1.0, 1.0, [0.0])
    with pytest.raises(ValueError, match="n_modes"):
        Truncation(n_modes=-3)


def test_operators_are_read_only_and_cached():
    omega = np.array([0.5, 1.0])
    ops1 = single_body_operators(3.0, 1.0, omega, truncation=Truncation(40, None, 3, 3))
    ops2 = single_body_operators(3.0, 1.0, omega.copy(), truncation=Truncation(40, None, 3, 3))
    assert ops1 is ops2
    with pytest.raises(ValueError):
        ops1.scattered[0, 0, 0, 0] = 0.0
