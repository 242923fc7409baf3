"""Multiple-scattering array solver: reference numbers, exact identities, invariances, limits."""

import numpy as np
import pytest
from scipy import special

from wecviz.conventions import Environment
from wecviz.hydro.cylinder import Truncation, isolated_coefficients, resolve_truncation
from wecviz.hydro.interaction import export_netcdf, solve_array, wave_field
from wecviz.waves import group_velocity, wavenumber

ENV1000 = Environment(rho=1000.0)
C6, S6 = np.cos(np.pi / 6), np.sin(np.pi / 6)
C9, S9 = np.cos(np.pi / 9), np.sin(np.pi / 9)
NEAR_SYM_X = np.array([0, 30 * C6, 30 * C6, 60 * C9, 60 * C9])
NEAR_SYM_Y = np.array([0, 30 * S6, -30 * S6, 60 * S9, -60 * S9])
TRI_X = np.array([0.0, 20.0, 10.0, 30.0, 20.0])
TRI_Y = np.array([0.0, 0.0, 17.32, 17.32, 34.64])


def test_two_body_reference():
    # Brief §4: a = 5, d = 2, bodies at (0,0), (20,0), N = 200, M = 8, N_int = 20, 6 significant digits.
    hc = solve_array(5, 2, [0, 20], [0, 0], [0.8, 1.5], np.array([0.0, np.pi / 4, np.pi / 2]), ENV1000,
                     Truncation(200, None, 8, 20))
    A, B, F = hc.added_mass, hc.radiation_damping, hc.excitation_force
    rt = 2e-5
    np.testing.assert_allclose(A[:, 0, 0], [2.70919e5, 1.89839e5], rtol=rt)
    np.testing.assert_allclose(A[:, 0, 1], [-8.3478e3, -1.44616e4], rtol=rt)
    np.testing.assert_allclose(B[:, 0, 0], [7.25848e4, 8.24450e4], rtol=rt)
    np.testing.assert_allclose(B[:, 0, 1], [4.57481e4, -2.14259e4], rtol=rt)
    np.testing.assert_allclose(F[:, 0, 0], [5.52379e5 - 5.97683e4j, 2.02169e5 - 1.75900e5j], rtol=rt)
    np.testing.assert_allclose(F[:, 0, 1], [1.88610e5 + 4.43890e5j, -1.11825e5 - 1.26381e5j], rtol=rt)
    np.testing.assert_allclose(F[0, 1, 0], 5.45867e5 - 7.65176e4j, rtol=rt)
    np.testing.assert_allclose(F[0, 2], [5.12157e5 - 9.56733e4j] * 2, rtol=rt)


def test_five_body_reference():
    # Brief §4: triangular patch, omega = 1, N = 400, M = 8, N_int = 20 (5 significant digits printed).
    hc = solve_array(5, 2, TRI_X, TRI_Y, [1.0], 0.0, ENV1000, Truncation(400, None, 8, 20))
    A, B, F = hc.added_mass[0], hc.radiation_damping[0], hc.excitation_force[0]
    rt = 5e-5
    assert A[0, 0] == pytest.approx(2.32411e5, rel=rt)
    assert A[0, 1] == pytest.approx(-3.89995e4, rel=rt)
    assert A[2, 2] == pytest.approx(2.24745e5, rel=rt)
    assert B[0, 0] == pytest.approx(1.02775e5, rel=rt)
    assert B[2, 2] == pytest.approx(1.31675e5, rel=rt)
    # a small off-diagonal term (12 % of B11): compare against the diagonal scale
    assert abs(B[0, 3] - -1.28181e4) < rt * B[0, 0]
    assert abs(F[0] - (4.08965e5 - 2.43861e4j)) < rt * abs(F[0])


@pytest.fixture(scope="module")
def farm():
    omega = np.linspace(0.3, 2.0, 12)
    betas = np.linspace(0.0, 2 * np.pi, 64, endpoint=False)
    return solve_array(2.85, 0.5, NEAR_SYM_X, NEAR_SYM_Y, omega, betas)


def test_reciprocity_and_positive_damping(farm):
    A, B = farm.added_mass, farm.radiation_damping
    assert np.max(np.abs(A - A.transpose(0, 2, 1))) <= 1e-8 * np.max(np.abs(A))
    assert np.max(np.abs(B - B.transpose(0, 2, 1))) <= 1e-8 * np.max(np.abs(B))
    eig = np.linalg.eigvalsh(0.5 * (B + B.transpose(0, 2, 1)))
    assert np.all(eig >= -1e-9 * np.max(np.abs(B)))


