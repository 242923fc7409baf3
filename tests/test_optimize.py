"""Optimisation problems and the GA runner, on an analytical evaluator (fast, hydrodynamics-free)."""

from __future__ import annotations

import itertools
import threading

import numpy as np
import pytest
from fakes import FakeEvaluator

from wecviz.design import PAPER_BOUNDS, FarmDesign
from wecviz.optimize.baselines import (
    grid_rank_check,
    layout_percentile,
    plot_layout,
    plot_percentile,
    plot_sensitivity,
    random_feasible_layouts,
    sensitivity_map,
)
from wecviz.optimize.problems import PENALTY, FarmProblem, StudySpec, study_spec
from wecviz.optimize.refine import refine
from wecviz.optimize.runner import GARunner, GenerationEvent


@pytest.mark.parametrize(
    ("study", "control", "n_var"),
    [
        ("P", "farm", 2),
        ("C", "farm", 2),
        ("C", "device", 10),
        ("L", "farm", 8),
        ("LP", "farm", 10),
        ("PC", "farm", 4),
        ("PC", "device", 12),
        ("PCL", "farm", 12),
        ("PCL", "device", 20),
        ("I", None, 10),
        ("II", None, 12),
        ("III", None, 20),
    ],
)
def test_variables_round_trip(study, control, n_var):
    problem = FarmProblem(FakeEvaluator(), study_spec(study, control))
    assert problem.n_var == n_var == len(problem.variable_names)
    rng = np.random.default_rng(0)
    X = problem.xl + rng.random((7, n_var)) * (problem.xu - problem.xl)
    for row in X:
        design = problem.to_design(row)
        np.testing.assert_allclose(problem.encode(design), row, rtol=1e-12)
        assert design.x[0] == 0.0 and design.y[0] == 0.0
    pop = problem.decode(X)
    if study_spec(study, control).plant:
        np.testing.assert_allclose(pop.draft, X[:, 0] / X[:, 1])


def test_study_one_uses_the_papers_fixed_control_and_bounds():
    problem = FarmProblem(FakeEvaluator(), "I")
    design = problem.to_design((problem.xl + problem.xu) / 2)
    assert design.pto_damping == (5e5,) * 5 and design.pto_stiffness == (-5e3,) * 5
    half = 0.5 * np.sqrt(20000 * 5)
    assert problem.variable_names[:2] == ("radius", "aspect_ratio")
    np.testing.assert_allclose(problem.xl, [0.5, 0.2] + [0.0] * 4 + [-half] * 4)
    np.testing.assert_allclose(problem.xu, [10.0, 10.0] + [half] * 4 + [half] * 4)
    with pytest.raises(ValueError, match="control"):
        study_spec("II", "device")
    with pytest.raises(ValueError, match="study"):
        study_spec("XYZ")


def test_constraints_match_a_direct_computation_of_the_design_violations():
    problem = FarmProblem(FakeEvaluator(), "III")
    rng = np.random.default_rng(1)
    X = problem.xl + rng.random((300, problem.n_var)) * (problem.xu - problem.xl)
    G = problem.geometric_constraints(X)
    assert G.shape == (300, 12)
    n_feasible = 0
    for row, g in zip(X, G):
        design = problem.to_design(row)
        # direct computation
        pos = design.positions()
        expected = [0.5 - design.draft, design.draft - 20.0]
        for p in range(5):
            for q in range(p + 1, 5):
                expected.append(2 * design.radius + 10.0 - float(np.linalg.norm(pos[p] - pos[q])))
        np.testing.assert_allclose(g, expected, rtol=1e-12, atol=1e-9)
        # the same verdict as FarmDesign.violations (the dashboard's and CLI's check)
        violated = {v.field if v.field.startswith("spacing") else v.field.split("[")[0] for v in design.violations()}
        from_g = set()
        if g[0] > 0 or g[1] > 0:
            from_g.add("draft")
        for j, name in enumerate(problem.constraint_names[2:]):
            if g[2 + j] > 0:
                from_g.add(name)
        assert violated == from_g
        n_feasible += design.is_feasible()
    assert 0 < n_feasible < 300  # the sample has both kinds


