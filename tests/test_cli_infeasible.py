"""Consistent infeasibility: overlapping or coincident cylinders are flagged and not evaluated by any method."""

from __future__ import annotations

import json

import numpy as np
import pytest

from wecviz.cli import main
from wecviz.hydro.providers import get_provider, overlapping

BASE = {"radius": 3.0, "draft": 1.0, "y": [0.0, 0.0, 0.0], "pto_damping": 1.0e5, "pto_stiffness": 0.0}
BATCH = [
    {**BASE, "x": [0.0, 0.0, 40.0]},  # two devices at the same point
    {**BASE, "x": [0.0, 4.0, 40.0]},  # overlapping (4 m < 2R = 6 m)
    {**BASE, "x": [0.0, 40.0, 80.0]},  # feasible
]


def test_overlapping_marks_layouts_with_touching_cylinders():
    x = np.array([[0.0, 0.0], [0.0, 6.0], [0.0, 6.01]])
    assert overlapping(np.full(3, 3.0), x, np.zeros_like(x)).tolist() == [True, True, False]


@pytest.mark.parametrize("method", ["ms", "ms-mbe", "sm-mbe"])
def test_every_method_flags_overlap_and_keeps_the_rest_of_the_batch(method, tmp_path, capsys):
    path = tmp_path / "batch.json"
    path.write_text(json.dumps(BATCH))
    rc = main(["evaluate", str(path), "--regular", "1", "--method", method, "--allow-infeasible", "--json"])
    captured = capsys.readouterr()
    assert rc == 0 and "Traceback" not in captured.err and captured.err == ""
    out = json.loads(captured.out)
    for record in out[:2]:
        assert record["p_v_kw_per_m3"] is None and record["q_factor"] is None
        assert any(v["field"] == "spacing[0,1]" and "overlap" in v["message"] for v in record["violations"])
        assert record["warnings"][0].startswith("not evaluated: the cylinders overlap")
    alone = json.loads(json.dumps(BATCH[2]))
    single = tmp_path / "single.json"
    single.write_text(json.dumps(alone))
    assert main(["evaluate", str(single), "--regular", "1", "--method", method, "--json"]) == 0
    reference = json.loads(capsys.readouterr().out)
    assert out[2]["p_v_kw_per_m3"] == pytest.approx(reference["p_v_kw_per_m3"], rel=1e-9)
    assert out[2]["violations"] == []


def test_without_allow_infeasible_the_overlap_is_named_and_exit_2(tmp_path, capsys):
    path = tmp_path / "batch.json"
    path.write_text(json.dumps(BATCH))
    assert main(["evaluate", str(path), "--regular", "1", "--method", "ms-mbe"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"wecviz evaluate: error: {path}: infeasible design: ")
    assert "design 0: spacing[0,1]" in err and "overlap" in err and "design 1: spacing[0,1]" in err
    assert "design 2" not in err and "--allow-infeasible" in err


@pytest.mark.parametrize("method", ["ms", "ms-mbe"])
def test_provider_batch_fills_nan_only_for_the_overlapping_layout(method):
    provider = get_provider(method)
    x = np.array([[0.0, 4.0], [0.0, 40.0]])
    bc = provider.batch([3.0, 3.0], [1.0, 1.0], x, np.zeros_like(x), np.array([0.8, 1.2]))
    assert np.isnan(bc.added_mass[0]).all() and np.isnan(bc.excitation_force[0]).all()
    one = provider.batch([3.0], [1.0], x[1:], np.zeros((1, 2)), np.array([0.8, 1.2]))
    np.testing.assert_allclose(bc.added_mass[1], one.added_mass[0])
    np.testing.assert_allclose(bc.excitation_force[1], one.excitation_force[0])


def test_a_batch_of_only_overlapping_layouts_is_all_nan():
    provider = get_provider("ms-mbe")
    x = np.array([[0.0, 0.0], [0.0, 1.0]])
    bc = provider.batch([3.0, 3.0], [1.0, 1.0], x, np.zeros_like(x), np.array([1.0]))
    assert bc.added_mass.shape == (2, 1, 2, 2) and np.isnan(bc.added_mass).all()
    assert np.iscomplexobj(bc.excitation_force) and np.isnan(bc.isolated_damping).all()
