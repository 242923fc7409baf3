"""``wecviz bench``: named benchmark sections, a table printer and docs/benchmarks.md writer.

Each section is a function registered with :func:`register` that returns a dict with
``"rows"``: a list of ``{"name": str, "value": float, "unit": str, "note": str}`` and optional
``"text"``: extra Markdown placed in the docs section. :func:`run` executes sections,
prints a table or JSON and (optionally) rewrites the section ``## <title>`` of
docs/benchmarks.md, keeping every other section untouched.
"""

from __future__ import annotations

import json
import os
import platform
import re
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wecviz.files import write_text_atomic


@dataclass(frozen=True)
class Section:
    """A benchmark section: ``func()`` returns {"rows": [...], "text": str (optional)}."""

    name: str
    title: str
    func: Callable[[], dict]


SECTIONS: dict[str, Section] = {}


def register(name: str, title: str) -> Callable[[Callable[[], dict]], Callable[[], dict]]:
    """Decorator registering a benchmark function under ``name`` with docs heading ``title``."""

    def deco(func: Callable[[], dict]) -> Callable[[], dict]:
        SECTIONS[name] = Section(name, title, func)
        return func

    return deco


def machine() -> dict:
    """Description of this machine: cores, CPU model, RAM, Python and numpy versions, load."""
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    ram_gib = float("nan")
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                ram_gib = int(line.split()[1]) / 2**20
                break
    except OSError:
        pass
    try:
        nproc = int(subprocess.run(["nproc"], capture_output=True, text=True, check=True).stdout.strip())
    except (OSError, ValueError, subprocess.CalledProcessError):
        nproc = os.cpu_count() or 0
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    return {
        "nproc": nproc,
        "cpu": cpu,
        "ram_gib": round(ram_gib, 1),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "load_1min": round(load, 2),
        "date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    }


def best_of(func: Callable[[], object], repeat: int = 3) -> float:
    """Smallest wall time (s) of ``repeat`` calls of ``func``."""
    return best_of_wall_cpu(func, repeat)[0]


def best_of_wall_cpu(func: Callable[[], object], repeat: int = 3) -> tuple[float, float]:
    """Smallest wall time and smallest process CPU time (s) of ``repeat`` calls of ``func``.

    On a shared machine the CPU time (all threads of this process) is the better measure of
    the work done; the wall time includes waiting for other jobs.
    """
    walls, cpus = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        func()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return min(walls), min(cpus)


def format_table(results: dict[str, dict]) -> str:
    """Plain-text table of every section's rows."""
    lines = [f"{'section':<10} {'benchmark':<58} {'value':>12} {'unit':<8} note"]
    for name, res in results.items():
        for row in res["rows"]:
            lines.append(f"{name:<10} {row['name']:<58} {row['value']:12.4g} {row['unit']:<8} {row.get('note', '')}")
    return "\n".join(lines)


def section_markdown(section: Section, result: dict, info: dict) -> str:
    """Markdown body of one docs section (heading included)."""
    out = [f"## {section.title}", ""]
    out.append(
        f"Measured {info['date_utc']} by `wecviz bench {section.name} --write-docs` on {info['nproc']} cores "
        f"({info['cpu']}), {info['ram_gib']} GiB RAM, Python {info['python']}, numpy {info['numpy']}; "
        f"1-min load average at the start {info['load_1min']} (other jobs share the machine)."
    )
    out += ["", "| benchmark | value | unit | note |", "|---|---|---|---|"]
    for row in result["rows"]:
        out.append(f"| {row['name']} | {row['value']:.4g} | {row['unit']} | {row.get('note', '')} |")
    if result.get("text"):
        out += ["", result["text"].strip()]
    return "\n".join(out) + "\n"


def write_docs(path: Path, section: Section, body: str) -> None:
    """Replace (or append) the ``## <title>`` section of the Markdown file ``path``."""
    text = path.read_text() if path.exists() else "# Benchmarks\n\nWritten by `wecviz bench --write-docs`.\n"
    pattern = re.compile(rf"^## {re.escape(section.title)}\n.*?(?=^## |\Z)", re.DOTALL | re.MULTILINE)
    if pattern.search(text):
        text = pattern.sub(lambda _: body + "\n", text, count=1)
    else:
        text = text.rstrip("\n") + "\n\n" + body
    write_text_atomic(path, text.rstrip("\n") + "\n")


def run(names: list[str] | None = None, as_json: bool = False, docs: bool = False,
        docs_path: Path | None = None) -> dict:
    """Run the named sections (all when empty); print; optionally update docs/benchmarks.md."""
    _load_sections()
    names = names or list(SECTIONS)
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        raise KeyError(f"unknown benchmark section(s) {unknown}; available: {sorted(SECTIONS)}")
    info = machine()
    results = {n: SECTIONS[n].func() for n in names}
    if as_json:
        print(json.dumps({"machine": info, "results": results}, indent=1, default=float))
    else:
        print(f"machine: {info}")
        print(format_table(results))
    if docs:
        path = docs_path or Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"
        for n in names:
            write_docs(path, SECTIONS[n], section_markdown(SECTIONS[n], results[n], info))
    return results


def _load_sections() -> None:
    """Import the modules that register sections (kept lazy: heavy imports)."""
    # each section lives next to its code; the hydro one is below
    import wecviz.learn.benchmark  # noqa: F401  (surrogate: sm_mbe_population_200_s, ms_design_s)
    from wecviz.evaluate import register_benchmark

    register_benchmark()  # evaluate: MS / MS-MBE single design, batched population
    from wecviz.optimize.studies import register_benchmark as register_optimize

    register_optimize()  # optimize: Study III GA (pop 200 x 100 gens, sm-mbe) and the polish
    from wecviz.dashboard.benchmark import register_benchmark as register_dashboard

    register_dashboard()  # dashboard: server-side drag callback (sm-mbe, 5 WECs)


# --- sections ---------------------------------------------------------------------------


@register("hydro", "Hydrodynamics (MS)")
def bench_hydro(capytaine: bool = True) -> dict:
    """5-WEC near-symmetrical farm, R = 2.85 m, D = 0.5 m, 200 frequencies 0.3-2.0 rad/s."""
    from wecviz.conventions import default_omega
    from wecviz.hydro.cylinder import clear_cache, resolve_truncation
    from wecviz.hydro.interaction import solve_array

    c6, s6 = np.cos(np.pi / 6), np.sin(np.pi / 6)
    c9, s9 = np.cos(np.pi / 9), np.sin(np.pi / 9)
    x = np.array([0, 30 * c6, 30 * c6, 60 * c9, 60 * c9])
    y = np.array([0, 30 * s6, -30 * s6, 60 * s9, -60 * s9])
    radius, draft = 2.85, 0.5
    omega = default_omega()

    def cold():
        clear_cache()
        return solve_array(radius, draft, x, y, omega)

    solve_array(radius, draft, x, y, omega[:2])  # imports and first-call set-up
    t_cold, c_cold = best_of_wall_cpu(cold, 5)
    hc = solve_array(radius, draft, x, y, omega)
    t_warm, c_warm = best_of_wall_cpu(lambda: solve_array(radius, draft, x, y, omega), 5)
    betas = np.linspace(0, 2 * np.pi, 36, endpoint=False)
    t_dirs, c_dirs = best_of_wall_cpu(lambda: solve_array(radius, draft, x, y, omega, betas), 3)
    tr = resolve_truncation(radius, draft, omega, min_gap=30.0 - 2 * radius)
    orders = f"N={tr.n_modes}, J={tr.n_interior}, M={tr.n_angular}, N_int={tr.n_exchange}"
    rows = [
        {"name": "MS 5 WECs x 200 omega, cold: wall", "value": t_cold, "unit": "s",
         "note": f"single-body operators computed; {orders}"},
        {"name": "MS 5 WECs x 200 omega, cold: CPU", "value": c_cold, "unit": "s", "note": "process CPU time"},
        {"name": "MS 5 WECs x 200 omega, warm: wall", "value": t_warm, "unit": "s",
         "note": "operators cached (LRU per R, D, omega grid, truncation), any layout"},
        {"name": "MS 5 WECs x 200 omega, warm: CPU", "value": c_warm, "unit": "s", "note": "process CPU time"},
        {"name": "MS 5 WECs x 200 omega x 36 directions, warm: wall", "value": t_dirs, "unit": "s",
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
    if capytaine:
        cpt = _capytaine_one_frequency(radius, draft, x, y, float(omega[100]), hc, 100)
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
    from wecviz.hydro._capytaine_study import capytaine_coefficients, deviations, farm_body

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
