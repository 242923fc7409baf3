"""The farm wave field (wecviz.wavefield): exact MS elevation around a design, as a labelled DataArray."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wecviz.design import FarmDesign
from wecviz.wavefield import PERIOD_RANGE, farm_wave_field, field_grid

SMALL_GRID = 21


def single_body() -> FarmDesign:
    return FarmDesign(radius=1.0, draft=0.5, x=(0.0,), y=(0.0,), pto_damping=(5e5,), pto_stiffness=(-5e3,))


def test_field_of_a_small_body_is_the_incident_wave_far_away_and_masked_inside():
    d = single_body()
    f = farm_wave_field(d, 1.0, 41)
    assert f.dims == ("y", "x") and f.shape == (f.y.size, f.x.size) == (41, 41)
    assert f.x.attrs["units"] == f.y.attrs["units"] == "m" and f.attrs["units"] == "m/m"
    assert f.attrs["omega"] == 1.0 and f.attrs["period"] == pytest.approx(2 * math.pi)
    assert f.attrs["convention_time_factor"] == "exp(-i omega t)"
    assert FarmDesign.from_json(f.attrs["design"]) == d
    eta = f.values
    gx, gy = np.meshgrid(f.x, f.y)
    r = np.hypot(gx, gy)
    inside = r <= d.radius
    assert inside.any() and np.all(np.isnan(eta[inside])) and np.all(np.isfinite(eta[~inside]))
    deviation = np.abs(np.abs(eta) - 1.0)  # |eta|/A - 1
    upstream = deviation[:, 0]  # the column half a wavelength upstream of the body (waves towards +x)
    assert np.max(upstream) < 0.01  # a body with k R ~ 0.1 perturbs the wave by ~1 % there
    near = deviation[(r > d.radius) & (r <= 3 * d.radius)]
    assert np.max(near) > 3 * np.max(upstream)  # ... and clearly more next to it


def test_field_motions_carry_the_ms_regular_wave_power_with_the_designs_pto():
    from wecviz.dynamics import absorbed_power
    from wecviz.evaluate import FarmEvaluator

    d = FarmDesign.from_layout("near-symmetrical", radius=3.0, draft=0.5, pto_damping=3e5, pto_stiffness=-5e3)
    d = d.replace(pto_damping=(3e5, 1e5, 2e5, 4e5, 5e4))
    omega = 0.9
    f = farm_wave_field(d, omega, SMALL_GRID)
    motions = f.attrs["heave_motions"]
    power = absorbed_power(np.array([omega]), np.asarray(d.pto_damping), motions[None, :])[0]
    exact = FarmEvaluator(None, method="ms").evaluate_regular(d, omega)
    np.testing.assert_allclose(power, exact.device_power_w, rtol=1e-9)
    # the grid: true scale (equal spacing in x and y), the bodies inside with half a wavelength around them
    x, y = field_grid(d, omega, SMALL_GRID)
    np.testing.assert_array_equal(f.x, x)
    np.testing.assert_array_equal(f.y, y)
    assert max(x.size, y.size) == SMALL_GRID and np.allclose(np.diff(x), x[1] - x[0])
    assert np.allclose(np.diff(y), x[1] - x[0])
    assert x[0] < min(d.x) - 30 and x[-1] > max(d.x) + 30 and y[0] < min(d.y) - 30 and y[-1] > max(d.y) + 30
    for xi, yi in zip(d.x, d.y):  # no grid point inside a body is finite
        dist = np.hypot(*np.meshgrid(x - xi, y - yi))
        assert np.all(np.isnan(f.values[dist <= d.radius]))
    assert np.isfinite(f.values).sum() > 0.9 * f.size


def test_bad_period_and_grid_are_refused_with_the_field_named():
    d = single_body()
    with pytest.raises(ValueError, match=r"wave period: T = 40 s is outside \[3\.2, 20\.9\] s"):
        farm_wave_field(d, 2 * math.pi / 40.0)
    with pytest.raises(ValueError, match="n_points: must be >= 2"):
        farm_wave_field(d, 1.0, 1)
    assert PERIOD_RANGE == (3.2, 20.9)
