"""Geometry of every plot and table on every tab, read through BokehJS, at 1440x900 and 1280x720.

For each visible Bokeh plot (and SVG chart): at least 250 px wide, with a data frame at least 50 px each way (a
chart laid out at zero size draws every category at one spot); the title fits the canvas; maps (axes in m,
"x (m)" / "y (m)") true scale, equal metres per pixel on both axes within 2 %, and every WEC
(the scatter points of a map) inside the view. For each table: no header or cell cut
(``scrollWidth <= clientWidth``). No widget's label runs past its widget.
"""

from __future__ import annotations

import re

import pytest

pytest.importorskip("playwright")
from playwright.sync_api import Page, expect

pytestmark = [pytest.mark.ui, pytest.mark.timeout(480)]

LOAD_TIMEOUT_MS = 90_000
MIN_PLOT_PX = 250
MIN_FRAME_PX = 50
SCALE_TOLERANCE = 0.02

PLOTS_JS = """
() => {
  const ctx = document.createElement('canvas').getContext('2d');
  const out = [];
  for (const v of Bokeh.index.query(v => v.frame != null && v.canvas_view != null)) {
    const rect = v.canvas_view.el.getBoundingClientRect();
    if (rect.width === 0 || rect.height === 0) continue;
    const m = v.model, t = m.title;
    let title = '', title_px = 0;
    if (t && t.text) {
      title = t.text;
      ctx.font = `${t.text_font_style} ${t.text_font_size} ${t.text_font}`;
      title_px = ctx.measureText(title).width;
    }
    const xl = m.below.length ? (m.below[0].axis_label || '') : '';
    const yl = m.left.length ? (m.left[0].axis_label || '') : '';
    const points = [];
    for (const r of m.renderers) {
      const g = r.glyph, src = r.data_source;
      if (!g || !src || g.type !== 'Scatter') continue;
      const d = src.data, get = k => (d instanceof Map ? d.get(k) : d[k]);
      const xs = get('x'), ys = get('y');
      if (xs && ys) for (let i = 0; i < xs.length; i++) points.push([xs[i], ys[i]]);
    }
    out.push({title, title_px, width: rect.width, xl, yl,
              frame_w: v.frame.bbox.width, frame_h: v.frame.bbox.height,
              x0: v.frame.x_range.start, x1: v.frame.x_range.end,
              y0: v.frame.y_range.start, y1: v.frame.y_range.end, points});
  }
  return out;
}
"""

CLIPPED_JS = """
els => els.filter(e => e.textContent.trim() && e.getBoundingClientRect().width > 0
                       && e.scrollWidth > e.clientWidth + 1)
          .map(e => e.textContent.trim())
"""

OVERFLOWING_LABELS_JS = """
els => els.filter(e => e.textContent.trim() && e.getBoundingClientRect().width > 0 && e.closest('.bk-input-group'))
          .filter(e => e.getBoundingClientRect().right > e.closest('.bk-input-group').getBoundingClientRect().right + 1)
          .map(e => e.textContent.trim())
"""


def show_tab(page: Page, name: str) -> None:
    page.locator(".bk-tab", has_text=name).first.click()
    page.wait_for_timeout(1500)


def problems_on_page(page: Page, where: str) -> list[str]:
    """Every geometry problem of the visible plots and tables, named."""
    found = []
    for p in page.evaluate(PLOTS_JS):
        name = f"{where}: plot {p['title']!r}"
        if p["width"] < MIN_PLOT_PX:
            found.append(f"{name} is {p['width']:.0f} px wide (< {MIN_PLOT_PX})")
        if min(p["frame_w"], p["frame_h"]) < MIN_FRAME_PX:
            found.append(f"{name}: its data frame is {p['frame_w']:.0f} x {p['frame_h']:.0f} px (< {MIN_FRAME_PX})")
        if p["title_px"] > p["width"]:
            found.append(f"{name}: title {p['title_px']:.0f} px in a {p['width']:.0f} px plot")
        if p["xl"].endswith("(m)") and p["yl"].endswith("(m)"):
            mx = (p["x1"] - p["x0"]) / p["frame_w"]
            my = (p["y1"] - p["y0"]) / p["frame_h"]
            if abs(mx / my - 1) > SCALE_TOLERANCE:
                found.append(f"{name}: {mx:.3f} m/px in x vs {my:.3f} m/px in y (not true scale)")
            outside = [pt for pt in p["points"] if not (p["x0"] <= pt[0] <= p["x1"] and p["y0"] <= pt[1] <= p["y1"])]
            if outside:
                found.append(f"{name}: WECs outside the view at {outside}")
    for box in page.locator("svg.wv-chart").evaluate_all(
            "els => els.map(e => e.getBoundingClientRect()).filter(b => b.width > 0).map(b => [b.width, b.height])"):
        if box[0] < MIN_PLOT_PX:
            found.append(f"{where}: an SVG chart is {box[0]:.0f} px wide (< {MIN_PLOT_PX})")
    wide = page.locator("label").evaluate_all(OVERFLOWING_LABELS_JS)
    if wide:
        found.append(f"{where}: widget labels wider than their widget: {wide[:6]}")
    for sel in (".tabulator-col-title", ".tabulator-cell"):
        cut = page.locator(sel).evaluate_all(CLIPPED_JS)
        if cut:
            found.append(f"{where}: cut table text ({sel}): {cut[:6]}")
    return found


@pytest.mark.parametrize("width, height", [(1440, 900), (1280, 720)])
def test_every_plot_and_table_fits_on_every_tab(browser, app_url: str, width: int, height: int) -> None:
    context = browser.new_context(viewport={"width": width, "height": height})
    page = context.new_page()
    page.set_default_timeout(60_000)
    try:
        page.goto(app_url)
        expect(page.locator('.wv-card[data-key="p_v"] .wv-fast')).to_contain_text(re.compile(r"\d"),
                                                                                 timeout=LOAD_TIMEOUT_MS)
        found = problems_on_page(page, "Layout")
        show_tab(page, "Sites")
        found += problems_on_page(page, "Sites")
        show_tab(page, "Optimise")
        inputs = page.locator(".wv-ga-settings input")
        for i, value in enumerate((6, 3)):  # population, generations: a short run, for the best layout
            inputs.nth(i).fill(str(value))
            inputs.nth(i).press("Enter")
        page.wait_for_timeout(500)
        page.locator(".wv-start button").click()
        expect(page.locator(".wv-ga-status")).to_contain_text("Finished after", timeout=120_000)
        page.wait_for_timeout(1500)
        found += problems_on_page(page, "Optimise")
        show_tab(page, "Site comparison")
        page.locator(".wv-compare-run button").click()
        expect(page.locator(".wv-compare-msg")).to_contain_text("evaluated at 4 sites", timeout=180_000)
        page.wait_for_timeout(2000)
        found += problems_on_page(page, "Site comparison")
        show_tab(page, "Validation")
        found += problems_on_page(page, "Validation")
        assert found == [], "\n".join(found)
    finally:
        context.close()
