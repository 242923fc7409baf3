"""Batched evaluator and metrics: physics bounds, consistency with the site weights, CLI, JSON."""

import json
import math

import numpy as np
import pytest
import torch
from fakes import ScaledTerms, SmoothCommittee, SmoothTerms

from wecviz.cli import main
from wecviz.conventions import default_omega
from wecviz.design import FarmDesign
from wecviz.dynamics import optimal_control
from wecviz.evaluate import ClimateGrid, FarmEvaluator
from wecviz.hydro.cylinder import isolated_coefficients
from wecviz.hydro.providers import BatchCoefficients, MBEProvider, get_provider
from wecviz.metrics import Efficiencies
from wecviz.sites import load_site
from wecviz.waves import group_velocity, wavenumber

OMEGA = default_omega(24)


@pytest.fixture(scope="module")
def site():
    return load_site("NAWC24")


@pytest.fixture(scope="module")
def smooth(site):
    return FarmEvaluator(site, omega=OMEGA, provider=MBEProvider(SmoothTerms(), "smooth"))


def random_population(P=6, seed=0):
    rng = np.random.default_rng(seed)
    radius = rng.uniform(1.0, 5.0, P)
    draft = radius / rng.uniform(1.0, 6.0, P)
    x = np.column_stack([np.zeros(P)] + [rng.uniform(0, 150, P) for _ in range(4)])
    y = np.column_stack([np.zeros(P)] + [rng.uniform(-150, 150, P) for _ in range(4)])
    return radius, draft, x, y, rng.uniform(1e4, 5e5, (P, 5)), rng.uniform(-5e4, 5e4, (P, 5))


def test_batched_population_equals_single_designs(smooth):
    radius, draft, x, y, bpto, kpto = random_population()
    pop = smooth.evaluate_population(radius, draft, x, y, bpto, kpto)
    for p in range(len(radius)):
        d = FarmDesign(radius[p], draft[p], x[p], y[p], bpto[p], kpto[p])
        m = smooth.evaluate(d)
        for name in ("p_v_kw_per_m3", "farm_power_w", "farm_power_delivered_w", "q_factor", "aep_mwh",
                     "max_significant_heave_over_draft"):
            assert getattr(m, name) == pytest.approx(getattr(pop, name)[p], rel=1e-10), name
        np.testing.assert_allclose(m.device_power_w, pop.device_power_w[p], rtol=1e-10)
        np.testing.assert_allclose(m.device_q_factor, pop.device_q_factor[p], rtol=1e-10)
    smooth.chunk_size = 4  # chunked evaluation gives the same numbers
    try:
        chunked = smooth.evaluate_population(radius, draft, x, y, bpto, kpto)
    finally:
        smooth.chunk_size = 512
    np.testing.assert_allclose(chunked.p_v_kw_per_m3, pop.p_v_kw_per_m3, rtol=1e-12)
    np.testing.assert_allclose(chunked.device_q_factor, pop.device_q_factor, rtol=1e-12)
    many = smooth.evaluate_designs([FarmDesign(radius[p], draft[p], x[p], y[p], bpto[p], kpto[p]) for p in range(3)])
    assert [m.farm_power_w for m in many] == pytest.approx(list(pop.farm_power_w[:3]), rel=1e-10)


