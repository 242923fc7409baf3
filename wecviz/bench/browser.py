"""``wecviz bench browser``: what a user of the dashboard waits for, measured in Chromium.

Each repetition starts a fresh ``panel serve app.py`` (on a free port, in the checkout being
measured, with that checkout's ``wecviz``), opens a first page (cold load: the first session of
the server) and a second one (warm load), and in the second drags a WEC, clicks the B and K
sliders and changes the site. Every action is timed inside the page: from the input event
(pointer-up of the drag, pointer-down on the slider track, the select's change) to the p_v
card's number changing, which a MutationObserver on the card's shadow root timestamps (a 50 ms
poll of the text backs it up); a page load runs from the page's navigation start to the first
animation frame at which it is ready (:data:`READY_CLOCK`), and is also given on the harness's clock.
No fixed waits: the next action starts once BokehJS is idle. ``against`` measures another checkout (a folder with ``app.py``,
e.g. ``git worktree add /tmp/wecviz-base 9223116``) in the same run, alternating repetitions,
so before and after see the same machine state. ``wecs`` (more than the default 5) opens the page with
a grid of that many WECs through the link's ``design`` query (:mod:`wecviz.dashboard.export`) and
drags its last WEC between two empty cell centres of the grid, zoomed to the farm.

Playwright, Panel and the dashboard are imported inside the functions, so the rest of ``wecviz
bench`` runs without them. ``python -m wecviz.bench.browser screenshots [DIR]`` saves a PNG of
each tab at 1440x900 (default docs/screenshots/).
"""

from __future__ import annotations

import itertools
import math
import os
import statistics
import sys
import time
from pathlib import Path
from urllib.parse import urlencode

from wecviz import optional
from wecviz.design import FarmDesign

REPO = Path(__file__).resolve().parents[2]
CHROMIUM = os.environ.get("CHROMIUM_PATH", "/usr/bin/chromium")
VIEWPORT = {"width": 1440, "height": 900}
TABS = {"Layout": '.wv-card[data-key="p_v"] .wv-fast', "Sites": ".site-cards", "Optimise": ".wv-start button",
        "Site comparison": ".wv-site-name", "Validation": ".wv-valtable, .validation-missing"}
"""The dashboard's tabs and, for each, an element that shows its content has arrived (tabs render lazily)."""
SCREENSHOTS = REPO / "docs" / "screenshots"

TARGETS_S = {"drag": 0.25, "B": 0.5, "K": 0.5, "site": 0.5, "warm": 2.0, "cold": 6.0}
"""Issue 13's targets (s) on this 2-core machine, one user, otherwise idle."""
LABELS = {"drag": "drag (mouse-up) -> p_v card", "B": "B slider -> p_v card", "K": "K slider -> p_v card",
          "site": "site change -> p_v card", "warm": "warm page load", "cold": "cold page load (first session)",
          "warm_wall": "warm page load, harness clock", "cold_wall": "cold page load, harness clock"}
"""The table's rows: the targets' actions, then the page loads as the harness sees them (no target).

A page load is timed in the page, from its navigation start to the first animation frame at which
it is ready (:data:`READY_CLOCK`), like the actions. The harness clock runs from Playwright's
``goto`` to its waits for the same state returning: it adds the page's creation, Playwright's
round trips and its polling interval (0.1-0.3 s here), which no user waits for."""
DRAG_SPOTS = ((110.0, -95.0), (80.0, -60.0))
"""Where WEC 4 of the default 5-WEC layout is dragged, alternately (m): both feasible."""
DEFAULT_WECS = 5
LARGE_DRAG_TARGET_S = 0.5
"""Issue 14's target (s) for drag -> p_v card at N = 50 (a farm of more than :data:`DEFAULT_WECS` WECs)."""
SLIDER_FRACTIONS = {"B": (0.5, 0.9), "K": (0.35, 0.65)}
"""Where on the B and K slider tracks the clicks land, alternately (fraction of the width)."""

P_V_CARD = '.wv-card[data-key="p_v"] .wv-fast'

