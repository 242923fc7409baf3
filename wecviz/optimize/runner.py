"""Genetic-algorithm runner stepped one generation at a time (pymoo ask-and-tell).

One runner feeds every listener: the CLI progress bar, the dashboard's live
convergence plot (which runs it in a background thread) and the batch studies.
After each generation it calls ``on_generation(GenerationEvent)``; a
``threading.Event`` set from outside stops it between generations. This module
imports no GUI toolkit.

Objective convention: problems minimise ``F = -objective``; events report the
maximised objective and, when the problem provides it (``out["p_v"]``), the
power per submerged volume p_v (kW/m^3).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from pymoo.algorithms.soo.nonconvex.ga import GA
from pymoo.core.problem import Problem
from pymoo.operators.crossover.sbx import SBX
from pymoo.operators.mutation.pm import PM
from pymoo.operators.sampling.rnd import FloatRandomSampling

__all__ = ["GAResult", "GARunner", "GASettings", "GenerationEvent"]


@dataclass(frozen=True)
class GASettings:
    """GA settings (pymoo ``GA``): real-coded, binary tournament by (constraint violation, fitness).

    Attributes:
        pop_size: population size (default 200; the paper gives none: its n_r = 200 counts regular waves).
        n_gen: number of generations (100).
        seed: seed of the algorithm's random generator (``None``: not reproducible).
        crossover_prob: SBX crossover probability per mating.
        crossover_eta: SBX distribution index (larger: children closer to parents).
        mutation_eta: polynomial-mutation distribution index.
        mutation_prob: per-variable mutation probability (``None``: pymoo's 1 / n_var).
        eliminate_duplicates: drop duplicate children before evaluation.
    """

    pop_size: int = 200
    n_gen: int = 100
    seed: int | None = None
    crossover_prob: float = 0.9
    crossover_eta: float = 15.0
    mutation_eta: float = 20.0
    mutation_prob: float | None = None
    eliminate_duplicates: bool = True

    def __post_init__(self) -> None:
        if int(self.pop_size) < 2:
            raise ValueError(f"pop_size must be >= 2, got {self.pop_size!r}")
        if int(self.n_gen) < 1:
            raise ValueError(f"n_gen must be >= 1, got {self.n_gen!r}")
        if not 0.0 <= self.crossover_prob <= 1.0:
            raise ValueError(f"crossover_prob must be in [0, 1], got {self.crossover_prob!r}")
        if self.mutation_prob is not None and not 0.0 <= self.mutation_prob <= 1.0:
            raise ValueError(f"mutation_prob must be in [0, 1] or None, got {self.mutation_prob!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings."""
        return asdict(self)


@dataclass(frozen=True)
class GenerationEvent:
    """What the runner reports after each generation.

    Attributes:
        generation: 1-based generation index (1 = the initial population).
        best_p_v: p_v (kW/m^3) of the best individual so far (feasible first, then least violating).
        mean_p_v: mean p_v (kW/m^3) over the feasible members of the current population
            (over all members if none is feasible).
        feasible_fraction: fraction of the individuals evaluated in this generation that are feasible.
        best_design: the best individual as a ``FarmDesign`` (``None`` for problems without ``to_design``).
        elapsed_s: wall time since ``run`` started (s).
        best_objective: the maximised objective of the best individual (p_v in kW/m^3, farm power in W
            or AEP in MWh, as the problem was built).
        best_feasible: whether the best individual satisfies every constraint.
        n_evals: evaluations so far.
    """

    generation: int
    best_p_v: float
    mean_p_v: float
    feasible_fraction: float
    best_design: Any
    elapsed_s: float
    best_objective: float = float("nan")
    best_feasible: bool = False
    n_evals: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record (the design as its JSON dict when it has one)."""
        design = self.best_design
        if design is not None and hasattr(design, "to_json"):
            import json

            design = json.loads(design.to_json())
        return {
            "generation": self.generation,
            "best_p_v": self.best_p_v,
            "mean_p_v": self.mean_p_v,
            "feasible_fraction": self.feasible_fraction,
            "best_objective": self.best_objective,
            "best_feasible": self.best_feasible,
            "n_evals": self.n_evals,
            "elapsed_s": self.elapsed_s,
            "best_design": design,
        }


@dataclass
class GAResult:
    """Outcome of a GA run.

    Attributes:
        best_x: best decision vector (n_var,).
        best_design: its ``FarmDesign`` (``None`` for problems without ``to_design``).
        best_objective: maximised objective of ``best_x``.
        best_p_v: its p_v (kW/m^3) when the problem reports p_v, else ``nan``.
        feasible: whether ``best_x`` satisfies every constraint.
        history: one ``GenerationEvent`` per generation run.
        n_gen: generations run; n_evals: evaluations; elapsed_s: wall time (s).
        stopped: ``True`` when the stop event ended the run early.
        settings: the ``GASettings`` used.
    """

    best_x: np.ndarray
    best_design: Any
    best_objective: float
    best_p_v: float
    feasible: bool
    history: list[GenerationEvent]
    n_gen: int
    n_evals: int
    elapsed_s: float
    stopped: bool
    settings: GASettings = field(default_factory=GASettings)


def _p_v_of(pop) -> np.ndarray:
    """p_v per individual (kW/m^3): the problem's extra output, else the maximised objective."""
    p_v = pop.get("p_v")
    if p_v is None or (isinstance(p_v, np.ndarray) and p_v.dtype == object):
        return -np.asarray(pop.get("F"), dtype=float)[:, 0]
    return np.asarray(p_v, dtype=float).reshape(len(pop))


def _feasible_of(pop) -> np.ndarray:
    cv = pop.get("CV")
    if cv is None:
        return np.ones(len(pop), dtype=bool)
    return np.asarray(cv, dtype=float).reshape(len(pop)) <= 0.0


class GARunner:
    """Run a pymoo GA one generation at a time, reporting each generation.

    Args:
        problem: a pymoo ``Problem`` minimising ``-objective``; optional ``to_design(x)`` and an
            extra ``out["p_v"]`` output are used for the events.
        pop_size, n_gen, seed: shortcuts for the matching ``GASettings`` fields.
        settings: full settings (the shortcuts override its fields when given).
        initial_population: optional (m, n_var) decision vectors placed first in the initial
            population (the rest is random), e.g. a known good design.
    """

    def __init__(
        self,
        problem: Problem,
        pop_size: int | None = None,
        n_gen: int | None = None,
        seed: int | None = None,
        settings: GASettings | None = None,
        initial_population: np.ndarray | None = None,
    ) -> None:
        base = settings or GASettings()
        overrides = {k: v for k, v in (("pop_size", pop_size), ("n_gen", n_gen), ("seed", seed)) if v is not None}
        self.settings = GASettings(**{**asdict(base), **overrides})
        self.problem = problem
        self.initial_population = None if initial_population is None else np.atleast_2d(initial_population)

    def _algorithm(self) -> GA:
        s = self.settings
        sampling: Any = FloatRandomSampling()
        if self.initial_population is not None:
            sampling = _SeededSampling(self.initial_population)
        mutation = (
            PM(eta=s.mutation_eta) if s.mutation_prob is None else PM(eta=s.mutation_eta, prob_var=s.mutation_prob)
        )
        return GA(
            pop_size=s.pop_size,
            sampling=sampling,
            crossover=SBX(prob=s.crossover_prob, eta=s.crossover_eta),
            mutation=mutation,
            eliminate_duplicates=s.eliminate_duplicates,
        )

    def run(
        self,
        on_generation: Callable[[GenerationEvent], None] | None = None,
        stop_event: threading.Event | None = None,
    ) -> GAResult:
        """Run up to ``n_gen`` generations; ``stop_event.set()`` stops before the next one.

        The first generation (the initial population) always runs, so a result always exists.
        """
        algorithm = self._algorithm()
        algorithm.setup(
            self.problem, termination=("n_gen", self.settings.n_gen), seed=self.settings.seed, verbose=False
        )
        to_design = getattr(self.problem, "to_design", None)
        start = time.perf_counter()
        history: list[GenerationEvent] = []
        stopped = False
        generation = 0
        while algorithm.has_next():
            if stop_event is not None and stop_event.is_set() and generation >= 1:
                stopped = True
                break
            infills = algorithm.ask()
            algorithm.evaluator.eval(self.problem, infills)
            algorithm.tell(infills=infills)
            generation += 1
            event = self._event(algorithm, infills, generation, start, to_design)
            history.append(event)
            if on_generation is not None:
                on_generation(event)
        elapsed = time.perf_counter() - start
        best = algorithm.opt[0] if algorithm.opt is not None and len(algorithm.opt) else None
        if best is None:
            raise RuntimeError("the GA was stopped before evaluating any individual")
        best_x = np.asarray(best.X, dtype=float)
        best_p_v = float(_p_v_of(algorithm.opt[:1])[0])
        return GAResult(
            best_x=best_x,
            best_design=to_design(best_x) if to_design is not None else None,
            best_objective=float(-best.F[0]),
            best_p_v=best_p_v,
            feasible=bool(best.CV[0] <= 0.0) if best.CV is not None else True,
            history=history,
            n_gen=generation,
            n_evals=int(algorithm.evaluator.n_eval),
            elapsed_s=elapsed,
            stopped=stopped,
            settings=self.settings,
        )

    @staticmethod
    def _event(algorithm, infills, generation: int, start: float, to_design) -> GenerationEvent:
        best = algorithm.opt[:1]
        best_x = np.asarray(best[0].X, dtype=float)
        pop = algorithm.pop
        p_v, cv, F = pop.get("p_v", "CV", "F")  # one pass over the individuals
        if p_v is None or p_v.dtype == object:
            p_v = -np.asarray(F, dtype=float)[:, 0]
        p_v = np.asarray(p_v, dtype=float).reshape(len(pop))
        feasible = np.asarray(cv, dtype=float).reshape(len(pop)) <= 0.0
        finite = np.isfinite(p_v)
        pool = p_v[feasible & finite] if np.any(feasible & finite) else p_v[finite]
        return GenerationEvent(
            generation=generation,
            best_p_v=float(_p_v_of(best)[0]),
            mean_p_v=float(np.mean(pool)) if pool.size else float("nan"),
            feasible_fraction=float(np.mean(_feasible_of(infills))) if len(infills) else float("nan"),
            best_design=to_design(best_x) if to_design is not None else None,
            elapsed_s=time.perf_counter() - start,
            best_objective=float(-best[0].F[0]),
            best_feasible=bool(_feasible_of(best)[0]),
            n_evals=int(algorithm.evaluator.n_eval),
        )


class _SeededSampling(FloatRandomSampling):
    """Random sampling whose first rows are given decision vectors (clipped to the bounds)."""

    def __init__(self, rows: np.ndarray) -> None:
        super().__init__()
        self.rows = np.asarray(rows, dtype=float)

    def _do(self, problem, n_samples, **kwargs):
        X = super()._do(problem, n_samples, **kwargs)
        m = min(len(self.rows), n_samples)
        X[:m] = np.clip(self.rows[:m], problem.xl, problem.xu)
        return X