def test_power_matches_site_lifetime_weights_and_efficiencies(smooth, site):
    d = FarmDesign.from_layout("near-symmetrical", radius=3.0, draft=1.0)
    m = smooth.evaluate(d)
    W = site.lifetime_weights(OMEGA)
    # power_spectrum_w is p_unit * W: its sum is the lifetime power, and a direct sum with the site weights agrees
    np.testing.assert_allclose(m.power_spectrum_w.sum(axis=0), m.device_power_w, rtol=1e-12)
    coeffs = smooth.hydrodynamics([3.0], [1.0], [d.x], [d.y])
    from wecviz.evaluate import population_metrics
    core = population_metrics(coeffs, np.array([3.0]), np.array([1.0]), np.array([d.pto_damping]),
                              np.array([d.pto_stiffness]), smooth.climate)
    assert (core["power_unit"][0] * W[:, None]).sum() == pytest.approx(m.farm_power_w, rel=1e-12)
    eta = 0.8 * 0.95 * 0.98
    assert m.farm_power_delivered_w == pytest.approx(eta * m.farm_power_w, rel=1e-14)
    assert m.p_v_kw_per_m3 == pytest.approx(eta * m.farm_power_w / (5 * math.pi * 9 * 1.0) / 1e3, rel=1e-14)
    assert m.aep_mwh == pytest.approx(eta * m.farm_power_w * 8760 / 1e6, rel=1e-14)
    assert len(m.aep_mwh_by_year) == 30 and np.mean(m.aep_mwh_by_year) == pytest.approx(m.aep_mwh, rel=1e-12)
    assert m.aep_mwh_std == pytest.approx(np.std(m.aep_mwh_by_year)) and m.aep_mwh_std > 0
    other = FarmEvaluator(site, omega=OMEGA, provider=smooth.provider, efficiencies=Efficiencies(1.0, 1.0, 0.5))
    assert other.evaluate(d).farm_power_delivered_w == pytest.approx(0.5 * m.farm_power_w, rel=1e-14)


@pytest.mark.parametrize("limit", [None, 2.0e4])
def test_fast_population_path_equals_the_per_sea_state_path(smooth, limit):
    """detail=False reassociates the lifetime sums and skips the per-sea-state arrays: same numbers."""
    from wecviz.evaluate import population_metrics

    radius, draft, x, y, bpto, kpto = random_population(P=4, seed=3)
    coeffs = smooth.hydrodynamics(radius, draft, x, y)
    args = (coeffs, radius, draft, bpto, kpto, smooth.climate, smooth.efficiencies, smooth.env, limit)
    full, fast = population_metrics(*args, detail=True), population_metrics(*args, detail=False)
    assert "sea_state_power_w" in full and "sea_state_power_w" not in fast
    for key in ("p_v_kw_per_m3", "device_power_w", "device_power_by_year_w", "aep_mwh_by_year", "q_factor",
                "device_q_factor", "device_max_significant_heave_m", "max_significant_heave_over_draft"):
        np.testing.assert_allclose(fast[key], full[key], rtol=1e-11, err_msg=key)


def test_worst_heave_weights_keep_every_sea_state_that_can_be_the_worst(site):
    """The envelope's rows are the undominated counted sea states: the same maximum for any motion."""
    climate = ClimateGrid.from_site(site, OMEGA)
    W, kept = climate.heave_weights, climate.worst_heave_weights
    assert 0 < len(kept) < len(W)
    for row in W:  # every counted sea state is at or below a kept one everywhere
        assert np.any(np.all(row <= kept, axis=1))
    for i, row in enumerate(kept):  # no kept row is at or below another kept one
        assert not np.any(np.all(row <= np.delete(kept, i, axis=0), axis=1))
    squared = np.abs(np.random.default_rng(4).normal(size=(50, W.shape[1]))) ** 2
    np.testing.assert_allclose((squared @ kept.T).max(1), (squared @ W.T).max(1), rtol=1e-14)
    twice = ClimateGrid(climate.omega, np.concatenate([W, W]), np.full((1, 2 * len(W)), 0.5 / len(W)),
                        np.ones(2 * len(W)), np.ones(2 * len(W)), np.zeros(1), climate.yearly_weights[:1],
                        climate.lifetime_weights)
    np.testing.assert_array_equal(twice.worst_heave_weights, kept)  # of identical rows one is kept

def test_power_limit_clips_each_sea_state(smooth, site):
    d = FarmDesign.from_layout("row", radius=3.0, draft=1.0)
    free = smooth.evaluate(d)
    big = FarmEvaluator(site, omega=OMEGA, provider=smooth.provider, power_limit_w=1e12).evaluate(d)
    assert big.farm_power_w == pytest.approx(free.farm_power_w, rel=1e-14)
    tiny = FarmEvaluator(site, omega=OMEGA, provider=smooth.provider, power_limit_w=1.0).evaluate(d)
    # nearly every sea state (by probability) produces more than 1 W: the mean is the limit, less the calm ones
    assert np.all(tiny.device_power_w <= 1.0 + 1e-12) and np.all(tiny.device_power_w > 0.99)
    mid = FarmEvaluator(site, omega=OMEGA, provider=smooth.provider,
                        power_limit_w=float(free.device_power_w.mean())).evaluate(d)
    assert np.all(mid.device_power_w < free.device_power_w)
    with pytest.raises(ValueError, match="power limit"):
        FarmEvaluator(site, omega=OMEGA, provider=smooth.provider, power_limit_w=-5.0)


