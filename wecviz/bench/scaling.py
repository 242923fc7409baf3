"""Benchmark: cost versus the number of bodies: MS dense, GMRES and motion, ms-mbe and sm-mbe, side by side.

Grid farms (``ceil(sqrt(N))`` columns, 20 m pitch) of R = 3 m, D = 0.5 m cylinders, the default
frequency grid, beta = 0.3 rad, single-body operators cached (warm). The MS motion path solves the
heave of one design (uniform PTO :data:`PTO_DAMPING`, :data:`PTO_STIFFNESS`) with one GMRES
right-hand side per frequency (:func:`wecviz.hydro.interaction.solve_array_motion`). Rows are
{name, value, unit, note}; the fitted exponents are least-squares slopes of log(time) against
log(N). Run: ``wecviz bench scaling [--write-docs]`` (the documented configuration, :data:`FULL`;
not part of the default ``wecviz bench``) or ``python -m wecviz.bench.scaling [--ns 5,10,20,40,100]
[--dense-max 40] [--paths iterative,motion]``.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from wecviz.conventions import default_omega
from wecviz.dynamics import body_mass, heave_impedance, hydrostatic_stiffness, solve_motion
from wecviz.files import save_figure
from wecviz.hydro.interaction import solve_array, solve_array_motion
from wecviz.hydro.mbe import MSTerms
from wecviz.hydro.providers import MBEProvider, get_provider
from wecviz.learn.truncation import grid_layout

PITCH = 20.0  # m
RADIUS = 3.0  # m
DRAFT = 0.5  # m
BETA = 0.3  # rad
PTO_DAMPING = 2e4  # N s/m, every device (motion path)
PTO_STIFFNESS = 0.0  # N/m


def _max_relative(new: NDArray, ref: NDArray) -> float:
    """max over omega of max |new - ref| / max |ref| (per-frequency, norm-wise)."""
    axes = tuple(range(1, ref.ndim))
    return float(np.max(np.max(np.abs(new - ref), axis=axes) / np.max(np.abs(ref), axis=axes)))


def _fit_exponent(ns: list[int], seconds: list[float]) -> tuple[float, float]:
    """Slope p and prefactor c of seconds = c N^p (least squares in log-log)."""
    p, logc = np.polyfit(np.log(ns), np.log(seconds), 1)
    return float(p), float(np.exp(logc))


PATHS: tuple[str, ...] = ("direct", "iterative", "motion", "ms-mbe", "sm-mbe")
"""The timed paths: MS by dense LU, MS by GMRES, MS heave of one design by GMRES (one right-hand side per
frequency), the MBE over exact pair terms, the MBE over surrogates."""

LABELS = {"direct": "MS dense", "iterative": "MS GMRES", "motion": "MS motion", "ms-mbe": "ms-mbe",
          "sm-mbe": "sm-mbe"}
MS_PATHS = ("direct", "iterative", "motion")

FULL = {"ns": (5, 10, 20, 40), "n_omega": 20, "dense_max": 40}
QUICK = {"ns": (2, 3, 4), "n_omega": 2, "dense_max": 3}
"""The documented configuration (20 frequencies, scaled x 10 to 200 in the text) and the quick one (seconds)."""

PLOT_PATH = Path(__file__).resolve().parents[2] / "docs" / "benchmarks_cost_vs_n.png"
"""The log-log plot of the documented run."""


def _mechanical_impedance(omega: NDArray, n: int) -> NDArray:
    """(nw, n) Z_mech of the benchmark's bodies and PTO (N/m), without hydrodynamic terms."""
    z = heave_impedance(omega[:, None], body_mass(RADIUS, DRAFT), hydrostatic_stiffness(RADIUS), 0.0, 0.0,
                        PTO_DAMPING, PTO_STIFFNESS)
    return np.broadcast_to(z, (omega.size, n))


def _motion(coefficients: tuple, omega: NDArray) -> NDArray:
    """(nw, n) heave of the benchmark's design from (A, B, F) by :func:`wecviz.dynamics.solve_motion`."""
    added_mass, damping, force = coefficients[:3]
    n = force.shape[-1]
    return solve_motion(omega, body_mass(RADIUS, DRAFT), hydrostatic_stiffness(RADIUS), added_mass, damping, force,
                        np.full(n, PTO_DAMPING), np.full(n, PTO_STIFFNESS))


