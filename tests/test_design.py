"""FarmDesign: bounds and violations, JSON schema, prescribed layouts."""

import json
import math

import numpy as np
import pytest

from wecviz.design import (
    PAPER_BOUNDS,
    PRESCRIBED_LAYOUTS,
    DesignError,
    FarmDesign,
    Violation,
    designs_from_json,
    grid_layout,
    layout_pitch,
    staggered_layout,
)


def feasible() -> FarmDesign:
    return FarmDesign.from_layout("near-symmetrical", radius=3.0, draft=0.5)


def fields(design: FarmDesign) -> set[str]:
    return {v.field for v in design.violations()}


def test_prescribed_layout_coordinates():
    x, y = PRESCRIBED_LAYOUTS["near-symmetrical"]
    np.testing.assert_allclose(x, [0, 30 * math.cos(math.pi / 6), 30 * math.cos(math.pi / 6),
                                   60 * math.cos(math.pi / 9), 60 * math.cos(math.pi / 9)])
    np.testing.assert_allclose(y, [0, 15, -15, 60 * math.sin(math.pi / 9), -60 * math.sin(math.pi / 9)])
    assert PRESCRIBED_LAYOUTS["row"] == ((0, 30, 60, 90, 120), (0, 0, 0, 0, 0))
    assert PRESCRIBED_LAYOUTS["column"] == ((0, 0, 0, 0, 0), (0, 30, -30, 60, -60))
    xf, yf = PRESCRIBED_LAYOUTS["far-symmetrical"]
    np.testing.assert_allclose(np.hypot(xf, yf), [0, 600, 600, 1200, 1200])
    np.testing.assert_allclose(np.arctan2(yf, xf)[1:], [math.pi / 3.8, -math.pi / 3.8] * 2)
    for name in ("near-symmetrical", "row", "column"):
        assert FarmDesign.from_layout(name).violations() == []
    assert {f[0] for f in fields(FarmDesign.from_layout("far-symmetrical"))} == {"x", "y"}


def test_aspect_ratio_view_is_consistent():
    d = FarmDesign.from_aspect_ratio(3.0, 6.0, x=(0,), y=(0,), pto_damping=(1.0,), pto_stiffness=(0.0,))
    assert d.draft == pytest.approx(0.5) and d.aspect_ratio == pytest.approx(6.0)
    assert d.volume == pytest.approx(math.pi * 9 * 0.5)


@pytest.mark.parametrize(
    "changes, expected",
    [
        ({"radius": 0.4, "draft": 0.5}, {"radius"}),
        ({"radius": 10.2, "draft": 5.0, "x": (0, 35, 35, 75, 75), "y": (0, 35, -35, 60, -60)}, {"radius"}),
        ({"radius": 3.0, "draft": 0.25}, {"aspect_ratio", "draft"}),
        ({"radius": 1.0, "draft": 6.0}, {"aspect_ratio"}),  # AR = 0.167 < 0.2
        ({"radius": 5.0, "draft": 21.0}, {"draft"}),
        ({"pto_damping": (5e5, 5e5, -1.0, 5e5, 5e5)}, {"pto_damping[2]"}),
        ({"pto_damping": (5e5, 5e5, 5e5, 5e5, 6e5)}, {"pto_damping[4]"}),
        ({"pto_stiffness": (-6e5, 0, 0, 0, 0)}, {"pto_stiffness[0]"}),
        ({"x": (0, 30, 30, 56, 170)}, {"x[4]"}),
        ({"x": (-1, 30, 30, 56, 56)}, {"x[0]"}),
        ({"y": (0, 15, -15, 20.5, -160)}, {"y[4]"}),
    ],
)
def test_each_bound_violation_is_detected(changes, expected):
    design = feasible().replace(**changes)
    assert fields(design) == expected
    with pytest.raises(DesignError) as info:
        design.validate()
    assert {v.field for v in info.value.violations} == expected
    for v in info.value.violations:
        assert isinstance(v, Violation) and v.allowed and v.field.split("[")[0] in v.message


def test_spacing_violation_names_the_pair_and_distance():
    # 2R + 10 = 16 m for R = 3; devices 0 and 1 are 15 m apart
    design = feasible().replace(x=(0, 15, 30, 56, 56), y=(0, 0, -15, 20.5, -20.5))
    found = [v for v in design.violations() if v.field.startswith("spacing")]
    assert [v.field for v in found] == ["spacing[0,1]"]
    assert found[0].value == pytest.approx(15.0)
    assert PAPER_BOUNDS.min_spacing(3.0) == 16.0
    assert PAPER_BOUNDS.x_range(5) == (0.0, pytest.approx(0.5 * math.sqrt(100000)))


