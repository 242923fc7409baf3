"""Property tests of the design and site loaders: any input gives a value or the loader's own error."""

from __future__ import annotations

import io
import json
import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wecviz.design import DesignError, FarmDesign, designs_from_json
from wecviz.sites import CSV_HS_MAX, CSV_TP_RANGE, SiteDataError, load_csv_site

FIELDS = ("radius", "draft", "aspect_ratio", "x", "y", "pto_damping", "pto_stiffness", "depth", "beta")
JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=3), inner, max_size=3),
    max_leaves=8,
)
BASE = {"radius": 3.0, "draft": 1.0, "x": [0.0, 40.0], "y": [0.0, 0.0], "pto_damping": 1.0e5, "pto_stiffness": 0.0}
FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(field=st.sampled_from(FIELDS), value=JSON_VALUES)
def test_any_field_value_is_a_design_or_a_design_error_naming_it(field, value):
    data = {**BASE, field: value}
    if field == "aspect_ratio":
        data.pop("draft")
    try:
        design = FarmDesign.from_dict(data)
    except DesignError as exc:
        # the field itself, or the one it clashes with (x and y lengths; draft vs depth; radius / aspect ratio)
        assert any(
            v.field.split("[")[0] in (field, "depth", "draft")
            or f"{field} has" in v.message
            or f", {field} has" in v.message
            for v in exc.violations
        ), exc
        return
    numbers = (
        design.radius,
        design.draft,
        design.depth,
        design.beta,
        *design.x,
        *design.y,
        *design.pto_damping,
        *design.pto_stiffness,
    )
    assert all(math.isfinite(v) for v in numbers) and not isinstance(value, bool)


@FAST
@given(text=st.text(max_size=60))
def test_any_text_is_designs_or_a_design_error(text):
    try:
        designs = designs_from_json(text)
    except DesignError:
        return
    assert all(isinstance(d, FarmDesign) for d in designs)


@FAST
@given(radius=st.floats(0.5, 10), draft=st.floats(0.5, 20), x2=st.floats(-1e4, 1e4), b=st.floats(0, 5e5))
def test_valid_designs_round_trip_through_json(radius, draft, x2, b):
    design = FarmDesign(
        radius=radius, draft=draft, x=(0.0, x2), y=(0.0, 0.0), pto_damping=(b, b), pto_stiffness=(0.0, 0.0)
    )
    assert designs_from_json(json.dumps(design.to_dict())) == [design]


CELL = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=4),
    st.floats(0.01, 40).map(lambda v: f"{v:.3f}"),
)


@FAST
@given(rows=st.lists(st.tuples(CELL, CELL), min_size=0, max_size=40))
def test_any_csv_is_a_site_or_a_site_data_error(rows):
    text = "Hs,Tp\n" + "".join(f"{h},{t}\n" for h, t in rows)
    try:
        climate = load_csv_site(io.StringIO(text))
    except SiteDataError:
        return
    assert 0 < climate.hs_hourly.min() and climate.hs_hourly.max() <= CSV_HS_MAX
    assert CSV_TP_RANGE[0] < climate.tp_hourly.min() and climate.tp_hourly.max() < CSV_TP_RANGE[1]
    probability = climate.sea_states.probability
    assert math.isclose(float(probability.sum()), climate.years, rel_tol=1e-9)


@FAST
@given(rows=st.lists(st.tuples(st.floats(-1, 40), st.floats(0, 45)), min_size=24, max_size=60))
def test_numeric_csv_rows_load_inside_the_bounds_or_name_the_line(rows):
    text = "hs,tp\n" + "".join(f"{h!r},{t!r}\n" for h, t in rows)
    bad = [i for i, (h, t) in enumerate(rows) if not (0 < h <= CSV_HS_MAX and CSV_TP_RANGE[0] < t < CSV_TP_RANGE[1])]
    try:
        climate = load_csv_site(io.StringIO(text), method="scatter")
    except SiteDataError as exc:
        assert bad and str(exc).startswith(f"line {bad[0] + 2}: "), exc
        return
    assert not bad and climate.years == 1 and climate.hs_hourly.size == len(rows)
