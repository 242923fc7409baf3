"""``wecviz bench evaluate``: the farm evaluator (hydrodynamics + dynamics + metrics) and its coupled solve."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from wecviz.bench.timing import best_of
from wecviz.conventions import Environment, default_omega
from wecviz.design import FarmDesign
from wecviz.dynamics import body_mass, hydrostatic_stiffness, impedance_matrix, solve_motion
from wecviz.evaluate import ClimateGrid, FarmEvaluator
from wecviz.hydro import cylinder
from wecviz.hydro.mbe import MSTerms
from wecviz.hydro.providers import BatchCoefficients, MBEProvider, MSProvider
from wecviz.sites import load_site

TEXT = ("Cold = every cache empty (single-body operators, pair solves); warm = the same layout "
        "again; batched = `metrics_from_coefficients` on 200 designs sharing precomputed MS "
        "coefficients with random controls. OPENBLAS_NUM_THREADS={threads} (on this shared "
        "2-core machine multi-threaded OpenBLAS was 5-20x slower under load). Physics and the "
        "MBE accuracy: docs/dynamics.md.")


def bench_evaluate(quick: bool = False) -> dict:
    """MS and MS-MBE single designs (5 WECs, 200 omega, NAWC24) and 200 designs batched (quick: 8 and 8)."""
    rows = evaluator_rows(n_omega=8, population=8) if quick else evaluator_rows()
    return {"rows": rows, "text": TEXT.format(threads=os.environ.get("OPENBLAS_NUM_THREADS", "unset"))}


def evaluator_rows(site_id: str = "NAWC24", n_omega: int = 200, population: int = 200,
                   layout: str = "near-symmetrical", radius: float = 3.0, draft: float = 0.5) -> list[dict[str, Any]]:
    """Timings of the evaluator: rows {name, value, unit, note}.

    * MS, one 5-WEC design, ``n_omega`` frequencies, the full site climate (cold caches);
    * MS-MBE, the same design, cold cache (new terms, single-body operators recomputed), warm cache
      (the same layout again) and one device moved (4 new pairs);
    * the batched metrics of ``population`` designs from precomputed hydrodynamics.
    """
    site = load_site(site_id)
    omega = default_omega(n_omega)
    design = FarmDesign.from_layout(layout, radius=radius, draft=draft)
    climate = ClimateGrid.from_site(site, omega)
    rows: list[dict[str, Any]] = []

    def timed(name: str, fn: Callable[[], Any], note: str = "") -> Any:
        t0 = time.perf_counter()
        value = fn()
        rows.append({"name": name, "value": time.perf_counter() - t0, "unit": "s", "note": note})
        return value

    label = f"{design.n} WECs {layout} R={radius:g} m D={draft:g} m, {n_omega} freqs, {site_id} hist"
    cylinder.clear_cache()
    ms = FarmEvaluator(climate, omega=omega, provider=MSProvider())
    m_ms = timed("MS single design (cold)", lambda: ms.evaluate(design), label)
    cylinder.clear_cache()
    mbe = FarmEvaluator(climate, omega=omega, provider=MBEProvider(MSTerms(), "ms-mbe"))
    m_mbe = timed("MS-MBE single design, cold cache", lambda: mbe.evaluate(design), label)
    timed("MS-MBE single design, warm cache", lambda: mbe.evaluate(design), "same layout again")
    moved = design.replace(x=(design.x[0], design.x[1] + 7.0) + design.x[2:])
    timed("MS-MBE single design, one device moved", lambda: mbe.evaluate(moved), "4 new pairs, rest cached")
    rng = np.random.default_rng(0)
    coeffs = ms.hydrodynamics([radius], [draft], [design.x], [design.y])
    tile = BatchCoefficients(
        omega, *(np.repeat(a, population, axis=0) for a in (coeffs.added_mass, coeffs.radiation_damping,
                                                             coeffs.excitation_force, coeffs.isolated_added_mass,
                                                             coeffs.isolated_damping, coeffs.isolated_force)),
        incident_elevation=np.repeat(coeffs.incident_elevation, population, axis=0))
    r = np.full(population, radius)
    d = np.full(population, draft)
    b = rng.uniform(0, 5e5, (population, design.n))
    k = rng.uniform(-5e5, 5e5, (population, design.n))
    timed(f"batched metrics, {population} designs, precomputed hydrodynamics",
          lambda: ms.metrics_from_coefficients(tile, r, d, b, k),
          f"{population} x {n_omega} coupled {design.n}x{design.n} solves + {climate.spectral_weights.shape[0]} "
          f"sea states x {climate.probability.shape[0]} years")
    rows += solve_rows(tile, r, d, b, k)
    rows.append({"name": "MS-MBE vs MS: relative p_v difference", "unit": "-",
                 "value": (m_mbe.p_v_kw_per_m3 - m_ms.p_v_kw_per_m3) / m_ms.p_v_kw_per_m3,
                 "note": f"p_v MS {m_ms.p_v_kw_per_m3:.4g} kW/m^3"})
    return rows


def solve_rows(coeffs: BatchCoefficients, radius: np.ndarray, draft: np.ndarray, pto_damping: np.ndarray,
               pto_stiffness: np.ndarray, env: Environment = Environment()) -> list[dict[str, Any]]:
    """Side-by-side timings (best of 5) of the batch's coupled solve: ours vs LAPACK."""
    omega = coeffs.omega
    M, G = body_mass(radius, draft, env), hydrostatic_stiffness(radius, env)
    args = (omega, M, G, coeffs.added_mass, coeffs.radiation_damping)

    def ours() -> np.ndarray:
        return solve_motion(*args, coeffs.excitation_force, pto_damping, pto_stiffness)

    def lapack() -> np.ndarray:
        Z = impedance_matrix(*args, pto_damping, pto_stiffness)
        return np.linalg.solve(Z, coeffs.excitation_force[..., None])[..., 0]

    t_ours, t_lapack = best_of(ours, 5), best_of(lapack, 5)
    dev = float(np.max(np.abs(ours() - lapack())) / np.max(np.abs(lapack())))
    n_sys = int(np.prod(coeffs.excitation_force.shape[:-1]))
    return [
        {"name": "coupled solve of the batch: vectorised elimination", "value": t_ours, "unit": "s",
         "note": f"{n_sys} systems, building Z included (`dynamics.solve_motion`, best of 5)"},
        {"name": "coupled solve of the batch: numpy.linalg.solve (LAPACK)", "value": t_lapack,
         "unit": "s", "note": f"same systems, same run; max relative difference {dev:.1e}"},
    ]
