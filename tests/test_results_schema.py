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
    ("evaluate_before_ms-mbe_NAWC24.json", ["--site", "NAWC24", "--method", "ms-mbe", "--n-omega", "40"]),
    ("evaluate_before_sm-mbe_NAWC24.json", ["--site", "NAWC24", "--method", "sm-mbe", "--n-omega", "40"]),
    ("evaluate_before_ms-mbe_regular.json", ["--regular", "0.8", "--method", "ms-mbe"]),
]


def assert_same_json(new, old, where: str = "") -> None:
    """Same nesting, same key sets, same strings and None, numbers to 1e-12 relative."""
    if isinstance(old, dict):
        assert isinstance(new, dict), where
        assert set(new) == set(old), f"{where}: keys differ: {set(new) ^ set(old)}"
        for k in old:
            assert_same_json(new[k], old[k], f"{where}.{k}")
    elif isinstance(old, list):
        assert isinstance(new, list) and len(new) == len(old), f"{where}: list length"
        for i, (a, b) in enumerate(zip(new, old)):
            assert_same_json(a, b, f"{where}[{i}]")
    elif isinstance(old, bool) or old is None or isinstance(old, str):
        assert new == old, f"{where}: {new!r} != {old!r}"
    else:
        assert isinstance(new, (int, float)) and not isinstance(new, bool), where
        assert type(new) is type(old), f"{where}: {type(new).__name__} != {type(old).__name__}"
        assert math.isclose(new, old, rel_tol=1e-12, abs_tol=0.0) or new == old, f"{where}: {new!r} != {old!r}"


@pytest.mark.parametrize("recorded, options", RECORDED, ids=[r[0] for r in RECORDED])
def test_cli_json_equals_the_recorded_before_file(recorded, options, capsys):
    if "sm-mbe" in options:
        pytest.importorskip("torch")
    assert main(["evaluate", str(DESIGN), *options, "--json"]) == 0
    assert_same_json(json.loads(capsys.readouterr().out), json.loads((DATA / recorded).read_text()))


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
