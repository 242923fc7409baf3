"""The Layout tab, sidebar and save/load/share (issue 13), against the dashboard's test double."""

from __future__ import annotations

import json
import time
import xml.etree.ElementTree as ET
from types import SimpleNamespace

import numpy as np
import param
import pytest
from fakes import analytic_evaluator, evaluator_factory

from wecviz.dashboard import export
from wecviz.dashboard.layout_plots import Frame, per_device_svg, q_range, spectrum_svg, ticks, zero_based_top
from wecviz.dashboard.layout_tab import cards_html, status_html
from wecviz.dashboard.plots import fit_aspect, layout_thumbnail
from wecviz.dashboard.session import DashboardSession
from wecviz.design import FarmDesign


@pytest.fixture
def session():
    s = DashboardSession(evaluator_factory=evaluator_factory(), method="sm-mbe", auto_exact=False, evaluation="auto")
    s.template()
    yield s
    s.close()


def settle(m, timeout: float = 10.0) -> None:
    deadline = time.time() + timeout
    while m.evaluating and time.time() < deadline:
        m.pump()
        time.sleep(0.02)


def test_cards_are_labelled_with_the_method_that_computed_them(session):
    m = session.model
    assert "SM-MBE: " in cards_html(m) and "committee spread" in cards_html(m)
    m.method = "ms"  # background: the shown numbers are still sm-mbe's
    assert m.evaluating and m.metrics_method == "sm-mbe"
    cards, status = cards_html(m), status_html(m)
    assert "SM-MBE: " in cards and "MS: " not in cards and "Computing with MS" in cards
    assert "metrics are exact" not in status
    settle(m)
    cards, status = cards_html(m), status_html(m)
    assert m.metrics_method == "ms" and "MS: " in cards and "committee spread" not in cards
    assert "metrics are exact (MS)" in status


def test_one_numbering_and_every_message_that_applies(session):
    m = session.model
    xs, ys = list(m.x), list(m.y)
    xs[2], ys[2] = xs[1] + 3.0, ys[1]  # devices 1 and 2 too close
    m.set_positions(xs, ys)
    assert "devices 1 and 2" in m.message
    xs[0] = 7.0  # and WEC 0 moved: both messages apply
    m.set_positions(xs, ys)
    lines = m.message.splitlines()
    assert any("WEC 0 is fixed at the origin" in line for line in lines)
    assert any("devices 1 and 2" in line for line in lines)
    assert "WEC 1 is fixed" not in m.message
    assert list(session.layout.layout_map.source.data["label"]) == ["0", "1", "2", "3", "4"]
    assert status_html(m).count('class="wv-alert"') == 2


def test_rejected_design_shows_no_evaluation_time(session):
    m = session.model
    xs, ys = list(m.x), list(m.y)
    xs[2], ys[2] = xs[1] + 3.0, ys[1]
    m.set_positions(xs, ys)
    assert "evaluation 0 ms" not in status_html(m)
    assert f"last valid design evaluated in {m.eval_ms:.0f} ms" in status_html(m) and m.eval_ms > 0


def test_out_of_range_pto_from_the_table_is_reverted(session):
    m, tab = session.model, session.layout
    good = m.design
    df = tab.table.value.copy()
    df.loc[2, "B (kN s/m)"] = -50.0
    tab.table.value = df
    tab._on_table_edit(type("E", (), {"column": "B (kN s/m)"})())
    assert "pto_damping[2]" in m.message and "Reverted" in m.message
    assert m.design.pto_damping == good.pto_damping and min(m.damping_per_device()) > 0
    assert (tab.table.value["B (kN s/m)"] > 0).all()
    df = tab.table.value.copy()
    df["B (kN s/m)"] = -50.0  # all equal, farm level: outside the slider's range, refused
    tab.table.value = df
    tab._on_table_edit(type("E", (), {"column": "B (kN s/m)"})())
    assert "Refused" in m.message and (tab.table.value["B (kN s/m)"] > 0).all()


