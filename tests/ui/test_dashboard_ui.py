"""Playwright browser tests of `panel serve app.py` on the system Chromium (see tests/conftest.py)."""

from __future__ import annotations

import os
import re
import time
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pytest

pytest.importorskip("playwright")
from playwright.sync_api import Page, expect

from wecviz.dashboard.loadtest import IDLE, drag_wec  # timing-independent drag (retries lost gestures)

pytestmark = [pytest.mark.ui, pytest.mark.timeout(600)]  # setup included: a loaded page takes minutes

LOAD_TIMEOUT_MS = 240_000
"""Page load allowance: under load (a CPU hog beside the tests) the page request alone took > 30 s."""

# The rendered plot view whose title starts with `title` (null until it is laid out).
PLOT_JS = """
([title]) => {
  const views = [...Bokeh.index.query(v => v.frame != null && v.canvas_view != null)];
  const pv = views.find(v => v.model.title && v.model.title.text && v.model.title.text.startsWith(title)
                        && v.canvas_view.el.getBoundingClientRect().width > 0);
  return pv ? pv : null;
}
"""

N_POINTS = """
([title]) => {
  const views = [...Bokeh.index.query(v => v.frame != null && v.canvas_view != null)];
  const pv = views.find(v => v.model.title && v.model.title.text && v.model.title.text.startsWith(title)
                        && v.canvas_view.el.getBoundingClientRect().width > 0);
  if (!pv) return -1;
  let best = 0;
  for (const r of pv.model.renderers) {
    const src = r.data_source; if (!src) continue;
    const d = src.data; const col = d instanceof Map ? d.get('best') : d['best'];
    if (col) best = Math.max(best, [...col].filter(v => Number.isFinite(v)).length);
  }
  return best;
}
"""


WATCH_BUSY = """() => {
  const spinners = () => [...Bokeh.documents[0].all_models].filter(m => m.css_classes && m.css_classes.includes('loader'));
  if (window.__wv_busy == null) {
    window.__wv_busy = {last: performance.now()};
    setInterval(() => { if (spinners().some(m => m.css_classes.includes('spin'))) window.__wv_busy.last = performance.now(); }, 50);
  }
  window.__wv_busy.last = Math.max(window.__wv_busy.last, performance.now());
  return spinners().length;
}"""
"""Arm a page-side watch of the header's busy spinner (Panel's ``pn.state.busy`` indicator, a model with
CSS class ``loader``, plus ``spin`` while busy); returns how many spinners the page has."""
SPINNER_QUIET = "([ms]) => performance.now() - window.__wv_busy.last > ms"


def wait_spinner_idle(page: Page, quiet_ms: float = 2000.0, timeout_ms: float = 60_000.0) -> None:
    """Wait until the header spinner has not spun for ``quiet_ms`` (an idle page; a spinner driven by a
    periodic callback, 5 times a second, never gets there)."""
    assert page.evaluate(WATCH_BUSY) == 1  # the template's busy indicator is on the page
    page.wait_for_function(SPINNER_QUIET, arg=[quiet_ms], timeout=timeout_ms)


@pytest.fixture(scope="module")
def dash(browser, app_url: str):
    """One page for the module's scenario (a page load costs 10-20 s on a loaded 2-core machine)."""
    context = browser.new_context(viewport={"width": 1366, "height": 768})
    page = context.new_page()
    page.set_default_timeout(30_000)
    problems: list[str] = []
    page.on("console", lambda m: problems.append(f"console.{m.type}: {m.text}") if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(f"pageerror: {e}"))
    page.on("requestfailed", lambda r: problems.append(
        f"request failed: {r.url} (during {os.environ.get('PYTEST_CURRENT_TEST', '?').split(' ')[0]})"))
    page.problems = problems
    wait_loaded(page, app_url)
    yield page
    context.close()


def wait_loaded(page: Page, url: str) -> None:
    """Open the dashboard and wait until the cards show numbers and the map is drawn."""
    page.goto(url, timeout=LOAD_TIMEOUT_MS)
    expect(page.locator('.wv-card[data-key="p_v"] .wv-fast')).to_contain_text(re.compile(r"\d"),
                                                                             timeout=LOAD_TIMEOUT_MS)
    page.wait_for_function(f"() => window.Bokeh && ({PLOT_JS.strip()})(['Farm layout']) !== null",
                           timeout=LOAD_TIMEOUT_MS)


