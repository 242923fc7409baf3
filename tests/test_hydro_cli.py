"""``wecviz hydro`` CLI: JSON layout, NetCDF export, bad-argument exit codes."""

import json

import numpy as np
import pytest

from wecviz.cli import main
from wecviz.conventions import CONVENTIONS_BLOCK
from wecviz.hydro.interaction import solve_array

BASE = ["hydro", "--radius", "2", "--draft", "1", "--x", "0,12", "--y", "0,5"]


def test_json_output(capsys):
    assert main(BASE + ["--omega", "0.5,1.2", "--beta", "0.3", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"omega", "added_mass", "radiation_damping", "excitation_force", "conventions"} <= set(doc)
    assert doc["conventions"] == CONVENTIONS_BLOCK
    hc = solve_array(2.0, 1.0, [0, 12], [0, 5], [0.5, 1.2], 0.3)
    np.testing.assert_allclose(doc["added_mass"], hc.added_mass)
    np.testing.assert_allclose(doc["radiation_damping"], hc.radiation_damping)
    fe = np.array(doc["excitation_force"]["re"]) + 1j * np.array(doc["excitation_force"]["im"])
    np.testing.assert_allclose(fe, hc.excitation_force)
    assert np.shape(doc["added_mass"]) == (2, 2, 2) and np.shape(doc["excitation_force"]["re"]) == (2, 2)


def test_omega_range_and_netcdf(tmp_path, capsys):
    import xarray as xr

    path = tmp_path / "out.nc"
    assert main(BASE + ["--omega-range", "0.3:2.0:5", "--netcdf", str(path)]) == 0
    ds = xr.open_dataset(path)
    np.testing.assert_allclose(ds.omega.values, np.linspace(0.3, 2.0, 5))
    assert set(ds.excitation_force.dims) == {"omega", "wave_direction", "influenced_dof", "complex"}
    ds.close()


@pytest.mark.parametrize(
    "args,name",
    [
        (["--radius", "-1", "--draft", "1", "--x", "0", "--y", "0", "--omega", "1"], "--radius"),
        (["--radius", "2", "--draft", "50", "--x", "0", "--y", "0", "--omega", "1"], "--draft"),
        (["--radius", "2", "--draft", "1", "--x", "0,3", "--y", "0,0", "--omega", "1"], "--x/--y"),
        (["--radius", "2", "--draft", "1", "--x", "0,abc", "--y", "0,0", "--omega", "1"], "--x"),
        (["--radius", "2", "--draft", "1", "--x", "0,10", "--y", "0", "--omega", "1"], "--y"),
        (["--radius", "2", "--draft", "1", "--x", "0", "--y", "0", "--omega", "1,x"], "--omega"),
        (["--radius", "2", "--draft", "1", "--x", "0", "--y", "0", "--omega", "-1"], "--omega"),
        (["--radius", "2", "--draft", "1", "--x", "0", "--y", "0", "--omega-range", "1:0.5:3"], "--omega-range"),
        (["--radius", "2", "--draft", "1", "--x", "0", "--y", "0", "--omega", "1", "--depth", "0"], "--depth"),
        (["--radius", "2", "--draft", "1", "--x", "0", "--y", "0", "--omega", "1", "--method", "bem"], "--method"),
        (["--radius", "nan", "--draft", "1", "--x", "0", "--y", "0", "--omega", "1"], "--radius"),
    ],
)
def test_bad_arguments_exit_2(args, name, capsys):
    assert main(["hydro"] + args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and name in err