def test_population_evaluation_skips_infeasible_and_matches_the_evaluator():
    evaluator = FakeEvaluator()
    problem = FarmProblem(evaluator, "III", heave_limit=0.4, device_power_limit_w=2.0e4)
    rng = np.random.default_rng(2)
    X = problem.xl + rng.random((200, problem.n_var)) * (problem.xu - problem.xl)
    out = problem.evaluate(X, return_as_dictionary=True)
    geo_ok = np.all(problem.geometric_constraints(X) <= 0, axis=1)
    assert 0 < geo_ok.sum() < 200
    assert evaluator.n_designs == geo_ok.sum()  # overlapping/out-of-draft designs never reach the physics
    assert np.all(out["F"][~geo_ok, 0] == PENALTY)
    assert np.all(np.isnan(out["p_v"][~geo_ok]))
    for i in np.flatnonzero(geo_ok)[:20]:
        m = evaluator.evaluate(problem.to_design(X[i]))
        assert out["F"][i, 0] == pytest.approx(-m.p_v_kw_per_m3, rel=1e-12)
        assert out["p_v"][i] == pytest.approx(m.p_v_kw_per_m3, rel=1e-12)
        assert out["G"][i, 12] == pytest.approx(m.max_significant_heave_over_draft - 0.4, rel=1e-12)
        np.testing.assert_allclose(out["G"][i, 13:], m.device_power_delivered_w / 2.0e4 - 1.0, rtol=1e-12)
    assert problem.constraint_names[12:] == ("heave_over_draft", *(f"device_power[{i}]" for i in range(5)))


def test_objective_choice():
    rng = np.random.default_rng(3)
    base = FarmProblem(FakeEvaluator(), "II")
    X = base.xl + rng.random((50, base.n_var)) * (base.xu - base.xl)
    ok = np.all(base.geometric_constraints(X) <= 0, axis=1)
    f_power = FarmProblem(FakeEvaluator(), "II", objective="farm_power").evaluate(X, return_as_dictionary=True)
    f_aep = FarmProblem(FakeEvaluator(), "II", objective="aep").evaluate(X, return_as_dictionary=True)
    np.testing.assert_allclose(f_aep["F"][ok, 0], f_power["F"][ok, 0] * 8760.0 / 1e6, rtol=1e-12)
    with pytest.raises(ValueError, match="objective"):
        FarmProblem(FakeEvaluator(), "II", objective="lcoe")


def _run(seed: int, **kwargs):
    problem = FarmProblem(FakeEvaluator(), "III")
    events: list[GenerationEvent] = []
    result = GARunner(problem, pop_size=24, n_gen=12, seed=seed).run(on_generation=events.append, **kwargs)
    return problem, result, events


def test_short_ga_improves_is_feasible_and_reproducible():
    _, result, events = _run(seed=7)
    assert [e.generation for e in events] == list(range(1, 13)) and result.n_gen == 12 and not result.stopped
    assert events[-1].best_p_v > events[0].best_p_v  # improves on the initial population's best
    assert all(b.best_p_v >= a.best_p_v - 1e-12 for a, b in itertools.pairwise(events))  # elitist
    assert result.feasible and result.best_design.is_feasible()
    assert isinstance(events[-1].best_design, FarmDesign)
    direct = FakeEvaluator().evaluate(result.best_design).p_v_kw_per_m3
    assert result.best_p_v == pytest.approx(direct, rel=1e-12)
    assert all(0.0 <= e.feasible_fraction <= 1.0 for e in events)
    assert np.all(np.diff([e.elapsed_s for e in events]) >= 0)
    _, again, _ = _run(seed=7)
    np.testing.assert_array_equal(result.best_x, again.best_x)


def test_stop_event_stops_between_generations():
    stop = threading.Event()
    problem = FarmProblem(FakeEvaluator(), "II")
    seen = []

    def on_generation(event):
        seen.append(event.generation)
        if event.generation == 3:
            stop.set()

    result = GARunner(problem, pop_size=16, n_gen=50, seed=1).run(on_generation, stop_event=stop)
    assert seen == [1, 2, 3] and result.stopped and result.n_gen == 3