def card(page: Page, key: str) -> str:
    """The fast-method number of a metric card (the exact MS number may replace the headline later)."""
    return page.locator(f'.wv-card[data-key="{key}"] .wv-fast').first.inner_text().strip()


def wait_card_change(page: Page, key: str, old: str, timeout_s: float = 60.0) -> str:
    """Wait until the fast number of card ``key`` differs from ``old``; returns the new text."""
    expect(page.locator(f'.wv-card[data-key="{key}"] .wv-fast').first).not_to_have_text(old, timeout=timeout_s * 1e3)
    return card(page, key)


def assert_not_blank(path: Path) -> None:
    from PIL import Image

    img = np.asarray(Image.open(path).convert("L"), dtype=float)
    assert img.shape[0] > 300 and img.shape[1] > 1000
    assert img.std() > 10.0, f"{path} looks blank (std {img.std():.1f})"
    assert len(np.unique(img.astype(np.uint8))) > 32


def show_tab(page: Page, name: str) -> None:
    """Click a tab and wait until BokehJS has rendered it."""
    page.locator(".bk-tab", has_text=name).first.click()
    page.wait_for_function(IDLE)


TEX_TEXTS = r"""() => { const tex = /\$\$[\s\S]*?\$\$|\\\[[\s\S]*?\\\]|\\\([\s\S]*?\\\)/;
  return [...Bokeh.documents[0].all_models].flatMap(m => ['text', 'title', 'axis_label'].map(k => m.properties[k]
    ? m.properties[k].get_value() : null)).filter(t => typeof t === 'string' && tex.test(t)); }"""
"""Every text, title and axis label of the page's models with TeX in MathJax's delimiters ($$, \\[ \\], \\( \\))."""


def test_page_loads_without_console_errors(dash: Page, tmp_path: Path) -> None:
    page = dash
    for tab in ("Sites", "Optimise", "Site comparison", "Validation", "Layout"):
        show_tab(page, tab)
    # no MathJax bundle (1.8 MB; wecviz.dashboard.page_resources), and no text on any tab that it would typeset
    assert [u for u in page.evaluate("performance.getEntriesByType('resource').map(r => r.name)") if "mathjax" in u] == []
    assert page.evaluate(TEX_TEXTS) == []
    expect(page.locator('.wv-card[data-key="p_v"] .wv-fast')).to_contain_text(re.compile(r"\d"), timeout=60_000)
    page.wait_for_function(f"() => ({PLOT_JS.strip()})(['Farm layout']) !== null", timeout=60_000)
    wait_spinner_idle(page)  # idle after load: the header spinner stops
    shot = tmp_path / "layout.png"
    page.screenshot(path=str(shot))
    assert_not_blank(shot)
    assert page.problems == []


def test_drag_changes_pv_and_q(dash: Page, tmp_path: Path) -> None:
    page = dash
    pv0, q0 = card(page, "p_v"), card(page, "q")
    drag_wec(page, 4, (110.0, -95.0))  # near-symmetrical layout: WEC 4 down-stream and aside
    pv1 = wait_card_change(page, "p_v", pv0)
    q1 = card(page, "q")
    assert pv1 != pv0 and q1 != q0
    expect(page.locator(".wv-table")).to_contain_text("110")
    wait_spinner_idle(page)  # and after a drag
    shot = tmp_path / "after_drag.png"
    page.screenshot(path=str(shot))
    assert_not_blank(shot)


def test_invalid_drag_shows_message_then_recovers(dash: Page) -> None:
    page = dash
    pv0 = card(page, "p_v")
    drag_wec(page, 3, (38.0, 15.0))  # WEC 3 12 m from WEC 1 (< 2R + 10 m)
    expect(page.locator(".wv-alert")).to_contain_text("apart", timeout=30_000)
    assert card(page, "p_v") == pv0  # last good metrics kept
    drag_wec(page, 3, (100.0, 60.0))  # from wherever the map shows WEC 3 now
    wait_card_change(page, "p_v", pv0)
    expect(page.locator(".wv-alert")).to_have_count(0, timeout=30_000)


def test_switching_site_changes_metrics(dash: Page) -> None:
    page = dash
    pv0 = card(page, "p_v")
    page.locator("select").first.select_option(label="NAEC8 (north-east coast)")
    pv1 = wait_card_change(page, "p_v", pv0, timeout_s=90)
    assert pv1 != pv0


