"""pymoo problems for the reference toolbox's studies, vectorised over the population.

Decision vector (only the blocks of the chosen toolbox are present, in this order):

* plant ``P``: R (m), AR = R / D (-);
* control ``C``: farm level B, K (N s/m, N/m) or device level B_1..B_n, K_1..K_n;
* layout ``L``: x_2..x_n, y_2..y_n (m); device 1 stays at the origin. With
  ``layout_encoding="grid"`` the layout block is instead a staggered grid plus small per-device
  offsets (:class:`~wecviz.optimize.grid_encoding.GridEncoding`), feasible by construction:
  the encoding for farms of 20-50 devices.

Variables that are not optimised come from a baseline :class:`~wecviz.design.FarmDesign`.
Bounds are the seed paper's Table 1 (:data:`wecviz.design.PAPER_BOUNDS`). Inequality
constraints ``G <= 0`` (in this column order):

* draft: ``D_min - R/AR`` and ``R/AR - D_max`` (m);
* spacing for every pair p < q: ``2R + s_d - l_pq`` (m);
* optional heave: ``max_i Hs-amplitude_i / D - limit`` (-), from the evaluator;
* optional relative heave: ``max_i Hs(xi_i - eta_I,i) / D - limit`` (-), the motion relative to the
  incident wave at the device (submergence and emergence), from the evaluator;
* optional PTO stroke: ``max_i Hs-stroke_i - limit`` (m), from the evaluator;
* optional per-device power: ``P_i / P_limit - 1`` (-) for each device.

The objective is maximised (pymoo minimises ``F = -objective``): p_v (kW/m^3), the
delivered farm power (W) or AEP (MWh). Under the toolbox bookkeeping
(``bookkeeping="toolbox"``, :mod:`wecviz.bookkeeping`) p_v is the toolbox's
(``p_v_toolbox_kw_per_m3``: the paper's P over n pi R^2 2D) and the farm power the paper's P
itself (``objective_toolbox_mw``, MW); AEP has no toolbox counterpart. Individuals that violate a geometric
constraint are not sent to the evaluator (their objective is set to a large
penalty; pymoo ranks by constraint violation first), which keeps overlapping
cylinders out of the hydrodynamics.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from pymoo.core.problem import Problem

from wecviz.arrays import array_namespace, as_array
from wecviz.bookkeeping import PHYSICAL, Bookkeeping, get_bookkeeping
from wecviz.design import FIXED_PTO_DAMPING, FIXED_PTO_STIFFNESS, PAPER_BOUNDS, DesignBounds, FarmDesign
from wecviz.optimize.grid_encoding import GridEncoding

__all__ = [
    "CONTROL_LEVELS",
    "LAYOUT_ENCODINGS",
    "OBJECTIVES",
    "PENALTY",
    "STUDIES",
    "TOOLBOXES",
    "FarmProblem",
    "Population",
    "StudySpec",
    "geometric_constraints",
    "make_problem",
    "study_spec",
]

TOOLBOXES: tuple[str, ...] = ("P", "C", "L", "LP", "PC", "PCL")
"""The reference toolbox's combinations of plant (P), control (C) and layout (L)."""

CONTROL_LEVELS: tuple[str, ...] = ("farm", "device")
"""Farm level: one (B, K) for all devices; device level: (B_i, K_i) per device."""

OBJECTIVES: tuple[str, ...] = ("p_v", "farm_power", "aep")
"""Maximised objectives: p_v (kW/m^3), delivered farm power (W), AEP (MWh)."""

_METRIC_OF: dict[tuple[str, bool], str] = {
    ("p_v", False): "p_v_kw_per_m3",
    ("farm_power", False): "farm_power_delivered_w",
    ("aep", False): "aep_mwh",
    ("p_v", True): "p_v_toolbox_kw_per_m3",
    ("farm_power", True): "objective_toolbox_mw",
}
"""(objective, booked as the toolbox) -> the PopulationMetrics field maximised."""
LAYOUT_ENCODINGS: tuple[str, ...] = ("xy", "grid")
"""Layout variables: per-device x, y (the paper's) or grid plus offsets (scales to 20-50 devices)."""