def test_map_patches_positions_and_follows_devices_outside_the_box(session):
    m, lm = session.model, session.layout.layout_map
    n = len(lm.source.data["x"])
    whole = lm.fig.x_range.end - lm.fig.x_range.start
    session.layout.zoom.value = True  # R = 3 m bodies: zoom to the farm's keep-out circles
    assert lm.fig.x_range.end - lm.fig.x_range.start < whole and session.layout.zoom.label == "Show whole area"
    session.layout.zoom.value = False
    xs, ys = list(m.x), list(m.y)
    xs[4], ys[4] = 400.0, -20.0  # outside the allowed box: kept (red) and in view
    lm.drop(xs, ys)
    assert m.violators == [4] and lm.source.data["status"][4] == "violates"
    assert lm.fig.x_range.end >= 400.0 + lm.keep_out.glyph.radius
    x0, x1, y0, y1 = lm.fig.x_range.start, lm.fig.x_range.end, lm.fig.y_range.start, lm.fig.y_range.end
    assert (x1 - x0) / lm.frame_width == pytest.approx((y1 - y0) / lm.fig.frame_height)  # true scale
    assert len(lm.source.data["x"]) == n
    lm.drop(xs[:4], ys[:4])  # Backspace deleted a point in the browser: refused, the source gets all back
    assert len(lm.source.data["x"]) == n and "exactly 5 WECs" in m.message
    m.radius = 3.5
    assert lm.bodies.glyph.radius == 3.5 and lm.keep_out.glyph.radius == pytest.approx(8.5)


def test_fit_aspect_keeps_equal_metres_per_pixel():
    x0, x1, y0, y1 = fit_aspect((0.0, 100.0, -10.0, 10.0), 200, 400)
    assert (x1 - x0) / 200 == pytest.approx((y1 - y0) / 400) and x1 - x0 == pytest.approx(100.0)


def test_heave_card_shows_relative_heave_and_warns_above_the_linear_range(session):
    m = session.model
    assert m.summary()["heave"] == pytest.approx(0.2 / m.draft) and 0.2 / m.draft < 1.0  # relative heave / D
    assert m.summary()["stroke"] == pytest.approx(0.3)
    cards = cards_html(m)
    assert "Above the linear-theory range" not in cards and "Worst relative heave/D" in cards
    assert 'data-key="stroke"' in cards and "Worst significant stroke" in cards
    m.param.update(metrics=SimpleNamespace(**{**vars(m.metrics), "max_significant_relative_heave_over_draft": 14.6}))
    assert "significant heave relative to the wave is 14.6 × the draft" in cards_html(m)
    m.param.update(metrics=SimpleNamespace(**{**vars(m.metrics), "max_significant_relative_heave_over_draft": 0.9,
                                              "max_significant_heave_over_draft": 14.6}))
    assert "Above the linear-theory range" not in cards_html(m)  # riding the waves is not a warning


def test_absorbed_and_delivered_power_are_labelled(session):
    cards = cards_html(session.model)
    assert "Farm power absorbed" in cards and "Farm power delivered" in cards and "p<sub>v</sub> (delivered)" in cards


def test_wave_period_follows_the_site_and_the_toggle_says_hide(session):
    wf = session.layout.wavefield
    te0 = wf.period.value
    session.model.site = "NAEC8"
    assert wf.period.value == wf._default_period() != te0
    wf.toggle.value = True
    assert wf.toggle.label == "Hide wave field"
    wf.toggle.value = False
    assert wf.toggle.label == "Show wave field"


def test_design_and_metrics_download_and_design_upload():
    session = DashboardSession(evaluator_factory=lambda site, scenario, method: analytic_evaluator(site),
                               method="ms-mbe", auto_exact=False, evaluation="sync")
    session.template()
    m, tab = session.model, session.layout
    text = tab._design_file().getvalue()
    assert FarmDesign.from_json(text) == m.design
    assert json.loads(tab._metrics_json().getvalue())["p_v_kw_per_m3"] == pytest.approx(m.metrics.p_v_kw_per_m3)
    rows = tab._metrics_csv().getvalue().splitlines()
    assert rows[0] == "metric,unit,device,value" and any(r.startswith("p_v_kw_per_m3,kW/m^3,,") for r in rows)
    moved = FarmDesign.from_json(text).replace(x=(0.0, 60.0, 60.0, 120.0, 120.0), y=(0.0, 40.0, -40.0, 40.0, -40.0))
    tab.upload.filename = "mine.json"
    tab.upload.value = moved.to_json().encode()
    session.jobs.wait("design-upload", 10)
    session.pump()
    assert m.design.x == moved.x and "Loaded mine.json" in tab.upload_msg.object
    tab.upload.filename = "<img src=x onerror=alert(1)>.json"
    tab.upload.value = b'{"schema": '
    session.jobs.wait("design-upload", 10)
    session.pump()
    assert "not valid JSON" in tab.upload_msg.object and "<img" not in tab.upload_msg.object
    assert "ValueError" not in tab.upload_msg.object  # an expected failure reads as a message, not a bug
    assert m.design.x == moved.x  # the last good design stays
    session.close()