def test_structural_errors_raise_at_construction():
    with pytest.raises(DesignError, match="y has 2 entries"):
        FarmDesign(1.0, 1.0, x=(0, 20, 40), y=(0, 0), pto_damping=(1, 1, 1), pto_stiffness=(0, 0, 0))
    with pytest.raises(DesignError, match="finite"):
        FarmDesign(1.0, 1.0, x=(0, float("nan")), y=(0, 0), pto_damping=(1, 1), pto_stiffness=(0, 0))
    with pytest.raises(DesignError, match="depth"):
        FarmDesign(1.0, 60.0, x=(0,), y=(0,), pto_damping=(1,), pto_stiffness=(0,))


def test_json_round_trip_and_schema():
    design = feasible().replace(pto_damping=(1e5, 2e5, 3e5, 4e5, 5e5), beta=0.3)
    text = design.to_json()
    back = FarmDesign.from_json(text)
    assert back == design
    data = json.loads(text)
    assert data["schema"] == "wecviz.farm-design/1" and data["aspect_ratio"] == pytest.approx(6.0)
    # aspect ratio instead of draft, scalar control broadcast to every device
    alt = {"radius": 3.0, "aspect_ratio": 6.0, "x": [0, 30], "y": [0, 0], "pto_damping": 5e5, "pto_stiffness": -5e3}
    d2 = FarmDesign.from_dict(alt)
    assert d2.draft == pytest.approx(0.5) and d2.pto_damping == (5e5, 5e5) and d2.depth == 50.0
    # a list gives a list
    both = designs_from_json(json.dumps([design.to_dict(), alt]))
    assert both == [design, d2]


def test_json_rejects_unknown_and_inconsistent_fields():
    data = feasible().to_dict()
    with pytest.raises(DesignError, match="unknown field 'radus'"):
        FarmDesign.from_dict({**data, "radus": 1.0})
    with pytest.raises(DesignError, match="aspect_ratio"):
        FarmDesign.from_dict({**data, "aspect_ratio": 2.0})
    missing = dict(data)
    del missing["x"]
    with pytest.raises(DesignError, match="missing field 'x'"):
        FarmDesign.from_dict(missing)
    with pytest.raises(DesignError, match=r"design 1: unknown field"):
        designs_from_json(json.dumps([data, {**data, "foo": 1}]))


def test_an_integer_too_long_for_a_float_is_named_by_its_digits_not_as_inf():
    text = feasible().to_json().replace('"radius": 3.0', '"radius": ' + "9" * 5001)
    with pytest.raises(DesignError, match=r"radius: .*got an integer of 5001 digits") as info:
        FarmDesign.from_json(text)
    assert "inf" not in str(info.value).split("got", 1)[1]
    assert FarmDesign.from_json(feasible().to_json().replace('"radius": 3.0', '"radius": 3')).radius == 3.0


@pytest.mark.parametrize("name", ["grid", "staggered"])
@pytest.mark.parametrize("n", [1, 2, 7, 20, 50])
def test_scalable_layouts_fit_the_box_that_grows_with_n(name, n):
    d = FarmDesign.from_layout(name, n=n, radius=3.0)
    assert d.n == n and (d.x[0], d.y[0]) == (0.0, 0.0)
    assert d.violations() == []  # inside x in [0, L], y in [-L, L] with L = 0.5 sqrt(20000 n), spacing kept
    if n > 1:
        p = d.positions()
        dist = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
        assert np.min(dist[np.triu_indices(n, 1)]) == pytest.approx(30.0)


def test_staggered_rows_are_shifted_by_half_a_pitch_and_large_radii_widen_the_pitch():
    x, y = staggered_layout(20, 30.0)
    rows = sorted(set(y))
    assert len(rows) == 5 and rows[1] - rows[0] == pytest.approx(30.0 * np.sqrt(3) / 2)
    assert min(xi for xi, yi in zip(x, y) if yi == rows[1]) == pytest.approx(15.0)
    assert grid_layout(20, 30.0) != (x, y)
    big = FarmDesign.from_layout("grid", n=50, radius=10.0, draft=2.0)
    assert layout_pitch(10.0) == pytest.approx(45.0) and big.violations() == []


def test_layout_names_and_bad_n_are_named():
    with pytest.raises(ValueError, match="n: the layout 'row' is defined for 5 devices"):
        FarmDesign.from_layout("row", n=6)
    with pytest.raises(ValueError, match="n: number of devices"):
        FarmDesign.from_layout("grid", n=0)
    with pytest.raises(ValueError, match="layout: unknown name .*staggered"):
        FarmDesign.from_layout("hexagon", n=6)