READY_CLOCK = """(() => {
  const deep = (root, sel) => { const hit = root.querySelector(sel); if (hit) return hit;
    for (const el of root.querySelectorAll('*')) if (el.shadowRoot) { const h = deep(el.shadowRoot, sel); if (h) return h; }
    return null; };
  const ready = () => {
    if (!(window.Bokeh && Bokeh.documents.length > 0 && Bokeh.documents.every(d => d.is_idle))) return false;
    if (!(%s)()) return false;
    const card = deep(document, '%s');
    return card != null && card.getBoundingClientRect().width > 0;
  };
  const frame = () => { if (ready()) window.__wvb_ready_ms = performance.now(); else requestAnimationFrame(frame); };
  requestAnimationFrame(frame);
})();"""
"""Init script of every measured page: ``window.__wvb_ready_ms``, the time (ms from the page's navigation
start, on the page's clock) of the first animation frame at which BokehJS is idle, the map drawn and the
p_v card shown (what :func:`open_page` waits for). Formatted with the map probe and the card's selector."""

WATCH = """([sel, kind]) => {
  const deep = (root) => { const hit = root.querySelector(sel); if (hit) return hit;
    for (const el of root.querySelectorAll('*')) if (el.shadowRoot) { const h = deep(el.shadowRoot); if (h) return h; }
    return null; };
  const w = window.__wvb || (window.__wvb = {});
  w.deep = deep;
  if (!w.listening) {
    w.listening = true;
    const mark = (k) => () => { if (w.kind === k && w.t_input == null) w.t_input = performance.now(); };
    addEventListener('pointerup', mark('drag'), true);
    addEventListener('pointerdown', mark('slider'), true);
  }
  const el = deep(document);
  w.text = el.textContent.trim(); w.kind = kind; w.t_input = null; w.t_changed = null; w.by = null;
  if (w.obs) w.obs.disconnect();
  const root = el.getRootNode();
  w.obs = new MutationObserver(() => {
    if (w.t_changed != null || w.t_input == null) return;
    const now = deep(root); const t = now ? now.textContent.trim() : null;
    if (t != null && t !== w.text) { w.t_changed = performance.now(); w.by = 'observer'; }
  });
  w.obs.observe(root, {subtree: true, childList: true, characterData: true});
  return w.text;
}"""
"""Arm the page: remember the p_v card's text, the kind of input to time, and observe the card."""

CHANGED = """() => { const w = window.__wvb;
  if (w.t_changed == null && w.t_input != null) { const el = w.deep(document);
    if (el && el.textContent.trim() !== w.text) { w.t_changed = performance.now(); w.by = 'poll'; } }
  return w.t_changed != null ? [w.t_changed - w.t_input, w.by] : null; }"""
"""(ms from the input to the card's change, how it was seen) once the card changed, else null."""

SLIDER_TRACK = """([title]) => {
  const roots = [document];
  for (let i = 0; i < roots.length; i++)
    for (const el of roots[i].querySelectorAll('*')) if (el.shadowRoot) roots.push(el.shadowRoot);
  for (const r of roots) { const t = [...r.querySelectorAll('.bk-slider-title')].find(e => e.textContent.includes(title));
    const track = t && r.querySelector('.noUi-target');
    if (track) { const b = track.getBoundingClientRect(); return [b.left, b.top, b.width, b.height]; } }
  return null; }"""
"""Viewport box [left, top, width, height] of the slider whose title contains ``title``."""

SELECT_SITE = """([index]) => {
  const roots = [document];
  for (let i = 0; i < roots.length; i++)
    for (const el of roots[i].querySelectorAll('*')) if (el.shadowRoot) roots.push(el.shadowRoot);
  for (const r of roots) { const label = [...r.querySelectorAll('label')].find(e => e.textContent.trim() === 'Site');
    const sel = label && r.querySelector('select');
    if (sel) { sel.selectedIndex = index; window.__wvb.t_input = performance.now();
               sel.dispatchEvent(new Event('change', {bubbles: true})); return sel.value; } }
  return null; }"""
"""Choose option ``index`` of the sidebar's Site select as a user does (the change event), timed."""

SLIDER_TITLES = {"B": "damping B", "K": "stiffness K"}


