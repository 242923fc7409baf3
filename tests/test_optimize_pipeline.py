"""The optimise pipeline (GA with events and a stop flag, then the polish) shared by the CLI and the dashboard."""

from __future__ import annotations

import threading

import pytest
from fakes import FakeEvaluator

from wecviz.optimize.pipeline import optimise, polish
from wecviz.optimize.problems import make_problem
from wecviz.optimize.runner import GASettings
from wecviz.optimize.studies import StudyRequest, run_study

SETTINGS = GASettings(pop_size=12, n_gen=4, seed=5)


def test_ga_events_in_order_then_a_polish_that_is_never_worse():
    problem = make_problem(FakeEvaluator(), "II")
    events = []
    res = optimise(problem, SETTINGS, polish_maxiter=15, on_generation=events.append)
    assert [e.generation for e in events] == [1, 2, 3, 4] and not res.ga.stopped
    assert events[-1].best_p_v == pytest.approx(res.ga.best_p_v, rel=1e-12)
    r = res.refinement
    assert r is not None and res.design is r.refined_design
    assert r.p_v_ga == pytest.approx(res.ga.best_p_v, rel=1e-9) and r.p_v_refined >= r.p_v_ga and r.feasible
    assert optimise(problem, SETTINGS).refinement is None  # no polish unless asked for


def test_stop_flag_stops_between_generations_and_skips_the_polish():
    stop = threading.Event()
    gens = []

    def on_generation(event):
        gens.append(event.generation)
        if event.generation == 2:
            stop.set()

    res = optimise(make_problem(FakeEvaluator(), "II"), GASettings(pop_size=12, n_gen=50, seed=5), polish_maxiter=15,
                   on_generation=on_generation, stop_event=stop)
    assert gens == [1, 2] and res.ga.stopped and res.ga.n_gen == 2
    assert res.refinement is None and res.design is res.ga.best_design


def test_run_study_is_the_pipeline_plus_the_check():
    request = StudyRequest(site="NAWC24", study="II", pop_size=12, n_gen=4, seed=5, refine=True, refine_maxiter=15)
    check = FakeEvaluator(scale=0.9, method="fake-check")
    record = run_study(request, evaluator=FakeEvaluator(), check_evaluator=check).to_dict()
    res = optimise(make_problem(FakeEvaluator(), "II"), SETTINGS, polish_maxiter=15, check_evaluator=check)
    assert record["design"] == res.design.to_dict()
    assert record["ga"]["design"] == res.ga.best_design.to_dict()
    assert record["refinement"]["p_v_refined_kw_per_m3"] == pytest.approx(res.refinement.p_v_refined, rel=1e-12)


def test_bad_polish_arguments_name_the_field():
    problem = make_problem(FakeEvaluator(), "II")
    x0 = problem.encode(problem.baseline)
    with pytest.raises(ValueError, match="maxiter: must be >= 0"):
        polish(problem, x0, maxiter=-1)
    with pytest.raises(ValueError, match="gradient: 'autograd' needs"):
        polish(problem, x0, gradient="autograd")