def test_zero_damping_zero_power_and_single_device_q_is_one(smooth):
    d = FarmDesign(3.0, 1.0, (0.0,), (0.0,), (0.0,), (0.0,))
    zero = smooth.evaluate(d)
    assert zero.farm_power_w == 0.0 and math.isnan(zero.q_factor)
    assert json.loads(json.dumps(zero.to_dict(), allow_nan=False))["q_factor"] is None
    m = smooth.evaluate(d.replace(pto_damping=(2e5,)))
    assert m.farm_power_w > 0 and m.q_factor == pytest.approx(1.0, rel=1e-14)


def test_capture_width_bound_for_a_single_heaving_cylinder():
    """MS cylinder: optimal control reaches lambda / (2 pi) J exactly; no other control exceeds it."""
    ev = FarmEvaluator(None, method="ms", omega=OMEGA)
    R, D = 5.0, 1.5
    w3 = OMEGA[[2, 9, 20]]
    A33, B33, _F3 = isolated_coefficients(R, D, w3)
    M, G = 1025 * math.pi * R**2 * D, 1025 * 9.81 * math.pi * R**2
    bopt, kopt = optimal_control(w3, M, G, A33, B33)
    bound = 0.5 * 1025 * 9.81 * group_velocity(w3, 50.0) / wavenumber(w3, 50.0)  # J lambda / (2 pi)
    rng = np.random.default_rng(1)
    P = 40
    full = ev.hydrodynamics(np.full(P, R), np.full(P, D), np.zeros((P, 1)), np.zeros((P, 1)), omega=w3)
    for j in range(3):
        sl = slice(j, j + 1)
        coeffs = BatchCoefficients(w3[sl], full.added_mass[:, sl], full.radiation_damping[:, sl],
                                   full.excitation_force[:, sl], full.isolated_added_mass[:, sl],
                                   full.isolated_damping[:, sl], full.isolated_force[:, sl],
                                   incident_elevation=full.incident_elevation[:, sl])
        bpto = np.concatenate([[bopt[j]], rng.uniform(0, 5e5, P - 1)])[:, None]
        kpto = np.concatenate([[kopt[j]], rng.uniform(-5e5, 5e5, P - 1)])[:, None]
        climate = ClimateGrid.regular_wave(float(w3[j]))
        power = ev.metrics_from_coefficients(coeffs, np.full(P, R), np.full(P, D), bpto, kpto, climate).farm_power_w
        assert power[0] == pytest.approx(bound[j], rel=1e-8)
        assert np.all(power[1:] > 0) and np.all(power[1:] <= bound[j] * (1 + 1e-10))


def test_regular_mode_heave_and_power_definitions():
    ev = FarmEvaluator(None, method="ms", omega=OMEGA)
    R, D, w = 2.0, 1.5, 0.8
    d = FarmDesign(R, D, (0.0,), (0.0,), (1e5,), (0.0,))
    A33, B33, F3 = isolated_coefficients(R, D, np.array([w]))
    M, G = 1025 * math.pi * R**2 * D, 1025 * 9.81 * math.pi * R**2
    xi = F3[0] / (-w**2 * (M + A33[0]) - 1j * w * (B33[0] + 1e5) + G)
    m = ev.evaluate_regular(d, w)
    assert m.device_power_w[0] == pytest.approx(0.5 * w**2 * 1e5 * abs(xi) ** 2, rel=1e-12)
    assert m.max_significant_heave_over_draft == pytest.approx(4 * math.sqrt(0.5 * abs(xi) ** 2) / D, rel=1e-12)
    assert m.aep_mwh is None and m.mode == "regular"


def test_far_symmetrical_layout_has_q_close_to_one(site):
    ev = FarmEvaluator(site, method="ms", omega=default_omega(16))
    m = ev.evaluate(FarmDesign.from_layout("far-symmetrical", radius=5.0, draft=1.0))
    assert abs(m.q_factor - 1.0) < 0.02
    assert np.all(np.abs(m.device_q_factor - 1.0) < 0.03)
    assert m.violations  # outside the paper's box


