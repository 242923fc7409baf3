"""Benchmark: MS cost versus the number of bodies, dense direct solve against GMRES, side by side.

Grid farms (``ceil(sqrt(N))`` columns, 20 m pitch) of R = 3 m, D = 0.5 m cylinders, the default
frequency grid, beta = 0.3 rad, single-body operators cached (warm). Rows are
{name, value, unit, note}; the fitted exponents are least-squares slopes of log(wall time)
against log(N). Run: ``python -m wecviz.bench.scaling [--ns 5,10,20,40,100] [--dense-max 40]``.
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
from wecviz.hydro.interaction import solve_array

PITCH = 20.0  # m
RADIUS = 3.0  # m
DRAFT = 0.5  # m
BETA = 0.3  # rad


def grid_farm(n: int, pitch: float = PITCH) -> tuple[NDArray, NDArray]:
    """Centres (m) of n bodies on a square grid of ``pitch`` (m), ceil(sqrt(n)) per row."""
    cols = int(np.ceil(np.sqrt(n)))
    i = np.arange(n)
    return pitch * (i % cols), pitch * (i // cols)


def _max_relative(new: NDArray, ref: NDArray) -> float:
    """max over omega of max |new - ref| / max |ref| (per-frequency, norm-wise)."""
    axes = tuple(range(1, ref.ndim))
    return float(np.max(np.max(np.abs(new - ref), axis=axes) / np.max(np.abs(ref), axis=axes)))


def _fit_exponent(ns: list[int], seconds: list[float]) -> tuple[float, float]:
    """Slope p and prefactor c of seconds = c N^p (least squares in log-log)."""
    p, logc = np.polyfit(np.log(ns), np.log(seconds), 1)
    return float(p), float(np.exp(logc))


def ms_scaling_benchmark(
    ns: tuple[int, ...] = (5, 10, 20, 40, 100),
    n_omega: int = 200,
    dense_max: int = 40,
    progress: Callable[[dict], None] | None = None,
) -> list[dict]:
    """Time the dense and the iterative MS solve for each N (dense only for N <= ``dense_max``).

    Returns rows {name, value, unit, note}: wall and CPU time (s) per N and solver, GMRES
    products per frequency, the largest deviation of the iterative from the dense solution
    (A, B, F), the fitted exponents and the dense time extrapolated to the largest N.
    ``progress`` is called with each row as it is measured.
    """
    omega = default_omega()
    if n_omega != omega.size:
        omega = np.linspace(float(omega[0]), float(omega[-1]), n_omega)
    x2, y2 = grid_farm(2)
    solve_array(RADIUS, DRAFT, x2, y2, omega, BETA)  # single-body operators (same gap: same truncation)
    rows: list[dict] = []

    def add(row: dict) -> None:
        rows.append(row)
        if progress is not None:
            progress(row)

    timed: dict[str, tuple[list[int], list[float], list[float]]] = {"direct": ([], [], []),
                                                                     "iterative": ([], [], [])}
    for n in ns:
        x, y = grid_farm(n)
        results = {}
        for solver in ("direct", "iterative"):
            if solver == "direct" and n > dense_max:
                continue
            t0, c0 = time.perf_counter(), time.process_time()
            results[solver] = solve_array(RADIUS, DRAFT, x, y, omega, BETA, solver=solver)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            timed[solver][0].append(n)
            timed[solver][1].append(wall)
            timed[solver][2].append(cpu)
            load = os.getloadavg()[0]
            add({"name": f"MS {solver}, N = {n}, {omega.size} omega: wall", "value": wall, "unit": "s",
                         "note": f"1-min load {load:.1f} at the end"})
            add({"name": f"MS {solver}, N = {n}, {omega.size} omega: CPU", "value": cpu, "unit": "s",
                         "note": "process CPU time, all threads"})
        it = results["iterative"].iterations
        add({"name": f"GMRES products per frequency, N = {n}", "value": float(np.mean(it)), "unit": "",
                     "note": f"min {int(it.min())}, max {int(it.max())} (all right-hand-side blocks)"})
        if "direct" in results:
            dev = [_max_relative(getattr(results["iterative"], k), getattr(results["direct"], k))
                   for k in ("added_mass", "radiation_damping", "excitation_force")]
            add({"name": f"iterative vs dense, N = {n}: max deviation", "value": max(dev), "unit": "",
                         "note": "A {:.1e}, B {:.1e}, F {:.1e} (per-frequency max-entry relative)".format(*dev)})
    for solver, (n_list, walls, cpus) in timed.items():
        if len(n_list) < 2:
            continue
        for kind, secs in (("wall", walls), ("CPU", cpus)):
            p, c = _fit_exponent(n_list, secs)
            add({"name": f"MS {solver}: fitted exponent p ({kind} = c N^p)", "value": p, "unit": "",
                 "note": f"N = {', '.join(map(str, n_list))}; c = {c:.3g} s"})
            if solver == "direct" and max(ns) > max(n_list):
                add({"name": f"MS direct, N = {max(ns)}: extrapolated {kind}", "value": c * max(ns) ** p,
                     "unit": "s", "note": "from the fitted exponent (not run)"})
    return rows


def main(argv: list[str] | None = None) -> None:
    """CLI: print the rows as a table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ns", default="5,10,20,40,100", help="comma-separated body counts")
    parser.add_argument("--n-omega", type=int, default=200, help="number of frequencies")
    parser.add_argument("--dense-max", type=int, default=40, help="largest N timed with the dense solve")
    args = parser.parse_args(argv)
    ns = tuple(int(v) for v in args.ns.split(","))
    print(f"load at start: {Path('/proc/loadavg').read_text().strip()}", flush=True)
    ms_scaling_benchmark(ns, args.n_omega, args.dense_max,
                         lambda row: print(f"{row['name']:<58} {row['value']:12.4g} {row['unit']:<3} {row['note']}",
                                           flush=True))
    print(f"load at end: {Path('/proc/loadavg').read_text().strip()}", flush=True)


if __name__ == "__main__":
    main()
