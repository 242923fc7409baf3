"""What the GA pays for its fast path: successive calls on new populations, in a fresh process.

A GA calls ``evaluate_population`` once per generation with a new population of the same size.
:func:`ga_call_times` times exactly that: ``calls`` successive calls of the GA's evaluator
(:func:`wecviz.optimize.studies.make_evaluator`, the distilled + adaptive fast path), each on a
different random population (:func:`wecviz.learn.validation.random_designs`, seeds
``seed``, ``seed + 1``, ...; drawn before timing), after ``warmup`` calls on other populations.

Run as a script (``python ga_calls.py CALLS DESIGNS SEED``), it prints the JSON of
:func:`ga_call_times`; :func:`measure_tree` runs it with another tree's ``wecviz`` on the path
(the baseline checkout), so each code version is measured in its own fresh process with no other
configuration's heap state. The script only uses names present since round one of issue 14
(``make_evaluator``, ``random_designs``, ``design_arrays``, ``single_threaded_torch``).
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path
from typing import Any

import wecviz
from wecviz.hydro._threads import single_threaded_torch
from wecviz.learn.validation import design_arrays, random_designs
from wecviz.optimize.studies import make_evaluator

SITE = "N46229"

BASELINES: tuple[tuple[str, str], ...] = (
    ("97a562b", "before issue 14 Deliver 6 round one"),
    ("cf1215a", "after round one (popfast5 merged)"),
)
"""Baseline commits of :func:`compare_trees` (git ref, label)."""


def ga_call_times(calls: int = 30, n_designs: int = 200, seed: int = 1000, warmup: int = 3,
                  site_id: str = SITE) -> dict[str, Any]:
    """CPU (s), wall (s) and minor page faults of ``calls`` GA calls, each on a new population.

    Returns ``cpu_s``, ``wall_s``, ``minflt`` (lists, one per timed call), their ``*_median`` and
    ``*_best``, ``calls``, ``designs`` and ``wecviz`` (the path of the package that ran).
    """
    evaluator = make_evaluator(site_id)
    populations = [design_arrays(random_designs(n_designs, seed=seed + i)) for i in range(warmup + calls)]
    cpu, wall, faults = [], [], []
    with single_threaded_torch():
        for i, arrays in enumerate(populations):
            f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
            t0, c0 = time.perf_counter(), time.process_time()
            evaluator.evaluate_population(*arrays)
            c1, t1 = time.process_time(), time.perf_counter()
            f1 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
            if i >= warmup:
                cpu.append(c1 - c0)
                wall.append(t1 - t0)
                faults.append(f1 - f0)
    out: dict[str, Any] = {"calls": calls, "designs": n_designs, "wecviz": str(Path(wecviz.__file__).parent)}
    for name, values in (("cpu_s", cpu), ("wall_s", wall), ("minflt", faults)):
        out[name] = values
        out[f"{name}_median"] = statistics.median(values)
        out[f"{name}_best"] = min(values)
    return out


def measure_tree(tree: str | Path | None = None, calls: int = 30, n_designs: int = 200, seed: int = 1000,
                 timeout_s: float = 600.0) -> dict[str, Any]:
    """:func:`ga_call_times` in a fresh Python process whose ``wecviz`` is the one in ``tree``.

    ``tree``: a checkout (its root holds the ``wecviz`` package); None = this package's tree.
    One thread for torch and BLAS, as in the bench.
    """
    root = Path(tree) if tree is not None else Path(__file__).resolve().parents[2]
    env = dict(os.environ, PYTHONPATH=str(root), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    done = subprocess.run([sys.executable, "-P", str(Path(__file__).resolve()), str(calls), str(n_designs), str(seed)],
                          env=env, cwd=root, capture_output=True, text=True, timeout=timeout_s, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"ga_calls in {root} failed ({done.returncode}): {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def checkout(ref: str, directory: str | Path) -> Path | None:
    """The files of commit ``ref`` of this package's git repository under ``directory`` (None without git)."""
    root = Path(__file__).resolve().parents[2]
    target = Path(directory) / ref
    with tempfile.TemporaryFile() as archive:
        done = subprocess.run(["git", "-C", str(root), "archive", "--format=tar", ref], stdout=archive,
                              stderr=subprocess.DEVNULL, check=False)
        if done.returncode != 0:
            return None
        archive.seek(0)
        with tarfile.open(fileobj=archive) as tar:
            tar.extractall(target, filter="data")
    return target


def compare_trees(baselines: tuple[tuple[str, str], ...] = BASELINES, calls: int = 30, n_designs: int = 200,
                  seed: int = 1000) -> list[dict[str, Any]]:
    """:func:`measure_tree` of each baseline commit and of this tree, one after the other, same populations.

    Returns one dict per tree (the :func:`ga_call_times` keys plus ``ref`` and ``label``); a baseline
    that cannot be checked out (no git repository) is left out.
    """
    out = []
    with tempfile.TemporaryDirectory(prefix="wecviz-ga-calls-") as tmp:
        for ref, label in baselines:
            tree = checkout(ref, tmp)
            if tree is not None:
                out.append({"ref": ref, "label": label} | measure_tree(tree, calls, n_designs, seed))
        out.append({"ref": "this tree", "label": "the code under test"} | measure_tree(None, calls, n_designs, seed))
    return out


def compare_markdown(rows: list[dict[str, Any]]) -> str:
    """Markdown table of :func:`compare_trees` (CPU and wall ms, minor page faults per call)."""
    lines = ["| code | CPU ms median / best | wall ms median / best | minor page faults per call, median / best |",
             "|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['ref']} ({r['label']}) | {1e3 * r['cpu_s_median']:.1f} / {1e3 * r['cpu_s_best']:.1f} | "
                     f"{1e3 * r['wall_s_median']:.1f} / {1e3 * r['wall_s_best']:.1f} | "
                     f"{r['minflt_median']:.0f} / {r['minflt_best']:.0f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    calls_arg, designs_arg, seed_arg = (int(v) for v in sys.argv[1:4])
    print(json.dumps(ga_call_times(calls_arg, designs_arg, seed_arg)))