def start_ga(page: Page, population: int, generations: int) -> None:
    """In the Optimise tab: set the GA's population and generations, then press Start."""
    show_tab(page, "Optimise")
    inputs = page.locator(".wv-ga-settings input")
    expect(inputs.nth(0)).to_be_visible(timeout=30_000)
    for i, value in enumerate((population, generations)):
        inputs.nth(i).fill(str(value))
        inputs.nth(i).press("Enter")  # sent before the click on the same websocket
    page.locator(".wv-start button").click()


def test_short_ga_streams_and_stops(dash: Page, tmp_path: Path) -> None:
    page = dash
    start_ga(page, population=8, generations=200)
    page.wait_for_function(f"() => ({N_POINTS.strip()})(['GA convergence']) >= 3", timeout=120_000)
    page.locator(".wv-stop button").click()
    status = page.locator(".wv-ga-status")
    expect(status).to_contain_text(re.compile("Stopped after"), timeout=60_000)
    n_gen, pressed = map(int, re.search(r"Stopped after (\d+) generations .*Stop pressed after generation (\d+)",
                                        page.locator(".wv-ga-status .gen").first.inner_text()).groups())
    assert 3 <= pressed <= n_gen <= pressed + 1  # Stop took effect within one generation of reaching the server
    n_stop = page.evaluate(N_POINTS, ["GA convergence"])
    wait_spinner_idle(page)  # and after a GA: idle, and no generation arrives any more
    assert page.evaluate(N_POINTS, ["GA convergence"]) == n_stop == n_gen
    shot = tmp_path / "ga.png"
    page.screenshot(path=str(shot))
    assert_not_blank(shot)


def test_site_comparison_renders_four_sites(dash: Page, tmp_path: Path) -> None:
    page = dash
    show_tab(page, "Site comparison")
    for site in ("NAWC24", "NAEC8", "PI14", "N46229"):
        expect(page.locator(".wv-site-name", has_text=site).first).to_be_visible(timeout=60_000)
    page.locator(".wv-compare-run button").click()
    expect(page.locator(".wv-compare-msg")).to_contain_text("evaluated at 4 sites", timeout=180_000)
    minis = page.locator(".wv-site-name .wv-mini")
    expect(minis).to_have_count(4)
    for k in range(4):
        expect(minis.nth(k)).to_contain_text("kW/m³", timeout=30_000)
    shot = tmp_path / "compare.png"
    page.screenshot(path=str(shot), full_page=True)
    assert_not_blank(shot)
    assert page.problems == []


def test_site_comparison_loads_a_result_file(dash: Page, tmp_path: Path) -> None:
    page = dash
    show_tab(page, "Site comparison")
    good = Path(__file__).resolve().parents[2] / "docs" / "optimization" / "study-I-NAWC24-ms.json"
    bad = tmp_path / "broken.json"
    bad.write_text('{"schema": "wecviz.optimize-result/1", ')
    page.locator(".wv-result-files input[type=file]").set_input_files([str(good), str(bad)])
    expect(page.locator(".wv-load-msg")).to_contain_text(f"Loaded {good.name}", timeout=60_000)
    expect(page.locator(".wv-load-msg")).to_contain_text("Not loaded: broken.json: malformed JSON")
    expect(page.locator(".wv-optima")).to_contain_text(good.name, timeout=30_000)
    page.wait_for_function(f"() => ({PLOT_JS.strip()})(['{good.name}']) !== null", timeout=60_000)
    assert page.problems == []


DRAWN = """([title]) => { const v = [...Bokeh.index.query(v => v.frame != null && v.canvas_view != null)].find(
  v => v.model.title && v.model.title.text && v.model.title.text.startsWith(title));
  if (!v) return null;
  const n = Math.max(0, ...v.model.renderers.map(r => r.data_source ? r.data_source.get_length() || 0 : 0));
  return [v.canvas_view.el.getBoundingClientRect().width, n]; }"""
"""[width (px), rows of its fullest source] of the plot titled ``title`` once BokehJS has built it, else null."""


