"""JONSWAP spectrum, spectral moments and energy flux: exact identities and agreement with MHKiT."""

from __future__ import annotations

import importlib
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from wecviz.waves import (
    energy_flux,
    frequency_weights,
    jonswap_energy_flux,
    jonswap_gamma,
    jonswap_in_grid_fraction,
    jonswap_m0_ratio,
    jonswap_spectrum,
    spectral_moment,
)

RHO, G, DEPTH = 1025.0, 9.81, 50.0


def _mhkit_resource():
    """mhkit.wave.resource; its package __init__ needs optional extras (statsmodels, scikit-learn)
    that the resource module itself does not use, so fall back to loading the module file directly."""
    try:
        return importlib.import_module("mhkit.wave.resource")
    except ImportError:
        import mhkit

        path = Path(mhkit.__file__).parent / "wave" / "resource.py"
        spec = importlib.util.spec_from_file_location("_mhkit_wave_resource", path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module


@pytest.fixture(scope="module")
def mhkit_resource():
    return _mhkit_resource()


def _mhkit_values(ds) -> np.ndarray:
    return np.asarray(next(iter(ds.data_vars.values())).values, dtype=float)


WIDE = np.linspace(0.005, 120.0, 480_000)


@pytest.mark.parametrize("tp", [4.0, 10.0, 18.0])
def test_m0_within_one_percent_and_exact_with_renormalisation(tp):
    hs = 2.0
    for gamma in np.linspace(1.0, 5.0, 9):
        m0 = spectral_moment(WIDE, jonswap_spectrum(WIDE, hs, tp, gamma))
        assert abs(m0 / (hs**2 / 16) - 1) < 0.01
        # the Tp-independent exact ratio agrees with the wide-grid integral
        assert m0 / (hs**2 / 16) == pytest.approx(float(jonswap_m0_ratio(gamma)), rel=1e-6)
        m0_norm = spectral_moment(WIDE, jonswap_spectrum(WIDE, hs, tp, gamma, normalise=True))
        assert m0_norm / (hs**2 / 16) == pytest.approx(1.0, abs=1e-6)
    assert float(jonswap_m0_ratio(1.0)) == pytest.approx(1.0, abs=1e-12)  # pure Pierson-Moskowitz


def test_gamma_rule():
    hs = np.array([1.0, 1.0, 1.0, 1.0, 4.0])
    tp = np.array([3.0, 3.6, 4.3, 5.5, 8.0])  # Tp/sqrt(Hs) = 3, 3.6, 4.3, 5.5, 4
    expected = [5.0, 5.0, math.exp(5.75 - 1.15 * 4.3), 1.0, math.exp(5.75 - 1.15 * 4.0)]
    np.testing.assert_allclose(jonswap_gamma(hs, tp), expected, rtol=1e-14)


@pytest.mark.parametrize(
    ("hs", "tp", "gamma"),
    [(0.8, 4.5, None), (2.0, 8.0, None), (3.5, 12.0, None), (1.5, 9.0, 3.3), (6.0, 16.0, 1.0), (2.5, 7.0, 5.0)],
)
def test_agrees_with_mhkit_jonswap(mhkit_resource, hs, tp, gamma):
    f = np.linspace(0.02, 1.5, 700)  # Hz
    s_f = _mhkit_values(mhkit_resource.jonswap_spectrum(f, float(tp), float(hs), gamma=gamma, to_pandas=False))
    s_w = jonswap_spectrum(2 * np.pi * f, hs, tp, gamma)  # m^2 s/rad = (m^2/Hz) / (2 pi)
    significant = s_f > 1e-12 * s_f.max()
    np.testing.assert_allclose(s_w[significant], s_f[significant] / (2 * np.pi), rtol=1e-6)


@pytest.mark.parametrize(("hs", "tp"), [(1.0, 5.0), (2.5, 9.0), (4.0, 14.0)])
def test_energy_flux_agrees_with_mhkit(mhkit_resource, hs, tp):
    f = np.linspace(0.002, 6.0, 12_000)  # Hz, wide and fine: the end bins carry nothing
    spec = mhkit_resource.jonswap_spectrum(f, float(tp), float(hs), to_pandas=False)
    j_mhkit = float(np.asarray(mhkit_resource.energy_flux(spec, DEPTH, rho=RHO, g=G, to_pandas=False)).ravel()[0])
    omega = 2 * np.pi * f
    j_grid = float(energy_flux(omega, jonswap_spectrum(omega, hs, tp), DEPTH, rho=RHO, g=G))
    j_exact = float(jonswap_energy_flux(hs, tp, depth=DEPTH, rho=RHO, g=G))
    assert j_grid == pytest.approx(j_mhkit, rel=1e-6)
    assert j_exact == pytest.approx(j_mhkit, rel=1e-6)


def test_deep_water_energy_flux_of_pierson_moskowitz_is_analytic():
    # deep water: J = rho g^2 / 2 m_{-1}; for PM m_{-1} = (5/16) Hs^2 / wp * (1/4) 1.25^(-1.25) Gamma(1.25)
    hs, tp = 2.0, 9.0
    wp = 2 * np.pi / tp
    m_minus1 = 5 / 16 * hs**2 / wp * 0.25 * 1.25**-1.25 * math.gamma(1.25)
    expected = RHO * G**2 / 2 * m_minus1
    assert float(jonswap_energy_flux(hs, tp, gamma=1.0, depth=20_000.0)) == pytest.approx(expected, rel=1e-9)


def test_energy_flux_scales_with_hs_squared_and_is_vectorised():
    hs = np.array([[0.5, 1.0], [2.0, 4.0]])
    tp = np.array([[7.0, 7.0], [11.0, 11.0]])
    j = jonswap_energy_flux(hs, tp, gamma=2.0)
    assert j.shape == (2, 2)
    assert j[0, 1] / j[0, 0] == pytest.approx(4.0, rel=1e-12)
    assert j[1, 1] / j[1, 0] == pytest.approx(4.0, rel=1e-12)
    single = [float(jonswap_energy_flux(h, t, gamma=2.0)) for h, t in zip(hs.ravel(), tp.ravel())]
    np.testing.assert_allclose(j.ravel(), single, rtol=1e-13)


def test_frequency_weights_and_moments():
    omega = np.array([0.3, 0.5, 0.6, 1.0])
    np.testing.assert_allclose(frequency_weights(omega), [0.1, 0.15, 0.25, 0.2])
    # trapezoid is exact for linear integrands: integral of w over [0.3, 1] = (1 - 0.09) / 2
    assert float(spectral_moment(omega, np.ones_like(omega), n=1)) == pytest.approx(0.455, rel=1e-14)
    with pytest.raises(ValueError, match="strictly increasing"):
        frequency_weights([1.0, 0.5])


def test_in_grid_fraction():
    hs, tp = np.array([1.0, 3.0]), np.array([6.0, 12.0])
    np.testing.assert_allclose(jonswap_in_grid_fraction(WIDE, hs, tp), 1.0, atol=1e-6)
    grid = np.linspace(0.3, 2.0, 200)
    frac = jonswap_in_grid_fraction(grid, hs, tp)
    direct = spectral_moment(grid, jonswap_spectrum(grid, hs, tp)) / (
        hs**2 / 16 * jonswap_m0_ratio(jonswap_gamma(hs, tp))
    )
    np.testing.assert_allclose(frac, direct, rtol=1e-12)
    assert np.all((frac > 0.5) & (frac < 1.0))


def test_bad_inputs_are_named():
    with pytest.raises(ValueError, match="hs"):
        jonswap_spectrum([1.0], -1.0, 8.0)
    with pytest.raises(ValueError, match="tp"):
        jonswap_energy_flux(1.0, 0.0)
    with pytest.raises(ValueError, match="gamma"):
        jonswap_spectrum([1.0], 1.0, 8.0, gamma=0.5)
    with pytest.raises(ValueError, match="omega"):
        jonswap_spectrum([0.0, 1.0], 1.0, 8.0)
