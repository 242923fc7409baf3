"""MS heave of a given design with one right-hand side per direction (solve_array_motion) against
dense coefficients + dynamics, and its use by FarmEvaluator(method="ms")."""

import numpy as np
import pytest
from scipy.special import hankel1
from test_hydro_scaling import OMEGA, random_farm

from wecviz import evaluate
from wecviz.conventions import Environment
from wecviz.design import FarmDesign
from wecviz.dynamics import body_mass, heave_impedance, hydrostatic_stiffness, isolated_motion, solve_motion
from wecviz.evaluate import FarmEvaluator
from wecviz.hydro.interaction import _solve, _validate_layout, solve_array, solve_array_motion
from wecviz.hydro.providers import MSProvider
from wecviz.sites import load_site


def mechanical(omega, radius, draft, bpto, kpto):
    """Z_mech (nw, n) = -omega^2 M - i omega B_pto + G + K_pto: no hydrodynamic terms."""
    return heave_impedance(np.asarray(omega)[:, None], body_mass(radius, draft), hydrostatic_stiffness(radius), 0.0,
                           0.0, np.asarray(bpto)[None], np.asarray(kpto)[None])


def dense_motion(radius, draft, x, y, omega, beta, bpto, kpto):
    """The reference: dense coefficients (LU per frequency) and the coupled equation of motion."""
    hc = solve_array(radius, draft, x, y, omega, beta, solver="direct")
    exc = hc.excitation_force if np.ndim(beta) == 0 else np.moveaxis(hc.excitation_force, 1, 0)  # (nb, nw, n)
    return solve_motion(omega, body_mass(radius, draft), hydrostatic_stiffness(radius), hc.added_mass,
                        hc.radiation_damping, exc, bpto, kpto)


@pytest.mark.parametrize("n, seed, uniform", [(5, 1, False), (10, 2, True), (20, 3, False)])
def test_motion_equals_dense_coefficients_and_dynamics(n, seed, uniform):
    rng = np.random.default_rng(seed)
    radius, draft = rng.uniform(1.5, 4.0), rng.uniform(0.5, 3.0)
    x, y = random_farm(n, radius, rng)
    beta = rng.uniform(-np.pi, np.pi)
    bpto = np.full(n, rng.uniform(1e3, 1e5)) if uniform else rng.uniform(1e3, 1e5, n)
    kpto = np.full(n, rng.uniform(-1e4, 5e4)) if uniform else rng.uniform(-1e4, 5e4, n)
    fast = solve_array_motion(radius, draft, x, y, OMEGA, beta, mechanical(OMEGA, radius, draft, bpto, kpto))
    ref = dense_motion(radius, draft, x, y, OMEGA, beta, bpto, kpto)
    assert fast.shape == ref.shape == (OMEGA.size, n)
    scale = np.max(np.abs(ref), axis=1, keepdims=True)
    assert np.max(np.abs(fast - ref) / scale) < 1e-3
    p_fast, p_ref = (0.5 * OMEGA[:, None] ** 2 * bpto * np.abs(xi) ** 2 for xi in (fast, ref))
    np.testing.assert_allclose(p_fast.sum(axis=1), p_ref.sum(axis=1), rtol=1e-3)  # farm power per frequency


def test_several_directions_at_once():
    rng = np.random.default_rng(4)
    x, y = random_farm(6, 2.5, rng)
    betas = np.array([0.0, 1.2, -2.5])
    bpto, kpto = rng.uniform(1e4, 5e4, 6), np.zeros(6)
    z = mechanical(OMEGA, 2.5, 1.0, bpto, kpto)
    both = solve_array_motion(2.5, 1.0, x, y, OMEGA, betas, z)
    assert both.shape == (OMEGA.size, betas.size, 6)
    ref = dense_motion(2.5, 1.0, x, y, OMEGA, betas, bpto, kpto)  # (nb, nw, n)
    for b, beta in enumerate(betas):
        single = solve_array_motion(2.5, 1.0, x, y, OMEGA, float(beta), z)
        assert np.max(np.abs(both[:, b] - single)) < 1e-4 * np.max(np.abs(single))
        assert np.max(np.abs(both[:, b] - ref[b])) < 1e-4 * np.max(np.abs(ref[b]))


