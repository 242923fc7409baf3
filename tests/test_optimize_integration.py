"""Problems, GA and refinement on the real FarmEvaluator pipeline (site weights, dynamics, metrics).

The hydrodynamic terms are cheap analytic stand-ins (tests/fakes.AnalyticTerms),
so this checks the wiring to wecviz.evaluate, including the torch gradient path, in seconds.
"""

from __future__ import annotations

import numpy as np
import pytest
from fakes import analytic_evaluator

from wecviz.design import FarmDesign
from wecviz.optimize.problems import FarmProblem
from wecviz.optimize.refine import refine
from wecviz.optimize.runner import GARunner


@pytest.fixture(scope="module")
def evaluator():
    return analytic_evaluator("NAWC24")


def test_population_values_match_single_design_evaluation(evaluator):
    problem = FarmProblem(evaluator, "III", heave_limit=30.0)
    rng = np.random.default_rng(0)
    X = problem.xl + rng.random((24, problem.n_var)) * (problem.xu - problem.xl)
    out = problem.evaluate(X, return_as_dictionary=True)
    ok = np.isfinite(out["p_v"])
    assert 0 < ok.sum() < 24
    for i in np.flatnonzero(ok)[:4]:
        m = evaluator.evaluate(problem.to_design(X[i]))
        assert out["p_v"][i] == pytest.approx(m.p_v_kw_per_m3, rel=1e-10)
        assert out["G"][i, -1] == pytest.approx(m.max_significant_heave_over_draft - 30.0, rel=1e-10, abs=1e-12)


def test_ga_and_autograd_polish_on_the_real_pipeline(evaluator):
    problem = FarmProblem(evaluator, "II")
    events = []
    result = GARunner(problem, pop_size=16, n_gen=4, seed=0).run(on_generation=events.append)
    assert result.feasible and events[-1].best_p_v >= events[0].best_p_v
    evaluator.differentiable = True  # the analytic terms are torch functions
    try:
        assert problem.supports_autograd()
        f, _, df, _ = problem.value_and_grad(result.best_x)
        h = 1e-6 * (problem.xu - problem.xl)
        X = np.vstack([result.best_x + np.diag(h), result.best_x - np.diag(h)])
        fd = problem.evaluate_metrics(X, force=True)["objective"]
        n = problem.n_var
        np.testing.assert_allclose(df, (fd[:n] - fd[n:]) / (2 * h), rtol=2e-4, atol=1e-6 * abs(f))
        res = refine(problem, result.best_x, maxiter=8)
    finally:
        del evaluator.differentiable
    assert res.gradient == "autograd" and res.feasible and res.p_v_refined >= res.p_v_ga
    assert FarmDesign.from_dict(res.refined_design.to_dict()).is_feasible()