PENALTY: float = 1.0e30
"""F assigned to individuals that are not evaluated (geometrically infeasible) or whose evaluation failed."""


@dataclass(frozen=True)
class StudySpec:
    """Which variables are optimised.

    Attributes:
        toolbox: one of :data:`TOOLBOXES`.
        control: ``"farm"`` or ``"device"`` (only used when the toolbox includes C).
        pto_damping, pto_stiffness: control used when C is not optimised (N s/m, N/m);
            ``None`` keeps the baseline design's.
        name: label used in reports (``"I"``, ``"II"``, ``"III"`` or the toolbox).
    """

    toolbox: str
    control: str = "farm"
    pto_damping: float | None = None
    pto_stiffness: float | None = None
    name: str = ""

    def __post_init__(self) -> None:
        if self.toolbox not in TOOLBOXES:
            raise ValueError(f"toolbox: {self.toolbox!r} is not one of {', '.join(TOOLBOXES)}")
        if self.control not in CONTROL_LEVELS:
            raise ValueError(f"control: {self.control!r} is not one of {', '.join(CONTROL_LEVELS)}")
        if not self.name:
            object.__setattr__(
                self, "name", self.toolbox if "C" not in self.toolbox else f"{self.toolbox}-{self.control}"
            )

    @property
    def plant(self) -> bool:
        return "P" in self.toolbox

    @property
    def has_control(self) -> bool:
        return "C" in self.toolbox

    @property
    def layout(self) -> bool:
        return "L" in self.toolbox


STUDIES: dict[str, StudySpec] = {
    "I": StudySpec("LP", "farm", FIXED_PTO_DAMPING, FIXED_PTO_STIFFNESS, name="I"),
    "II": StudySpec("PCL", "farm", name="II"),
    "III": StudySpec("PCL", "device", name="III"),
}
"""The seed paper's studies: I = plant + layout with fixed control (K = -5e3 N/m, B = 5e5 N s/m);
II = plant + farm-level control + layout; III = plant + device-level control + layout."""


def study_spec(study: str, control: str | None = None) -> StudySpec:
    """A study by name: ``"I"``, ``"II"``, ``"III"`` or a toolbox (``"LP"``, ``"PCL"``, ...).

    ``control`` ("farm"/"device") applies to toolboxes with C; for I/II/III it must agree or be None.
    A toolbox without C keeps the baseline's control (Study I's fixed control by default).
    """
    key = study.strip().upper()
    if key in STUDIES:
        spec = STUDIES[key]
        if control is not None and spec.has_control and control != spec.control:
            raise ValueError(f"control: study {key} uses {spec.control}-level control, got {control!r}")
        return spec
    if key in TOOLBOXES:
        return StudySpec(key, control or "farm")
    raise ValueError(f"study: {study!r} is not one of {', '.join([*STUDIES, *TOOLBOXES])}")


class PopulationEvaluator(Protocol):
    """What the problems need from :class:`wecviz.evaluate.FarmEvaluator`."""

    def evaluate_population(self, radius, draft, x, y, pto_damping, pto_stiffness) -> Any: ...


@dataclass(frozen=True)
class Population:
    """Decoded designs: radius, draft (P,) in m; x, y (P, n) in m; pto_damping (P, n) N s/m; pto_stiffness (P, n) N/m."""

    radius: np.ndarray
    draft: np.ndarray
    x: np.ndarray
    y: np.ndarray
    pto_damping: np.ndarray
    pto_stiffness: np.ndarray

    def __len__(self) -> int:
        return len(self.radius)

    def take(self, index: np.ndarray) -> Population:
        """The sub-population at ``index`` (boolean mask or integer indices)."""
        return Population(
            *(
                np.asarray(a)[index]
                for a in (self.radius, self.draft, self.x, self.y, self.pto_damping, self.pto_stiffness)
            )
        )

    def as_kwargs(self) -> dict[str, np.ndarray]:
        """Keyword arguments of ``FarmEvaluator.evaluate_population``."""
        return {
            "radius": self.radius,
            "draft": self.draft,
            "x": self.x,
            "y": self.y,
            "pto_damping": self.pto_damping,
            "pto_stiffness": self.pto_stiffness,
        }


