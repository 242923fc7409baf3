"""Baselines from the seed paper's appendix: random feasible layouts and a position sensitivity map.

* :func:`layout_percentile`: the optimum against N random feasible layouts with the same
  plant and control (the paper: 2,500 layouts by MS); reports the optimum's percentile.
* :func:`grid_rank_check`: does the (coarse) frequency grid of a percentile run rank the optimum
  and its first random layouts as a finer grid does (Spearman rho, largest p_v change)?
* :func:`sensitivity_map`: p_v over a grid of positions of one device, the others fixed
  (the paper's Fig. 8, by MS); positions that break the spacing or box constraints are NaN.

Both accept any evaluator with ``evaluate_population`` (normally ``FarmEvaluator(site, "ms")``)
and evaluate in batches. Plots are written with matplotlib's object API (no pyplot state),
so they are safe from worker threads.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wecviz.design import PAPER_BOUNDS, DesignBounds, FarmDesign
from wecviz.files import atomic_path, save_figure
from wecviz.optimize.problems import PopulationEvaluator, geometric_constraints

__all__ = [
    "GridRankCheck",
    "PercentileResult",
    "SensitivityMap",
    "grid_rank_check",
    "layout_percentile",
    "plot_layout",
    "plot_percentile",
    "plot_sensitivity",
    "random_feasible_layouts",
    "sensitivity_map",
]


def random_feasible_layouts(
    n_layouts: int, radius: float, n: int = 5, seed: int | None = 0, bounds: DesignBounds = PAPER_BOUNDS
) -> tuple[np.ndarray, np.ndarray]:
    """Uniformly random layouts in the paper's box satisfying the spacing 2R + s_d (device 1 at the origin).

    Rejection sampling of whole layouts (uniform over the feasible set).

    Returns:
        x, y: (n_layouts, n) in m.
    """
    if n_layouts < 1:
        raise ValueError(f"n_layouts: must be >= 1, got {n_layouts}")
    rng = np.random.default_rng(seed)
    (x_lo, x_hi), (y_lo, y_hi) = bounds.x_range(n), bounds.y_range(n)
    xs, ys = [], []
    have, tries = 0, 0
    while have < n_layouts:
        m = max(256, 4 * (n_layouts - have))
        x = np.zeros((m, n))
        y = np.zeros((m, n))
        x[:, 1:] = rng.uniform(x_lo, x_hi, (m, n - 1))
        y[:, 1:] = rng.uniform(y_lo, y_hi, (m, n - 1))
        g = geometric_constraints(np.full(m, radius), np.full(m, bounds.draft[0]), x, y, bounds)[:, 2:]
        ok = np.all(g <= 0.0, axis=1)
        xs.append(x[ok])
        ys.append(y[ok])
        have += int(ok.sum())
        tries += 1
        if tries > 1000:
            raise RuntimeError(f"could not draw {n_layouts} feasible layouts for R = {radius} m")
    return np.concatenate(xs)[:n_layouts], np.concatenate(ys)[:n_layouts]


def _evaluate_layouts(
    evaluator: PopulationEvaluator, design: FarmDesign, x: np.ndarray, y: np.ndarray, batch: int
) -> np.ndarray:
    """p_v (kW/m^3) of the design's plant and control at each layout (N, n)."""
    N = len(x)
    out = np.empty(N)
    for s in range(0, N, batch):
        e = min(N, s + batch)
        m = e - s
        metrics = evaluator.evaluate_population(
            radius=np.full(m, design.radius),
            draft=np.full(m, design.draft),
            x=x[s:e],
            y=y[s:e],
            pto_damping=np.tile(design.pto_damping, (m, 1)),
            pto_stiffness=np.tile(design.pto_stiffness, (m, 1)),
        )
        out[s:e] = np.asarray(metrics.p_v_kw_per_m3, dtype=float)
    return out


def _n_omega(evaluator: PopulationEvaluator) -> int | None:
    """Frequencies of the evaluator's grid (None for an evaluator without one)."""
    omega = getattr(evaluator, "omega", None)
    return None if omega is None else int(np.size(omega))


