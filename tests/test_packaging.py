"""Packaging: the wheel carries the modules and the run-time data; ``import wecviz`` stays cheap.

The full install-and-run check from an unrelated folder is ``.ci/wheel-smoke`` (run by CI).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import wecviz
from wecviz.resources import data_dir, data_path
from wecviz.sites import SCENARIOS, SITE_IDS

REPO = Path(__file__).resolve().parents[1]
WHEEL_INPUTS = ("pyproject.toml", "README.md", "wecviz", "data")
"""What pyproject.toml builds the wheel from (readme, packages, and data/ as wecviz._data)."""
SHIPPED = ("sites/*.json", "sites/*.npz", "models/*.json", "models/*.safetensors", "validation/*.json")
"""Files of data/ that the package reads at run time (relative to data/)."""
HEAVY = ("numpy", "scipy", "torch", "panel", "param", "bokeh", "holoviews", "dask", "pymoo", "matplotlib")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel built offline from a clean copy of the sources (no stale build/ output)."""
    pytest.importorskip("setuptools", minversion="77", reason="build backend setuptools>=77 unavailable offline")
    tmp = tmp_path_factory.mktemp("wheel")
    (tmp / "src").mkdir()
    for name in WHEEL_INPUTS:
        source = REPO / name
        if source.is_dir():
            shutil.copytree(source, tmp / "src" / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(source, tmp / "src" / name)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                    "-w", str(tmp / "dist"), str(tmp / "src")], check=True, capture_output=True, timeout=300)
    (built,) = (tmp / "dist").glob("wecviz-*.whl")
    return built


def test_wheel_carries_every_module_and_the_shipped_data(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    data = [p for pattern in SHIPPED for p in sorted((REPO / "data").glob(pattern))]
    assert {"sites.json", "usgs_series.npz", "manifest.json", "surrogate.safetensors", "summary.json"} <= {
        p.name for p in data}
    missing_data = [p for p in data if f"wecviz/_data/{p.relative_to(REPO / 'data').as_posix()}" not in names]
    assert not missing_data, f"not in the wheel: {missing_data}"
    # pyproject lists the packages by hand: a new folder of wecviz/ must be added there
    modules = [p.relative_to(REPO).as_posix() for p in (REPO / "wecviz").rglob("*.py")
               if "__pycache__" not in p.parts]
    missing_modules = [m for m in modules if m not in names]
    assert not missing_modules, f"add their packages to [tool.setuptools] packages in pyproject.toml: {missing_modules}"


def test_installed_wheel_reads_its_own_data(wheel: Path, tmp_path: Path) -> None:
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-index", "--target",
                    str(target), str(wheel)], check=True, capture_output=True, timeout=300)
    probe = ("import json, wecviz, wecviz.sites as s, wecviz.hydro.surrogate as m; "
             "print(json.dumps([wecviz.__file__, str(s.DATA_DIR), str(m.DEFAULT_MODEL_DIR), len(s.list_sites())]))")
    env = {**os.environ, "PYTHONPATH": str(target)}
    out = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, env=env, check=True, capture_output=True,
                         text=True, timeout=120).stdout
    package, sites_dir, models_dir, n_series = json.loads(out)
    installed = target / "wecviz"
    assert Path(package).parent == installed
    assert Path(sites_dir) == installed / "_data" / "sites"
    assert Path(models_dir) == installed / "_data" / "models"
    assert n_series == len(SITE_IDS) * len(SCENARIOS)  # every series, read from the installed copy


def test_checkout_reads_its_own_data_folder() -> None:
    assert data_dir() == Path(wecviz.__file__).resolve().parents[1] / "data" == REPO / "data"
    assert data_path("sites", "sites.json").is_file()


def test_import_wecviz_is_cheap() -> None:
    probe = (f"import sys, wecviz; dir(wecviz); wecviz.__all__; "
             f"print([m for m in sys.modules if m.split('.')[0] in {HEAVY!r}])")
    out = subprocess.run([sys.executable, "-c", probe], check=True, capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "[]"


def test_public_names_resolve_lazily_to_their_modules() -> None:
    from wecviz.design import FarmDesign
    from wecviz.evaluate import FarmEvaluator
    from wecviz.hydro.interaction import solve_array
    from wecviz.sites import load_csv_site, load_site

    for name in ("FarmEvaluator", "FarmDesign", "load_site", "load_csv_site", "solve_array",
                 "PRESCRIBED_LAYOUTS", "Environment"):
        assert name in wecviz.__all__ and name in dir(wecviz)
    assert (wecviz.FarmEvaluator, wecviz.FarmDesign, wecviz.load_site, wecviz.load_csv_site, wecviz.solve_array) == (
        FarmEvaluator, FarmDesign, load_site, load_csv_site, solve_array)
    for name in wecviz.__all__:
        assert getattr(wecviz, name) is not None
    with pytest.raises(AttributeError, match="no attribute 'not_a_public_name'"):
        wecviz.not_a_public_name  # noqa: B018
