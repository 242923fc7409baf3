"""The fast population path: the site-placed frequency grid, the smaller committee mean, the folded spline."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from wecviz.conventions import default_omega
from wecviz.evaluate import ADAPTIVE_NODES, FarmEvaluator, adaptive_omega
from wecviz.hydro.mbe import pair_geometry
from wecviz.hydro.providers import MBEProvider
from wecviz.hydro.surrogate import Committee, load_default_terms
from wecviz.learn.validation import design_arrays, random_designs
from wecviz.sites import load_site
from wecviz.waves import frequency_weights, placed_grid

BUDGET = 1e-3  # docs/validation.md: p_v within 0.1 % of the 200-point grid and the full committee


@pytest.fixture(scope="module")
def site():
    return load_site("N46229")


@pytest.fixture(scope="module")
def terms():
    return load_default_terms()


def test_placed_grid_follows_the_weights_and_integrates_them(site):
    fine = default_omega(2001)
    weights = site.lifetime_weights(fine)
    nodes = placed_grid(fine, weights, 80)
    assert nodes.shape == (80,) and nodes[0] == fine[0] and nodes[-1] == fine[-1]
    assert np.all(np.diff(nodes) > 0)
    widths = frequency_weights(nodes)
    assert widths.sum() == pytest.approx(fine[-1] - fine[0], rel=1e-12)
    # denser where W carries energy: the smallest step sits near the peak of the weight density
    density = weights / frequency_weights(fine)
    peak = fine[np.argmax(density)]
    steps = np.diff(nodes)
    assert abs(nodes[np.argmin(steps)] - peak) < 0.15
    assert steps.max() > 1.5 * steps.min()
    # the site's own weights on the placed grid integrate W like the fine grid does
    assert site.lifetime_weights(nodes).sum() == pytest.approx(weights.sum(), rel=2e-3)
    # a flat weight density (W = const x d_omega) gives the uniform grid
    np.testing.assert_allclose(placed_grid(fine, 3.0 * frequency_weights(fine), 11), default_omega(11), atol=1e-12)


@pytest.mark.parametrize("kwargs, field", [({"n": 1}, "n"), ({"floor": 0.0}, "floor"), ({"exponent": -1.0}, "exponent"),
                                           ({"weights": -1.0}, "weights")])
def test_placed_grid_rejects_bad_input(kwargs, field):
    fine = default_omega(50)
    args = {"weights": np.ones(50), "n": 10} | kwargs
    args["weights"] = np.broadcast_to(args["weights"], fine.shape)
    with pytest.raises(ValueError, match=field):
        placed_grid(fine, args.pop("weights"), **args)


def test_adaptive_evaluator_matches_the_reference_within_budget(site, terms):
    arrays = design_arrays(random_designs(8, seed=11))
    provider = MBEProvider(terms, "sm-mbe", spread=False)
    reference = FarmEvaluator(site, provider=provider).evaluate_population(*arrays).p_v_kw_per_m3
    fast = FarmEvaluator(site, omega="adaptive", provider=provider)
    assert fast.omega.size == ADAPTIVE_NODES
    np.testing.assert_array_equal(fast.omega, adaptive_omega(site))
    pv = fast.evaluate_population(*arrays).p_v_kw_per_m3
    assert np.all(np.abs(pv / reference - 1) <= BUDGET)


def test_adaptive_needs_a_site_and_names_are_checked(site):
    with pytest.raises(ValueError, match="omega"):
        FarmEvaluator(None, method="ms", omega="adaptive")
    with pytest.raises(ValueError, match="omega"):
        FarmEvaluator(site, method="ms", omega="coarse")


def test_folded_spline_equals_network_then_spline(terms):
    spline, _ = terms._interp(default_omega(40))
    committee = terms.models.committees["pair_exc"]
    x = torch.rand(50, 4) * (committee.x_hi - committee.x_lo) + committee.x_lo
    with torch.no_grad():
        for select in (None, slice(0, 3), 2):
            expected = committee(x, select).mean(0).reshape(50, 2, -1) @ spline
            W, b = committee.folded_mean(spline, select)
            h = committee.hidden(x, select)
            folded = (h.transpose(0, 1).reshape(50, -1) @ W + b).reshape(50, 2, -1)
            torch.testing.assert_close(folded, expected, rtol=1e-4, atol=1e-5 * float(expected.abs().max()))


def test_mean_members_is_a_cheaper_mean_with_the_full_spread(terms):
    R, D = np.array([3.0, 5.0]), np.array([1.0, 2.0])
    omega = default_omega(30)
    three = terms.with_mean_members(3)
    assert len(three.members()) == terms.models.members
    np.testing.assert_array_equal(terms.with_mean_members(None).single(R, D, omega)[0], terms.single(R, D, omega)[0])
    by_hand = np.mean([m.single(R, D, omega)[0] for m in terms.members()[:3]], axis=0)
    np.testing.assert_allclose(three.single(R, D, omega)[0], by_hand, rtol=1e-5)
    # folded last layers are cached per selection: one member and "the first one" must not collide
    D_pair, psi = np.array([[30.0], [40.0]]), np.array([[0.3], [1.0]])
    member_one = terms.members()[1].pair(R, D, D_pair, psi, omega).f_self
    np.testing.assert_array_equal(terms.with_mean_members(1).pair(R, D, D_pair, psi, omega).f_self,
                                  terms.members()[0].pair(R, D, D_pair, psi, omega).f_self)
    assert not np.allclose(member_one, terms.members()[0].pair(R, D, D_pair, psi, omega).f_self)
    with pytest.raises(ValueError, match="mean_members"):
        terms.with_mean_members(terms.models.members + 1)


def test_fast_path_study_reports_each_lever_against_the_reference(terms):
    from wecviz.bench.surrogate import Lever, fast_path_study

    levers = (Lever("reference"), Lever("adaptive 20", "adaptive", 20), Lever("adaptive 80", "adaptive", 80))
    study = fast_path_study(4, seed=11, levers=levers, repeat=1, terms=terms)
    assert [r["name"] for r in study] == ["reference", "adaptive 20", "adaptive 80"]
    assert [r["nodes"] for r in study] == [200, 20, 80]
    assert study[0]["p99_percent"] == 0.0 and study[0]["cpu_s"] > 0
    assert study[1]["worst_percent"] > study[2]["worst_percent"] > 0  # coarser grid, larger change


def test_the_ga_fast_path_with_the_students_stays_within_budget(site, terms):
    from wecviz.hydro.providers import get_fast_provider

    arrays = design_arrays(random_designs(8, seed=11))
    reference = FarmEvaluator(site, provider=MBEProvider(terms, "sm-mbe", spread=False)).evaluate_population(*arrays)
    provider = get_fast_provider()
    assert provider.terms.models is not terms.models  # the students, not the committee
    pv = FarmEvaluator(site, omega="adaptive", provider=provider).evaluate_population(*arrays).p_v_kw_per_m3
    assert np.all(np.abs(pv / reference.p_v_kw_per_m3 - 1) <= BUDGET)


def test_accuracy_over_seeds_pools_the_design_sets(terms):
    from wecviz.bench.surrogate import Lever, accuracy_over_seeds

    levers = (Lever("reference"), Lever("distilled + adaptive 80", "adaptive", 80, distilled=True))
    rows = accuracy_over_seeds(levers, seeds=(11, 12), n_designs=3, terms=terms)
    assert [r["designs"] for r in rows] == [6, 6]
    assert rows[0]["worst_percent"] == 0.0 and set(rows[1]["by_seed"]) == {11, 12}
    assert rows[1]["worst_percent"] == max(worst for _, worst in rows[1]["by_seed"].values()) > 0


def test_the_provider_attaches_the_incident_wave_the_evaluator_would_compute(site, terms):
    from wecviz.hydro.mbe import assemble
    from wecviz.waves import incident_elevation

    R, D, x, y, _, _ = design_arrays(random_designs(6, seed=4))
    ev = FarmEvaluator(site, omega="adaptive", provider=MBEProvider(terms, "sm-mbe", spread=False))
    coeffs = ev.hydrodynamics(R, D, x, y, 0.3)
    exact = incident_elevation(ev.omega, x, y, 0.3, ev.env.depth, ev.env.g)
    assert coeffs.incident_elevation.dtype == np.complex64  # single-precision terms: single-precision phase
    np.testing.assert_allclose(coeffs.incident_elevation, exact, rtol=0, atol=1e-6)
    _, _, F = assemble(terms, R, D, x, y, 0.3, ev.omega, ev.env, incident=exact)  # the phase in double precision
    np.testing.assert_allclose(coeffs.excitation_force, F, rtol=0, atol=2e-6 * np.abs(F).max())


def test_single_precision_metrics_match_the_double_precision_ones(site, terms):
    R, D, x, y, bpto, kpto = design_arrays(random_designs(12, seed=5))
    ev = FarmEvaluator(site, omega="adaptive", provider=MBEProvider(terms, "sm-mbe", spread=False))
    coeffs = ev.hydrodynamics(R, D, x, y)
    assert coeffs.added_mass.dtype == np.float32 and coeffs.excitation_force.dtype == np.complex64
    single = ev.metrics_from_coefficients(coeffs, R, D, bpto, kpto)
    double = ev.metrics_from_coefficients(coeffs.as_double(), R, D, bpto, kpto)
    for name in ("p_v_kw_per_m3", "q_factor", "max_significant_heave_over_draft",
                 "max_significant_relative_heave_over_draft", "device_power_w"):
        np.testing.assert_allclose(getattr(single, name), getattr(double, name), rtol=2e-5, err_msg=name)


def test_stacked_hidden_layers_equal_each_committee_alone(terms):
    committees = [terms.models.committees[f] for f in ("single_a", "single_b", "single_f")]
    x = torch.rand(30, 2) * (committees[0].x_hi - committees[0].x_lo) + committees[0].x_lo
    with torch.no_grad():
        for select in (None, slice(0, 3), 1):
            stack = Committee.stacked_hidden(committees, select)
            parts = stack.hidden(x).split([c.hidden(x, select).shape[0] for c in committees])
            for c, part in zip(committees, parts):
                torch.testing.assert_close(part, c.hidden(x, select), rtol=1e-6, atol=1e-6)
    other = Committee(committees[0].weights, committees[0].biases, committees[0].x_lo - 1.0, committees[0].x_hi,
                      committees[0].y_mean, committees[0].y_scale)
    assert Committee.stacked_hidden([committees[0], other]) is None  # another input box: no shared pass


def test_shared_hidden_pass_gives_the_per_family_terms(terms):
    R, D, x, y, _, _ = design_arrays(random_designs(6, seed=9))
    _, _, L, psi = pair_geometry(x, y, 0.0)
    omega = default_omega(30)
    shared = terms.with_mean_members(None)
    alone = terms.with_mean_members(None)
    # no stacks: every family's hidden layers alone
    alone._stacks = {(("single_a", "single_b", "single_f"), ("first", None)): (None, [5, 5, 5]),
                     (("pair_self", "pair_cross"), ("first", None)): (None, [5, 5])}
    for got, want in zip(shared.single(R, D, omega), alone.single(R, D, omega)):
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6 * np.abs(want).max())
    got, want = shared.pair(R, D, L, psi, omega), alone.pair(R, D, L, psi, omega)
    for name in ("a_self", "a_cross", "b_self", "b_cross", "f_self"):
        np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=1e-5,
                                   atol=1e-6 * np.abs(getattr(want, name)).max())