def loadtest():
    """:mod:`wecviz.dashboard.loadtest` (its page probes and server launcher), loaded on first use: it imports Panel."""
    return optional.load("wecviz.dashboard.loadtest", "the browser benchmark")


def launch(playwright):
    """The system Chromium, offline-friendly (the flags of tests/conftest.py)."""
    return playwright.chromium.launch(executable_path=CHROMIUM, args=[
        "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--disable-background-networking",
        "--disable-component-update", "--host-resolver-rules=MAP localhost 127.0.0.1"])


def open_page(browser, url: str, timeout_s: float = 180.0):
    """A new 1440x900 page at ``url``, ready (p_v card filled, map drawn, BokehJS idle).

    Returns (context, page, s in the page, s on the harness clock): see :data:`LABELS`."""
    lt = loadtest()

    context = browser.new_context(viewport=VIEWPORT)
    context.add_init_script(READY_CLOCK % (lt.HAS_MAP, P_V_CARD))
    page = context.new_page()
    page.set_default_timeout(timeout_s * 1e3)
    t0 = time.perf_counter()
    page.goto(url)
    page.locator(P_V_CARD).first.wait_for()
    page.wait_for_function(lt.HAS_MAP)
    page.wait_for_function(lt.IDLE)
    wall = time.perf_counter() - t0
    in_page = page.wait_for_function("() => window.__wvb_ready_ms").json_value() / 1e3
    return context, page, in_page, wall


def card_latency_s(page, kind: str, act, timeout_s: float = 60.0) -> float:
    """Seconds from the input ``act()`` makes (timed in the page) to the p_v card changing."""
    page.wait_for_function(loadtest().IDLE)
    page.evaluate(WATCH, [P_V_CARD, kind])
    act()
    ms, _ = page.wait_for_function(CHANGED, polling=50, timeout=timeout_s * 1e3).json_value()
    return ms / 1e3


def grid_farm(wecs: int):
    """The ``wecs``-WEC grid the page opens with and the centres (m) of its cells where its last WEC can go,
    nearest first (a centre is pitch / sqrt 2 from its corners; only those that keep the farm feasible)."""
    design = FarmDesign.from_layout("grid", n=wecs)
    xs, ys = sorted(set(design.x)), sorted(set(design.y))
    centres = [((a + b) / 2, (c + d) / 2) for a, b in itertools.pairwise(xs) for c, d in itertools.pairwise(ys)]
    centres.sort(key=lambda p: (math.hypot(p[0] - design.x[-1], p[1] - design.y[-1]), p))
    return design, [p for p in centres if not moved(design, p).violations()]


def moved(design, spot: tuple[float, float]):
    """``design`` with its last WEC at ``spot`` (m)."""
    return design.replace(x=(*design.x[:-1], spot[0]), y=(*design.y[:-1], spot[1]))


def drag_spots(wecs: int) -> tuple[int, tuple[tuple[float, float], ...]]:
    """The WEC dragged in the ``wecs``-WEC grid (its last) and two cell centres to drag it to, alternately,
    whose p_v, as its card shows it (4 significant digits, sm-mbe at NAWC24 as the page), differs from the
    previous one: one WEC of 50 moved by a cell changes p_v by about 0.05 %, often not on the card."""
    backend = optional.load("wecviz.dashboard.backend", "the browser benchmark")
    card_format = optional.load("wecviz.dashboard.layout_tab", "the browser benchmark")._fmt  # the card's own format
    design, cells = grid_farm(wecs)
    evaluator = backend.evaluator("NAWC24", "hist", "sm-mbe", backend.with_spread(wecs))

    def shown(d) -> str:
        return card_format(evaluator.evaluate(d).p_v_kw_per_m3)

    spots, last = [], shown(design)
    for cell in cells:  # the first differs from the grid's card, the second from the first's
        text = shown(moved(design, cell))
        if text != last:
            spots.append(cell)
            last = text
            if len(spots) == 2:
                return wecs - 1, tuple(spots)
    raise ValueError(f"wecs: no two cells of the {wecs}-WEC grid change the p_v card in turn")