def test_array_haskind(farm):
    env = Environment()
    omega = farm.omega
    k0 = wavenumber(omega, env.depth)
    cg = group_velocity(omega, env.depth)
    F = farm.excitation_force  # (nw, nb, n)
    dbeta = 2 * np.pi / F.shape[1]
    integral = np.einsum("wbi,wbj->wij", F, F.conj()) * dbeta
    b_haskind = (k0 / (8 * np.pi * env.rho * env.g * cg))[:, None, None] * integral
    scale = np.max(np.abs(farm.radiation_damping), axis=(1, 2))[:, None, None]
    assert np.max(np.abs(b_haskind.real - farm.radiation_damping) / scale) < 1e-6
    assert np.max(np.abs(b_haskind.imag) / scale) < 1e-6


def test_scalar_beta_matches_array_beta(farm):
    one = solve_array(2.85, 0.5, NEAR_SYM_X, NEAR_SYM_Y, farm.omega, float(farm.beta[5]))
    assert one.excitation_force.shape == (farm.omega.size, 5)
    np.testing.assert_allclose(one.excitation_force, farm.excitation_force[:, 5], rtol=1e-12)
    np.testing.assert_allclose(one.added_mass, farm.added_mass, rtol=1e-12)


def test_translation_and_rotation_invariance():
    omega = np.array([0.5, 1.2, 1.9])
    beta = 0.4
    base = solve_array(3.0, 1.5, NEAR_SYM_X, NEAR_SYM_Y, omega, beta)
    X, Y = 17.0, -41.0
    moved = solve_array(3.0, 1.5, NEAR_SYM_X + X, NEAR_SYM_Y + Y, omega, beta)
    np.testing.assert_allclose(moved.added_mass, base.added_mass, rtol=1e-9, atol=1e-9 * base.added_mass.max())
    np.testing.assert_allclose(moved.radiation_damping, base.radiation_damping, rtol=1e-9,
                               atol=1e-9 * base.radiation_damping.max())
    k0 = wavenumber(omega, 50.0)
    shift = np.exp(1j * k0 * (X * np.cos(beta) + Y * np.sin(beta)))[:, None]
    np.testing.assert_allclose(moved.excitation_force, base.excitation_force * shift, rtol=1e-9)
    gamma = 0.7
    c, s = np.cos(gamma), np.sin(gamma)
    rot = solve_array(3.0, 1.5, c * NEAR_SYM_X - s * NEAR_SYM_Y, s * NEAR_SYM_X + c * NEAR_SYM_Y, omega, beta + gamma)
    np.testing.assert_allclose(rot.added_mass, base.added_mass, rtol=1e-9, atol=1e-9 * base.added_mass.max())
    np.testing.assert_allclose(rot.excitation_force, base.excitation_force, rtol=1e-9)


def test_pair_on_x_axis_at_normal_incidence():
    hc = solve_array(5.0, 2.0, [0, 25], [0, 0], [0.6, 1.3], np.pi / 2)
    np.testing.assert_allclose(hc.excitation_force[:, 0], hc.excitation_force[:, 1], rtol=1e-10)


def test_far_pair_tends_to_isolated():
    omega = np.array([0.8, 1.5])
    a33, b33, f3 = isolated_coefficients(2.0, 1.0, omega)
    k0 = wavenumber(omega, 50.0)
    errs = []
    for L in (200.0, 2000.0):
        hc = solve_array(2.0, 1.0, [0, L], [0, 0], omega, np.pi / 2)
        errs.append(np.max(np.abs(hc.added_mass[:, 0, 0] / a33 - 1)))
        # phase of body 2 at normal incidence equals the origin's
        np.testing.assert_allclose(hc.excitation_force[:, 1], hc.excitation_force[:, 0], rtol=1e-10)
        # off-diagonal damping ~ B_iso sqrt(2/(pi k0 L)) at most (point-absorber scaling)
        assert np.all(np.abs(hc.radiation_damping[:, 0, 1]) < 2 * b33 * np.sqrt(2 / (np.pi * k0 * L)))
    assert errs[1] < 2e-3 and errs[1] < errs[0]
    # head seas along the pair: the shadowing of body 1 by body 2 decays like (k0 L)^(-1/2)
    dev = []
    for L in (500.0, 2000.0):
        hc = solve_array(2.0, 1.0, [0, L], [0, 0], omega, 0.0)
        dev.append(np.max(np.abs(hc.excitation_force[:, 0] / f3 - 1)))
    assert dev[1] < 0.02 and 0.3 < dev[1] / dev[0] < 0.7