def test_runner_in_a_background_thread_reports_through_a_queue():
    import queue

    q: queue.Queue = queue.Queue()
    runner = GARunner(FarmProblem(FakeEvaluator(), "LP"), pop_size=10, n_gen=4, seed=0)
    thread = threading.Thread(target=lambda: q.put(runner.run(on_generation=q.put)))
    thread.start()
    thread.join(timeout=30)
    items = [q.get_nowait() for _ in range(q.qsize())]
    assert [e.generation for e in items[:-1]] == [1, 2, 3, 4]
    assert items[-1].best_design.is_feasible()


def test_seeded_initial_population_keeps_a_known_design():
    problem = FarmProblem(FakeEvaluator(), "LP")
    good = FarmDesign.from_layout("near-symmetrical", radius=3.0, draft=0.5)
    result = GARunner(problem, pop_size=10, n_gen=1, seed=0, initial_population=problem.encode(good)).run()
    assert result.best_p_v >= FakeEvaluator().evaluate(good).p_v_kw_per_m3 - 1e-12


def test_bad_settings_are_rejected():
    with pytest.raises(ValueError, match="pop_size"):
        GARunner(FarmProblem(FakeEvaluator(), "LP"), pop_size=1)
    with pytest.raises(ValueError, match="toolbox"):
        StudySpec("X")
    assert PAPER_BOUNDS.min_spacing(3.0) == 16.0


# ----------------------------------------------------------------- refinement


def test_refinement_never_returns_a_worse_or_infeasible_design():
    problem, result, _ = _run(seed=3)
    check = FakeEvaluator(scale=1.1)
    res = refine(problem, result.best_x, check_evaluator=check, maxiter=30, gradient="finite-difference")
    assert res.feasible and res.refined_design.is_feasible()
    assert res.p_v_refined >= res.p_v_ga
    assert res.improved and res.p_v_refined > 1.02 * res.p_v_ga  # the short GA leaves room
    # the analytical optimum: draft on its lower bound, R = 3 m, B = 2e5 N s/m, K = -1e5 N/m
    assert res.refined_design.draft == pytest.approx(0.5, abs=1e-3)
    assert res.refined_design.radius == pytest.approx(3.0, abs=0.05)
    np.testing.assert_allclose(res.refined_design.pto_damping, 2e5, rtol=0.02)
    # the check evaluator was used for both designs
    assert res.p_v_refined_check == pytest.approx(1.1 * res.p_v_refined, rel=1e-9)
    assert res.p_v_ga_check == pytest.approx(1.1 * res.p_v_ga, rel=1e-9)
    assert res.to_dict()["refined_design"]["radius"] == res.refined_design.radius


def test_refinement_keeps_the_start_when_the_polish_cannot_help():
    problem = FarmProblem(FakeEvaluator(), "LP")
    # start at the analytical optimum of the plant with a feasible layout: nothing to gain but layout noise
    start = problem.encode(FarmDesign.from_layout("near-symmetrical", radius=3.0, draft=0.5))
    res = refine(problem, start, maxiter=0, gradient="finite-difference")
    assert res.p_v_refined >= res.p_v_ga and res.feasible
    with pytest.raises(ValueError, match="gradient"):
        refine(problem, start, gradient="adjoint")


# ------------------------------------------------------------------ baselines


def test_random_layouts_are_feasible_and_reproducible():
    x, y = random_feasible_layouts(300, radius=4.0, seed=5)
    assert x.shape == y.shape == (300, 5)
    for xi, yi in zip(x[:50], y[:50]):
        d = FarmDesign(radius=4.0, draft=0.5, x=xi, y=yi, pto_damping=(5e5,) * 5, pto_stiffness=(-5e3,) * 5)
        assert d.is_feasible()
    x2, _ = random_feasible_layouts(300, radius=4.0, seed=5)
    np.testing.assert_array_equal(x, x2)
    assert np.unique(np.round(x[:, 1], 6)).size > 250  # really random


