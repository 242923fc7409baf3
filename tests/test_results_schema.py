"""The results schema: one declaration per metric, and the evaluate CLI's JSON unchanged by the refactor."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from wecviz.cli import main
from wecviz.schema import METRICS, get_metric

DATA = Path(__file__).parent / "data"
DESIGN = DATA / "design_near_symmetrical.json"
RECORDED = [
    ("evaluate_before_ms-mbe_NAWC24.json", ["--site", "NAWC24", "--method", "ms-mbe", "--n-omega", "40"], 1e-12),
    ("evaluate_before_sm-mbe_NAWC24.json", ["--site", "NAWC24", "--method", "sm-mbe", "--n-omega", "40"], 1e-5),
    ("evaluate_before_ms-mbe_regular.json", ["--regular", "0.8", "--method", "ms-mbe"], 1e-12),
]
"""(before file, options, relative tolerance). Issue 11's refactor matched all three to 1e-12. The sm-mbe
numbers then moved by up to ~1e-7 relative when issue 14 folded the committee mean into the networks'
last layer (float32 networks: another summation order, float32 epsilon 6e-8). The file was recorded on an
Intel Xeon; on an AMD EPYC the same code differs from it by up to 2.3e-6 relative (its BLAS picks other
float32 kernels, so other summation orders). 1e-5 relative (and 1e-6 absolute, for the committee spread, a
small difference of large numbers) is float32 round-off of the surrogate terms carried through the solve,
on any CPU, and still two orders of magnitude below the surrogates' own error (p99 1 %)."""


ADDED_KEYS = frozenset({"max_significant_relative_heave_over_draft", "device_max_significant_relative_heave_m",
                        "max_significant_pto_stroke_m", "significant_relative_heave_m",  # issue 15: relative motion
                        "warnings", "q_factor_note",  # issue 12: plausibility warnings
                        "fast_path"})  # issue 14: the trust verdict of ms-mbe / sm-mbe against MS
"""Top-level keys added to the evaluate JSON after the before files were recorded."""


def assert_same_json(new, old, where: str = "", rel_tol: float = 1e-12, added: frozenset[str] = frozenset()) -> None:
    """Same nesting, same key sets (``new`` may also have the top-level ``added`` keys), same strings
    and None, numbers to ``rel_tol`` relative."""
    if isinstance(old, dict):
        assert isinstance(new, dict), where
        assert set(new) - (added - set(old)) == set(old), f"{where}: keys differ: {(set(new) - added) ^ set(old)}"
        for k in old:
            assert_same_json(new[k], old[k], f"{where}.{k}", rel_tol)
    elif isinstance(old, list):
        assert isinstance(new, list) and len(new) == len(old), f"{where}: list length"
        for i, (a, b) in enumerate(zip(new, old)):
            assert_same_json(a, b, f"{where}[{i}]", rel_tol)
    elif isinstance(old, bool) or old is None or isinstance(old, str):
        assert new == old, f"{where}: {new!r} != {old!r}"
    else:
        assert isinstance(new, (int, float)) and not isinstance(new, bool), where
        assert type(new) is type(old), f"{where}: {type(new).__name__} != {type(old).__name__}"
        assert math.isclose(new, old, rel_tol=rel_tol, abs_tol=0.0 if rel_tol <= 1e-12 else 1e-6) or new == old, f"{where}: {new!r} != {old!r}"


@pytest.mark.parametrize("recorded, options, rel_tol", RECORDED, ids=[r[0] for r in RECORDED])
def test_cli_json_equals_the_recorded_before_file(recorded, options, rel_tol, capsys):
    if "sm-mbe" in options:
        pytest.importorskip("torch")
    assert main(["evaluate", str(DESIGN), *options, "--json"]) == 0
    new = json.loads(capsys.readouterr().out)
    assert ADDED_KEYS <= set(new) and isinstance(new["warnings"], list)
    assert_same_json(new, json.loads((DATA / recorded).read_text()), rel_tol=rel_tol, added=ADDED_KEYS)


def test_the_comparison_catches_a_changed_number_or_key():
    old = json.loads((DATA / "evaluate_before_ms-mbe_regular.json").read_text())
    changed = json.loads(json.dumps(old))
    changed["device_power_w"][2] *= 1 + 1e-9
    with pytest.raises(AssertionError, match="device_power_w"):
        assert_same_json(changed, old)
    changed = dict(old, extra=1)
    with pytest.raises(AssertionError, match="keys differ"):
        assert_same_json(changed, old)


def test_every_json_key_is_declared_once():
    keys = [m.json_key for m in METRICS]
    assert len(keys) == len(set(keys))
    old = json.loads((DATA / "evaluate_before_ms-mbe_NAWC24.json").read_text())
    assert set(old) - set(keys) == {"method", "mode", "climate", "n_devices", "violations", "design"}
    for m in METRICS:
        assert m.unit and m.description and m.label, m.name
    assert get_metric("farm_power_w").display(2500.0) == pytest.approx(2.5)
    assert get_metric("farm_power_w").shown_unit == "kW"
    with pytest.raises(KeyError, match="not one of"):
        get_metric("p_v")


def _netcdf_run(tmp_path, designs, options):
    import xarray as xr

    path = tmp_path / "designs.json"
    path.write_text(json.dumps([d.to_dict() for d in designs]) if isinstance(designs, list) else designs.to_json())
    nc = tmp_path / "out" / "metrics.nc"
    nc.parent.mkdir()
    assert main(["evaluate", str(path), *options, "--method", "ms-mbe", "--json", "--netcdf", str(nc)]) == 0
    with xr.open_dataset(nc, engine="h5netcdf") as ds:
        ds.load()
    assert [p.name for p in nc.parent.iterdir()] == ["metrics.nc"]  # atomic: no temporary file left
    return ds