def _checkpoint_key(evaluator: PopulationEvaluator, design: FarmDesign) -> np.ndarray:
    """What a layout's p_v depends on besides the layout: plant, control and the evaluator's frequencies."""
    omega = np.asarray(getattr(evaluator, "omega", ()), dtype=float).ravel()
    return np.concatenate([[design.radius, design.draft], design.pto_damping, design.pto_stiffness, omega])


def _evaluate_layouts_resumable(
    evaluator: PopulationEvaluator,
    design: FarmDesign,
    x: np.ndarray,
    y: np.ndarray,
    batch: int,
    checkpoint: str | Path | None = None,
    progress: Any = None,
) -> np.ndarray:
    """p_v (kW/m^3) at each layout (N, n), saved to ``checkpoint`` after every batch.

    The checkpoint (``.npz``, written atomically) holds ``key`` (plant, control, frequencies),
    ``x``, ``y`` (the layouts, m) and ``p_v_random`` (their p_v, NaN where not yet evaluated).

    A rerun reuses every saved layout that is row for row the same as one asked for, with the same
    plant, control and frequencies, so a longer run of the same generator and seed only evaluates
    the layouts it adds.
    """
    p_v = np.full(len(x), np.nan)
    key = _checkpoint_key(evaluator, design)
    ckpt = Path(checkpoint) if checkpoint is not None else None
    if ckpt is not None:
        ckpt.parent.mkdir(parents=True, exist_ok=True)
        if ckpt.exists():
            with np.load(ckpt) as saved:
                if saved["key"].shape == key.shape and np.array_equal(saved["key"], key):
                    m = min(len(x), len(saved["x"]))
                    same = np.all(saved["x"][:m] == x[:m], axis=1) & np.all(saved["y"][:m] == y[:m], axis=1)
                    p_v[:m][same] = saved["p_v_random"][:m][same]
    missing = np.flatnonzero(np.isnan(p_v))
    for s in range(0, missing.size, batch):
        rows = missing[s : s + batch]
        p_v[rows] = _evaluate_layouts(evaluator, design, x[rows], y[rows], batch)
        if ckpt is not None:
            with atomic_path(ckpt) as tmp, open(tmp, "wb") as fh:  # a file object: savez adds no suffix
                np.savez(fh, key=key, p_v_random=p_v, x=x, y=y)
        if progress is not None:
            progress(int(np.sum(np.isfinite(p_v))), len(x))
    return p_v


@dataclass
class PercentileResult:
    """The optimum vs random feasible layouts (same plant and control).

    Attributes:
        p_v_optimum: the optimum's p_v (kW/m^3) by ``method``.
        p_v_random: (N,) p_v of the random layouts (kW/m^3).
        x_random, y_random: (N, n) the random layouts (m).
        percentile: percentage of random layouts with p_v strictly below the optimum's.
        p90, p99: the 90th and 99th percentiles of ``p_v_random`` (kW/m^3).
        method: evaluator method; n_omega: its frequencies (None if it has no grid);
        design: the optimum; elapsed_s: wall time (s).
    """

    p_v_optimum: float
    p_v_random: np.ndarray
    x_random: np.ndarray
    y_random: np.ndarray
    percentile: float
    p90: float
    p99: float
    method: str
    n_omega: int | None
    design: FarmDesign
    elapsed_s: float = 0.0
    seed: int | None = 0

    def to_dict(self) -> dict[str, Any]:
        r = self.p_v_random
        return {
            "p_v_optimum_kw_per_m3": self.p_v_optimum,
            "percentile": self.percentile,
            "p90_kw_per_m3": self.p90,
            "p99_kw_per_m3": self.p99,
            "n_layouts": int(r.size),
            "p_v_random_min": float(r.min()),
            "p_v_random_median": float(np.median(r)),
            "p_v_random_max": float(r.max()),
            "method": self.method,
            "n_omega": self.n_omega,
            "seed": self.seed,
            "elapsed_s": self.elapsed_s,
            "design": self.design.to_dict(),
        }