def test_layout_percentile_and_sensitivity_map(tmp_path):
    evaluator = FakeEvaluator()
    # the fake rewards 60 m spacing: a layout with all pairs near 60 m beats almost every random one
    design = FarmDesign(
        radius=3.0,
        draft=0.5,
        x=(0, 52, 52, 104, 104),
        y=(0, 30, -30, 0, 60),
        pto_damping=(2e5,) * 5,
        pto_stiffness=(-1e5,) * 5,
    )
    res = layout_percentile(evaluator, design, n_layouts=400, seed=1, batch=128)
    direct = FakeEvaluator().evaluate(design).p_v_kw_per_m3
    assert res.p_v_optimum == pytest.approx(direct, rel=1e-12)
    assert res.p_v_random.shape == (400,)
    assert res.percentile == pytest.approx(100 * np.mean(res.p_v_random < direct))
    assert res.percentile > 90
    # resumable: a checkpointed rerun gives the same answer without evaluating the layouts again
    ckpt = tmp_path / "ckpt.npz"
    first = layout_percentile(evaluator, design, n_layouts=400, seed=1, batch=128, checkpoint=ckpt)
    np.testing.assert_array_equal(first.p_v_random, res.p_v_random)
    counting = FakeEvaluator()
    again = layout_percentile(counting, design, n_layouts=400, seed=1, batch=128, checkpoint=ckpt)
    assert counting.n_designs == 1 and again.percentile == res.percentile
    assert plot_percentile(res, tmp_path / "hist.png").stat().st_size > 1000
    smap = sensitivity_map(evaluator, design, device=1, half_width=44.0, n_grid=9)
    assert smap.p_v.shape == (9, 9)
    centre = smap.p_v[4, 4]
    assert centre == pytest.approx(smap.p_v_design, rel=1e-12)
    assert np.nanmax(smap.p_v) >= centre
    # NaN exactly where device 2 would break the spacing to another device
    XX, YY = np.meshgrid(smap.xs, smap.ys)
    others = np.delete(design.positions(), 1, axis=0)
    too_close = np.min(np.hypot(XX[..., None] - others[:, 0], YY[..., None] - others[:, 1]), axis=-1) < 16.0
    assert too_close.any() and not too_close.all()
    np.testing.assert_array_equal(np.isnan(smap.p_v), too_close)
    assert plot_sensitivity(smap, tmp_path / "sens.png").stat().st_size > 1000
    assert plot_layout(design, tmp_path / "layout.png").stat().st_size > 1000


def _fake_farm(n: int = 5) -> FarmDesign:
    """A design the fake evaluator ranks high (pairs near 60 m)."""
    x = (0, 52, 52, 104, 104)[:n]
    y = (0, 30, -30, 0, 60)[:n]
    return FarmDesign(radius=3.0, draft=0.5, x=x, y=y, pto_damping=(2e5,) * n, pto_stiffness=(-1e5,) * n)


def test_layout_percentile_extends_a_shorter_run_from_its_checkpoint(tmp_path):
    design, ckpt = _fake_farm(), tmp_path / "ckpt.npz"
    short = layout_percentile(FakeEvaluator(), design, n_layouts=30, seed=3, batch=7, checkpoint=ckpt)
    counting = FakeEvaluator()
    longer = layout_percentile(counting, design, n_layouts=60, seed=3, batch=7, checkpoint=ckpt)
    assert counting.n_designs == 30 + 1  # only the 30 added layouts, and the optimum
    np.testing.assert_array_equal(longer.p_v_random[:30], short.p_v_random)
    np.testing.assert_array_equal(longer.p_v_random, layout_percentile(FakeEvaluator(), design, 60, seed=3).p_v_random)
    assert longer.p90 == pytest.approx(np.percentile(longer.p_v_random, 90)) and longer.p90 <= longer.p99
    # the same layouts with another control (or plant, or frequency grid) are evaluated again
    other = FakeEvaluator()
    layout_percentile(other, design.replace(pto_damping=(3e5,) * 5), n_layouts=30, seed=3, batch=7, checkpoint=ckpt)
    assert other.n_designs == 31