def test_one_body_is_the_isolated_motion():
    radius, draft, bpto, kpto = 2.0, 1.5, np.array([3e4]), np.array([-2e3])
    xi = solve_array_motion(radius, draft, [7.0], [-3.0], OMEGA, 0.6, mechanical(OMEGA, radius, draft, bpto, kpto))
    one = solve_array(radius, draft, [7.0], [-3.0], OMEGA, 0.6)
    iso = isolated_motion(OMEGA, body_mass(radius, draft), hydrostatic_stiffness(radius), one.added_mass[:, 0, 0],
                          one.radiation_damping[:, 0, 0], one.excitation_force[:, 0], bpto, kpto)
    np.testing.assert_allclose(xi, iso, rtol=1e-12)


def power_from_the_incident_wave(radius, draft, x, y, omega, beta, xi):
    """(nw,) W/m^2 taken from a unit incident wave by the farm heaving with xi, from the far field.

    Outgoing propagating coefficients a_S = a_S,diffraction + sum_q u_q a_S,radiation(q) (dense fields,
    basis H_|m|(k r)/H_|m|(k a) e^{i m theta} Z_0, int Z_0^2 dz = h) give the Kochin function
    H(theta) = sum_p,m a_pm (-i)^|m| / H_|m|(k a) e^{i m theta} e^{-i k (x_p cos theta + y_p sin theta)};
    the energy flux through a large circle (Wronskian of J_m, Y_m) is
    P = -2 omega rho h [(1/2 pi) int |H|^2 dtheta + Re(conj(alpha) H(beta))], alpha the plane wave's coefficient.
    """
    env = Environment()
    xa, ya, dist = _validate_layout(radius, x, y)
    sol = _solve(radius, draft, xa, ya, dist, omega, np.array([beta]), env, None, keep_fields=True)
    m = np.arange(-sol.ops.truncation.n_angular, sol.ops.truncation.n_angular + 1)
    u = -1j * omega[:, None] * xi
    a = sol.a_scat_diff[:, 0, :, :, 0] + np.einsum("wq,wqpm->wpm", u, sol.a_scat_rad[:, :, :, :, 0])  # (nw, n, m)
    theta = np.append(np.linspace(0.0, 2 * np.pi, 1024, endpoint=False), beta)
    power = []
    for w, k in enumerate(sol.ops.k0):
        c = a[w] * (-1j) ** np.abs(m) / hankel1(np.abs(m), k * radius)
        kochin = np.einsum("pm,mt,pt->t", c, np.exp(1j * np.outer(m, theta)),
                           np.exp(-1j * k * (np.outer(xa, np.cos(theta)) + np.outer(ya, np.sin(theta)))))
        flux = np.mean(np.abs(kochin[:-1]) ** 2) + np.real(np.conj(sol.ops.wave_coefficient[w]) * kochin[-1])
        power.append(-2.0 * omega[w] * env.rho * env.depth * flux)
    return np.array(power)


@pytest.mark.parametrize("n, seed", [(3, 9), (8, 10)])
def test_absorbed_power_is_the_power_taken_from_the_incident_wave(n, seed):
    rng = np.random.default_rng(seed)
    radius, draft, beta = 2.5, 1.2, rng.uniform(-np.pi, np.pi)
    x, y = random_farm(n, radius, rng)
    bpto, kpto = rng.uniform(1e4, 8e4, n), rng.uniform(0.0, 2e4, n)
    xi = solve_array_motion(radius, draft, x, y, OMEGA, beta, mechanical(OMEGA, radius, draft, bpto, kpto))
    absorbed = (0.5 * OMEGA[:, None] ** 2 * bpto * np.abs(xi) ** 2).sum(axis=1)
    np.testing.assert_allclose(power_from_the_incident_wave(radius, draft, x, y, OMEGA, beta, xi), absorbed, rtol=1e-4)
    lossless = solve_array_motion(radius, draft, x, y, OMEGA, beta, mechanical(OMEGA, radius, draft, 0 * bpto, kpto))
    taken = power_from_the_incident_wave(radius, draft, x, y, OMEGA, beta, lossless)
    assert np.max(np.abs(taken)) < 1e-6 * np.max(absorbed)  # without PTO damping the farm takes nothing


