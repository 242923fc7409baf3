"""The optimise pipeline: GA (per-generation events, stop flag), then the optional gradient polish.

This is the one code path behind ``wecviz optimize`` (through
:func:`wecviz.optimize.studies.run_study`, which adds the check by another method and the
result record) and the dashboard's Optimise tab (its GA thread calls :func:`optimise`, its
"Refine" button :func:`polish`; its "Apply + MS check" is the layout's exact evaluation).
Imports no GUI toolkit.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from wecviz.design import FarmDesign
from wecviz.optimize.problems import FarmProblem, PopulationEvaluator
from wecviz.optimize.refine import RefineResult, refine
from wecviz.optimize.runner import GAResult, GARunner, GASettings, GenerationEvent

__all__ = ["OptimiseResult", "optimise", "polish"]


@dataclass(frozen=True)
class OptimiseResult:
    """The GA's answer and, when the polish ran, its refinement.

    Attributes:
        ga: the GA run (best design, history, whether it was stopped).
        refinement: the polish of the GA's best (``None`` when not asked for or the GA was stopped).
    """

    ga: GAResult
    refinement: RefineResult | None = None

    @property
    def design(self) -> FarmDesign:
        """The answer: the refined design when polished, else the GA's best."""
        return self.refinement.refined_design if self.refinement is not None else self.ga.best_design


def polish(
    problem: FarmProblem,
    start: np.ndarray | FarmDesign,
    maxiter: int = 50,
    gradient: str = "auto",
    check_evaluator: PopulationEvaluator | None = None,
) -> RefineResult:
    """SLSQP polish of ``start`` (a decision vector (n_var,) or a design) on ``problem``.

    See :func:`wecviz.optimize.refine.refine`: the answer is never worse nor less feasible than
    ``start`` by the problem's evaluator; ``check_evaluator`` (normally ``ms``) re-evaluates both.
    """
    if int(maxiter) < 0:
        raise ValueError(f"maxiter: must be >= 0, got {maxiter!r}")
    return refine(problem, start, check_evaluator=check_evaluator, maxiter=int(maxiter), gradient=gradient)


def optimise(
    problem: FarmProblem,
    settings: GASettings,
    polish_maxiter: int | None = None,
    gradient: str = "auto",
    check_evaluator: PopulationEvaluator | None = None,
    on_generation: Callable[[GenerationEvent], None] | None = None,
    stop_event: threading.Event | None = None,
) -> OptimiseResult:
    """Run the GA on ``problem``; then, if ``polish_maxiter`` is given and the GA was not stopped, polish its best.

    ``on_generation`` receives a :class:`GenerationEvent` after each generation; setting
    ``stop_event`` stops the GA between generations (no polish then).
    """
    ga = GARunner(problem, settings=settings).run(on_generation=on_generation, stop_event=stop_event)
    if polish_maxiter is None or ga.stopped:
        return OptimiseResult(ga)
    return OptimiseResult(ga, polish(problem, ga.best_x, polish_maxiter, gradient, check_evaluator))