def layout_percentile(
    evaluator: PopulationEvaluator,
    design: FarmDesign,
    n_layouts: int = 2500,
    seed: int | None = 0,
    batch: int = 250,
    checkpoint: str | Path | None = None,
    progress: Any = None,
) -> PercentileResult:
    """Percentile of ``design``'s p_v among ``n_layouts`` random feasible layouts with its plant and control.

    Args:
        checkpoint: optional ``.npz`` file updated (atomically) after every batch; a rerun with the
            same plant, control, frequencies and seed resumes from it, and a rerun with more layouts
            evaluates only the ones added (while the generator draws the same first layouts: it does
            for up to 64 layouts, whose draws come in the same blocks of 256).
        progress: optional callable ``progress(done, total)`` after each batch.
    """
    start = time.perf_counter()
    x, y = random_feasible_layouts(n_layouts, design.radius, design.n, seed)
    p_random = _evaluate_layouts_resumable(evaluator, design, x, y, batch, checkpoint, progress)
    p_opt = float(_evaluate_layouts(evaluator, design, np.array([design.x]), np.array([design.y]), 1)[0])
    return PercentileResult(
        p_v_optimum=p_opt,
        p_v_random=p_random,
        x_random=x,
        y_random=y,
        percentile=float(100.0 * np.mean(p_random < p_opt)),
        p90=float(np.percentile(p_random, 90)),
        p99=float(np.percentile(p_random, 99)),
        method=str(getattr(evaluator, "method", "?")),
        n_omega=_n_omega(evaluator),
        design=design,
        elapsed_s=time.perf_counter() - start,
        seed=seed,
    )


@dataclass
class GridRankCheck:
    """The optimum and the first random layouts of a percentile run on its grid and on a finer one.

    Attributes:
        p_v_coarse, p_v_fine: (k + 1,) p_v (kW/m^3) on the two grids, the optimum first.
        n_omega_coarse, n_omega_fine: frequencies of the two grids (None: an evaluator without a grid).
        spearman_rho: Spearman rank correlation of ``p_v_coarse`` and ``p_v_fine``.
        max_relative_change: the largest |p_v_coarse - p_v_fine| / p_v_fine.
        optimum_rank_coarse, optimum_rank_fine: the optimum's place on each grid (1 = best).
        method: evaluator method; elapsed_s: wall time of the fine evaluations (s).
    """

    p_v_coarse: np.ndarray
    p_v_fine: np.ndarray
    n_omega_coarse: int | None
    n_omega_fine: int | None
    spearman_rho: float
    max_relative_change: float
    optimum_rank_coarse: int
    optimum_rank_fine: int
    method: str
    elapsed_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "n_layouts": int(self.p_v_fine.size - 1),
            "n_omega_coarse": self.n_omega_coarse,
            "n_omega_fine": self.n_omega_fine,
            "p_v_coarse_kw_per_m3": self.p_v_coarse.tolist(),
            "p_v_fine_kw_per_m3": self.p_v_fine.tolist(),
            "spearman_rho": self.spearman_rho,
            "max_relative_change": self.max_relative_change,
            "optimum_rank_coarse": self.optimum_rank_coarse,
            "optimum_rank_fine": self.optimum_rank_fine,
            "method": self.method,
            "elapsed_s": self.elapsed_s,
        }


def grid_rank_check(
    fine_evaluator: PopulationEvaluator,
    percentile: PercentileResult,
    n_layouts: int,
    checkpoint: str | Path | None = None,
    progress: Any = None,
) -> GridRankCheck:
    """Re-evaluate the optimum and the first ``n_layouts`` random layouts of ``percentile`` with ``fine_evaluator``.

    ``percentile`` was computed on a coarser frequency grid; the check says whether that grid ranks
    the layouts as the fine one does. Evaluated one layout at a time, each
    saved to ``checkpoint`` (resumable, as :func:`layout_percentile`).
    """
    from scipy.stats import spearmanr

    if not 2 <= n_layouts <= percentile.p_v_random.size:
        raise ValueError(f"n_layouts: must be in [2, {percentile.p_v_random.size}] (the percentile run's), "
                         f"got {n_layouts}")
    start = time.perf_counter()
    design = percentile.design
    x = np.vstack([np.asarray(design.x)[None, :], percentile.x_random[:n_layouts]])
    y = np.vstack([np.asarray(design.y)[None, :], percentile.y_random[:n_layouts]])
    fine = _evaluate_layouts_resumable(fine_evaluator, design, x, y, 1, checkpoint, progress)
    coarse = np.concatenate([[percentile.p_v_optimum], percentile.p_v_random[:n_layouts]])
    return GridRankCheck(
        p_v_coarse=coarse,
        p_v_fine=fine,
        n_omega_coarse=percentile.n_omega,
        n_omega_fine=_n_omega(fine_evaluator),
        spearman_rho=float(spearmanr(coarse, fine).statistic),
        max_relative_change=float(np.max(np.abs(coarse - fine) / np.abs(fine))),
        optimum_rank_coarse=int(1 + np.sum(coarse[1:] > coarse[0])),
        optimum_rank_fine=int(1 + np.sum(fine[1:] > fine[0])),
        method=str(getattr(fine_evaluator, "method", "?")),
        elapsed_s=time.perf_counter() - start,
    )