def test_single_body_array_equals_isolated():
    omega = np.linspace(0.3, 2.0, 7)
    hc = solve_array(2.85, 0.5, [12.0], [-3.0], omega, 0.3)
    tr = resolve_truncation(2.85, 0.5, omega)
    a33, b33, f3 = isolated_coefficients(2.85, 0.5, omega, truncation=tr)
    np.testing.assert_allclose(hc.added_mass[:, 0, 0], a33, rtol=1e-12)
    np.testing.assert_allclose(hc.radiation_damping[:, 0, 0], b33, rtol=1e-12)
    k0 = wavenumber(omega, 50.0)
    phase = np.exp(1j * k0 * (12.0 * np.cos(0.3) - 3.0 * np.sin(0.3)))
    np.testing.assert_allclose(hc.excitation_force[:, 0], f3 * phase, rtol=1e-12)


def test_truncation_doubling_near_symmetric_farm():
    omega = np.array([0.3, 0.9, 1.5, 2.0])
    min_gap = 30.0 - 2 * 2.85
    auto = resolve_truncation(2.85, 0.5, omega, min_gap=min_gap)
    base = solve_array(2.85, 0.5, NEAR_SYM_X, NEAR_SYM_Y, omega, 0.0, truncation=auto)
    fine = solve_array(2.85, 0.5, NEAR_SYM_X, NEAR_SYM_Y, omega, 0.0, truncation=auto.doubled(auto))
    for name in ("added_mass", "radiation_damping", "excitation_force"):
        q0, q1 = getattr(base, name), getattr(fine, name)
        # matrix (vector) max-norm change relative to the max-norm, at every frequency
        axes = tuple(range(1, q1.ndim))
        change = np.max(np.abs(q1 - q0), axis=axes) / np.max(np.abs(q1), axis=axes)
        assert np.max(change) < 1e-3, name


def test_exchange_truncation_matters_at_close_spacing():
    # propagating-only exchange is visibly wrong at 10 m gaps (brief §2.6); N_int = 10 is converged
    omega = [1.0]
    ref = solve_array(5, 2, [0, 20], [0, 0], omega, truncation=Truncation(100, None, 8, 20))
    prop = solve_array(5, 2, [0, 20], [0, 0], omega, truncation=Truncation(100, None, 8, 0))
    ten = solve_array(5, 2, [0, 20], [0, 0], omega, truncation=Truncation(100, None, 8, 10))
    e_prop = abs(prop.added_mass[0, 0, 1] / ref.added_mass[0, 0, 1] - 1)
    e_ten = abs(ten.added_mass[0, 0, 1] / ref.added_mass[0, 0, 1] - 1)
    assert e_prop > 1e-2 and e_ten < 1e-3


def test_input_validation_names_the_argument():
    with pytest.raises(ValueError, match="radius"):
        solve_array(0.0, 1.0, [0], [0], [1.0])
    with pytest.raises(ValueError, match="draft"):
        solve_array(1.0, 60.0, [0], [0], [1.0])
    with pytest.raises(ValueError, match="overlap"):
        solve_array(2.0, 1.0, [0, 4.0], [0, 0], [1.0])
    with pytest.raises(ValueError, match="same length"):
        solve_array(2.0, 1.0, [0, 10.0], [0], [1.0])
    with pytest.raises(ValueError, match="beta"):
        solve_array(2.0, 1.0, [0], [0], [1.0], beta=np.nan)
    with pytest.raises(ValueError, match="omega"):
        solve_array(2.0, 1.0, [0], [0], [-1.0])


def test_to_xarray_and_netcdf(tmp_path, farm):
    import xarray as xr

    ds = farm.to_xarray()
    assert ds.added_mass.dims == ("omega", "radiating_dof", "influenced_dof")
    assert ds.excitation_force.dims == ("omega", "wave_direction", "influenced_dof", "complex")
    assert list(ds.complex.values) == ["re", "im"]
    path = tmp_path / "farm.nc"
    export_netcdf(farm, str(path))
    back = xr.open_dataset(path)
    fe = back.excitation_force.sel(complex="re").values + 1j * back.excitation_force.sel(complex="im").values
    np.testing.assert_allclose(fe, farm.excitation_force)
    np.testing.assert_allclose(back.radiation_damping.values, farm.radiation_damping)
    back.close()