def zoom_to_farm(page) -> None:
    """Press "Zoom to farm", as a user of a large farm does first: in the whole-area view the markers of a
    30 m grid overlap (13 px on about 14 px), and a press on one drags its neighbours with it."""
    page.locator(".wv-zoom button").first.click()
    page.locator(".wv-zoom button", has_text="Show whole area").first.wait_for()
    page.wait_for_function(loadtest().IDLE)


def page_url(base: str, wecs: int) -> str:
    """The dashboard's address, with a grid of ``wecs`` WECs in the link's design query beyond the default 5."""
    if wecs == DEFAULT_WECS:
        return base
    query_state = optional.load("wecviz.dashboard.export", "the browser benchmark").query_state
    return f"{base}?{urlencode(query_state('NAWC24', 'hist', 'sm-mbe', grid_farm(wecs)[0]))}"


def session_actions(page, drags: int, clicks: int, wecs: int = DEFAULT_WECS) -> dict[str, list[float]]:
    """Time ``drags`` drags, ``clicks`` clicks on each of the B and K sliders and ``clicks`` site changes."""
    drag_wec = loadtest().drag_wec
    wec, spots = (4, DRAG_SPOTS) if wecs == DEFAULT_WECS else drag_spots(wecs)
    out: dict[str, list[float]] = {"drag": [], "B": [], "K": [], "site": []}
    for k in range(drags):
        target = spots[k % 2]
        out["drag"].append(card_latency_s(page, "drag", lambda: drag_wec(
            page, wec, target, before_attempt=lambda: page.evaluate(WATCH, [P_V_CARD, "drag"]))))
    for key, title in SLIDER_TITLES.items():
        for k in range(clicks):
            box = page.evaluate(SLIDER_TRACK, [title])
            if box is None:
                raise RuntimeError(f"no slider titled '{title}' on the page")
            frac = SLIDER_FRACTIONS[key][k % 2]
            out[key].append(card_latency_s(page, "slider", lambda: click_slider(page, title, box, frac)))
    for k in range(clicks):
        index = 1 - k % 2  # NAEC8, then back to NAWC24

        def choose() -> None:
            if page.evaluate(SELECT_SITE, [index]) is None:
                raise RuntimeError("no select labelled 'Site' on the page")

        out["site"].append(card_latency_s(page, "select", choose))
    return out


SLIDER_TEXT = """([title]) => {
  const roots = [document];
  for (let i = 0; i < roots.length; i++)
    for (const el of roots[i].querySelectorAll('*')) if (el.shadowRoot) roots.push(el.shadowRoot);
  for (const r of roots) { const t = [...r.querySelectorAll('.bk-slider-title')].find(e => e.textContent.includes(title));
    if (t) return t.textContent; }
  return null; }"""
"""The title text of the slider whose title contains ``title`` (it shows the slider's value)."""

SLIDER_CLICK_TRIES = 4


def click_slider(page, title: str, box: list[float], frac: float) -> None:
    """Click the slider's track at ``frac`` and make sure the browser took the click.

    noUiSlider ignores a tap on the track while it still animates the previous one (about 0.3 s),
    so a click right after the last update can be lost; the title (which shows the value) tells,
    and the click is repeated, re-arming the timer, until the value moves (a state check, no sleep).
    """
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    before = page.evaluate(SLIDER_TEXT, [title])
    for _ in range(SLIDER_CLICK_TRIES):
        page.evaluate("() => { window.__wvb.t_input = null; }")
        page.mouse.click(box[0] + frac * box[2], box[1] + box[3] / 2)
        try:
            page.wait_for_function("([title, before, text]) => eval(text)([title]) !== before",
                                   arg=[title, before, SLIDER_TEXT], timeout=3000, polling=50)
            return
        except PlaywrightTimeout:  # the tap was swallowed: tap again
            pass
    raise RuntimeError(f"slider '{title}': {SLIDER_CLICK_TRIES} clicks at {frac:.2f} of the track left it at {before!r}")


RETRIES = 1
"""A failed repetition (its server died, a wait timed out) is repeated this many times."""