def plot_percentile(result: PercentileResult, path: str | Path, title: str = "") -> Path:
    """Histogram of the random layouts' p_v with the optimum and the 90th and 99th percentiles marked (PNG)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4), dpi=120)
    ax = fig.subplots()
    ax.hist(result.p_v_random, bins=50, color="#8fb3d9", edgecolor="#3d6a99")
    ax.axvline(result.p90, color="0.4", ls=":", label=f"90th percentile {result.p90:.3f}")
    ax.axvline(result.p99, color="k", ls="--", label=f"99th percentile {result.p99:.3f}")
    ax.axvline(
        result.p_v_optimum,
        color="#c0392b",
        lw=2,
        label=f"optimum {result.p_v_optimum:.3f} ({result.percentile:.1f}th pct)",
    )
    ax.set_xlabel(f"p_v by {result.method} (kW/m$^3$)")
    ax.set_ylabel(f"random feasible layouts (of {result.p_v_random.size})")
    ax.set_title(title or "Optimum vs random feasible layouts (same plant and control)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


@dataclass
class SensitivityMap:
    """p_v over a grid of positions of one device (others fixed).

    Attributes:
        device: index of the moved device (0-based).
        xs, ys: grid coordinates (m), (nx,) and (ny,).
        p_v: (ny, nx) kW/m^3; NaN where the position breaks a spacing or box constraint.
        best_xy: the grid position with the largest p_v (m).
        p_v_design: p_v at the design's own position. method: evaluator method.
    """

    device: int
    xs: np.ndarray
    ys: np.ndarray
    p_v: np.ndarray
    best_xy: tuple[float, float]
    p_v_design: float
    method: str
    design: FarmDesign = field(repr=False, default=None)  # type: ignore[assignment]

    def to_dict(self) -> dict[str, Any]:
        return {
            "device": self.device,
            "best_xy": list(self.best_xy),
            "p_v_best": float(np.nanmax(self.p_v)),
            "p_v_design": self.p_v_design,
            "method": self.method,
            "nx": int(self.xs.size),
            "ny": int(self.ys.size),
            "distance_to_best_m": float(
                np.hypot(self.best_xy[0] - self.design.x[self.device], self.best_xy[1] - self.design.y[self.device])
            ),
        }


def sensitivity_map(
    evaluator: PopulationEvaluator,
    design: FarmDesign,
    device: int = 1,
    half_width: float = 30.0,
    n_grid: int = 21,
    batch: int = 250,
    bounds: DesignBounds = PAPER_BOUNDS,
) -> SensitivityMap:
    """Evaluate p_v with device ``device`` moved over a square grid of half-width ``half_width`` (m) around it."""
    if not 0 <= device < design.n:
        raise ValueError(f"device: must be in [0, {design.n - 1}], got {device}")
    if n_grid < 2:
        raise ValueError(f"n_grid: must be >= 2, got {n_grid}")
    x0, y0 = design.x[device], design.y[device]
    xs = np.linspace(x0 - half_width, x0 + half_width, n_grid)
    ys = np.linspace(y0 - half_width, y0 + half_width, n_grid)
    XX, YY = np.meshgrid(xs, ys)
    m = XX.size
    x = np.tile(design.x, (m, 1))
    y = np.tile(design.y, (m, 1))
    x[:, device] = XX.ravel()
    y[:, device] = YY.ravel()
    g = geometric_constraints(np.full(m, design.radius), np.full(m, design.draft), x, y, bounds)[:, 2:]
    (x_lo, x_hi), (y_lo, y_hi) = bounds.x_range(design.n), bounds.y_range(design.n)
    ok = (
        np.all(g <= 0.0, axis=1)
        & (x[:, device] >= x_lo)
        & (x[:, device] <= x_hi)
        & (y[:, device] >= y_lo)
        & (y[:, device] <= y_hi)
    )
    p_v = np.full(m, np.nan)
    if np.any(ok):
        p_v[ok] = _evaluate_layouts(evaluator, design, x[ok], y[ok], batch)
    grid = p_v.reshape(XX.shape)
    if np.any(np.isfinite(grid)):
        i = int(np.nanargmax(p_v))
        best = (float(XX.ravel()[i]), float(YY.ravel()[i]))
    else:
        best = (float("nan"), float("nan"))
    p_design = float(_evaluate_layouts(evaluator, design, np.array([design.x]), np.array([design.y]), 1)[0])
    return SensitivityMap(
        device=device,
        xs=xs,
        ys=ys,
        p_v=grid,
        best_xy=best,
        p_v_design=p_design,
        method=str(getattr(evaluator, "method", "?")),
        design=design,
    )


def plot_sensitivity(smap: SensitivityMap, path: str | Path, title: str = "") -> Path:
    """Contour of p_v over the moved device's positions, the farm and the best grid point (PNG)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 5), dpi=120)
    ax = fig.subplots()
    cs = ax.contourf(smap.xs, smap.ys, np.ma.masked_invalid(smap.p_v), levels=20, cmap="viridis")
    fig.colorbar(cs, ax=ax, label=f"p_v by {smap.method} (kW/m$^3$)")
    d = smap.design
    ax.scatter(d.x, d.y, c="w", edgecolors="k", s=40, zorder=3, label="design")
    ax.scatter(
        [d.x[smap.device]],
        [d.y[smap.device]],
        marker="x",
        c="r",
        s=60,
        zorder=4,
        label=f"device {smap.device + 1} (design)",
    )
    ax.scatter([smap.best_xy[0]], [smap.best_xy[1]], marker="*", c="orange", s=120, zorder=4, label="best on grid")
    ax.set_xlim(smap.xs[0], smap.xs[-1])
    ax.set_ylim(smap.ys[0], smap.ys[-1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"Sensitivity of p_v to the position of device {smap.device + 1}")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_layout(design: FarmDesign, path: str | Path, title: str = "", bounds: DesignBounds = PAPER_BOUNDS) -> Path:
    """The farm drawn to scale in the paper's layout box, wave direction marked (PNG)."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Rectangle

    fig = Figure(figsize=(4.5, 6), dpi=120)
    ax = fig.subplots()
    (x_lo, x_hi), (y_lo, y_hi) = bounds.x_range(design.n), bounds.y_range(design.n)
    ax.add_patch(Rectangle((x_lo, y_lo), x_hi - x_lo, y_hi - y_lo, fill=False, ls=":", ec="0.5"))
    for i, (xi, yi) in enumerate(zip(design.x, design.y)):
        ax.add_patch(Circle((xi, yi), design.radius, fc="#3d6a99", ec="k"))
        ax.add_patch(Circle((xi, yi), design.radius + bounds.min_gap / 2, fill=False, ls="--", ec="0.6"))
        ax.annotate(
            str(i + 1), (xi, yi), xytext=(design.radius + 3, design.radius + 3), textcoords="offset points", fontsize=8
        )
    c, s = np.cos(design.beta), np.sin(design.beta)
    ax.annotate(
        "",
        xy=(x_lo + 25 * c + 5, y_hi - 10 + 25 * s),
        xytext=(x_lo + 5, y_hi - 10),
        arrowprops={"arrowstyle": "->", "color": "#c0392b"},
    )
    ax.text(x_lo + 5, y_hi - 20, "waves", color="#c0392b", fontsize=8)
    ax.set_xlim(x_lo - 10, x_hi + 10)
    ax.set_ylim(y_lo - 10, y_hi + 10)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"R = {design.radius:.2f} m, D = {design.draft:.2f} m", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)