def geometric_constraints(radius: Any, draft: Any, x: Any, y: Any, bounds: DesignBounds = PAPER_BOUNDS) -> Any:
    """Draft and spacing constraint values (m), ``<= 0`` when satisfied (numpy or torch).

    Args:
        radius, draft: (P,) in m; x, y: (P, n) in m.

    Returns:
        (P, 2 + n (n - 1) / 2): ``[D_min - D, D - D_max, 2R + s_d - l_pq for p < q]``.
    """
    xp = array_namespace(radius, draft, x, y)
    radius, draft = as_array(xp, radius) * 1.0, as_array(xp, draft) * 1.0
    x, y = as_array(xp, x) * 1.0, as_array(xp, y) * 1.0
    if x.ndim == 1:
        x, y = x[None, :], y[None, :]
    n = x.shape[1]
    p, q = np.triu_indices(n, k=1)
    if xp is not np:
        p, q = xp.as_tensor(p), xp.as_tensor(q)
    dist = xp.sqrt((x[:, q] - x[:, p]) ** 2 + (y[:, q] - y[:, p]) ** 2)
    spacing = bounds.min_spacing(radius)[:, None] - dist
    d_lo, d_hi = bounds.draft
    return (
        xp.concatenate([(d_lo - draft)[:, None], (draft - d_hi)[:, None], spacing], 1)
        if xp is np
        else xp.cat([(d_lo - draft)[:, None], (draft - d_hi)[:, None], spacing], 1)
    )


def _constant(xp: Any, value: Any, P: int) -> Any:
    """``value`` (scalar or (n,)) repeated over P designs, in namespace xp (float64)."""
    arr = np.tile(np.asarray(value, dtype=float), (P,) + (1,) * np.ndim(value))
    return as_array(xp, arr)


def _hstack(xp: Any, parts: list[Any]) -> Any:
    return np.concatenate(parts, axis=1) if xp is np else xp.cat(parts, 1)