def test_metrics_json_round_trip(smooth):
    m = smooth.evaluate(FarmDesign.from_layout("column", radius=3.0, draft=1.0))
    data = json.loads(json.dumps(m.to_dict()))
    for name in ("p_v_kw_per_m3", "farm_power_w", "farm_power_delivered_w", "q_factor", "aep_mwh",
                 "max_significant_heave_over_draft"):
        assert data[name] == pytest.approx(getattr(m, name), rel=1e-15)
    assert data["device_power_w"] == pytest.approx(list(m.device_power_w), rel=1e-15)
    assert np.shape(data["power_spectrum_w"]) == (len(OMEGA), 5) and data["violations"] == []
    ns = len(data["sea_state_hs_m"])
    assert ns == 400 and np.shape(data["significant_heave_m"]) == (ns, 5)
    # per-sea-state power weighted by the lifetime probabilities gives the lifetime power (no limit)
    np.testing.assert_allclose(np.asarray(data["sea_state_probability"]) @ np.asarray(data["sea_state_power_w"]),
                               m.device_power_w, rtol=1e-12)
    assert max(map(max, data["significant_heave_m"])) >= m.device_max_significant_heave_m.max()
    assert FarmDesign.from_dict({k: v for k, v in data["design"].items()}) == m.design


def test_torch_path_matches_numpy_and_gives_control_gradients(smooth):
    radius, draft, x, y, bpto, kpto = random_population(P=2, seed=4)
    pop = smooth.evaluate_population(radius, draft, x, y, bpto, kpto)
    t = torch.as_tensor
    b = t(bpto).requires_grad_(True)
    out = smooth.evaluate_tensors(t(radius), t(draft), t(x), t(y), b, t(kpto))
    np.testing.assert_allclose(out["p_v_kw_per_m3"].detach().numpy(), pop.p_v_kw_per_m3, rtol=1e-12)
    out["p_v_kw_per_m3"].sum().backward()
    assert torch.all(torch.isfinite(b.grad)) and torch.all(b.grad != 0)


def test_unknown_method_and_missing_site_are_clear_errors():
    with pytest.raises(ValueError, match="method"):
        get_provider("bem")
    ev = FarmEvaluator(None, method="ms", omega=OMEGA)
    with pytest.raises(ValueError, match="site"):
        ev.evaluate(FarmDesign.from_layout("row"))
    with pytest.raises(ValueError, match="regular"):
        ClimateGrid.regular_wave(-1.0)


