"""Toolbox bookkeeping: each switch alone moves the objective as its derivation says; physics unchanged."""

import io
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from wecviz.bookkeeping import (
    PHYSICAL,
    TOOLBOX,
    Bookkeeping,
    BookkeptClimate,
    bookkept_objective,
    get_bookkeeping,
)
from wecviz.cli import main
from wecviz.conventions import Environment, default_omega
from wecviz.design import FarmDesign
from wecviz.dynamics import absorbed_power, body_mass, hydrostatic_stiffness, solve_motion
from wecviz.evaluate import ClimateGrid, FarmEvaluator
from wecviz.metrics import Efficiencies
from wecviz.sites import gauss_kde_probabilities, load_csv_site
from wecviz.waves import frequency_weights

OMEGA = default_omega(30)
ETA = Efficiencies().total


def _csv(n_years: int = 2, seed: int = 3, hs_floor: float = 0.2) -> str:
    rng = np.random.default_rng(seed)
    n = n_years * 8760
    hs = np.maximum(rng.lognormal(0.3, 0.5, n), hs_floor)
    tp = np.clip(4.0 + 2.2 * np.sqrt(hs) + rng.normal(0.0, 1.5, n), 2.5, 20.0)
    return "Hs,Tp\n" + "\n".join(f"{h:.3f},{t:.2f}" for h, t in zip(hs, tp))


@pytest.fixture(scope="module")
def site():
    return load_csv_site(io.StringIO(_csv()), name="synthetic")


@pytest.fixture(scope="module")
def farm():
    """Two close devices (strong interactions), the evaluator and their MS coefficients."""
    design = FarmDesign(2.0, 1.0, (0.0, 12.0), (0.0, 5.0), (1e5, 2e5), (-5e3, 1e4))
    return design


@pytest.fixture(scope="module")
def evaluator(site):
    return FarmEvaluator(site, method="ms", omega=OMEGA)


@pytest.fixture(scope="module")
def coeffs(evaluator, farm):
    return evaluator.hydrodynamics([farm.radius], [farm.draft], [farm.x], [farm.y])


def _objective(site, coeffs, design, bookkeeping):
    climate = BookkeptClimate.from_site(site, OMEGA, bookkeeping)
    return bookkept_objective(coeffs, [design.radius], [design.draft], [design.pto_damping],
                              [design.pto_stiffness], climate, bookkeeping)


def _power(site, coeffs, design, bookkeeping):
    return float(_objective(site, coeffs, design, bookkeeping)["objective_toolbox_mw"][0])


def test_physical_bookkeeping_is_the_evaluators_lifetime_mean(site, evaluator, coeffs, farm):
    metrics = evaluator.evaluate(farm)
    booked = _objective(site, coeffs, farm, PHYSICAL)
    assert booked["objective_toolbox_mw"][0] * 1e6 == pytest.approx(metrics.farm_power_delivered_w, rel=1e-12)
    assert booked["p_v_kw_per_m3"][0] == pytest.approx(metrics.p_v_kw_per_m3, rel=1e-12)
    assert "objective_toolbox_mw" not in metrics.to_dict()
    explicit = FarmEvaluator(site, method="ms", omega=OMEGA, bookkeeping="physical").evaluate(farm)
    assert json.dumps(explicit.to_dict()) == json.dumps(metrics.to_dict())


def test_sum_over_years_multiplies_by_the_number_of_years(site, coeffs, farm):
    mean = _power(site, coeffs, farm, PHYSICAL)
    total = _power(site, coeffs, farm, TOOLBOX.only("sum_over_years"))
    assert site.years == 2
    assert total == pytest.approx(site.years * mean, rel=1e-12)


def test_double_draft_volume_halves_p_v_only(site, coeffs, farm):
    base = _objective(site, coeffs, farm, PHYSICAL)
    doubled = _objective(site, coeffs, farm, replace(PHYSICAL, volume_double_draft=True))
    assert doubled["p_v_kw_per_m3"][0] == pytest.approx(0.5 * base["p_v_kw_per_m3"][0], rel=1e-12)
    assert doubled["objective_toolbox_mw"][0] == base["objective_toolbox_mw"][0]


def test_spectrum_2pi_multiplies_by_four_pi_squared(site, coeffs, farm):
    ratio = _power(site, coeffs, farm, TOOLBOX.only("spectrum_2pi")) / _power(site, coeffs, farm, PHYSICAL)
    assert ratio == pytest.approx((2 * math.pi) ** 2, rel=1e-12)


