"""Dispersion relation and group velocity: residuals, limits, bracketing."""

import math

import numpy as np
import pytest

from wecviz.waves import (
    energy_period,
    evanescent_wavenumbers,
    frequency_weights,
    group_velocity,
    incident_elevation,
    jonswap_spectrum,
    wavenumber,
)

G = 9.81


def test_propagating_root_residual_over_whole_range():
    omega = np.geomspace(0.01, 10.0, 300)[:, None]
    depth = np.geomspace(1.0, 5000.0, 200)[None, :]
    k = wavenumber(omega, depth)
    residual = np.abs(omega**2 - G * k * np.tanh(k * depth)) / omega**2
    assert residual.max() < 1e-12


def test_deep_and_shallow_limits():
    omega = np.array([1.0, 2.0, 5.0])
    np.testing.assert_allclose(wavenumber(omega, 5000.0), omega**2 / G, rtol=1e-12)
    omega_small = np.array([1e-3, 1e-2])
    np.testing.assert_allclose(wavenumber(omega_small, 1.0), omega_small / np.sqrt(G * 1.0), rtol=1e-4)
    # group velocity: half the phase speed in deep water, equal to it in shallow water
    np.testing.assert_allclose(group_velocity(omega, 5000.0), 0.5 * G / omega, rtol=1e-12)
    np.testing.assert_allclose(group_velocity(omega_small, 1.0), np.sqrt(G), rtol=1e-4)


def test_evanescent_roots_are_bracketed_and_satisfy_the_relation():
    omega = np.array([0.05, 0.3, 1.0, 2.0, 8.0])
    depth = 50.0
    kn = evanescent_wavenumbers(omega, depth, 400)
    n = np.arange(1, 401)
    x = kn * depth
    assert np.all(x > (n - 0.5) * np.pi) and np.all(x < n * np.pi)
    # independent check: brentq on the original relation, mode by mode
    from scipy.optimize import brentq

    for i, w in enumerate(omega):
        for j in (0, 1, 9, 99, 399):
            lo, hi = (j + 0.5) * np.pi / depth * (1 + 1e-12), (j + 1) * np.pi / depth * (1 - 1e-14)
            root = brentq(lambda k: w**2 + G * k * np.tan(k * depth), lo, hi, xtol=1e-16, rtol=1e-15)
            assert abs(kn[i, j] - root) <= 1e-12 * root
    assert np.all(np.diff(kn, axis=-1) > 0)


@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan])
def test_bad_input_is_rejected(bad):
    with pytest.raises(ValueError, match="omega"):
        wavenumber(bad, 50.0)
    with pytest.raises(ValueError, match="depth"):
        wavenumber(1.0, bad)


def test_energy_period_of_a_pierson_moskowitz_sea_is_the_closed_form():
    # PM (gamma = 1): Te = 2 pi m_-1 / m_0 = Tp Gamma(5/4) (5/4)^(-1/4) = 0.857 Tp
    omega = np.linspace(0.05, 6.0, 4000)
    tp = 10.0
    weights = 2.0 * jonswap_spectrum(omega, 2.0, tp, 1.0) * frequency_weights(omega)  # W = 2 S d omega (m^2)
    assert energy_period(omega, weights) == pytest.approx(tp * math.gamma(1.25) * 1.25**-0.25, rel=1e-3)
    assert energy_period(np.array([0.5, 1.0]), np.array([0.0, 2.0])) == pytest.approx(2 * math.pi)


@pytest.mark.parametrize("omega, weights, field", [
    ([0.5, 1.0], [0.0, 0.0], "weights"),
    ([0.5, 1.0], [1.0, -0.5], "weights"),
    ([0.5, 1.0], [1.0], "weights"),
    ([0.0, 1.0], [1.0, 1.0], "omega"),
])
def test_energy_period_rejects_bad_input(omega, weights, field):
    with pytest.raises(ValueError, match=field):
        energy_period(np.array(omega), np.array(weights))


def test_a_cached_grid_gives_the_solved_wavenumbers_and_cannot_be_corrupted():
    omega = np.linspace(0.3, 2.0, 37)
    first = wavenumber(omega, 50.0)
    np.testing.assert_allclose(first, wavenumber(omega[:, None], 50.0)[:, 0], rtol=1e-14)  # 2-D: not cached
    first[:] = -1.0  # the caller owns its copy: the cache keeps the solved roots
    again = wavenumber(omega, 50.0)
    assert np.all(again > 0)
    np.testing.assert_allclose(G * again * np.tanh(50.0 * again), omega**2, rtol=1e-12)


def test_single_precision_incident_wave_matches_double_to_1e_6():
    rng = np.random.default_rng(3)
    x, y = rng.uniform(-150, 150, (7, 5)), rng.uniform(-150, 150, (7, 5))
    omega = np.linspace(0.3, 2.0, 40)
    double = incident_elevation(omega, x, y, 0.4, 50.0)
    single = incident_elevation(omega, x, y, 0.4, 50.0, dtype=np.complex64)
    assert double.dtype == np.complex128 and single.dtype == np.complex64
    k = wavenumber(omega, 50.0)
    np.testing.assert_allclose(double, np.exp(1j * k[:, None] * (x * np.cos(0.4) + y * np.sin(0.4))[:, None, :]),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(single, double, rtol=0, atol=1e-6)
