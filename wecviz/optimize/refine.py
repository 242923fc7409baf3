"""Hybrid refinement: gradient polish of the GA's answer (SLSQP), then an MS check.

The seed paper names this as its next step: start a gradient-based optimiser
from the GA solution found with the surrogate, and check the result against
exact multiple scattering. :func:`refine` runs SciPy's SLSQP on the problem's
variables scaled to [0, 1], with every inequality constraint of the problem
(draft, spacing, optional heave and power limits), then evaluates the GA answer
and the refined answer with a check evaluator (normally ``ms``).

Gradients: the objective and every constraint are differentiated together.
``gradient="autograd"`` uses the evaluator's torch path when it has one
(``evaluator.population_value_and_grad``); ``"finite-difference"`` sends all
2 n_var + 1 perturbed designs to the batched evaluator in one call (central
differences), which is cheap because the evaluator is vectorised over designs.
``"auto"`` picks autograd when available.

Guarantee: every design evaluated during the polish is a candidate; the answer is
the best *feasible* candidate by the optimising method, so the refined design is
never worse than, nor less feasible than, the GA's.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize

from wecviz.design import FarmDesign
from wecviz.optimize.problems import FarmProblem, PopulationEvaluator

__all__ = ["GRADIENTS", "RefineResult", "refine"]

GRADIENTS: tuple[str, ...] = ("auto", "autograd", "finite-difference")


@dataclass
class RefineResult:
    """GA answer vs refined answer.

    Attributes:
        ga_design, refined_design: the starting and the returned designs.
        ga_x, refined_x: their decision vectors (n_var,).
        method: the optimising evaluator's method name (e.g. ``"sm-mbe"``).
        p_v_ga, p_v_refined: p_v (kW/m^3) by the optimising method.
        objective_ga, objective_refined: the maximised objective by the optimising method.
        check_method: the check evaluator's method (``"ms"``) or ``None``.
        p_v_ga_check, p_v_refined_check: p_v (kW/m^3) by the check method (``None`` without one).
        feasible: whether the returned design satisfies every constraint.
        improved: whether the polish found a better feasible design than the GA's.
        gradient: ``"autograd"`` or ``"finite-difference"``.
        n_iter: SLSQP iterations; n_evaluations: designs evaluated; message: SLSQP's.
        elapsed_s: wall time (s).
    """

    ga_design: FarmDesign
    refined_design: FarmDesign
    ga_x: np.ndarray
    refined_x: np.ndarray
    method: str
    p_v_ga: float
    p_v_refined: float
    objective_ga: float
    objective_refined: float
    check_method: str | None
    p_v_ga_check: float | None
    p_v_refined_check: float | None
    feasible: bool
    improved: bool
    gradient: str
    n_iter: int
    n_evaluations: int
    message: str
    elapsed_s: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (designs in the FarmDesign schema)."""
        return {
            "ga_design": self.ga_design.to_dict(),
            "refined_design": self.refined_design.to_dict(),
            "method": self.method,
            "p_v_ga_kw_per_m3": self.p_v_ga,
            "p_v_refined_kw_per_m3": self.p_v_refined,
            "objective_ga": self.objective_ga,
            "objective_refined": self.objective_refined,
            "check_method": self.check_method,
            "p_v_ga_check_kw_per_m3": self.p_v_ga_check,
            "p_v_refined_check_kw_per_m3": self.p_v_refined_check,
            "feasible": self.feasible,
            "improved": self.improved,
            "gradient": self.gradient,
            "n_iter": self.n_iter,
            "n_evaluations": self.n_evaluations,
            "message": self.message,
            "elapsed_s": self.elapsed_s,
        }


def _method_name(evaluator: Any) -> str:
    return str(getattr(evaluator, "method", type(evaluator).__name__))