def test_double_draft_mass_matches_a_direct_single_device_solve(site, evaluator):
    design = FarmDesign(2.5, 1.5, (0.0,), (0.0,), (2e5,), (-1e4,))
    coeffs = evaluator.hydrodynamics([design.radius], [design.draft], [design.x], [design.y])
    env = Environment()
    mass = env.rho * math.pi * design.radius**2 * 2 * design.draft
    stiffness = env.rho * env.g * math.pi * design.radius**2
    a, b = coeffs.added_mass[0, :, 0, 0], coeffs.radiation_damping[0, :, 0, 0]
    xi = coeffs.excitation_force[0, :, 0] / (-OMEGA**2 * (mass + a) - 1j * OMEGA * (b + 2e5) + stiffness - 1e4)
    unit_power = 0.5 * OMEGA**2 * 2e5 * np.abs(xi) ** 2
    climate = ClimateGrid.from_site(site, OMEGA)
    direct = ETA * float(climate.lifetime_weights @ unit_power)
    booked = _power(site, coeffs, design, TOOLBOX.only("mass_double_draft")) * 1e6
    assert booked == pytest.approx(direct, rel=1e-10)
    assert booked != pytest.approx(_power(site, coeffs, design, PHYSICAL) * 1e6, rel=1e-3)


def _farm_unit_power(coeffs, farm):
    """(nw,) W per m^2: the farm's absorbed power in unit-amplitude waves (coupled, physical mass)."""
    xi = solve_motion(OMEGA, body_mass(farm.radius, farm.draft), hydrostatic_stiffness(farm.radius),
                      coeffs.added_mass[0], coeffs.radiation_damping[0], coeffs.excitation_force[0],
                      np.array(farm.pto_damping), np.array(farm.pto_stiffness))
    return absorbed_power(OMEGA, np.array(farm.pto_damping), xi).sum(-1)


def test_spectrum_squared_weights_the_power_by_the_spectrum_again(site, coeffs, farm):
    spectra = site.sea_state_spectra(OMEGA)  # the same 20 x 20 nodes as the physical bookkeeping
    widths = frequency_weights(OMEGA)
    probability = site.sea_states.probability.mean(axis=0)
    explicit = ETA * float(probability @ (2 * spectra**2 * widths**2) @ _farm_unit_power(coeffs, farm))
    assert _power(site, coeffs, farm, TOOLBOX.only("spectrum_squared")) * 1e6 == pytest.approx(explicit, rel=1e-10)


def test_uniform_dw_doubles_only_the_end_widths(site):
    physical = BookkeptClimate.from_site(site, OMEGA, PHYSICAL)
    uniform = BookkeptClimate.from_site(site, OMEGA, TOOLBOX.only("uniform_dw"))
    factor = np.ones(OMEGA.size)
    factor[[0, -1]] = 2.0
    np.testing.assert_allclose(uniform.weights, physical.weights * factor, rtol=1e-12, atol=0.0)
    assert np.any(uniform.weights[:, 0] > physical.weights[:, 0])
    with pytest.raises(ValueError, match="uniform"):
        BookkeptClimate.from_site(site, np.array([0.3, 0.5, 1.0]), TOOLBOX.only("uniform_dw"))


def test_probability_twice_is_the_trapezoid_of_the_raw_products(site, coeffs, farm):
    raw = gauss_kde_probabilities(site.hs_hourly, site.tp_hourly, site.year_offsets, 20, normalise=False)
    normalised = site.sea_states.probability
    sums = raw.probability.sum(axis=1, keepdims=True)
    np.testing.assert_allclose(raw.probability / sums, normalised, rtol=1e-12)
    np.testing.assert_allclose(sums, 1.0, atol=0.05)  # Gauss quadrature of the KDE over the padded range
    # per-sea-state delivered farm power (physical weights), then the explicit double integral
    grid = (ETA * site.sea_state_weights(OMEGA) @ _farm_unit_power(coeffs, farm)).reshape(20, 20)
    expected = np.mean([np.trapezoid(np.trapezoid(raw.probability[y].reshape(20, 20) * grid, raw.hs_axis, axis=0),
                                     raw.tp_axis) for y in range(site.years)])
    assert _power(site, coeffs, farm, TOOLBOX.only("probability_twice")) * 1e6 == pytest.approx(expected, rel=1e-10)


def test_twice_integrated_probabilities_scale_with_one_over_the_node_count(site, coeffs, farm):
    """Integrating the Gauss-weighted products again multiplies P by one node cell.

    Gauss weights are about the node spacing, so P scales as 1/n_hs to leading order: 20 -> 25 Hs
    nodes gives x20/25; the trapezoid's end gaps and the uneven Gauss weights add O(1/n) (0.80-0.82
    measured here and at the four sites), while the normalised mean does not move.
    """
    twice = TOOLBOX.only("probability_twice")
    ratio = _power(site, coeffs, farm, replace(twice, n_gq=(25, 20))) / _power(site, coeffs, farm, twice)
    assert ratio == pytest.approx(20 / 25, rel=0.05)
    physical = _power(site, coeffs, farm, replace(PHYSICAL, n_gq=(25, 20))) / _power(site, coeffs, farm, PHYSICAL)
    # a probability-weighted mean moves only by the quadrature error (1.5 % on this sparse 2-year
    # climate, <= 0.6 % at the four sites), an order of magnitude less than the twice-integrated P
    assert abs(physical - 1.0) < 0.02 < abs(ratio - 1.0)


