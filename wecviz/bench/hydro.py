"""``wecviz bench hydro``: exact multiple scattering on the reference 5-WEC farm, with Capytaine alongside."""

from __future__ import annotations

import time

import numpy as np

from wecviz.bench.timing import best_of_wall_cpu
from wecviz.conventions import default_omega
from wecviz.hydro._capytaine_study import capytaine_coefficients, deviations, farm_body
from wecviz.hydro.cylinder import clear_cache, resolve_truncation
from wecviz.hydro.interaction import solve_array

FULL = {"n_omega": 200, "repeat": 5, "n_directions": 36, "repeat_directions": 3, "capytaine": True}
QUICK = {"n_omega": 8, "repeat": 1, "n_directions": 4, "repeat_directions": 1, "capytaine": False}
"""The documented configuration and the quick one (seconds, for tests; no Capytaine)."""


def bench_hydro(quick: bool = False) -> dict:
    """5-WEC near-symmetrical farm, R = 2.85 m, D = 0.5 m, 200 frequencies 0.3-2.0 rad/s (quick: 8)."""
    cfg = QUICK if quick else FULL
    c6, s6 = np.cos(np.pi / 6), np.sin(np.pi / 6)
    c9, s9 = np.cos(np.pi / 9), np.sin(np.pi / 9)
    x = np.array([0, 30 * c6, 30 * c6, 60 * c9, 60 * c9])
    y = np.array([0, 30 * s6, -30 * s6, 60 * s9, -60 * s9])
    radius, draft = 2.85, 0.5
    omega = default_omega(cfg["n_omega"])
    repeat, n_w, n_dirs = cfg["repeat"], cfg["n_omega"], cfg["n_directions"]

    def cold():
        clear_cache()
        return solve_array(radius, draft, x, y, omega)

    solve_array(radius, draft, x, y, omega[:2])  # imports and first-call set-up
    t_cold, c_cold = best_of_wall_cpu(cold, repeat)
    hc = solve_array(radius, draft, x, y, omega)
    t_warm, c_warm = best_of_wall_cpu(lambda: solve_array(radius, draft, x, y, omega), repeat)
    betas = np.linspace(0, 2 * np.pi, n_dirs, endpoint=False)
    t_dirs, c_dirs = best_of_wall_cpu(lambda: solve_array(radius, draft, x, y, omega, betas),
                                      cfg["repeat_directions"])
    tr = resolve_truncation(radius, draft, omega, min_gap=30.0 - 2 * radius)
    orders = f"N={tr.n_modes}, J={tr.n_interior}, M={tr.n_angular}, N_int={tr.n_exchange}"
    rows = [
        {"name": f"MS 5 WECs x {n_w} omega, cold: wall", "value": t_cold, "unit": "s",
         "note": f"single-body operators computed; {orders}"},
        {"name": f"MS 5 WECs x {n_w} omega, cold: CPU", "value": c_cold, "unit": "s", "note": "process CPU time"},
        {"name": f"MS 5 WECs x {n_w} omega, warm: wall", "value": t_warm, "unit": "s",
         "note": "operators cached (LRU per R, D, omega grid, truncation), any layout"},
        {"name": f"MS 5 WECs x {n_w} omega, warm: CPU", "value": c_warm, "unit": "s", "note": "process CPU time"},
        {"name": f"MS 5 WECs x {n_w} omega x {n_dirs} directions, warm: wall", "value": t_dirs, "unit": "s",
         "note": f"one LU per frequency for all directions; CPU {c_dirs:.3g} s"},
    ]
    text = (
        "Farm: the reference toolbox's near-symmetrical layout, 5 cylinders R = 2.85 m, D = 0.5 m, "
        "depth 50 m, 200 frequencies 0.3-2.0 rad/s, beta = 0; full A, B (5 x 5) and F. *Cold* empties "
        "the single-body operator cache first (eigenfunction matching for every frequency and angular "
        "order, then the array system); *warm* reuses the cached operators, as any new layout of the "
        "same bodies does. Best of 5. BLAS single-threaded inside the solver, frequency chunks on "
        "`WECVIZ_THREADS` worker threads (default: the CPUs). CPU = process CPU time, the better "
        "measure on this shared machine; wall includes waiting for other jobs. Capytaine: default "
        "Green function, mesh (10, 50, 4) per cylinder (600 panels), chosen from the mesh study in "
        "docs/hydrodynamics.md as the coarsest that agrees with MS to 2 %, timed in the same run."
    )
    if cfg["capytaine"]:
        k = n_w // 2
        cpt = _capytaine_one_frequency(radius, draft, x, y, float(omega[k]), hc, k)
        rows += cpt["rows"]
        rows.append({"name": "ratio: Capytaine 1 omega / MS 200 omega, cold, wall", "value": cpt["seconds"] / t_cold,
                     "unit": "x", "note": "measured in the same run"})
        rows.append({"name": "ratio: Capytaine 1 omega / MS 200 omega, cold, CPU", "value": cpt["cpu"] / c_cold,
                     "unit": "x", "note": "measured in the same run"})
        text = (text + " " + cpt["text"]).strip()
    return {"rows": rows, "text": text}


CAPYTAINE_FARM_MESH = (10, 50, 4)
"""Per-cylinder mesh (nr, ntheta, nz of the closed 2D-long cylinder): 600 immersed panels,
within 2 % of MS for R = 2.85 m, D = 0.5 m (docs/hydrodynamics.md, Capytaine mesh study)."""


def _capytaine_one_frequency(radius, draft, x, y, omega, hc, k) -> dict:
    """Time Capytaine 3 (default Green function) on the farm at one frequency; compare with MS."""
    body = farm_body(radius, draft, x, y, CAPYTAINE_FARM_MESH)
    capytaine_coefficients(farm_body(radius, draft, [0.0], [0.0], (4, 20, 2)), omega)  # solver set-up
    c0 = time.process_time()
    result = capytaine_coefficients(body, omega)
    cpu = time.process_time() - c0
    dev = deviations(hc, result, k)
    seconds = result[3]
    rows = [{"name": f"Capytaine 3 one frequency (omega = {omega:.3f} rad/s), {body.mesh.nb_faces} panels",
             "value": seconds, "unit": "s",
             "note": f"wall; CPU {cpu:.3g} s; max-norm dev. from MS: A {100 * dev['A']:.2f} %, "
                     f"B {100 * dev['B']:.2f} %, F {100 * dev['F']:.2f} %"}]
    return {"rows": rows, "seconds": seconds, "cpu": cpu, "text": ""}