def test_held_bodies_do_not_move_and_free_ones_do():
    rng = np.random.default_rng(5)
    x, y = random_farm(8, 3.0, rng)
    held = solve_array_motion(3.0, 1.0, x, y, OMEGA, 0.3, mechanical(OMEGA, 3.0, 1.0, np.zeros(8), np.full(8, 1e15)))
    free = solve_array_motion(3.0, 1.0, x, y, OMEGA, 0.3, mechanical(OMEGA, 3.0, 1.0, np.zeros(8), np.zeros(8)))
    assert np.max(np.abs(held)) < 1e-8 * np.max(np.abs(free))
    assert np.min(np.abs(free)) > 1e-2  # floating bodies in a unit wave heave


def test_progress_reaches_the_total_and_raising_cancels():
    rng = np.random.default_rng(6)
    x, y = random_farm(4, 2.0, rng)
    z = mechanical(OMEGA, 2.0, 1.0, np.full(4, 2e4), np.zeros(4))
    calls = []
    solve_array_motion(2.0, 1.0, x, y, OMEGA, 0.0, z, progress=lambda done, total: calls.append((done, total)))
    assert calls[-1] == (OMEGA.size, OMEGA.size) and [c[0] for c in calls] == sorted(c[0] for c in calls)

    def stop(done, total):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        solve_array_motion(2.0, 1.0, x, y, OMEGA, 0.0, z, progress=stop)


@pytest.mark.parametrize("z, message", [
    (np.full((OMEGA.size, 3), np.nan + 0j), "finite"),
    (np.ones((OMEGA.size, 2), complex), r"shape \(nw, n\) = \(3, 3\)"),
    (np.full((OMEGA.size, 3), 1e5 + 1e4j), "B_pto >= 0"),
])
def test_bad_impedance_is_a_clear_error(z, message):
    with pytest.raises(ValueError, match=f"mechanical_impedance.*{message}"):
        solve_array_motion(2.0, 1.0, [0.0, 20.0, 40.0], [0.0, 0.0, 5.0], OMEGA, 0.0, z)


def test_ms_evaluator_takes_the_motion_path_for_large_farms(monkeypatch):
    n = evaluate.MOTION_MIN_BODIES
    rng = np.random.default_rng(8)
    x, y = random_farm(n, 2.5, rng)
    design = FarmDesign(2.5, 1.0, x, y, rng.uniform(1e4, 5e4, n), rng.uniform(0.0, 2e4, n), beta=0.4)
    omega = np.linspace(0.3, 2.0, 6)
    site = load_site("NAWC24")
    provider = MSProvider()
    fast = FarmEvaluator(site, omega=omega, provider=provider).evaluate(design)
    assert provider.solves == 0  # no coefficients: the motion path
    monkeypatch.setattr(evaluate, "MOTION_MIN_BODIES", n + 1)
    ref = FarmEvaluator(site, omega=omega, provider=provider).evaluate(design)
    assert provider.solves == 1
    for name in ("farm_power_w", "p_v_kw_per_m3", "q_factor", "aep_mwh", "max_significant_heave_over_draft",
                 "max_significant_relative_heave_over_draft"):
        assert getattr(fast, name) == pytest.approx(getattr(ref, name), rel=1e-4), name
    np.testing.assert_allclose(fast.device_power_w, ref.device_power_w, rtol=1e-4)
    np.testing.assert_allclose(fast.isolated_device_power_w, ref.isolated_device_power_w, rtol=1e-12)
    assert fast.to_dict().keys() == ref.to_dict().keys()
