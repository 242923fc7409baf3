"""Without the dashboard's packages (panel, holoviews, bokeh, param) the library and ``wecviz bench`` still work.

Each test runs a fresh interpreter with a ``sitecustomize`` on ``PYTHONPATH`` that installs a
``sys.meta_path`` finder raising ImportError for those packages, as if they were not installed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BLOCKED = ("panel", "holoviews", "bokeh", "param")

SITECUSTOMIZE = f"""
import sys
from importlib.abc import MetaPathFinder

BLOCKED = {BLOCKED!r}


class BlockOptional(MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"{{name}} is blocked: the test runs as if it were not installed")
        return None


sys.meta_path.insert(0, BlockOptional())
"""

IMPORT_ALL = """
import importlib
import os
import pkgutil
import sys

import wecviz

try:
    import panel  # noqa: F401
except ImportError:
    pass
else:
    raise SystemExit("the blocker did not block panel")



def walk(path, prefix):
    # pkgutil.iter_modules per folder: unlike walk_packages it imports nothing while listing
    for m in pkgutil.iter_modules([path]):
        yield prefix + m.name
        if m.ispkg:
            yield from walk(os.path.join(path, m.name), prefix + m.name + ".")


names = sorted(n for n in walk(wecviz.__path__[0], "wecviz.")
               if not n.startswith("wecviz.dashboard") and n != "wecviz.__main__")
top = ("wecviz.bench", "wecviz.commands", "wecviz.cli")
library = [n for n in names if not n.startswith(top)]
for name in library:
    importlib.import_module(name)
leaked = sorted(m for m in sys.modules if m.startswith(("wecviz.bench", "wecviz.dashboard")))
if leaked:
    raise SystemExit(f"library modules imported {leaked}")
for name in names:
    importlib.import_module(name)
print(len(library), len(names))
"""


def _run(args: list[str], tmp_path: Path, timeout: float = 120.0) -> subprocess.CompletedProcess:
    (tmp_path / "sitecustomize.py").write_text(SITECUSTOMIZE)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(REPO), os.environ.get("PYTHONPATH", "")]),
           "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, *args], cwd=tmp_path, env=env, capture_output=True, text=True, check=False,
                          timeout=timeout)


def test_every_non_dashboard_module_imports_without_the_dashboard_packages(tmp_path):
    proc = _run(["-c", IMPORT_ALL], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:] + proc.stdout[-1000:]
    n_library, n_all = map(int, proc.stdout.split())
    assert n_library >= 30 and n_all > n_library  # the walk found the package, bench and commands included


@pytest.mark.parametrize("section", ["hydro", "evaluate"])
def test_bench_runs_without_the_dashboard_packages(tmp_path, section):
    proc = _run(["-m", "wecviz", "bench", section, "--quick", "--json"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout)
    rows = out["results"][section]["rows"]
    assert len(rows) >= 5 and out["machine"]["nproc"] >= 1
    assert all(row["value"] > 0 for row in rows if row["unit"] == "s")