# --- free-surface elevation ---------------------------------------------------------------


def test_wave_field_incident_exact_and_masked():
    gx, gy = np.meshgrid(np.linspace(-40, 100, 29), np.linspace(-60, 60, 25))
    eta = wave_field(2.85, 0.5, NEAR_SYM_X, NEAR_SYM_Y, 1.1, 0.3, np.zeros(5), gx, gy, parts="incident")
    k0 = wavenumber(1.1, 50.0)
    exact = np.exp(1j * k0 * (gx * np.cos(0.3) + gy * np.sin(0.3)))
    inside = np.zeros(gx.shape, bool)
    for x, y in zip(NEAR_SYM_X, NEAR_SYM_Y):
        inside |= np.hypot(gx - x, gy - y) <= 2.85
    assert inside.any()
    assert np.all(np.isnan(eta[inside]))
    np.testing.assert_allclose(eta[~inside], exact[~inside], rtol=1e-13)
    total = wave_field(2.85, 0.5, NEAR_SYM_X, NEAR_SYM_Y, 1.1, 0.3, 0.1 * np.ones(5), gx, gy)
    assert np.all(np.isnan(total[inside])) and np.all(np.isfinite(total[~inside]))
    assert np.max(np.abs(total[~inside] - exact[~inside])) > 1e-2  # bodies do disturb the field


def test_radiated_far_field_carries_the_damping_power():
    env = Environment()
    omega = 1.2
    a, d = 2.85, 2.0
    _, b33, _ = isolated_coefficients(a, d, [omega])
    xi = 0.7 - 0.2j
    r = np.array([1500.0, 3000.0])
    eta = wave_field(a, d, [0.0], [0.0], omega, 0.0, [xi], r, np.zeros(2), parts="radiated")
    k0 = float(wavenumber(omega, env.depth))
    cg = float(group_velocity(omega, env.depth))
    amp = eta / special.hankel1(0, k0 * r)  # eta_R = A H_0(k0 r) in the far field
    np.testing.assert_allclose(amp[0], amp[1], rtol=1e-9)
    power_far = 2 * env.rho * env.g * cg * np.abs(amp[0]) ** 2 / k0
    power_body = 0.5 * b33[0] * abs(-1j * omega * xi) ** 2
    assert power_far == pytest.approx(power_body, rel=1e-6)


def test_diffracted_field_conserves_energy_for_a_fixed_body():
    # a fixed lossless body: the net radial energy flux of the total field through a large
    # circle, proportional to Im(conj(eta) d eta/dr) integrated over theta, vanishes
    omega, a, d, r, dr = 0.9, 4.0, 2.0, 800.0, 0.05
    th = np.linspace(0, 2 * np.pi, 2048, endpoint=False)

    def flux(part):
        e = [wave_field(a, d, [0.0], [0.0], omega, 0.0, [0.0], rr * np.cos(th), rr * np.sin(th), parts=part)
             for rr in (r - dr, r, r + dr)]
        deta = (e[2] - e[0]) / (2 * dr)
        return np.sum(np.imag(np.conj(e[1]) * deta)) * r * (th[1] - th[0])

    total = flux("diffracted")
    sc = [wave_field(a, d, [0.0], [0.0], omega, 0.0, [0.0], rr * np.cos(th), rr * np.sin(th), parts="diffracted")
          - wave_field(a, d, [0.0], [0.0], omega, 0.0, [0.0], rr * np.cos(th), rr * np.sin(th), parts="incident")
          for rr in (r - dr, r, r + dr)]
    sc_flux = np.sum(np.imag(np.conj(sc[1]) * (sc[2] - sc[0]) / (2 * dr))) * r * (th[1] - th[0])
    assert sc_flux > 0
    assert abs(total) < 1e-4 * sc_flux


def test_wave_field_inputs():
    with pytest.raises(ValueError, match="motions"):
        wave_field(2.0, 1.0, [0, 10], [0, 0], 1.0, 0.0, [0.0], [20.0], [0.0])
    with pytest.raises(ValueError, match="omega"):
        wave_field(2.0, 1.0, [0], [0], [1.0, 2.0], 0.0, [0.0], [20.0], [0.0])
