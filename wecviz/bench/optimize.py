"""``wecviz bench optimize``: the GA of a study at one site and the gradient polish of its answer."""

from __future__ import annotations

import time
from typing import Any

from wecviz.hydro._threads import single_threaded_torch
from wecviz.optimize.problems import FarmProblem, study_spec
from wecviz.optimize.refine import refine
from wecviz.optimize.runner import GARunner
from wecviz.optimize.studies import make_evaluator

TEXT = ("Target: Study III with sm-mbe in <= 30 s (the seed: 2.1 to 4.6 h per generation). "
        "The evaluator share counts `FarmProblem.evaluate_metrics` (decode, constraints, hydrodynamics, "
        "dynamics, metrics); the rest is pymoo's GA bookkeeping. API and results: docs/optimization.md.")


def bench_optimize(quick: bool = False) -> dict:
    """Study III (20 variables, population 200, 100 generations) at NAWC24 with sm-mbe; target <= 30 s.

    Quick: population 8 x 2 generations, 2 polish iterations.
    """
    rows = optimizer_rows(pop_size=8, n_gen=2, refine_maxiter=2) if quick else optimizer_rows()
    return {"rows": rows, "text": TEXT}


@single_threaded_torch()
def optimizer_rows(site_id: str = "NAWC24", method: str = "sm-mbe", study: str = "III", pop_size: int = 200,
                   n_gen: int = 100, seed: int = 0, refine_maxiter: int = 30) -> list[dict[str, Any]]:
    """Timings of the optimiser: rows {name, value, unit, note}.

    * the GA of ``study`` (Study III: 20 variables) with ``pop_size`` x ``n_gen`` at one site;
    * one generation (mean), and the share of the time spent in the evaluator;
    * the gradient polish of the GA answer (``refine_maxiter`` SLSQP iterations).
    """
    evaluator = make_evaluator(site_id, "hist", method)
    problem = FarmProblem(evaluator, study_spec(study))
    spent = [0.0]
    inner = problem.evaluate_metrics

    def timed_metrics(X, force=False):
        t = time.perf_counter()
        try:
            return inner(X, force=force)
        finally:
            spent[0] += time.perf_counter() - t

    problem.evaluate_metrics = timed_metrics  # type: ignore[method-assign]
    t0 = time.perf_counter()
    ga = GARunner(problem, pop_size=pop_size, n_gen=n_gen, seed=seed).run()
    t_ga = time.perf_counter() - t0
    label = f"Study {study} ({problem.n_var} variables), {site_id} hist, {method}, pop {pop_size} x {n_gen} gens"
    rows = [
        {"name": f"GA Study {study}", "value": t_ga, "unit": "s",
         "note": label + f"; best p_v {ga.best_p_v:.4g} kW/m^3"},
        {"name": "GA per generation", "value": t_ga / max(ga.n_gen, 1), "unit": "s", "note": label},
        {"name": "GA time in the evaluator", "value": spent[0], "unit": "s", "note": f"{ga.n_evals} evaluations"},
    ]
    problem.evaluate_metrics = inner  # type: ignore[method-assign]
    res = refine(problem, ga.best_x, maxiter=refine_maxiter)
    rows.append({"name": "gradient polish", "value": res.elapsed_s, "unit": "s",
                 "note": f"{res.gradient}, {res.n_iter} SLSQP iterations: p_v {res.p_v_ga:.4g} -> "
                         f"{res.p_v_refined:.4g} kW/m^3 ({method})"})
    return rows