class _ReversedFake(FakeEvaluator):
    """Ranks layouts the other way round (p_v -> 1 / p_v)."""

    def evaluate_population(self, *args, **kwargs):
        metrics = super().evaluate_population(*args, **kwargs)
        metrics.p_v_kw_per_m3 = 1.0 / np.asarray(metrics.p_v_kw_per_m3)
        return metrics


def test_grid_rank_check_compares_the_optimum_and_the_first_layouts_on_two_grids(tmp_path):
    design = _fake_farm()
    res = layout_percentile(FakeEvaluator(), design, n_layouts=20, seed=1)
    same = grid_rank_check(FakeEvaluator(scale=1.25), res, 6, checkpoint=tmp_path / "rank.npz")
    np.testing.assert_allclose(same.p_v_coarse, [res.p_v_optimum, *res.p_v_random[:6]], rtol=1e-12)
    np.testing.assert_allclose(same.p_v_fine, 1.25 * same.p_v_coarse, rtol=1e-12)
    assert same.spearman_rho == pytest.approx(1.0)
    assert same.max_relative_change == pytest.approx(0.25 / 1.25)
    assert same.optimum_rank_coarse == same.optimum_rank_fine == 1
    counting = FakeEvaluator(scale=1.25)
    assert grid_rank_check(counting, res, 6, checkpoint=tmp_path / "rank.npz").to_dict() | {"elapsed_s": 0} == (
        same.to_dict() | {"elapsed_s": 0}
    )
    assert counting.n_designs == 0  # resumed from the checkpoint
    flipped = grid_rank_check(_ReversedFake(), res, 6)
    assert flipped.spearman_rho == pytest.approx(-1.0) and flipped.optimum_rank_fine == 7
    with pytest.raises(ValueError, match="n_layouts"):
        grid_rank_check(FakeEvaluator(), res, 21)


def test_autograd_gradients_match_finite_differences_and_drive_the_polish():
    evaluator = FakeEvaluator(method="sm-mbe", torch_path=True)
    problem = FarmProblem(evaluator, "III", heave_limit=0.5, device_power_limit_w=1.5e5)
    assert problem.supports_autograd() and not FarmProblem(FakeEvaluator(), "III").supports_autograd()
    x = problem.encode(
        FarmDesign(
            radius=3.5,
            draft=0.8,
            x=(0, 40, 40, 80, 90),
            y=(0, 30, -30, 10, -50),
            pto_damping=(1e5, 2e5, 3e5, 1.5e5, 2.5e5),
            pto_stiffness=(-5e4,) * 5,
        )
    )
    f, G, df, dG = problem.value_and_grad(x)
    res = problem.evaluate_metrics(x[None, :])
    assert f == pytest.approx(res["objective"][0], rel=1e-12)
    np.testing.assert_allclose(G, res["G"][0], rtol=1e-10, atol=1e-12)
    h = 1e-6 * (problem.xu - problem.xl)
    X = np.vstack([x + np.diag(h), x - np.diag(h)])
    fd = problem.evaluate_metrics(X, force=True)
    n = problem.n_var
    np.testing.assert_allclose(df, (fd["objective"][:n] - fd["objective"][n:]) / (2 * h), rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(dG, ((fd["G"][:n] - fd["G"][n:]) / (2 * h)[:, None]).T, rtol=1e-5, atol=1e-7)
    ref = refine(problem, x, maxiter=5)
    assert ref.gradient == "autograd" and ref.feasible and ref.p_v_refined > res["p_v"][0]


def test_refinement_from_an_infeasible_start_reports_feasibility_honestly():
    problem = FarmProblem(FakeEvaluator(), "LP")
    start = FarmDesign.from_layout("near-symmetrical", radius=3.0, draft=0.35)  # draft below its 0.5 m bound
    assert not start.is_feasible()
    res = refine(problem, problem.encode(start), maxiter=20, gradient="finite-difference")
    assert res.feasible == res.refined_design.is_feasible()
    assert res.feasible and res.improved and res.refined_design.draft >= 0.5 - 1e-9