def test_upload_is_size_capped_and_validated():
    with pytest.raises(ValueError, match="more than the"):
        export.parse_design_upload(b" " * (export.MAX_DESIGN_BYTES + 1))
    with pytest.raises(ValueError, match="UTF-8"):
        export.parse_design_upload(b"\x89PNG\r\n")
    bad = FarmDesign.from_layout("row").replace(radius=50.0).to_json().encode()
    with pytest.raises(ValueError, match="radius"):
        export.parse_design_upload(bad)


def test_a_shared_link_opens_the_same_farm(session):
    m = session.model
    xs, ys = list(m.x), list(m.y)
    xs[3], ys[3] = 100.0, 45.0
    m.set_positions(xs, ys)
    m.param.update(site="PI14", scenario="rcp45")
    query = session.query()
    args = {k: [v.encode()] for k, v in query.items()}  # as Tornado gives the request's arguments
    other = DashboardSession(evaluator_factory=evaluator_factory(), method="ms-mbe", auto_exact=False,
                             evaluation="sync")
    other.open_query(args)
    assert other.model.design == m.design
    assert (other.model.site, other.model.scenario, other.model.method) == ("PI14", "rcp45", "sm-mbe")
    other.open_query({"design": [b"{broken"]})
    assert "link's design was not opened" in other.model.message and other.model.design == m.design
    other.close()


def test_thumbnail_is_true_scale_shows_every_wec_and_warns_nothing(caplog):
    import holoviews as hv

    hv.extension("bokeh", logo=False)
    d = FarmDesign.from_layout("row").replace(x=(0.0, 40.0, 80.0, 120.0, 400.0))  # one far outside the box
    with caplog.at_level("WARNING"):
        fig = hv.renderer("bokeh").get_plot(layout_thumbnail(d, "Best layout so far (true scale, m)", 290)).state
    assert not [r for r in caplog.records if "aspect" in r.getMessage() or "responsive" in r.getMessage()]
    xr, yr = fig.x_range, fig.y_range
    assert xr.start <= min(d.x) and xr.end >= max(d.x) and yr.start <= min(d.y) and yr.end >= max(d.y)
    assert (xr.end - xr.start) / fig.frame_width == pytest.approx((yr.end - yr.start) / fig.frame_height)
    assert fig.frame_width >= 200


def test_n_and_beta_sliders_apply_on_release(session):
    """The slider, status, table and cards show one n: nothing changes while the knob moves."""
    m, farm = session.model, session.controls.farm
    n_slider, beta_slider = farm._widgets["n_wecs"], farm._widgets["beta_deg"]
    n_slider.value = 7  # dragging the knob
    assert m.n_wecs == 5 and m.design.n == 5
    with param.edit_constant(n_slider):
        n_slider.value_throttled = 7  # released
    assert m.n_wecs == 7 and m.design.n == 7 and len(session.layout.table.value) == 7
    assert "7 WECs" in status_html(m) and len(session.layout.layout_map.source.data["x"]) == 7
    beta_slider.value = 40.0
    assert m.beta_deg == 0.0
    with param.edit_constant(beta_slider):
        beta_slider.value_throttled = 40.0
    assert m.beta_deg == 40.0 and session.layout.layout_map.arrow_label.text == "waves 40°"



def test_a_new_layout_is_evaluated_once_and_never_as_a_mix_of_old_and_new_positions():
    factory = evaluator_factory()
    s = DashboardSession(evaluator_factory=factory, method="sm-mbe", auto_exact=False, evaluation="sync")
    s.template()
    try:
        m = s.model
        ev = factory(m.site, m.scenario, "sm-mbe")
        seen = []
        real = ev.evaluate
        ev.evaluate = lambda d, progress=None: seen.append((d.x, d.y)) or real(d, progress)
        m.n_wecs = 12
        seen.clear()
        m.apply_layout("staggered")  # every x and y change at once: the map patches both columns
        target = FarmDesign.from_layout("staggered", n=12)
        assert seen == [(target.x, target.y)]
        assert list(s.layout.layout_map.source.data["x"]) == list(target.x)
    finally:
        s.close()


