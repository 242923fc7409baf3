"""The toolbox bookkeeping in the optimiser: the option reaches the evaluators, the GA maximises the
booked objective, and bad values are refused before anything is computed."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fakes import FakeEvaluator, analytic_evaluator, fake_make_evaluator

from wecviz.bookkeeping import PHYSICAL, TOOLBOX
from wecviz.cli import main
from wecviz.conventions import default_omega
from wecviz.optimize import studies
from wecviz.optimize.problems import make_problem
from wecviz.optimize.studies import StudyRequest, run_study

OMEGA = default_omega(24)


def test_option_reaches_both_evaluators_and_the_result_file(tmp_path, monkeypatch, capsys):
    made: list[tuple[str, ...]] = []
    monkeypatch.setattr(studies, "make_evaluator", fake_make_evaluator(made=made, with_bookkeeping=True))
    rc = main(["optimize", "--study", "I", "--site", "PI14", "--pop", "8", "--gens", "2", "--bookkeeping",
               "toolbox", "--out", str(tmp_path), "--json", "--no-progress"])
    assert rc == 0
    record = json.loads(capsys.readouterr().out)
    assert {m[2:] for m in made} == {("sm-mbe", "toolbox"), ("ms", "toolbox")}  # optimising and check evaluators
    assert record["settings"]["bookkeeping"] == "toolbox"
    assert record["metrics"]["objective_toolbox_mw"] > 0 and record["check"]["metrics"]["objective_toolbox_mw"] > 0
    (path,) = tmp_path.glob("*.json")
    assert "-toolbox-" in path.name
    # the physical run of the same settings writes another file
    assert main(["optimize", "--study", "I", "--site", "PI14", "--pop", "8", "--gens", "2", "--out", str(tmp_path),
                 "--no-progress"]) == 0
    capsys.readouterr()
    assert len(list(tmp_path.glob("*.json"))) == 2
    assert "objective_toolbox_mw" not in json.loads(next(p for p in tmp_path.glob("*.json") if p != path)
                                                    .read_text())["metrics"]


@pytest.mark.parametrize("objective", ["p_v", "farm_power"])
def test_fake_toolbox_ga_maximises_the_booked_objective(objective):
    evaluator = FakeEvaluator(bookkeeping="toolbox")
    result = run_study(StudyRequest(site="NAWC24", study="I", pop_size=10, n_gen=3, check_method=None,
                                    objective=objective, bookkeeping="toolbox"), evaluator=evaluator)
    booked = evaluator.evaluate(result.ga.design)
    key = {"p_v": "p_v_toolbox_kw_per_m3", "farm_power": "objective_toolbox_mw"}[objective]
    assert result.ga.objective == pytest.approx(float(getattr(booked, key)), rel=1e-12)
    assert result.ga.objective != pytest.approx(float(booked.p_v_kw_per_m3 if objective == "p_v"
                                                      else booked.farm_power_delivered_w), rel=1e-3)


def test_real_pipeline_toolbox_ga_objective_is_objective_toolbox_mw_of_its_best():
    """The real FarmEvaluator (analytic hydrodynamics, the site's hourly records) booked as the toolbox."""
    evaluator = analytic_evaluator("NAEC8", omega=OMEGA, bookkeeping="toolbox")
    assert evaluator.bookkeeping is TOOLBOX
    result = run_study(StudyRequest(site="NAEC8", study="I", pop_size=6, n_gen=2, check_method=None,
                                    objective="farm_power", bookkeeping="toolbox"), evaluator=evaluator)
    best = evaluator.evaluate(result.ga.design)
    assert result.ga.objective == pytest.approx(best.objective_toolbox_mw, rel=1e-10)
    assert result.metrics["objective_toolbox_mw"] == pytest.approx(best.objective_toolbox_mw, rel=1e-10)
    assert result.ga.objective != pytest.approx(best.farm_power_delivered_w / 1e6, rel=0.1)  # not the physics
    # p_v booked as the toolbox: P over n pi R^2 2D (kW/m^3)
    d = result.ga.design
    assert best.p_v_toolbox_kw_per_m3 == pytest.approx(
        1e3 * best.objective_toolbox_mw / (d.n * np.pi * d.radius**2 * 2 * d.draft), rel=1e-12)


def test_api_rejects_bad_bookkeeping():
    with pytest.raises(ValueError, match="bookkeeping: must be one of physical, toolbox"):
        StudyRequest(site="NAWC24", bookkeeping="matlab")
    with pytest.raises(ValueError, match="objective: 'aep' has no toolbox"):
        StudyRequest(site="NAWC24", objective="aep", bookkeeping="toolbox")
    with pytest.raises(ValueError, match="bookkeeping: the evaluator does not book"):
        make_problem(FakeEvaluator(), "I", bookkeeping="toolbox")
    with pytest.raises(ValueError, match="objective: 'aep' has no toolbox"):
        make_problem(FakeEvaluator(bookkeeping="toolbox"), "I", objective="aep", bookkeeping="toolbox")
    problem = make_problem(FakeEvaluator(bookkeeping="toolbox", torch_path=True), "I", bookkeeping="toolbox")
    assert not problem.supports_autograd()  # the torch path books physically: polish by finite differences
    assert make_problem(FakeEvaluator(torch_path=True), "I").bookkeeping is PHYSICAL


@pytest.mark.parametrize(("argv", "culprit"), [
    (["optimize", "--bookkeeping", "matlab"], "--bookkeeping"),
    (["optimize", "--bookkeeping", "toolbox", "--objective", "aep"], "--objective"),
    (["study", "--bookkeeping", "Toolbox"], "--bookkeeping"),
])
def test_cli_rejects_bad_bookkeeping_before_any_computation(argv, culprit, tmp_path, monkeypatch, capsys):
    def never(*args, **kwargs):
        raise AssertionError("computed before the options were checked")

    monkeypatch.setattr(studies, "make_evaluator", never)
    monkeypatch.setattr(studies, "run_batch", never)
    assert main([*argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"wecviz {argv[0]}: error: {culprit}") and len(err.splitlines()) == 1, err
    assert not list(tmp_path.iterdir())
