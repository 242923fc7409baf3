"""Dashboard model objects against the real evaluator (sm-mbe when shipped, else ms-mbe), no browser."""

from __future__ import annotations

import numpy as np
import pytest

from wecviz.dashboard import backend
from wecviz.dashboard.jobs import SessionJobs
from wecviz.dashboard.model import FarmModel

pytestmark = pytest.mark.skipif(not backend.surrogate_available(),
                                reason="sm-mbe models not loadable (data/models/); ms-mbe is too slow for unit tests")


def model(**kw) -> FarmModel:
    return FarmModel(jobs=SessionJobs(), auto_exact=False, **kw)


def test_default_is_sm_mbe_and_the_study_i_design():
    m = model()
    assert m.method == "sm-mbe" and m.synchronous()
    d = m.design
    assert (d.radius, d.draft) == (3.0, 0.5) and d.pto_damping == (5e5,) * 5 and d.pto_stiffness == (-5e3,) * 5
    s = m.summary()
    assert s["p_v"] > 0 and s["power_kw"] > 0 and s["aep"] > 0 and 0.5 < s["q"] < 1.5
    assert s["p_v_std"] is not None and s["p_v_std"] >= 0
    assert m.metrics.power_spectrum_w.shape == (200, 5)


def test_drag_and_parameter_changes_move_the_metrics():
    m = model()
    pv, q = m.metrics.p_v_kw_per_m3, m.metrics.q_factor
    xs, ys = list(m.x), list(m.y)
    xs[4], ys[4] = 110.0, -95.0
    assert m.set_positions(xs, ys)
    assert m.metrics.p_v_kw_per_m3 != pv and m.metrics.q_factor != q
    power = m.metrics.farm_power_w
    m.pto_damping = 2e5
    assert m.metrics.farm_power_w != power and m.design.pto_damping == (2e5,) * 5


def test_invalid_drag_keeps_last_good_metrics():
    m = model()
    good, metrics = m.design, m.metrics
    xs, ys = list(m.x), list(m.y)
    xs[3], ys[3] = xs[1] + 5.0, ys[1]
    m.set_positions(xs, ys)
    assert m.design is good and m.metrics is metrics and 1 in m.violators and 3 in m.violators
    assert "less than 2R + 10 = 16 m" in m.message


def test_sessions_are_isolated_and_sites_differ():
    a, b = model(), model()
    a.site = "NAEC8"
    assert b.site == "NAWC24" and a.metrics.p_v_kw_per_m3 != b.metrics.p_v_kw_per_m3
    assert b.design == FarmModel.candidate(b)


def test_validation_tab_shows_the_shipped_2000_design_study(tmp_path):
    import json

    import holoviews as hv
    import panel as pn

    from wecviz.dashboard import backend
    from wecviz.dashboard.validation_tab import load_study, relative_error_pct, validation_view

    hv.extension("bokeh", logo=False)

    summary, designs = load_study()
    assert summary == json.loads((backend.VALIDATION_DIR / "summary.json").read_text())
    e = summary["errors"]["sm-mbe_vs_ms-mbe"]
    assert e["n"] == 2000
    _, _, err = relative_error_pct(designs, "sm-mbe", "ms-mbe")  # the plotted designs are the summary's
    assert err.size == e["n"] and np.isclose(np.percentile(np.abs(err), 99), 100 * e["p99"], rtol=1e-3)
    view = validation_view()
    table = view[0].object
    assert isinstance(view, pn.Column) and "99th" in table and "<td>2000</td>" in table
    assert f"<td>{100 * e['p99']:.3g}</td>" in table  # 0.998 %: the README's 1.0 %
    parity = [p.object for p in view[1] if isinstance(p.object, hv.Overlay)]
    assert len(parity) == 3
    for overlay in parity:
        line = overlay.get(1)
        (x0, y0), (x1, y1) = line.array()[[0, -1]]
        assert x0 == y0 and x1 == y1 and x1 > x0  # the y = x line spans the data
    missing = validation_view(tmp_path)  # an empty folder: a clear message, no plots
    assert "not available yet" in missing.object
