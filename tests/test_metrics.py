"""Metric formulas: sea-state sums, significant heave, power limit, q-factor, units (numpy and torch)."""

import math

import numpy as np
import pytest
import torch

from wecviz.metrics import (
    Efficiencies,
    _frequency_sums,
    annual_energy_mwh,
    limit_power,
    power_per_volume_kw,
    q_factor,
    sea_state_power,
    significant_heave,
    worst_significant_heave,
    yearly_mean_power,
)
from wecviz.waves import frequency_weights, jonswap_spectrum


def test_sea_state_power_and_yearly_means_against_loops():
    rng = np.random.default_rng(0)
    p = rng.random((3, 7, 4))  # (P, nw, n)
    W = rng.random((5, 7))  # (ns, nw)
    prob = rng.random((2, 5))
    prob /= prob.sum(1, keepdims=True)
    ps = sea_state_power(p, W)
    for P in range(3):
        for s in range(5):
            np.testing.assert_allclose(ps[P, s], (p[P] * W[s][:, None]).sum(0), rtol=1e-14)
    yearly = yearly_mean_power(ps, prob)
    np.testing.assert_allclose(yearly[1, 0], prob[0] @ ps[1], rtol=1e-14)
    # torch gives the same
    np.testing.assert_allclose(sea_state_power(torch.as_tensor(p), W).numpy(), ps, rtol=1e-14)


def test_significant_heave_of_a_surface_follower_is_hs():
    """A body with |xi| = 1 at every frequency heaves like the surface: 4 sqrt(m0) = Hs."""
    omega = np.linspace(0.05, 12.0, 6000)
    hs, tp = np.array([1.5, 3.0]), np.array([8.0, 11.0])
    S = jonswap_spectrum(omega, hs, tp, normalise=True)  # (ns, nw)
    W = 2 * S * frequency_weights(omega)
    heave = significant_heave(np.ones((1, omega.size, 2), dtype=complex), W)
    np.testing.assert_allclose(heave[0], np.repeat(hs[:, None], 2, axis=1), rtol=2e-3)


def test_power_limit_and_q_factor():
    p = np.array([[0.5, 2.0, 10.0]])
    np.testing.assert_array_equal(limit_power(p, 3.0), [[0.5, 2.0, 3.0]])
    assert limit_power(p, None) is p
    t = torch.tensor(p, requires_grad=True)
    limit_power(t, 3.0).sum().backward()
    np.testing.assert_array_equal(t.grad.numpy(), [[1.0, 1.0, 0.0]])
    with pytest.raises(ValueError, match="power limit"):
        limit_power(p, 0.0)
    q, qd = q_factor(np.array([1.0, 3.0]), np.array([2.0, 2.0]))
    assert q == pytest.approx(1.0) and list(qd) == [0.5, 1.5]
    q0, qd0 = q_factor(np.zeros(2), np.zeros(2))
    assert math.isnan(q0) and np.all(np.isnan(qd0))


def test_units_and_efficiencies():
    assert Efficiencies().total == pytest.approx(0.8 * 0.95 * 0.98)
    with pytest.raises(ValueError, match="Efficiencies.oa"):
        Efficiencies(oa=1.5)
    assert power_per_volume_kw(1.0e6, 5, 2.0, 1.0) == pytest.approx(1.0e6 / (5 * math.pi * 4) / 1e3)
    assert annual_energy_mwh(1.0e6) == pytest.approx(8760.0)


def test_worst_significant_heave_is_the_largest_height_over_the_sea_states():
    rng = np.random.default_rng(5)
    xi = (rng.normal(size=(3, 40, 4)) + 1j * rng.normal(size=(3, 40, 4))).astype(np.complex64)
    W = rng.uniform(0.0, 0.1, (25, 40))
    worst = worst_significant_heave(xi, W)
    assert worst.shape == (3, 4)
    np.testing.assert_allclose(worst, significant_heave(xi, W).max(-2), rtol=1e-6)
    t = torch.as_tensor(xi.astype(np.complex128), dtype=torch.complex128)
    np.testing.assert_allclose(worst_significant_heave(t, W).numpy(), worst, rtol=1e-6)


def test_frequency_sums_by_one_gemm_equal_the_batched_products():
    rng = np.random.default_rng(8)
    W = rng.random((6, 11))
    values = np.swapaxes(rng.random((3, 4, 11)).astype(np.float32), -1, -2)  # (P, nw, n), devices-first memory
    expected = np.swapaxes(values, -1, -2) @ W.T
    got = _frequency_sums(values, W)
    assert got.shape == (3, 4, 6)
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    np.testing.assert_allclose(sea_state_power(values, W), W @ values, rtol=1e-12)
    np.testing.assert_allclose(_frequency_sums(torch.as_tensor(values).double(), torch.as_tensor(W)).numpy(), expected,
                               rtol=1e-12)