class FarmProblem(Problem):
    """A study as a vectorised pymoo problem over FarmDesign variables.

    Args:
        evaluator: anything with ``evaluate_population`` (normally ``FarmEvaluator``).
        spec: a :class:`StudySpec` (or a study name for :func:`study_spec`).
        baseline: supplies the variables that are not optimised (and n, depth, beta);
            default: the ``near-symmetrical`` prescribed layout with R = 3 m, D = 0.5 m and the
            spec's control (Study I's fixed control if the spec names none).
        objective: one of :data:`OBJECTIVES`.
        heave_limit: optional limit on max significant heave amplitude / draft (-).
        relative_heave_limit: optional limit on max significant relative heave / draft (-).
        stroke_limit_m: optional limit on the max significant PTO stroke (m).
        device_power_limit_w: optional limit on each device's delivered mean power (W).
        bounds: variable bounds (default: the paper's Table 1).
        bookkeeping: ``"physical"`` (default) or ``"toolbox"`` (or a
            :class:`~wecviz.bookkeeping.Bookkeeping`): the objective as the reference toolbox books
            it; the evaluator must have been built with the same bookkeeping.
        layout_encoding: one of :data:`LAYOUT_ENCODINGS` (used when the spec optimises the layout).
    """

    def __init__(
        self,
        evaluator: PopulationEvaluator,
        spec: StudySpec | str = "III",
        baseline: FarmDesign | None = None,
        objective: str = "p_v",
        heave_limit: float | None = None,
        device_power_limit_w: float | None = None,
        bounds: DesignBounds = PAPER_BOUNDS,
        relative_heave_limit: float | None = None,
        stroke_limit_m: float | None = None,
        bookkeeping: str | Bookkeeping = "physical",
        layout_encoding: str = "xy",
    ) -> None:
        spec = study_spec(spec) if isinstance(spec, str) else spec
        if layout_encoding not in LAYOUT_ENCODINGS:
            raise ValueError(f"layout_encoding: {layout_encoding!r} is not one of {', '.join(LAYOUT_ENCODINGS)}")
        if objective not in OBJECTIVES:
            raise ValueError(f"objective: {objective!r} is not one of {', '.join(OBJECTIVES)}")
        self.bookkeeping = get_bookkeeping(bookkeeping)
        booked = self.bookkeeping != PHYSICAL
        if (objective, booked) not in _METRIC_OF:
            raise ValueError(f"objective: {objective!r} has no toolbox bookkeeping; choose p_v or farm_power")
        evaluator_bookkeeping = getattr(evaluator, "bookkeeping", PHYSICAL)
        if booked and evaluator_bookkeeping != self.bookkeeping:
            raise ValueError("bookkeeping: the evaluator does not book the objective as the problem asks; "
                             "build it with FarmEvaluator(site, ..., bookkeeping=...) of the same value")
        self.objective_metric = _METRIC_OF[objective, booked]
        if heave_limit is not None and not heave_limit > 0:
            raise ValueError(f"heave_limit: must be > 0, got {heave_limit!r}")
        if relative_heave_limit is not None and not relative_heave_limit > 0:
            raise ValueError(f"relative_heave_limit: must be > 0, got {relative_heave_limit!r}")
        if stroke_limit_m is not None and not stroke_limit_m > 0:
            raise ValueError(f"stroke_limit_m: must be > 0 m, got {stroke_limit_m!r}")
        if device_power_limit_w is not None and not device_power_limit_w > 0:
            raise ValueError(f"device_power_limit_w: must be > 0 W, got {device_power_limit_w!r}")
        if baseline is None:
            baseline = FarmDesign.from_layout(
                "near-symmetrical",
                pto_damping=FIXED_PTO_DAMPING if spec.pto_damping is None else spec.pto_damping,
                pto_stiffness=FIXED_PTO_STIFFNESS if spec.pto_stiffness is None else spec.pto_stiffness,
            )
        if spec.pto_damping is not None and not spec.has_control:
            baseline = baseline.replace(pto_damping=(spec.pto_damping,) * baseline.n)
        if spec.pto_stiffness is not None and not spec.has_control:
            baseline = baseline.replace(pto_stiffness=(spec.pto_stiffness,) * baseline.n)
        if spec.layout and (baseline.x[0] != 0.0 or baseline.y[0] != 0.0):
            raise ValueError("baseline: device 1 must sit at the origin when the layout is optimised")
        self.evaluator = evaluator
        self.spec = spec
        self.baseline = baseline
        self.objective = objective
        self.heave_limit = heave_limit
        self.relative_heave_limit = relative_heave_limit
        self.stroke_limit_m = stroke_limit_m
        self.device_power_limit_w = device_power_limit_w
        self.design_bounds = bounds
        self.n_devices = n = baseline.n
        self.grid_encoding = GridEncoding(n, bounds) if spec.layout and layout_encoding == "grid" else None
        self.layout_encoding = layout_encoding if spec.layout else "xy"

        names: list[str] = []
        lo: list[float] = []
        hi: list[float] = []

        def add(name: str, rng: tuple[float, float]) -> None:
            names.append(name)
            lo.append(rng[0])
            hi.append(rng[1])

        if spec.plant:
            add("radius", bounds.radius)
            add("aspect_ratio", bounds.aspect_ratio)
        if spec.has_control:
            if spec.control == "farm":
                add("pto_damping", bounds.pto_damping)
                add("pto_stiffness", bounds.pto_stiffness)
            else:
                for i in range(n):
                    add(f"pto_damping[{i}]", bounds.pto_damping)
                for i in range(n):
                    add(f"pto_stiffness[{i}]", bounds.pto_stiffness)
        if self.grid_encoding is not None:
            for name, rng in self.grid_encoding.variables:
                add(name, rng)
        elif spec.layout:
            for i in range(1, n):
                add(f"x[{i}]", bounds.x_range(n))
            for i in range(1, n):
                add(f"y[{i}]", bounds.y_range(n))
        self.variable_names: tuple[str, ...] = tuple(names)

        n_pairs = n * (n - 1) // 2
        self.n_geometric = 2 + n_pairs
        self.constraint_names: tuple[str, ...] = (
            "draft_min",
            "draft_max",
            *(f"spacing[{p},{q}]" for p, q in zip(*np.triu_indices(n, k=1))),
            *(("heave_over_draft",) if heave_limit is not None else ()),
            *(("relative_heave_over_draft",) if relative_heave_limit is not None else ()),
            *(("pto_stroke",) if stroke_limit_m is not None else ()),
            *((f"device_power[{i}]" for i in range(n)) if device_power_limit_w is not None else ()),
        )
        super().__init__(
            n_var=len(names), n_obj=1, n_ieq_constr=len(self.constraint_names), xl=np.array(lo), xu=np.array(hi)
        )

    # ------------------------------------------------------------- encoding
    def decode(self, X: Any) -> Population:
        """Decision vectors (P, n_var) -> designs (numpy in -> numpy out; torch stays torch for autograd)."""
        xp = array_namespace(X)
        X = np.atleast_2d(np.asarray(X, dtype=float)) if xp is np else (X if X.ndim == 2 else X[None, :])
        P, n, b = X.shape[0], self.n_devices, self.baseline
        col = 0
        if self.spec.plant:
            radius = X[:, 0] * 1.0
            draft = radius / X[:, 1]
            col = 2
        else:
            radius, draft = _constant(xp, b.radius, P), _constant(xp, b.draft, P)
        damping, stiffness = _constant(xp, b.pto_damping, P), _constant(xp, b.pto_stiffness, P)
        if self.spec.has_control:
            ones = _constant(xp, np.ones(n), P)
            if self.spec.control == "farm":
                damping = X[:, col : col + 1] * ones
                stiffness = X[:, col + 1 : col + 2] * ones
                col += 2
            else:
                damping, stiffness = X[:, col : col + n] * 1.0, X[:, col + n : col + 2 * n] * 1.0
                col += 2 * n
        if self.grid_encoding is not None:
            if xp is not np:
                raise ValueError("layout_encoding: the grid encoding is numpy only (no autograd); use 'xy'")
            x, y = self.grid_encoding.positions(X[:, col:], radius)
        elif self.spec.layout:
            zero = _constant(xp, [0.0], P)
            x = _hstack(xp, [zero, X[:, col : col + n - 1]])
            y = _hstack(xp, [zero, X[:, col + n - 1 : col + 2 * (n - 1)]])
        else:
            x, y = _constant(xp, b.x, P), _constant(xp, b.y, P)
        return Population(radius, draft, x, y, damping, stiffness)

    def encode(self, design: FarmDesign) -> np.ndarray:
        """A design -> its decision vector (n_var,); the non-optimised fields are ignored.

        Farm-level control takes device 1's (B, K); the layout takes devices 2..n relative to
        the design's frame (device 1 must sit at the origin).
        """
        if design.n != self.n_devices:
            raise ValueError(f"design: has {design.n} devices, the problem has {self.n_devices}")
        if self.grid_encoding is not None:
            raise ValueError("design: the grid encoding cannot encode an arbitrary layout; use layout_encoding='xy'")
        out: list[float] = []
        if self.spec.plant:
            out += [design.radius, design.aspect_ratio]
        if self.spec.has_control:
            if self.spec.control == "farm":
                out += [design.pto_damping[0], design.pto_stiffness[0]]
            else:
                out += [*design.pto_damping, *design.pto_stiffness]
        if self.spec.layout:
            out += [*design.x[1:], *design.y[1:]]
        return np.array(out, dtype=float)

    def to_design(self, x: np.ndarray) -> FarmDesign:
        """A decision vector (n_var,) -> FarmDesign (depth and beta from the baseline)."""
        pop = self.decode(np.asarray(x, dtype=float)[None, :])
        return FarmDesign(
            radius=float(pop.radius[0]),
            draft=float(pop.draft[0]),
            x=pop.x[0],
            y=pop.y[0],
            pto_damping=pop.pto_damping[0],
            pto_stiffness=pop.pto_stiffness[0],
            depth=self.baseline.depth,
            beta=self.baseline.beta,
        )

    # ----------------------------------------------------------- evaluation
    def geometric_constraints(self, X: np.ndarray) -> np.ndarray:
        """Draft and spacing constraints (P, 2 + n(n-1)/2) in m for decision vectors X."""
        pop = self.decode(X)
        return geometric_constraints(pop.radius, pop.draft, pop.x, pop.y, self.design_bounds)

    def with_evaluator(self, evaluator: PopulationEvaluator) -> FarmProblem:
        """The same problem evaluated by another evaluator (e.g. ms for a check)."""
        other = copy.copy(self)
        other.evaluator = evaluator
        return other

    def evaluate_metrics(self, X: np.ndarray, force: bool = False) -> dict[str, np.ndarray]:
        """Objective, p_v and constraints for decision vectors X (P, n_var).

        Args:
            X: (P, n_var) decision vectors.
            force: also evaluate designs that violate the draft or spacing constraints, as long as
                they are physical (cylinders do not overlap, 0 < D < depth): the refinement needs
                values just outside the feasible set.

        Returns a dict with ``objective`` (P,) (maximised; ``nan`` where not evaluated),
        ``p_v`` (P,) kW/m^3, ``G`` (P, n_ieq_constr) and ``evaluated`` (P,) bool.
        """
        X = np.atleast_2d(np.asarray(X, dtype=float))
        pop = self.decode(X)
        P = len(pop)
        g_geo = geometric_constraints(pop.radius, pop.draft, pop.x, pop.y, self.design_bounds)
        if force:
            gap = self.design_bounds.min_gap
            ok = np.all(g_geo[:, 2:] < gap, axis=1) & (pop.draft > 0) & (pop.draft < self.baseline.depth)
        else:
            ok = np.all(g_geo <= 0.0, axis=1)
        objective = np.full(P, np.nan)
        p_v = np.full(P, np.nan)
        extra: list[np.ndarray] = []
        motion = {name: np.full(P, np.nan) for name, _ in self._motion_limits()}
        device_power = np.full((P, self.n_devices), np.nan)
        if np.any(ok):
            metrics = self.evaluator.evaluate_population(**pop.take(ok).as_kwargs())
            p_v[ok] = np.asarray(metrics.p_v_kw_per_m3, dtype=float)
            objective[ok] = self._objective_of(metrics)
            for name, _ in self._motion_limits():
                motion[name][ok] = np.asarray(getattr(metrics, name), dtype=float)
            if self.device_power_limit_w is not None:
                device_power[ok] = _device_power(metrics)
        for name, limit in self._motion_limits():
            g = motion[name] - limit
            extra.append(np.where(np.isfinite(g), g, 0.0)[:, None])
        if self.device_power_limit_w is not None:
            g = device_power / self.device_power_limit_w - 1.0
            extra.append(np.where(np.isfinite(g), g, 0.0))
        G = np.column_stack([g_geo, *extra]) if extra else g_geo
        return {"objective": objective, "p_v": p_v, "G": G, "evaluated": ok}

    def _motion_limits(self) -> list[tuple[str, float]]:
        """(metric name, limit) of the motion constraints that are set, in constraint order."""
        limits = (("max_significant_heave_over_draft", self.heave_limit),
                  ("max_significant_relative_heave_over_draft", self.relative_heave_limit),
                  ("max_significant_pto_stroke_m", self.stroke_limit_m))
        return [(name, limit) for name, limit in limits if limit is not None]

    def supports_autograd(self) -> bool:
        """Whether the evaluator differentiates every variable (a torch path through sm-mbe).

        ``FarmEvaluator.evaluate_tensors`` differentiates the control for every method, but the
        plant and layout only through torch surrogate terms, so only ``sm-mbe`` qualifies (an
        evaluator attribute ``differentiable`` overrides this, e.g. for torch test terms). The
        torch path books physically, so a toolbox-booked problem has none (finite differences).
        """
        if self.bookkeeping != PHYSICAL or self.grid_encoding is not None:
            return False
        has_path = callable(getattr(self.evaluator, "evaluate_tensors", None))
        flag = getattr(self.evaluator, "differentiable", None)
        if flag is not None:
            return has_path and bool(flag)
        return has_path and getattr(self.evaluator, "method", "") == "sm-mbe"

    def value_and_grad(self, x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """Objective, constraints and their gradients at one decision vector, by torch autograd.

        Returns:
            (objective, G (n_constr,), d objective / dx (n_var,), dG / dx (n_constr, n_var)).
        """
        import torch

        if self.bookkeeping != PHYSICAL:
            raise ValueError("bookkeeping: the torch gradient path books physically; polish a toolbox-booked "
                             "problem by finite differences")
        xt = torch.tensor(np.asarray(x, dtype=float), dtype=torch.float64, requires_grad=True)
        pop = self.decode(xt[None, :])
        core = self.evaluator.evaluate_tensors(pop.radius, pop.draft, pop.x, pop.y, pop.pto_damping, pop.pto_stiffness)
        heavy = [core[self.objective_metric].reshape(1)]
        for name, limit in self._motion_limits():
            heavy.append(core[name].reshape(1) - limit)
        if self.device_power_limit_w is not None:
            eta = float(self.evaluator.efficiencies.total)
            heavy.append(eta * core["device_power_w"].reshape(-1) / self.device_power_limit_w - 1.0)
        heavy_t = torch.cat(heavy)
        m = heavy_t.shape[0]
        if m == 1:
            (g,) = torch.autograd.grad(heavy_t[0], xt, allow_unused=True)
            grads = (torch.zeros_like(xt) if g is None else g)[None, :]
        else:
            try:  # all rows of the Jacobian in one vectorised backward pass
                (grads,) = torch.autograd.grad(
                    heavy_t,
                    xt,
                    grad_outputs=torch.eye(m, dtype=heavy_t.dtype),
                    retain_graph=True,
                    is_grads_batched=True,
                    allow_unused=True,
                )
            except RuntimeError:  # an op without a batching rule: one backward pass per row
                rows = []
                for i in range(m):
                    (g,) = torch.autograd.grad(heavy_t[i], xt, retain_graph=i + 1 < m, allow_unused=True)
                    rows.append(torch.zeros_like(xt) if g is None else g)
                grads = torch.stack(rows)
            if grads is None:
                grads = torch.zeros(m, xt.shape[0], dtype=torch.float64)
        heavy_grad = grads.detach().numpy()
        heavy_val = heavy_t.detach().numpy()

        def geo(v):
            p = self.decode(v[None, :])
            return geometric_constraints(p.radius, p.draft, p.x, p.y, self.design_bounds)[0]

        xg = torch.tensor(np.asarray(x, dtype=float), dtype=torch.float64)
        g_geo = geo(xg).numpy()
        j_geo = torch.autograd.functional.jacobian(geo, xg).numpy()  # small graph: the loop is cheapest
        G = np.concatenate([g_geo, heavy_val[1:]])
        dG = np.vstack([j_geo, heavy_grad[1:]])
        return float(heavy_val[0]), G, heavy_grad[0], dG

    def _objective_of(self, metrics: Any) -> np.ndarray:
        value = getattr(metrics, self.objective_metric, None)
        if value is None:
            raise ValueError(f"objective {self.objective!r}: the evaluator's PopulationMetrics has no "
                             f"{self.objective_metric} field")
        return np.asarray(value, dtype=float)

    def _evaluate(self, X, out, *args, **kwargs):
        res = self.evaluate_metrics(X)
        F = -res["objective"]
        F[~np.isfinite(F)] = PENALTY
        out["F"] = F[:, None]
        out["G"] = res["G"]
        out["p_v"] = res["p_v"]


def _device_power(metrics: Any) -> np.ndarray:
    """Per-device delivered mean power (P, n) in W from PopulationMetrics."""
    for name in ("device_power_delivered_w", "device_power_w"):
        value = getattr(metrics, name, None)
        if value is not None:
            return np.asarray(value, dtype=float)
    raise ValueError("device_power_limit_w: the evaluator's PopulationMetrics has no per-device power field")


def make_problem(
    evaluator: PopulationEvaluator, study: str = "III", control: str | None = None, **kwargs: Any
) -> FarmProblem:
    """Shortcut: ``FarmProblem(evaluator, study_spec(study, control), **kwargs)``."""
    return FarmProblem(evaluator, study_spec(study, control), **kwargs)