def test_tabs_are_built_when_opened_and_the_layout_plots_are_drawn(browser, app_url: str) -> None:
    """The Layout tab's two SVG charts are drawn with data; hidden (dynamic) tabs are rendered
    when opened, the comparison's four probability maps and the Validation parity plots included;
    the exact check of the opening farm arrives (answered from the worker's cache after the first page)."""
    context = browser.new_context(viewport={"width": 1440, "height": 900})
    page = context.new_page()
    page.set_default_timeout(60_000)
    wait_loaded(page, app_url)
    page.wait_for_function(IDLE)
    bars = page.locator("svg.wv-per-device rect.wv-bar")
    expect(bars).to_have_count(5)  # one bar per WEC of the opening farm
    assert min(bars.nth(i).bounding_box()["height"] for i in range(5)) > 20
    for chart, shape in (("wv-per-device", "polygon.wv-q"), ("wv-spectrum", "polyline.wv-spec")):
        box = page.locator(f"svg.{chart}").bounding_box()
        assert box["width"] >= 250 and box["height"] >= 200, (chart, box)
        expect(page.locator(f"svg.{chart} {shape}").first).to_be_attached()
    assert page.evaluate(DRAWN, ["NAWC24: P(Tp, Hs)"]) is None  # the comparison tab not built yet
    expect(page.locator(".wv-card .wv-badge", has_text="exact MS").first).to_be_visible(timeout=180_000)
    show_tab(page, "Site comparison")
    for site in ("NAWC24", "NAEC8", "PI14", "N46229"):
        page.wait_for_function(f"() => {{ const d = ({DRAWN})(['{site}: P(Tp, Hs)']); return d && d[0] >= 250; }}")
    show_tab(page, "Validation")
    expect(page.locator(".wv-valtable")).to_be_visible()
    page.wait_for_function(f"() => ({DRAWN})(['Parity: ']) !== null")
    context.close()


def wec_position(page: Page, wec: int) -> tuple[float, float]:
    """(x, y) of a WEC (m) as the layout table shows it."""
    row = page.locator(".wv-table .tabulator-row").nth(wec)
    return tuple(float(row.locator(f'.tabulator-cell[tabulator-field="{c} (m)"]').inner_text()) for c in "xy")


def external_requests(page: Page) -> list[str]:
    """Collect the URLs of requests the page makes to any host but this machine."""
    seen: list[str] = []

    def on_request(req) -> None:
        parts = urlparse(req.url)
        if parts.scheme in ("http", "https", "ws", "wss") and parts.hostname not in ("localhost", "127.0.0.1"):
            seen.append(req.url)

    page.on("request", on_request)
    return seen


def test_no_external_requests_when_the_session_is_recreated(browser, app_url: str) -> None:
    """Full flow on a page whose first server session expired before its websocket connected.

    BokehJS is held back longer than the server's unused-session lifetime (2 s, checked every
    1 s, see conftest.serve_app), so the server discards the page's session and builds a new
    one when the websocket connects, as it does for slow page loads under load. Panel then had
    no local ``dist_url`` for that document and pointed stylesheets at cdn.holoviz.org.
    """
    context = browser.new_context(viewport={"width": 1366, "height": 768})
    page = context.new_page()
    page.set_default_timeout(60_000)
    external = external_requests(page)

    def hold_back(route) -> None:
        time.sleep(4.0)
        route.continue_()

    page.route(re.compile(r".*/static/js/bokeh\.min\.js.*"), hold_back)
    try:
        wait_loaded(page, app_url)
        for tab in ("Sites", "Optimise", "Site comparison", "Validation", "Layout"):
            show_tab(page, tab)
        pv0 = card(page, "p_v")
        drag_wec(page, 4, (110.0, -95.0))
        pv1 = wait_card_change(page, "p_v", pv0)
        start_ga(page, population=8, generations=3)
        expect(page.locator(".wv-ga-status")).to_contain_text("Finished after", timeout=180_000)
        page.locator(".wv-apply button").click()
        show_tab(page, "Layout")
        pv2 = wait_card_change(page, "p_v", pv1)
        x1, y1 = wec_position(page, 1)  # WEC 0 is fixed
        drag_wec(page, 1, (x1 + 20.0, y1 - 20.0))
        deadline = time.time() + 60.0  # accepted (the table moves) or rejected by a constraint (a message)
        while abs(wec_position(page, 1)[0] - x1) < 1.0 and page.locator(".wv-alert").count() == 0:
            assert time.time() < deadline, "the drag after returning to Layout got no answer"
            page.wait_for_timeout(200)
        if page.locator(".wv-alert").count() == 0:
            wait_card_change(page, "p_v", pv2)
        page.wait_for_load_state("networkidle")
    finally:
        context.close()
    assert external == []