def one_repetition(browser, checkout: Path, drags: int, clicks: int,
                   wecs: int = DEFAULT_WECS) -> dict[str, list[float]]:
    """A fresh server in ``checkout``: cold load, warm load, then the timed actions in the warm page
    (samples per :data:`LABELS` key)."""
    with loadtest().PanelServer(checkout) as server:
        url = page_url(server.url, wecs)
        context, _, cold, cold_wall = open_page(browser, url)
        context.close()
        context, page, warm, warm_wall = open_page(browser, url)
        try:
            if wecs != DEFAULT_WECS:
                zoom_to_farm(page)
            acts = session_actions(page, drags, clicks, wecs)
        except Exception as exc:
            if server.exit_code() is not None:
                raise RuntimeError(f"the server exited ({server.exit_code()}); log tail:\n"
                                   f"{server.log_text()[-500:]}") from exc
            raise
        finally:
            context.close()
    return acts | {"cold": [cold], "warm": [warm], "cold_wall": [cold_wall], "warm_wall": [warm_wall]}


def measure(checkouts: dict[str, Path], repeats: int = 3, drags: int = 3,
            clicks: int = 2, wecs: int = DEFAULT_WECS) -> tuple[dict[str, dict], dict[str, int]]:
    """Per checkout label: every sample (s) of each action, and the number of repeated (failed) repetitions.

    Repetitions alternate between the checkouts."""
    from playwright.sync_api import sync_playwright

    samples = {label: {k: [] for k in LABELS} for label in checkouts}
    failed = dict.fromkeys(checkouts, 0)
    with sync_playwright() as p:
        browser = launch(p)
        try:
            for rep in range(repeats):
                for label, path in checkouts.items():
                    for attempt in range(1, RETRIES + 2):
                        try:
                            acts = one_repetition(browser, path, drags, clicks, wecs)
                            break
                        except Exception as exc:  # e.g. the server killed from outside: repeat, then give up
                            print(f"browser bench: {label} repetition {rep + 1} failed (try {attempt}): "
                                  f"{type(exc).__name__}: {str(exc)[:300]}", file=sys.stderr, flush=True)
                            failed[label] += 1
                            if attempt > RETRIES:
                                raise
                    for k, v in acts.items():
                        samples[label][k].extend(v)
                    print(f"browser bench: {label} repetition {rep + 1}/{repeats}: " + ", ".join(
                        f"{k} {statistics.median(v) * 1e3:.0f} ms" for k, v in acts.items()), file=sys.stderr,
                        flush=True)
        finally:
            browser.close()
    return samples, failed


def targets_s(wecs: int = DEFAULT_WECS) -> dict[str, float]:
    """The target of each action (s): issue 13's, with issue 14's drag target for a larger farm."""
    return TARGETS_S if wecs == DEFAULT_WECS else TARGETS_S | {"drag": LARGE_DRAG_TARGET_S}


