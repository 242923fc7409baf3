"""Truncation convergence study: doubling every order over the seed's design space.

Run ``python -m wecviz.hydro.convergence [--quick] [--json FILE]``. For each sampled
geometry (R in 0.5-10 m, D in 0.5-20 m, depth 50 m) and the frequency grid 0.3-2.0 rad/s,
the automatic truncation (:func:`wecviz.hydro.cylinder.resolve_truncation`) is compared with
every order doubled, for an isolated body and for a 3-body cluster at a 10 m gap. The
change metric of a quantity X(omega) (scalar, vector or matrix) is

    max_omega max_entries |X_2(omega) - X_1(omega)| / max_omega max_entries |X_2(omega)|

(peak-normalised over the grid, so that exact zeros of B or F at isolated frequencies do not
dominate); the per-frequency norm-wise change max_omega ||dX(omega)|| / ||X(omega)|| is also
reported. Results are recorded in docs/hydrodynamics.md.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time

import numpy as np
from numpy.typing import NDArray

from wecviz.conventions import Environment
from wecviz.files import write_json_atomic
from wecviz.hydro.cylinder import isolated_coefficients, resolve_truncation
from wecviz.hydro.interaction import solve_array

RADII = (0.5, 1.0, 2.0, 2.85, 5.0, 10.0)
DRAFTS = (0.5, 2.0, 5.0, 10.0, 20.0)
QUICK_RADII = (0.5, 2.85, 10.0)
QUICK_DRAFTS = (0.5, 5.0, 20.0)


def peak_change(q1: NDArray, q2: NDArray) -> float:
    """max |q2 - q1| / max |q2| over frequency and entries."""
    return float(np.max(np.abs(q2 - q1)) / np.max(np.abs(q2)))


def normwise_change(q1: NDArray, q2: NDArray) -> float:
    """max over frequency of max-entry |q2 - q1| / max-entry |q2| (per-frequency norm-wise)."""
    axes = tuple(range(1, q1.ndim))
    if not axes:
        return float(np.max(np.abs(q2 - q1) / np.abs(q2)))
    return float(np.max(np.max(np.abs(q2 - q1), axis=axes) / np.max(np.abs(q2), axis=axes)))


def study_case(radius: float, draft: float, omega: NDArray, env: Environment, array: bool) -> dict:
    """Doubling study for one geometry; returns orders, changes and timings."""
    t0 = time.perf_counter()
    if array:
        gap = 10.0
        L = 2 * radius + gap
        x = np.array([0.0, L, 0.5 * L])
        y = np.array([0.0, 0.0, L * np.sqrt(3) / 2])
        auto = resolve_truncation(radius, draft, omega, env, None, min_gap=gap)
        q1 = solve_array(radius, draft, x, y, omega, 0.3, env, auto)
        q2 = solve_array(radius, draft, x, y, omega, 0.3, env, auto.doubled(auto))
        pairs = [(q1.added_mass, q2.added_mass), (q1.radiation_damping, q2.radiation_damping),
                 (q1.excitation_force, q2.excitation_force)]
    else:
        auto = resolve_truncation(radius, draft, omega, env)
        r1 = isolated_coefficients(radius, draft, omega, env, auto)
        r2 = isolated_coefficients(radius, draft, omega, env, auto.doubled(auto))
        pairs = list(zip(r1, r2))
    out = {"radius": radius, "draft": draft, "array": array, "n_modes": auto.n_modes,
           "n_interior": auto.n_interior, "n_angular": auto.n_angular, "n_exchange": auto.n_exchange}
    for name, (a, b) in zip(("A", "B", "F"), pairs):
        out[f"d{name}"] = peak_change(a, b)
        out[f"d{name}_normwise"] = normwise_change(a, b)
    out["seconds"] = time.perf_counter() - t0
    return out


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 x 3 geometries instead of 6 x 5")
    parser.add_argument("--n-omega", type=int, default=8, help="frequencies in 0.3-2.0 rad/s (default 8)")
    parser.add_argument("--json", metavar="FILE", help="write the rows as JSON")
    parser.add_argument("--no-array", action="store_true", help="isolated bodies only")
    args = parser.parse_args(argv)
    env = Environment()
    omega = np.linspace(0.3, 2.0, args.n_omega)
    radii, drafts = (QUICK_RADII, QUICK_DRAFTS) if args.quick else (RADII, DRAFTS)
    rows = []
    print(f"{'R':>5} {'D':>5} {'kind':>8} {'N':>5} {'J':>5} {'M':>3} {'Nint':>4} "
          f"{'dA':>8} {'dB':>8} {'dF':>8} {'dA_nw':>8} {'dB_nw':>8} {'dF_nw':>8} {'s':>6}")
    for radius, draft in itertools.product(radii, drafts):
        for array in (False,) if args.no_array else (False, True):
            row = study_case(radius, draft, omega, env, array)
            rows.append(row)
            print(f"{radius:5.2f} {draft:5.1f} {'array' if array else 'isolated':>8} {row['n_modes']:5d} "
                  f"{row['n_interior']:5d} {row['n_angular']:3d} {row['n_exchange']:4d} {row['dA']:8.1e} "
                  f"{row['dB']:8.1e} {row['dF']:8.1e} {row['dA_normwise']:8.1e} {row['dB_normwise']:8.1e} "
                  f"{row['dF_normwise']:8.1e} {row['seconds']:6.1f}", flush=True)
    worst = {k: max(r[k] for r in rows) for k in ("dA", "dB", "dF", "dA_normwise", "dB_normwise", "dF_normwise")}
    print("max change: " + ", ".join(f"{k} {v:.2e}" for k, v in worst.items()))
    if args.json:
        write_json_atomic(args.json, {"omega": omega.tolist(), "rows": rows, "max": worst})
    return 0 if max(worst["dA"], worst["dB"], worst["dF"]) < 1e-3 else 1


if __name__ == "__main__":
    sys.exit(main())