def _solver(path: str) -> Callable:
    """``solve(x, y, omega) -> (A, B, F, coefficients)`` of one path (``(xi,)`` for the motion path).

    ms-mbe gets fresh pair terms at each call, so no pair cache is shared across N (within one
    farm its per-distance cache stays: a grid has far fewer distinct pair distances than pairs).
    """
    if path in ("direct", "iterative"):
        def ms(x, y, omega):
            hc = solve_array(RADIUS, DRAFT, x, y, omega, BETA, solver=path)
            return hc.added_mass, hc.radiation_damping, hc.excitation_force, hc
        return ms
    if path == "motion":
        def motion(x, y, omega):
            return (solve_array_motion(RADIUS, DRAFT, x, y, omega, BETA, _mechanical_impedance(omega, x.size)),)
        return motion
    surrogate = get_provider("sm-mbe").terms if path == "sm-mbe" else None

    def mbe(x, y, omega):
        provider = MBEProvider(MSTerms() if surrogate is None else surrogate, path, spread=False)
        c = provider.batch(np.array([RADIUS]), np.array([DRAFT]), x[None, :], y[None, :], omega, BETA).as_double()
        return c.added_mass[0], c.radiation_damping[0], c.excitation_force[0], None
    return mbe


def cost_benchmark(
    ns: tuple[int, ...] = (5, 10, 20, 40, 100),
    n_omega: int = 200,
    dense_max: int = 40,
    paths: tuple[str, ...] = PATHS,
    progress: Callable[[dict], None] | None = None,
) -> tuple[list[dict], dict[str, tuple[list[int], list[float], list[float]]]]:
    """Time each path of :data:`PATHS` for each N, side by side (dense only for N <= ``dense_max``).

    Returns rows {name, value, unit, note} and the timings {path: (N list, wall s, CPU s)}. Rows:
    wall and CPU time (s) per N and path, GMRES products per frequency, the largest deviation of
    each path from the dense solution (A, B, F; from GMRES where dense is not run; the motion path's
    heave against that of the reference coefficients by :func:`wecviz.dynamics.solve_motion`), the fitted
    exponents and the dense time extrapolated to the largest N. ``progress`` gets each row.
    """
    omega = default_omega()
    if n_omega != omega.size:
        omega = np.linspace(float(omega[0]), float(omega[-1]), n_omega)
    x2, y2 = grid_layout(2, PITCH)
    solve_array(RADIUS, DRAFT, x2, y2, omega, BETA)  # single-body operators (same gap: same truncation)
    solvers = {path: _solver(path) for path in paths}
    for path in paths:  # imports, model loading and the single-body terms on this grid outside the timings
        if path not in MS_PATHS:
            solvers[path](x2, y2, omega)
    rows: list[dict] = []

    def add(row: dict) -> None:
        rows.append(row)
        if progress is not None:
            progress(row)

    timed: dict[str, tuple[list[int], list[float], list[float]]] = {p: ([], [], []) for p in paths}
    for n in ns:
        x, y = grid_layout(n, PITCH)
        results = {}
        for path in paths:
            if path == "direct" and n > dense_max:
                continue
            t0, c0 = time.perf_counter(), time.process_time()
            results[path] = solvers[path](x, y, omega)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            for series, value in zip(timed[path], (n, wall, cpu)):
                series.append(value)
            label = f"MS {path}" if path in MS_PATHS else path
            add({"name": f"{label}, N = {n}, {omega.size} omega: wall", "value": wall, "unit": "s",
                 "note": f"1-min load {os.getloadavg()[0]:.1f} at the end"})
            add({"name": f"{label}, N = {n}, {omega.size} omega: CPU", "value": cpu, "unit": "s",
                 "note": "process CPU time, all threads"})
        if "iterative" in results:
            it = results["iterative"][3].iterations
            add({"name": f"GMRES products per frequency, N = {n}", "value": float(np.mean(it)), "unit": "",
                 "note": f"min {int(it.min())}, max {int(it.max())} (all right-hand-side blocks)"})
        ref_name = "direct" if "direct" in results else "iterative"
        for path, res in results.items():
            if path == ref_name or ref_name not in results:
                continue
            if path == "motion":
                dev = _max_relative(res[0], _motion(results[ref_name], omega))
                add({"name": f"motion vs {'dense' if ref_name == 'direct' else 'GMRES'}, N = {n}: max deviation",
                     "value": dev, "unit": "", "note": f"heave xi, PTO {PTO_DAMPING:g} N s/m (per-frequency "
                                                       "max-entry relative)"})
                continue
            dev = [_max_relative(a, b) for a, b in zip(res[:3], results[ref_name][:3])]
            label = "iterative" if path == "iterative" else path
            add({"name": f"{label} vs {'dense' if ref_name == 'direct' else 'GMRES'}, N = {n}: max deviation",
                 "value": max(dev), "unit": "",
                 "note": "A {:.1e}, B {:.1e}, F {:.1e} (per-frequency max-entry relative)".format(*dev)})
    for path, (n_list, walls, cpus) in timed.items():
        if len(n_list) < 2:
            continue
        label = f"MS {path}" if path in MS_PATHS else path
        for kind, secs in (("wall", walls), ("CPU", cpus)):
            p, c = _fit_exponent(n_list, secs)
            add({"name": f"{label}: fitted exponent p ({kind} = c N^p)", "value": p, "unit": "",
                 "note": f"N = {', '.join(map(str, n_list))}; c = {c:.3g} s"})
            if path == "direct" and max(ns) > max(n_list):
                add({"name": f"MS direct, N = {max(ns)}: extrapolated {kind}", "value": c * max(ns) ** p,
                     "unit": "s", "note": "from the fitted exponent (not run)"})
    return rows, timed