def side_by_side(samples: dict[str, dict], wecs: int = DEFAULT_WECS) -> str:
    """Markdown table: one row per action, median (min-max) per checkout, and the target."""
    labels = list(samples)
    out = ["| action | target | " + " | ".join(f"{label}: median (min-max)" for label in labels) + " |",
           "|---|---|" + "---|" * len(labels)]
    for key, label in LABELS.items():
        cells = []
        for lab in labels:
            v = samples[lab].get(key, [])
            cells.append(f"{statistics.median(v):.2f} s ({min(v):.2f}-{max(v):.2f}, n = {len(v)})" if v else "-")
        target = targets_s(wecs).get(key)
        out.append(f"| {label} | {'-' if target is None else f'<= {target:g} s'} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def bench_browser(quick: bool = False, against: str | None = None, wecs: int = DEFAULT_WECS,
                  repeats: int | None = None) -> dict:
    """Median browser latencies of this checkout (and of ``against``, a checkout folder, when given).

    ``wecs``: farm size, 5 (the default layout) to 50 (a grid opened through the link's design query);
    ``repeats``: repetitions per checkout (default 3, 1 with ``quick``).
    """
    max_wecs = optional.load("wecviz.dashboard.backend", "the browser benchmark").MAX_WECS
    if not (isinstance(wecs, int) and DEFAULT_WECS <= wecs <= max_wecs):
        raise ValueError(f"wecs: the farm size must be an integer in [{DEFAULT_WECS}, {max_wecs}], got {wecs!r}")
    if repeats is not None and not (isinstance(repeats, int) and repeats >= 1):
        raise ValueError(f"repeats: must be an integer >= 1, got {repeats!r}")
    checkouts = {"this checkout": REPO}
    if against:
        ref = Path(against).resolve()
        if not (ref / "app.py").is_file():
            raise ValueError(f"against: {ref} is not a checkout with app.py (e.g. git worktree add {ref} <commit>)")
        checkouts = {f"against {ref.name}": ref, "this checkout": REPO}
    default_repeats, drags, clicks = (1, 1, 1) if quick else (3, 3, 2)
    repeats = repeats or default_repeats
    load0 = os.getloadavg()[0]
    samples, failed = measure(checkouts, repeats, drags, clicks, wecs)
    targets = targets_s(wecs)
    rows = []
    for lab, by_key in samples.items():
        for key, v in by_key.items():
            target = f"target <= {targets[key]:g} s" if key in targets else "no target (see the page-load clock)"
            rows.append({"name": f"{LABELS[key]} ({lab})", "value": statistics.median(v), "unit": "s",
                         "note": f"median of {len(v)}, min {min(v):.3f}, max {max(v):.3f}; {target}"})
    against_note = f" `against` = {Path(against).resolve()}." if against else ""
    farm = ("default 5-WEC layout" if wecs == DEFAULT_WECS else
            f"a {wecs}-WEC grid opened through the link's design query")
    dragged = "WEC 4" if wecs == DEFAULT_WECS else f"WEC {wecs - 1} between two empty cell centres (zoomed to the farm)"
    text = (f"Chromium ({CHROMIUM}, software rendering, 1440x900) through Playwright against `panel serve app.py` with the flags of the checkout's README, "
            f"sm-mbe, {farm} at NAWC24; {repeats} repetitions per checkout, alternating, each on a "
            f"fresh server (cold = its first page, warm = the second page); in the warm page {drags} drags of "
            f"{dragged}, "
            f"{clicks} clicks on each of the B and K slider tracks, {clicks} site changes (NAEC8 and back). Each "
            f"latency runs from the input event to the p_v card's number changing, both timed in the page (a "
            f"MutationObserver on the card); page loads run from the page's navigation start to the first animation "
            f"frame with the p_v card shown, the map drawn and BokehJS idle, on the page's clock (the harness clock "
            f"rows: from Playwright's goto to its waits for that state returning). 1-min load average {load0:.2f} at the start, {os.getloadavg()[0]:.2f} at the end; "
            f"repetitions repeated after a failure: {failed}.{against_note}\n\n"
            + side_by_side(samples, wecs))
    return {"rows": rows, "text": text}


def screenshots(out_dir: Path = SCREENSHOTS, checkout: Path = REPO) -> list[Path]:
    """Save a PNG of each tab at 1440x900 into ``out_dir`` (served from ``checkout``); returns the paths."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout
    from playwright.sync_api import sync_playwright

    lt = loadtest()

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    with lt.PanelServer(checkout) as server, sync_playwright() as p:
        browser = launch(p)
        try:
            context, page, *_ = open_page(browser, server.url)
            for tab, ready in TABS.items():
                page.locator(".bk-tab", has_text=tab).first.click()
                try:
                    page.locator(ready).first.wait_for(state="visible", timeout=90_000)
                except PlaywrightTimeout:
                    print(f"screenshots: {tab}: {ready!r} not shown after 90 s; saving the tab as it is",
                          file=sys.stderr)
                page.wait_for_function(lt.IDLE)
                page.wait_for_load_state("networkidle")
                path = out_dir / f"{tab.lower().replace(' ', '-')}.png"
                page.screenshot(path=str(path))
                paths.append(path)
            context.close()
        finally:
            browser.close()
    return paths


def main(argv: list[str] | None = None) -> int:
    """``python -m wecviz.bench.browser screenshots [DIR]``."""
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] != "screenshots" or len(argv) > 2:
        print("usage: python -m wecviz.bench.browser screenshots [DIR]", file=sys.stderr)
        return 2
    for path in screenshots(Path(argv[1]) if len(argv) == 2 else SCREENSHOTS):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