def test_netcdf_of_one_design_holds_the_json_values_units_and_conventions(tmp_path, capsys):
    from wecviz.conventions import CONVENTIONS_BLOCK
    from wecviz.design import FarmDesign

    design = FarmDesign.from_layout("near-symmetrical")
    ds = _netcdf_run(tmp_path, design, ["--site", "NAWC24", "--n-omega", "8"])
    data = json.loads(capsys.readouterr().out)
    assert dict(ds.sizes) == {"device": 5, "year": len(data["years"]), "omega": 8,
                              "sea_state": len(data["sea_state_hs_m"])}
    for m in METRICS:
        name = m.variable_name
        if data.get(m.json_key) is None:  # None is left out (no power limit, no committee for ms-mbe)
            assert name not in ds and m.optional, m.name
            assert m.json_key in data or m.on_request, m.name  # only on-request keys leave the JSON
            continue
        assert ds[name].dims == m.dims, m.name
        assert ds[name].attrs["units"] == m.unit and ds[name].attrs["long_name"] == m.label
        np.testing.assert_allclose(ds[name].values, np.array(data[m.json_key], dtype=float), rtol=1e-15,
                                   err_msg=m.name)
    assert "power_limit_w" not in ds and "p_v_kw_per_m3" in ds
    assert ds.attrs["method"] == "ms-mbe" and FarmDesign.from_json(ds.attrs["design"]) == design
    assert ds.attrs["convention_time_factor"] == CONVENTIONS_BLOCK["time_factor"]


def test_netcdf_of_a_batch_pads_fewer_devices_and_regular_waves_have_no_sea_states(tmp_path, capsys):
    from wecviz.design import FarmDesign

    five = FarmDesign.from_layout("row")
    three = FarmDesign(radius=3.0, draft=0.5, x=(0.0, 30.0, 60.0), y=(0.0, 0.0, 0.0), pto_damping=(5e5,) * 3,
                       pto_stiffness=(-5e3,) * 3)
    ds = _netcdf_run(tmp_path, [five, three], ["--regular", "0.8"])
    data = json.loads(capsys.readouterr().out)
    assert ds.sizes["design"] == 2 and ds.sizes["device"] == 5 and ds.sizes["sea_state"] == 0
    assert list(ds["n_devices"].values) == [5, 3]
    np.testing.assert_allclose(ds["device_power_w"].values[1, :3], data[1]["device_power_w"], rtol=1e-15)
    assert np.isnan(ds["device_power_w"].values[1, 3:]).all()
    np.testing.assert_allclose(ds["q_factor"].values, [d["q_factor"] for d in data], rtol=1e-15)
    assert "aep_mwh" not in ds and FarmDesign.from_json(str(ds["design_json"].values[1])) == three


@pytest.mark.parametrize("bookkeeping", ["physical", "toolbox"])
def test_population_dataset_matches_the_single_design_metrics(bookkeeping):
    from wecviz.conventions import default_omega
    from wecviz.design import FarmDesign
    from wecviz.evaluate import FarmEvaluator
    from wecviz.schema import population_metrics_names
    from wecviz.sites import load_site

    designs = [FarmDesign.from_layout(name) for name in ("row", "column")]
    evaluator = FarmEvaluator(load_site("NAWC24"), method="ms-mbe", omega=default_omega(8), bookkeeping=bookkeeping)
    pop = evaluator.evaluate_population([d.radius for d in designs], [d.draft for d in designs],
                                        [d.x for d in designs], [d.y for d in designs],
                                        [d.pto_damping for d in designs], [d.pto_stiffness for d in designs])
    ds = pop.to_xarray()
    on_request = {m.name for m in METRICS if m.on_request} if bookkeeping == "physical" else set()
    assert set(ds.data_vars) == set(population_metrics_names()) - {"p_v_std_kw_per_m3"} - on_request  # no committee
    assert dict(ds.sizes) == {"design": 2, "device": 5} and ds["aep_mwh"].attrs["units"] == "MWh/yr"
    for i, design in enumerate(designs):
        single = evaluator.evaluate(design)
        for name in ds.data_vars:
            np.testing.assert_allclose(ds[name].values[i], getattr(single, name), rtol=1e-12, err_msg=name)


def test_cli_table_shows_every_scalar_metric_in_its_display_unit(tmp_path, capsys):
    assert main(["evaluate", str(DESIGN), "--regular", "0.8", "--method", "ms-mbe", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert main(["evaluate", str(DESIGN), "--regular", "0.8", "--method", "ms-mbe"]) == 0
    text = capsys.readouterr().out
    farm = get_metric("farm_power_w")
    assert f"{farm.label:<26} {data['farm_power_w'] / 1e3:12.5g} kW" in text
    scalars, devices = text.split("\n  device  ")
    for m in METRICS:
        shown = not m.dims and data.get(m.json_key) is not None
        assert (f"  {m.label} " in scalars) == shown, m.name
    head, *rows = devices.strip("\n").splitlines()
    assert head.split("  ") == [f"{m.label} ({m.shown_unit})" if m.shown_unit else m.label
                                for m in METRICS if m.dims == ("device",)]
    assert [int(r.split()[0]) for r in rows] == list(range(data["n_devices"]))


def test_cli_netcdf_into_a_missing_folder_is_a_usage_error(tmp_path, capsys):
    assert main(["evaluate", str(DESIGN), "--regular", "0.8", "--method", "ms-mbe",
                 "--netcdf", str(tmp_path / "no" / "x.nc")]) == 2
    assert "--netcdf: the folder" in capsys.readouterr().err  # checked before anything is computed