def test_cli_regular_json_lists_and_infeasible(tmp_path, capsys):
    one = FarmDesign(2.0, 1.5, (0.0, 40.0), (0.0, 0.0), (1e5, 1e5), (0.0, 0.0))
    path = tmp_path / "d.json"
    path.write_text(one.to_json())
    assert main(["evaluate", str(path), "--regular", "0.8", "--method", "ms-mbe", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for name in ("p_v_kw_per_m3", "farm_power_w", "farm_power_delivered_w", "device_power_w", "q_factor",
                 "device_q_factor", "aep_mwh", "max_significant_heave_over_draft", "violations"):
        assert name in data
    assert len(data["device_power_w"]) == 2 and data["violations"] == [] and data["aep_mwh"] is None
    bad = one.replace(x=(0.0, 10.0))  # closer than 2R + 10 m
    lst = tmp_path / "list.json"
    lst.write_text(json.dumps([one.to_dict(), bad.to_dict()]))
    assert main(["evaluate", str(lst), "--regular", "0.8", "--json"]) == 2
    report = json.loads(capsys.readouterr().out)
    assert report[0]["design"] == 1 and report[0]["violations"][0]["field"] == "spacing[0,1]"
    assert main(["evaluate", str(lst), "--regular", "0.8", "--json", "--allow-infeasible", "--method", "ms-mbe"]) == 0
    both = json.loads(capsys.readouterr().out)
    assert isinstance(both, list) and len(both) == 2 and both[1]["violations"] and both[0]["farm_power_w"] > 0
    assert main(["evaluate", str(path), "--site", "NAWC24", "--n-omega", "8", "--json", "--power-limit", "1e9"]) == 0
    life = json.loads(capsys.readouterr().out)
    assert life["mode"] == "lifetime" and len(life["aep_mwh_by_year"]) == 30 and life["aep_mwh"] > 0
    assert life["power_limit_w"] == 1e9 and life["climate"].startswith("NAWC24 hist")
    assert main(["evaluate", str(path), "--method", "bem", "--regular", "1"]) == 2
    assert main(["evaluate", str(path)]) == 2  # no --site and no --regular
    assert "--site" in capsys.readouterr().err


def test_committee_members_give_the_p_v_spread(site):
    d = FarmDesign.from_layout("row", radius=3.0, draft=1.0)
    m = FarmEvaluator(site, omega=OMEGA, provider=MBEProvider(SmoothCommittee(), "sm-mbe")).evaluate(d)
    members = [FarmEvaluator(site, omega=OMEGA, provider=MBEProvider(ScaledTerms(s), "x")).evaluate(d).p_v_kw_per_m3
               for s in (0.9, 1.0, 1.2)]
    assert m.p_v_std_kw_per_m3 == pytest.approx(np.std(members), rel=1e-12) and m.p_v_std_kw_per_m3 > 0
    assert m.p_v_kw_per_m3 == pytest.approx(members[1], rel=1e-12)  # the committee mean terms here = member 2
    # the optimiser's hot path: the same mean, no members assembled, no spread
    fast = FarmEvaluator(site, omega=OMEGA, provider=MBEProvider(SmoothCommittee(), "sm-mbe", spread=False)).evaluate(d)
    assert fast.p_v_std_kw_per_m3 is None and fast.p_v_kw_per_m3 == pytest.approx(m.p_v_kw_per_m3, rel=1e-12)


def test_coupled_power_balance_with_ms_coefficients():
    """Excitation work = radiated + absorbed power: 1/2 Re(F conj(u)) = 1/2 w^2 xi^H (B + B_pto) xi."""
    ev = FarmEvaluator(None, method="ms", omega=OMEGA)
    R, D = 3.0, 1.0
    x, y = np.array([[0.0, 25.0, 10.0]]), np.array([[0.0, 5.0, 30.0]])
    w = OMEGA[[3, 12]]
    coeffs = ev.hydrodynamics([R], [D], x, y, beta=0.4, omega=w)
    bpto, kpto = np.array([[1e5, 2e5, 3e4]]), np.array([[0.0, -2e4, 1e4]])
    from wecviz.dynamics import absorbed_power, body_mass, hydrostatic_stiffness, solve_motion

    xi = solve_motion(w, body_mass(R, D), hydrostatic_stiffness(R), coeffs.added_mass, coeffs.radiation_damping,
                      coeffs.excitation_force, bpto, kpto)[0]
    u = -1j * w[:, None] * xi
    work = 0.5 * np.real(np.sum(coeffs.excitation_force[0] * np.conj(u), axis=-1))
    radiated = 0.5 * w**2 * np.real(np.einsum("wi,wij,wj->w", np.conj(xi), coeffs.radiation_damping[0], xi))
    absorbed = absorbed_power(w, bpto[0], xi).sum(-1)
    np.testing.assert_allclose(work, radiated + absorbed, rtol=1e-10)
    assert np.all(radiated > 0) and np.all(absorbed > 0)


def test_tensor_path_with_numpy_providers_differentiates_the_control(site):
    """ms / ms-mbe terms are numpy: plant and layout are constants, the control still has gradients."""
    ev = FarmEvaluator(site, omega=OMEGA[::4], provider=MBEProvider(SmoothTerms(), "smooth"))
    d = FarmDesign.from_layout("row", radius=3.0, draft=1.0)
    t = torch.tensor
    R = t([3.0], dtype=torch.float64, requires_grad=True)
    b = t([d.pto_damping], dtype=torch.float64, requires_grad=True)
    out = ev.evaluate_tensors(R, R / 3.0, t([d.x], dtype=torch.float64), t([d.y], dtype=torch.float64), b,
                              t([d.pto_stiffness], dtype=torch.float64))
    out["p_v_kw_per_m3"].sum().backward()
    assert torch.all(b.grad != 0) and R.grad is not None  # R still enters through M, G and the volume