def plot_cost(timed: dict[str, tuple[list[int], list[float], list[float]]], path: str | Path, n_omega: int) -> Path:
    """Log-log plot of CPU time against N per path, with the fitted exponents (atomic PNG write)."""
    from matplotlib.figure import Figure


    fig = Figure(figsize=(6.0, 4.2))
    ax = fig.add_subplot()
    for name, (n_list, _, cpus) in timed.items():
        if not n_list:
            continue
        label = LABELS[name] + (f" (p = {_fit_exponent(n_list, cpus)[0]:.2f})" if len(n_list) > 1 else "")
        ax.loglog(n_list, cpus, "o-", label=label)
    ax.set_xlabel("number of devices N (grid, 20 m pitch)")
    ax.set_ylabel(f"CPU time for {n_omega} frequencies (s)")
    ax.set_title("Cost versus N (R 3 m, D 0.5 m)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def cost_table(timed: dict[str, tuple[list[int], list[float], list[float]]], scale: float = 1.0) -> str:
    """Markdown table: CPU (wall) seconds per N and path, times ``scale``, and the fitted CPU exponents."""
    ns = sorted({n for n_list, _, _ in timed.values() for n in n_list})
    names = [p for p in timed if timed[p][0]]
    lines = ["| N | " + " | ".join(f"{LABELS[p]} CPU (wall), s" for p in names) + " |",
             "|---|" + "---|" * len(names)]
    for n in ns:
        cells = []
        for p in names:
            n_list, walls, cpus = timed[p]
            cells.append(f"{scale * cpus[n_list.index(n)]:.3g} ({scale * walls[n_list.index(n)]:.3g})"
                         if n in n_list else "-")
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    fits = ["fitted CPU exponent" + "".join(
        f" | {_fit_exponent(*timed[p][::2])[0]:.2f}" if len(timed[p][0]) > 1 else " | -" for p in names) + " |"]
    return "\n".join(lines + fits)


def bench_scaling(quick: bool = False) -> dict:
    """``wecviz bench scaling``: MS dense, GMRES and motion, ms-mbe and sm-mbe against N on grid farms (see :func:`cost_benchmark`).

    The full run (20 frequencies, N = 5-40) also writes :data:`PLOT_PATH`; the table scales its
    times x 10 to 200 frequencies (the cost is linear in the frequency count).
    """
    cfg = QUICK if quick else FULL
    rows, timed = cost_benchmark(cfg["ns"], cfg["n_omega"], cfg["dense_max"])
    if quick:
        return {"rows": rows}
    plot = plot_cost(timed, PLOT_PATH, cfg["n_omega"])
    scale = 200 / cfg["n_omega"]
    text = (f"Times for 200 frequencies: the {cfg['n_omega']}-frequency run x {scale:g}. "
            f"Plot: `{plot.relative_to(plot.parents[1])}`.\n\n" + cost_table(timed, scale))
    return {"rows": rows, "text": text}


def main(argv: list[str] | None = None) -> None:
    """CLI: print the rows as a table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ns", default="5,10,20,40,100", help="comma-separated body counts")
    parser.add_argument("--n-omega", type=int, default=200, help="number of frequencies")
    parser.add_argument("--dense-max", type=int, default=40, help="largest N timed with the dense solve")
    parser.add_argument("--paths", default=",".join(PATHS), help=f"comma-separated paths of {', '.join(PATHS)}")
    args = parser.parse_args(argv)
    ns = tuple(int(v) for v in args.ns.split(","))
    paths = tuple(args.paths.split(","))
    if not set(paths) <= set(PATHS):
        parser.error(f"--paths: choose among {', '.join(PATHS)}, got {args.paths!r}")
    print(f"load at start: {Path('/proc/loadavg').read_text().strip()}", flush=True)
    def show(row: dict) -> None:
        print(f"{row['name']:<58} {row['value']:12.4g} {row['unit']:<3} {row['note']}", flush=True)

    cost_benchmark(ns, args.n_omega, args.dense_max, paths, progress=show)
    print(f"load at end: {Path('/proc/loadavg').read_text().strip()}", flush=True)


if __name__ == "__main__":
    main()