def test_row_sums_change_nothing_for_one_device_and_decouple_many(site, evaluator, coeffs, farm):
    single = FarmDesign(2.0, 1.0, (0.0,), (0.0,), (1e5,), (0.0,))
    c1 = evaluator.hydrodynamics([single.radius], [single.draft], [single.x], [single.y])
    rows = TOOLBOX.only("row_sum_interactions")
    assert _power(site, c1, single, rows) == pytest.approx(_power(site, c1, single, PHYSICAL), rel=1e-12)
    M, G = 1025 * math.pi * 4.0 * 1.0, 1025 * 9.81 * math.pi * 4.0
    A, B, F = (coeffs.added_mass[0].sum(-1), coeffs.radiation_damping[0].sum(-1), coeffs.excitation_force[0])
    bpto, kpto = np.array(farm.pto_damping), np.array(farm.pto_stiffness)
    w = OMEGA[:, None]
    xi = F / (-(w**2) * (M + A) - 1j * w * (B + bpto) + G + kpto)
    power = (0.5 * w**2 * bpto * np.abs(xi) ** 2).sum(-1)
    direct = ETA * float(ClimateGrid.from_site(site, OMEGA).lifetime_weights @ power)
    booked = _power(site, coeffs, farm, rows) * 1e6
    assert booked == pytest.approx(direct, rel=1e-10)
    assert booked != pytest.approx(_power(site, coeffs, farm, PHYSICAL) * 1e6, rel=1e-3)


def test_unclipped_padding_extends_the_range_below_zero():
    site = load_csv_site(io.StringIO(_csv(n_years=1, hs_floor=0.2)), name="low")
    clipped = gauss_kde_probabilities(site.hs_hourly, site.tp_hourly, site.year_offsets, 10)
    free = gauss_kde_probabilities(site.hs_hourly, site.tp_hourly, site.year_offsets, 10, clip_at_zero=False)
    assert clipped.hs_edges[0] == 0.0
    assert free.hs_edges[0] == pytest.approx(site.hs_hourly.min() - 0.5)
    climate = BookkeptClimate.from_site(site, OMEGA, TOOLBOX.only("unclipped_padding"))
    assert np.all(np.isfinite(climate.weights)) and climate.hs_axis[0] < 0


def test_toolbox_bookkeeping_and_bad_input(site, farm):
    assert all(getattr(TOOLBOX, name) for name in Bookkeeping.switch_names()) and TOOLBOX.n_gq == (25, 20)
    assert get_bookkeeping("toolbox") is TOOLBOX and get_bookkeeping(PHYSICAL) is PHYSICAL
    with pytest.raises(ValueError, match="bookkeeping: must be one of physical, toolbox"):
        get_bookkeeping("matlab")
    with pytest.raises(ValueError, match="n_gq"):
        Bookkeeping(n_gq=(25, 1))
    with pytest.raises(ValueError, match="unknown 'spectrum'"):
        TOOLBOX.only("spectrum")
    with pytest.raises(ValueError, match="SiteClimate"):
        FarmEvaluator(ClimateGrid.from_site(site, OMEGA), method="ms", omega=OMEGA, bookkeeping="toolbox")


def test_cli_reports_objective_toolbox_mw(tmp_path, capsys, site, farm):
    csv_path = tmp_path / "site.csv"
    csv_path.write_text(_csv())
    design_path = tmp_path / "design.json"
    design_path.write_text(farm.to_json())
    rc = main(["evaluate", str(design_path), "--site", str(csv_path), "--method", "ms", "--n-omega", "30",
               "--bookkeeping", "toolbox", "--allow-infeasible", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    api = FarmEvaluator(load_csv_site(csv_path), method="ms", omega=OMEGA, bookkeeping="toolbox").evaluate(farm)
    assert out["objective_toolbox_mw"] == pytest.approx(api.objective_toolbox_mw, rel=1e-12)
    assert out["farm_power_delivered_w"] == pytest.approx(api.farm_power_delivered_w, rel=1e-12)


def test_paper_table2_nawc24_within_ten_percent():
    """The seed's Study I NAWC24 plant (R = 3 m, D = 0.5 m, B = 5e5, K = -5e3) books P = 160.73 MW.

    One device by MS; the seed's farm has q = 0.99-1.02, so the farm's P is 5 devices' P
    (our far 5-WEC layout gives q = 1.004 and 162.45 MW, docs/optimization.md).
    """
    from wecviz.sites import load_site

    site = load_site("NAWC24")
    design = FarmDesign(3.0, 0.5, (0.0,), (0.0,), (5e5,), (-5e3,))
    single = FarmEvaluator(site, method="ms", bookkeeping="toolbox").evaluate(design)
    assert 5 * single.objective_toolbox_mw == pytest.approx(160.73, rel=0.10)
    assert 5 * single.farm_power_delivered_w * 30 / 1e6 < 0.05 * 160.73  # the physics books far less