def svg_shapes(pane) -> dict[str, list[ET.Element]]:
    """The marked shapes of a chart pane's SVG (bars, q diamonds, the power curve, the W(ω) area), by class."""
    root = ET.fromstring(pane.object)
    out: dict[str, list[ET.Element]] = {}
    for el in root.iter():
        for cls in (el.get("class") or "").split():
            out.setdefault(cls, []).append(el)
    return out


def points(el: ET.Element) -> np.ndarray:
    """The (x, y) SVG points of a polygon or polyline."""
    return np.array([[float(v) for v in p.split(",")] for p in el.get("points").split()])


def inside(frame: Frame, px: float, py: float) -> bool:
    """Whether SVG point (px, py) is in the chart's data frame (edges included)."""
    return frame.x0 - 1e-6 <= px <= frame.x1 + 1e-6 and frame.y1 - 1e-6 <= py <= frame.y0 + 1e-6


def test_layout_plots_follow_the_shown_metrics_and_site(session):
    """The two SVG charts: one bar and one q diamond per WEC (0-based), bar heights in proportion to the
    devices' power, every diamond and the curve inside the frame, the ω curve of the metrics, and the W(ω)
    area the site's weights (redrawn, in the same panes, when the site changes)."""
    m, plots = session.model, session.layout.plots
    panes = plots.panes
    with param.edit_constant(session.controls.farm._widgets["n_wecs"]):
        session.controls.farm._widgets["n_wecs"].value_throttled = 7
    settle(m)
    shapes = svg_shapes(plots.per_device)
    bars, diamonds = shapes["wv-bar"], shapes["wv-q"]
    assert len(bars) == 7 and len(diamonds) == 7
    heights = np.array([float(b.get("height")) for b in bars])
    p = m.metrics.device_power_w / 1e3
    assert heights / heights.max() == pytest.approx(p / p.max(), rel=1e-3)
    frame = Frame((0.0, 7.0), (0.0, zero_based_top(p)), q_range(np.asarray(m.metrics.device_q_factor)))
    assert all(inside(frame, x, y) for d in diamonds for x, y in points(d))
    bottoms = [float(b.get("y")) + float(b.get("height")) for b in bars]
    assert bottoms == pytest.approx([frame.y0] * 7)
    spectrum = svg_shapes(plots.spectrum)
    curve, area = points(spectrum["wv-spec"][0]), points(spectrum["wv-weights"][0])
    assert len(curve) == len(m.metrics.omega) and np.all(np.diff(curve[:, 0]) > 0)
    assert len(area) == len(plots._weights["weights"]) + 2  # the weights, closed down to the axis at both ends
    assert area[:, 1].min() >= frame.y1 - 1e-6 and curve[:, 1].min() >= frame.y1 - 1e-6  # nothing above the frame
    m.site = "NAEC8"
    settle(m)
    assert not np.array_equal(points(svg_shapes(plots.spectrum)["wv-weights"][0]), area)
    assert plots.panes == panes  # the same panes, their SVG replaced


def test_nice_ticks_cover_the_axis_in_steps_of_1_2_or_5():
    for lo, hi in ((0.0, 1.0), (0.0, 37.2), (0.31, 2.05), (-1.6, 0.2), (0.0, 0.0153)):
        t = ticks(lo, hi)
        step = t[1] - t[0]
        mantissa = step / 10 ** np.floor(np.log10(step))
        assert min(abs(mantissa - m) for m in (1, 2, 5, 10)) < 1e-9, (lo, hi, step)
        assert lo - 1e-12 <= t[0] < lo + step and hi - step < t[-1] <= hi + 1e-12 and 3 <= len(t) <= 11
    assert zero_based_top(np.array([31.9, np.nan])) == 40.0 and zero_based_top(np.array([np.nan])) == 1.0


def test_charts_of_no_design_say_so():
    empty = {"wec": np.zeros(0, str), "p": np.zeros(0), "q": np.zeros(0), "omega": np.zeros(0), "spec": np.zeros(0)}
    weights = {"omega": np.linspace(0.3, 2.0, 5), "weights": np.ones(5)}
    assert "no valid design" in per_device_svg(empty) and "no valid design" in spectrum_svg(empty, weights)
    ET.fromstring(per_device_svg(empty))  # well-formed SVG
