"""Browser checks of the Layout tab's map (BokehJS geometry) and of a shared link (issue 13)."""

from __future__ import annotations

import re

import pytest

pytest.importorskip("playwright")
from playwright.sync_api import Page, expect

from wecviz.dashboard.loadtest import IDLE, SOURCE_XY, TO_PX

pytestmark = [pytest.mark.ui, pytest.mark.timeout(240)]

MAP = "Farm layout"
VIEW = """([title]) => {
  const pv = [...Bokeh.index.query(v => v.frame != null && v.canvas_view != null)].find(
    v => v.model.title && v.model.title.text && v.model.title.text.startsWith(title)
         && v.canvas_view.el.getBoundingClientRect().width > 0);
  const xr = pv.model.x_range, yr = pv.model.y_range, d = pv.model.renderers.map(r => r.data_source)
    .find(s => s && s.data && s.data.wec != null).data;
  return {x0: xr.start, x1: xr.end, y0: yr.start, y1: yr.end, fw: pv.frame.bbox.width, fh: pv.frame.bbox.height,
          x: [...d.x].map(Number), y: [...d.y].map(Number)};
}"""
"""The map's ranges (m), frame size (px) and the positions in its WEC source, as BokehJS has them."""


def open_page(page: Page, url: str) -> None:
    page.goto(url, timeout=120_000)
    expect(page.locator('.wv-card[data-key="p_v"] .wv-fast')).to_contain_text(re.compile(r"\d"), timeout=90_000)
    page.wait_for_function(IDLE, timeout=90_000)


def drag_wec(page: Page, wec: int, dst: tuple[float, float], attempts: int = 3) -> None:
    """Drag a WEC to ``dst`` (m); retried when the browser's source did not move (a lost gesture)."""
    for _ in range(attempts):
        src = page.evaluate(SOURCE_XY, [MAP, wec])
        sx, sy = page.evaluate(TO_PX, [MAP, *src])
        tx, ty = page.evaluate(TO_PX, [MAP, *dst])
        page.mouse.move(sx, sy)
        page.mouse.down()
        page.mouse.move(tx, ty, steps=8)
        page.mouse.up()
        moved = page.evaluate(SOURCE_XY, [MAP, wec])
        if abs(moved[0] - src[0]) > 1.0 or abs(moved[1] - src[1]) > 1.0:
            return
    raise AssertionError(f"WEC {wec} did not move in the browser after {attempts} gestures")


def test_map_is_true_scale_and_keeps_every_wec_in_view_and_links_reopen_the_farm(browser, app_url: str) -> None:
    context = browser.new_context(viewport={"width": 1440, "height": 900})
    page = context.new_page()
    page.set_default_timeout(30_000)
    try:
        open_page(page, app_url)
        v = page.evaluate(VIEW, [MAP])
        assert (v["x1"] - v["x0"]) / v["fw"] == pytest.approx((v["y1"] - v["y0"]) / v["fh"], rel=0.02)
        x_edge = v["x1"] - 0.02 * (v["x1"] - v["x0"])
        drag_wec(page, 4, (x_edge, -20.0))  # to the right edge: outside the allowed box
        expect(page.locator(".wv-alert")).to_contain_text("x[4]", timeout=30_000)
        page.wait_for_function(f"() => ({VIEW})(['{MAP}']).x1 > {x_edge} + 10", timeout=30_000)  # view grew
        v = page.evaluate(VIEW, [MAP])
        assert all(v["x0"] <= x <= v["x1"] for x in v["x"]) and all(v["y0"] <= y <= v["y1"] for y in v["y"])
        assert (v["x1"] - v["x0"]) / v["fw"] == pytest.approx((v["y1"] - v["y0"]) / v["fh"], rel=0.02)
        drag_wec(page, 4, (80.0, -60.0))  # back inside: accepted
        expect(page.locator(".wv-alert")).to_have_count(0, timeout=30_000)
        page.locator(".wv-zoom button").click()
        page.wait_for_function(f"() => ({VIEW})(['{MAP}']).x1 - ({VIEW})(['{MAP}']).x0 < {v['x1'] - v['x0']} * 0.9")
        expect(page.locator(".wv-table")).to_contain_text("80", timeout=30_000)
        page.wait_for_function("() => location.search.includes('design=')", timeout=30_000)
        link = page.url
        other = context.new_page()
        open_page(other, link)
        xs = other.evaluate(VIEW, [MAP])["x"]
        assert xs[4] == pytest.approx(page.evaluate(VIEW, [MAP])["x"][4], abs=0.01)
        other.close()
    finally:
        context.close()
