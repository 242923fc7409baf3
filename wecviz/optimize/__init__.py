"""Optimisation: pymoo problems, the GA runner, hybrid refinement, baselines and batch studies.

* :mod:`~wecviz.optimize.problems`: ``FarmProblem`` for the toolbox's P, C, L, LP, PC, PCL
  (farm or device control) and the seed's Studies I-III (``study_spec``, ``make_problem``).
* :mod:`~wecviz.optimize.runner`: ``GARunner(problem, pop_size, n_gen, seed).run(on_generation, stop_event)``
  emitting ``GenerationEvent`` per generation (no GUI imports; safe in a background thread).
* :mod:`~wecviz.optimize.refine`: ``refine(problem, x0, check_evaluator)`` SLSQP polish + MS check.
* :mod:`~wecviz.optimize.pipeline`: ``optimise(problem, settings, polish_maxiter, ..., on_generation,
  stop_event)``: GA then polish, the one path of ``wecviz optimize`` and the dashboard; ``polish``.
* :mod:`~wecviz.optimize.baselines`: random-layout percentile, position sensitivity map, plots.
* :mod:`~wecviz.optimize.studies`: ``run_study`` (GA + polish + check -> ``StudyResult``) and
  ``run_batch`` (sites x studies on Dask -> Tables 2-4).
* :mod:`~wecviz.optimize.results`: ``StudyResult`` (``to_json``/``from_json``) and atomic result files.
"""

from wecviz.optimize.problems import STUDIES, TOOLBOXES, FarmProblem, StudySpec, make_problem, study_spec
from wecviz.optimize.results import StudyResult
from wecviz.optimize.runner import GAResult, GARunner, GASettings, GenerationEvent

__all__ = [
    "STUDIES",
    "TOOLBOXES",
    "FarmProblem",
    "GAResult",
    "GARunner",
    "GASettings",
    "GenerationEvent",
    "StudyResult",
    "StudySpec",
    "make_problem",
    "study_spec",
]
