"""``wecviz bench``: named benchmark sections, a table printer and docs/benchmarks.md writer.

The package sits on top of the library: each area has its module (:mod:`~wecviz.bench.hydro`,
:mod:`~wecviz.bench.surrogate`, :mod:`~wecviz.bench.evaluate`, :mod:`~wecviz.bench.optimize`,
:mod:`~wecviz.bench.dashboard`, :mod:`~wecviz.bench.browser`), and :data:`SECTIONS` below lists
them explicitly; no library module imports this package. A section function ``func(quick)``
returns a dict with ``"rows"``: a list of ``{"name": str, "value": float, "unit": str, "note":
str}`` and optional ``"text"``: extra Markdown placed in the docs section. A section that takes
options (``against`` of the browser section) names them in ``Section.options``; :func:`run`
passes them as keywords. ``quick=True`` runs a small configuration (seconds; for tests, never
written to the docs). :func:`run` executes sections, prints a table or JSON
and (optionally) rewrites the section ``## <title>`` of docs/benchmarks.md, keeping every
other section untouched.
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

from wecviz.bench import browser, dashboard, evaluate, hydro, optimize, scaling, surrogate
from wecviz.files import write_text_atomic

DOCS_PATH = Path(__file__).resolve().parents[2] / "docs" / "benchmarks.md"
"""docs/benchmarks.md of the source checkout (what ``--write-docs`` rewrites)."""


@dataclass(frozen=True)
class Section:
    """A benchmark section: ``func(quick)`` returns {"rows": [...], "text": str (optional)}.

    ``default``: run by a plain ``wecviz bench`` (``False`` for sections that take long; name them).
    """

    name: str
    title: str
    func: Callable[..., dict]
    options: tuple[str, ...] = ()
    """Keyword options ``func`` accepts beyond ``quick`` (e.g. ``against``)."""
    default: bool = True
    """Run by a plain ``wecviz bench`` (False: only when named, e.g. the minutes-long scaling)."""


SECTIONS: dict[str, Section] = {
    s.name: s
    for s in (
        Section("hydro", "Hydrodynamics (MS)", hydro.bench_hydro),
        Section("surrogate", "Surrogates (SM-MBE) vs MS", surrogate.bench_surrogate),
        Section("evaluate", "Farm evaluator (dynamics and metrics)", evaluate.bench_evaluate),
        Section("optimize", "Optimisation (GA and refinement)", optimize.bench_optimize),
        Section("dashboard", "Dashboard", dashboard.bench_dashboard),
        Section("browser", "Dashboard in the browser", browser.bench_browser,
                options=("against", "wecs", "repeats")),
        Section("scaling", "Cost versus N", scaling.bench_scaling, default=False),
    )
}
"""Every section, in the order ``wecviz bench`` runs them; the titles are the docs headings.
``scaling`` (minutes) runs only when named."""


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
        env = {k: v for k, v in os.environ.items() if not k.startswith("OMP_")}  # GNU nproc obeys OMP_NUM_THREADS
        nproc = int(subprocess.run(["nproc"], capture_output=True, text=True, check=True, env=env).stdout.strip())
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
        docs_path: Path | None = None, quick: bool = False, **options: object) -> dict:
    """Run the named sections (the default ones when empty); print; optionally update docs/benchmarks.md.

    ``quick`` runs each section's small configuration; it cannot be combined with ``docs``
    (the docs hold the full measurements only). ``options`` (those not None) go to the sections
    that declare them, e.g. ``against="/tmp/wecviz-base"`` for the browser section.
    """
    names = names or [n for n, s in SECTIONS.items() if s.default]
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        raise KeyError(f"unknown benchmark section(s) {unknown}; available: {sorted(SECTIONS)}")
    if quick and docs:
        raise ValueError("quick: the quick configuration is never written to docs/benchmarks.md")
    options = {k: v for k, v in options.items() if v is not None}
    for key in options:
        if not all(key in SECTIONS[n].options for n in names):
            takers = [n for n in SECTIONS if key in SECTIONS[n].options]
            raise ValueError(f"{key}: only for the section(s) {takers}; got {names}")
    info = machine()
    results = {n: SECTIONS[n].func(quick, **options) for n in names}
    if as_json:
        print(json.dumps({"machine": info, "results": results}, indent=1, default=float))
    else:
        print(f"machine: {info}")
        print(format_table(results))
    if docs:
        path = docs_path or DOCS_PATH
        for n in names:
            write_docs(path, SECTIONS[n], section_markdown(SECTIONS[n], results[n], info))
    return results


__all__ = ["DOCS_PATH", "SECTIONS", "Section", "format_table", "machine", "run", "section_markdown", "write_docs"]