class _Polish:
    """Objective/constraints of the problem in scaled variables u in [0, 1], with a candidate log."""

    def __init__(self, problem: FarmProblem, gradient: str, step: float) -> None:
        self.problem = problem
        self.lo = np.asarray(problem.xl, dtype=float)
        self.span = np.asarray(problem.xu, dtype=float) - self.lo
        self.step = step
        self.gradient = gradient
        self.n_evaluations = 0
        self.best_x: np.ndarray | None = None
        self.best_objective = -np.inf
        self._cache_key: bytes | None = None
        self._cache: tuple[float, np.ndarray, np.ndarray, np.ndarray] | None = None
        self._values: dict[bytes, tuple[float, np.ndarray]] = {}
        g_names = problem.constraint_names
        # constraints in m are scaled by the minimum gap (10 m); the others are dimensionless
        self.g_scale = np.array(
            [problem.design_bounds.min_gap if n.startswith(("draft", "spacing")) else 1.0 for n in g_names]
        )
        self.f_scale = 1.0

    def x_of(self, u: np.ndarray) -> np.ndarray:
        return self.lo + np.clip(u, 0.0, 1.0) * self.span

    def _record(self, X: np.ndarray, res: dict[str, np.ndarray]) -> None:
        self.n_evaluations += int(np.sum(res["evaluated"]))
        feasible = res["evaluated"] & np.all(res["G"] <= 0.0, axis=1) & np.isfinite(res["objective"])
        for i in np.flatnonzero(feasible):
            if res["objective"][i] > self.best_objective:
                self.best_objective = float(res["objective"][i])
                self.best_x = X[i].copy()

    def value(self, u: np.ndarray) -> tuple[float, np.ndarray]:
        """(objective, G) at u: one design evaluated (line-search points need no gradient)."""
        key = np.asarray(u, dtype=float).tobytes()
        if key in self._values:
            return self._values[key]
        if key == self._cache_key and self._cache is not None:
            return self._cache[0], self._cache[1]
        X = self.x_of(np.asarray(u, dtype=float))[None, :]
        res = self.problem.evaluate_metrics(X, force=True)
        self._record(X, res)
        if not np.isfinite(res["objective"][0]):
            raise FloatingPointError("the objective is not finite at the current point")
        out = (float(res["objective"][0]), res["G"][0])
        if len(self._values) > 64:
            self._values.clear()
        self._values[key] = out
        return out

    def evaluate(self, u: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """(objective, G, d objective / du, dG / du) at u, cached."""
        key = np.asarray(u, dtype=float).tobytes()
        if key == self._cache_key and self._cache is not None:
            return self._cache
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        if self.gradient == "autograd":
            out = self._autograd(u)
        else:
            out = self._finite_difference(u, self._values.get(key))
        self._cache_key, self._cache = key, out
        return out

    def _finite_difference(
        self, u: np.ndarray, centre: tuple[float, np.ndarray] | None = None
    ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """Central differences: the 2 n perturbed designs (and the centre unless known) in one batch."""
        n = len(u)
        h = self.step
        up = np.minimum(u + h, 1.0)
        down = np.maximum(u - h, 0.0)
        eye = np.eye(n, dtype=bool)
        rows = [np.where(eye, up[None, :], u[None, :]), np.where(eye, down[None, :], u[None, :])]
        U = np.vstack(rows if centre is not None else [u[None, :], *rows])
        X = self.lo + U * self.span
        res = self.problem.evaluate_metrics(X, force=True)
        self._record(X, res)
        f = res["objective"]
        G = res["G"]
        if centre is not None:
            f = np.concatenate([[centre[0]], f])
            G = np.vstack([centre[1][None, :], G])
        if not np.isfinite(f[0]):
            raise FloatingPointError("the objective is not finite at the current point")
        f_up, f_dn = f[1 : n + 1], f[n + 1 :]
        G_up, G_dn = G[1 : n + 1], G[n + 1 :]
        du_c = up - down
        ok_up, ok_dn = np.isfinite(f_up), np.isfinite(f_dn)
        df = np.where(
            ok_up & ok_dn,
            (f_up - f_dn) / np.where(du_c > 0, du_c, 1.0),
            np.where(
                ok_up,
                (f_up - f[0]) / np.where(up - u > 0, up - u, 1.0),
                np.where(ok_dn, (f[0] - f_dn) / np.where(u - down > 0, u - down, 1.0), 0.0),
            ),
        )
        dG = np.where(
            (ok_up & ok_dn)[:, None],
            (G_up - G_dn) / np.where(du_c > 0, du_c, 1.0)[:, None],
            np.where(
                ok_up[:, None],
                (G_up - G[0]) / np.where(up - u > 0, up - u, 1.0)[:, None],
                (G[0] - G_dn) / np.where(u - down > 0, u - down, 1.0)[:, None],
            ),
        )
        return float(f[0]), G[0], df, dG.T

    def _autograd(self, u: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        X = self.x_of(u)[None, :]
        f, G, df_dx, dG_dx = self.problem.value_and_grad(X[0])
        res = {"objective": np.array([f]), "G": G[None, :], "evaluated": np.array([True])}
        self._record(X, res)
        return float(f), G, df_dx * self.span, dG_dx * self.span[None, :]

    # scipy callables (minimise -objective; constraints c = -G / scale >= 0)
    def fun(self, u):
        return -self.value(u)[0] / self.f_scale

    def jac(self, u):
        return -self.evaluate(u)[2] / self.f_scale

    def cons(self, u):
        return -self.value(u)[1] / self.g_scale

    def cons_jac(self, u):
        return -self.evaluate(u)[3] / self.g_scale[:, None]


def refine(
    problem: FarmProblem,
    x0: np.ndarray | FarmDesign,
    check_evaluator: PopulationEvaluator | None = None,
    maxiter: int = 50,
    gradient: str = "auto",
    step: float = 1e-4,
    ftol: float = 1e-10,
    check_steps: int = 0,
) -> RefineResult:
    """Polish ``x0`` (the GA's best) by SLSQP, keep the best feasible design, check it.

    Args:
        problem: the problem the GA solved (its evaluator is the optimising method).
        x0: starting decision vector (n_var,) or design.
        check_evaluator: evaluator for the check (normally ``FarmEvaluator(site, "ms")``).
        maxiter: SLSQP iterations.
        gradient: ``"auto"``, ``"autograd"`` or ``"finite-difference"``.
        step: finite-difference step in scaled variables (fraction of each variable's range).
        ftol: SLSQP's tolerance on the scaled objective.
        check_steps: if > 0 and a check evaluator is given, continue the polish for this many
            SLSQP iterations with the check evaluator (MS refinement), keeping the result only
            if it is better by the check method (then "never worse" holds for the check method).
    """
    if gradient not in GRADIENTS:
        raise ValueError(f"gradient: {gradient!r} is not one of {', '.join(GRADIENTS)}")
    supports = getattr(problem, "supports_autograd", None)
    has_autograd = bool(callable(supports) and supports())
    if gradient == "autograd" and not has_autograd:
        raise ValueError("gradient: 'autograd' needs an evaluator with a torch gradient path; use 'finite-difference'")
    mode = "autograd" if (gradient == "autograd" or (gradient == "auto" and has_autograd)) else "finite-difference"
    start = time.perf_counter()
    if isinstance(x0, FarmDesign):
        x0 = problem.encode(x0)
    x0 = np.clip(np.asarray(x0, dtype=float), problem.xl, problem.xu)
    start_res = problem.evaluate_metrics(x0[None, :])
    start_feasible = bool(start_res["evaluated"][0] and np.all(start_res["G"][0] <= 0.0))
    objective_ga = float(start_res["objective"][0])
    p_v_ga = float(start_res["p_v"][0])

    polish = _Polish(problem, mode, step)
    if start_feasible:
        polish.best_x, polish.best_objective = x0.copy(), objective_ga
    polish.f_scale = abs(objective_ga) if np.isfinite(objective_ga) and objective_ga != 0 else 1.0
    u0 = (x0 - polish.lo) / polish.span
    n_iter, message = 0, "not run"
    try:
        sol = minimize(
            polish.fun,
            u0,
            jac=polish.jac,
            method="SLSQP",
            bounds=[(0.0, 1.0)] * len(u0),
            constraints=[{"type": "ineq", "fun": polish.cons, "jac": polish.cons_jac}],
            options={"maxiter": int(maxiter), "ftol": ftol},
        )
        n_iter, message = int(sol.nit), str(sol.message)
        final = polish.x_of(sol.x)
        polish._record(final[None, :], problem.evaluate_metrics(final[None, :]))
    except (FloatingPointError, ValueError, np.linalg.LinAlgError) as exc:
        message = f"polish stopped: {exc}"

    best_x = polish.best_x if polish.best_x is not None else x0
    best = problem.evaluate_metrics(best_x[None, :])
    feasible = bool(best["evaluated"][0] and np.all(best["G"][0] <= 0.0))
    improved = bool(feasible and (not start_feasible or best["objective"][0] > objective_ga))
    n_evaluations = polish.n_evaluations

    check_method = p_ga_check = p_ref_check = None
    if check_evaluator is not None:
        check_method = _method_name(check_evaluator)
        checked = problem.with_evaluator(check_evaluator)
        if check_steps > 0 and feasible:
            sub = refine(checked, best_x, None, maxiter=check_steps, gradient="finite-difference", step=step)
            n_evaluations += sub.n_evaluations
            if sub.improved:  # better by the check method: the check method is the truth
                best_x = sub.refined_x
                best = problem.evaluate_metrics(best_x[None, :])
                feasible = bool(best["evaluated"][0] and np.all(best["G"][0] <= 0.0))
                improved = True
                message += f"; {check_method} polish: {sub.message}"
        both = checked.evaluate_metrics(np.vstack([x0, best_x]))
        p_ga_check, p_ref_check = (float(v) for v in both["p_v"])

    return RefineResult(
        ga_design=problem.to_design(x0),
        refined_design=problem.to_design(best_x),
        ga_x=x0,
        refined_x=best_x,
        method=_method_name(problem.evaluator),
        p_v_ga=p_v_ga,
        p_v_refined=float(best["p_v"][0]),
        objective_ga=objective_ga,
        objective_refined=float(best["objective"][0]),
        check_method=check_method,
        p_v_ga_check=p_ga_check,
        p_v_refined_check=p_ref_check,
        feasible=feasible,
        improved=improved,
        gradient=mode,
        n_iter=n_iter,
        n_evaluations=n_evaluations,
        message=message,
        elapsed_s=time.perf_counter() - start,
    )
