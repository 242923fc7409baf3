"""The CLI as a process: closed pipes, bugs with and without --debug, atomic writes under SIGKILL, NetCDF.

Sub-processes only where the process itself is under test; the rest runs in-process.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wecviz.cli import main
from wecviz.files import atomic_path, write_json_atomic, write_text_atomic

ROOT = Path(__file__).resolve().parent.parent
HYDRO = ["hydro", "--radius", "2", "--draft", "1", "--x", "0,12", "--y", "0,5"]


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}


def test_closed_pipe_ends_quietly():
    proc = subprocess.Popen(
        [sys.executable, "-m", "wecviz", *HYDRO, "--omega-range", "0.3:2:400", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=_env(),
    )
    assert proc.stdout.read(20)  # like `| head -c 20`
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0 and err == "", err


_BUG = """
import sys
import wecviz.commands.sites as sites
def broken(args):
    return {}["missing"]
sites.run = broken
from wecviz.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("debug", [False, True])
def test_a_bug_is_one_line_and_the_traceback_needs_debug(debug):
    argv = ["--debug", "sites"] if debug else ["sites"]
    proc = subprocess.run(
        [sys.executable, "-c", _BUG, *argv], capture_output=True, text=True, env=_env(), timeout=60, check=False
    )
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith("wecviz sites: bug: unexpected KeyError") and "--debug" in lines[-1]
    assert ("Traceback (most recent call last)" in proc.stderr) is debug
    if not debug:
        assert len(lines) == 1


def test_debug_after_the_command_also_works(monkeypatch, capsys):
    from wecviz.commands import sites

    monkeypatch.setattr(sites, "run", lambda args: 1 / 0)
    assert main(["sites", "--debug"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "ZeroDivisionError" in err.splitlines()[-1]


def test_a_missing_dependency_is_an_error_naming_it(monkeypatch, capsys, tmp_path):
    from wecviz.commands import hydro

    def no_h5py(coefficients, path):
        raise ModuleNotFoundError("No module named 'h5py'", name="h5py")

    monkeypatch.setattr(hydro, "export_netcdf", no_h5py)
    assert main([*HYDRO, "--omega", "1", "--netcdf", str(tmp_path / "a.nc")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "wecviz hydro: error: missing dependency 'h5py': install it (pip install h5py)"


def test_an_import_error_inside_wecviz_is_a_bug_not_a_dependency(monkeypatch, capsys):
    from wecviz.commands import sites

    def broken(args):
        raise ImportError("cannot import name 'gone'", name="wecviz.gone")

    monkeypatch.setattr(sites, "run", broken)
    assert main(["sites"]) == 1
    assert capsys.readouterr().err.startswith("wecviz sites: bug: unexpected ImportError")


# -- atomic writes ------------------------------------------------------------------------------
def test_atomic_write_uses_umask_permissions_and_replaces(tmp_path):
    old = os.umask(0o027)
    try:
        path = write_text_atomic(tmp_path / "a.txt", "one")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o640 and path.read_text() == "one"
    write_json_atomic(path, {"v": 2})
    assert json.loads(path.read_text()) == {"v": 2}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_atomic_write_failure_keeps_the_old_file_and_no_temp(tmp_path):
    path = write_text_atomic(tmp_path / "a.txt", "old")
    with pytest.raises(RuntimeError), atomic_path(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("writer failed")
    assert path.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]
    with pytest.raises(ValueError):  # NaN is not standard JSON: refused before the file is touched
        write_json_atomic(path, {"v": float("nan")})
    assert path.read_text() == "old" and len(list(tmp_path.iterdir())) == 1


_KILLED_WRITER = """
import sys, time
from wecviz.files import atomic_path
with atomic_path(sys.argv[1]) as tmp:
    tmp.write_text("half a file")
    print("writing", flush=True)
    time.sleep(60)
"""


def test_sigkill_inside_an_atomic_write_leaves_the_target_and_the_orphan_is_cleaned(tmp_path):
    target = tmp_path / "result.json"
    write_text_atomic(target, "complete")
    proc = subprocess.Popen(
        [sys.executable, "-c", _KILLED_WRITER, str(target)], stdout=subprocess.PIPE, text=True, env=_env()
    )
    assert proc.stdout.readline().strip() == "writing"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    orphans = [p for p in tmp_path.iterdir() if p.name != target.name]
    assert target.read_text() == "complete" and len(orphans) == 1 and orphans[0].name.endswith(".tmp")
    write_text_atomic(target, "next")  # the next writer removes the dead writer's temporary file
    assert target.read_text() == "next" and sorted(p.name for p in tmp_path.iterdir()) == [target.name]


# -- NetCDF -------------------------------------------------------------------------------------
def test_hydro_netcdf_opens_in_xarray_and_capytaine(tmp_path, capsys):
    import xarray as xr

    path = tmp_path / "array.nc"
    assert main([*HYDRO, "--omega", "0.6,1.1", "--netcdf", str(path)]) == 0
    assert f"wrote {path}" in capsys.readouterr().err
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~_current_umask()
    with xr.open_dataset(path) as ds:
        np.testing.assert_allclose(ds.omega.values, [0.6, 1.1])
        assert {"added_mass", "radiation_damping", "excitation_force"} <= set(ds.data_vars)
        loaded = ds.load()
    cpt_xarray = pytest.importorskip("capytaine.io.xarray")
    merged = cpt_xarray.merge_complex_values(loaded)
    assert np.iscomplexobj(merged.excitation_force.values)
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_hydro_netcdf_engine_is_a_declared_dependency():
    text = (ROOT / "pyproject.toml").read_text()
    deps = text.split("dependencies = [", 1)[1].split("]", 1)[0]
    assert '"h5netcdf' in deps and '"h5py' in deps


def test_optimize_result_names_hold_the_settings_that_make_runs_differ():
    from wecviz.commands.optimize import result_path
    from wecviz.optimize.studies import StudyRequest

    base = StudyRequest(site="NAWC24", study="II", pop_size=40, n_gen=7, seed=3)
    variants = [base, *(dataclasses.replace(base, **change) for change in (
        {"n_gen": 8}, {"pop_size": 41}, {"seed": 4}, {"objective": "aep"}, {"heave_limit": 0.5},
        {"device_power_limit_w": 3e5}, {"n_omega": 100}, {"study": "PC", "control": "farm"},
        {"study": "PC", "control": "device"}))]
    names = [Path(result_path("out", r)).name for r in variants]
    assert len(set(names)) == len(names)
    assert names[0] == "optimize-II-NAWC24-hist-sm-mbe-pop40-gen7-seed3.json"
    assert names[-1] == "optimize-PC-device-NAWC24-hist-sm-mbe-pop40-gen7-seed3.json"
