"""Bounded load test: N concurrent browser sessions on ``panel serve app.py`` (localhost).

``python -m wecviz.dashboard.loadtest --sessions 10 --rounds 2`` starts the server on a free
port, opens N Chromium pages at once (Playwright on the system Chromium) and in each: waits for
the metrics, drags WEC 4 from its current browser position to a session-specific spot (up to 3
attempts, each classified: registered, registered late, applied in the browser but not registered
by the server, or lost in the browser), checks that its own table (and no other session's) shows
that spot, runs a short GA to the end, and checks the layout again. The
server's resident memory is sampled throughout; rounds repeat the whole thing with fresh
sessions so that leaks show as growth between rounds (psutil; after round 3 the server's RSS must
stay within 5 % of round 3's: ``--sessions 4 --rounds 10``). Prints a JSON report, and a Markdown
table of the RSS per round on stderr.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from wecviz.dashboard.ga import GA_SLOTS_TOTAL

REPO = Path(__file__).resolve().parents[2]
APP_RE = re.compile(r"Bokeh app running at: http://[^:/]+:(\d+)/(\w+)")
SERVE_RE = re.compile(r"panel serve app\.py((?: +--?[\w-]+(?:[ =][^\s-][^\s]*)?)*)")


def readme_serve_flags(checkout: Path = REPO) -> tuple[str, ...]:
    """The flags the README's set-up command gives ``panel serve app.py`` (e.g. ``--warm``), so that benchmarks
    and browser tests serve a checkout the way its README tells users to; none when it gives none."""
    readme = Path(checkout) / "README.md"
    m = SERVE_RE.search(readme.read_text(encoding="utf-8")) if readme.is_file() else None
    return tuple(m.group(1).split()) if m else ()
TO_PX = """
([title, x, y]) => {
  const views = [...Bokeh.index.query(v => v.frame != null && v.canvas_view != null)];
  const pv = views.find(v => v.model.title && v.model.title.text && v.model.title.text.startsWith(title)
                        && v.canvas_view.el.getBoundingClientRect().width > 0);
  const r = pv.canvas_view.el.getBoundingClientRect();
  return [r.left + pv.frame.x_scale.compute(x), r.top + pv.frame.y_scale.compute(y)];
}
"""

SOURCE_XY = """
([title, wec]) => {
  const views = [...Bokeh.index.query(v => v.frame != null && v.canvas_view != null)];
  const pv = views.find(v => v.model.title && v.model.title.text && v.model.title.text.startsWith(title)
                        && v.canvas_view.el.getBoundingClientRect().width > 0);
  const tool = pv.model.toolbar.tools.find(t => t.renderers != null && "num_objects" in t.properties);
  const d = tool.renderers[0].data_source.data;
  const i = d.wec != null ? [...d.wec].map(Number).indexOf(wec) : wec;
  return [Number(d.x[i]), Number(d.y[i])];
}
"""
"""(x, y) (m) of WEC ``wec`` in the browser's PointDraw data source of the plot titled ``title``."""

HIT = """([x, y]) => { let e = document.elementFromPoint(x, y);
  while (e && e.shadowRoot && e.shadowRoot.elementFromPoint(x, y) && e.shadowRoot.elementFromPoint(x, y) !== e)
    e = e.shadowRoot.elementFromPoint(x, y);
  return e ? `${e.tagName.toLowerCase()}.${[...e.classList].join(".")}` : null; }"""
"""Innermost element (through shadow roots) at viewport pixel (x, y): what a press there hits."""

WATCH_PRESS = """() => { window.__wv_ptr = {down: null, move: null};
  addEventListener("pointerdown", () => { window.__wv_ptr.down = performance.now(); }, {capture: true, once: true});
  addEventListener("pointermove", () => { if (window.__wv_ptr.down != null && window.__wv_ptr.move == null)
    window.__wv_ptr.move = performance.now(); }, {capture: true}); }"""
PRESS_GAP_MS = "() => window.__wv_ptr.move != null ? window.__wv_ptr.move - window.__wv_ptr.down : null"
"""Page-side time (ms) from handling the press to handling the first move after it. BokehJS turns a
press not followed by a move within ``UIGestures.press_threshold`` (300 ms) into a long press and then
ignores the moves: no pan, so PointDraw neither selects nor drags the point."""


IDLE = "() => window.Bokeh && Bokeh.documents.length > 0 && Bokeh.documents.every(d => d.is_idle)"
"""True once BokehJS has rendered every view of the page (a drop before that can be lost)."""

HAS_MAP = """() => window.Bokeh && [...Bokeh.index.query(v => v.frame != null && v.canvas_view != null)].some(
  v => v.model.title && v.model.title.text && v.model.title.text.startsWith("Farm layout")
       && v.canvas_view.el.getBoundingClientRect().width > 0)"""


PRESS_THRESHOLD_MS = 300.0
"""BokehJS ``UIGestures.press_threshold``: a press with no move for this long becomes a long press."""


class DragLost(AssertionError):
    """A drag gesture that BokehJS did not apply in the browser, after every retry."""


def drag_wec(page, wec: int, target: tuple[float, float], title: str = "Farm layout", tries: int = 4,
             tol_m: float = 1.0, before_attempt: Callable[[], None] | None = None) -> int:
    """Drag WEC ``wec`` (Playwright sync page) from its browser position to ``target`` (m); returns attempts.

    Independent of timing: each attempt waits for BokehJS to be idle, reads the WEC's position
    from the browser's PointDraw source (so a point the server snapped back is found where it
    is), presses, moves in steps and releases, then checks that the browser's source holds the
    WEC at ``target``. A gesture BokehJS ignored (on a busy machine, the first move can arrive
    after the 300 ms long-press threshold, and the press is then not a drag) leaves the source
    unmoved, and the gesture is repeated. ``before_attempt`` runs before each press (e.g. to arm
    a timer in the page). Raises :class:`DragLost` with the press-to-move delays if no attempt
    moved the point.
    """
    gaps: list[float | None] = []
    for attempt in range(1, tries + 1):
        page.wait_for_function(IDLE)
        x0, y0 = page.evaluate(SOURCE_XY, [title, wec])
        sx, sy = page.evaluate(TO_PX, [title, x0, y0])
        tx, ty = page.evaluate(TO_PX, [title, *target])
        if before_attempt is not None:
            before_attempt()
        page.evaluate(WATCH_PRESS)
        page.mouse.move(sx, sy)
        page.mouse.down()
        page.mouse.move(tx, ty, steps=10)
        page.mouse.up()
        bx, by = page.evaluate(SOURCE_XY, [title, wec])
        if abs(bx - target[0]) < tol_m and abs(by - target[1]) < tol_m:
            return attempt
        gaps.append(page.evaluate(PRESS_GAP_MS))
    raise DragLost(f"WEC {wec} not moved to {target} in the browser after {tries} gestures; press-to-first-move "
                   f"delays {gaps} ms (BokehJS long-press threshold {PRESS_THRESHOLD_MS:.0f} ms)")


GEN_BUDGET_S = 10.0
"""Allowance per GA generation (s, population 8, sm-mbe) on a saturated machine, for the timeouts."""


def timeouts(sessions: int, gens: int, slots: int) -> dict[str, float]:
    """Timeouts (s) that scale with the queueing the load implies.

    Page load: 60 s + 20 s per concurrent session (10 Chromium pages on 2 cores took 100-145 s).
    Drop -> p_v card, per attempt: 10 s + 5 s per session (the browsers share the CPU; no server queue).
    GA: ``slots`` runs execute at once, so the last of ``sessions`` runs waits for
    ceil(sessions / slots) - 1 runs ahead of it: 60 s + ceil(sessions / slots) * gens * GEN_BUDGET_S.
    """
    return {"load_s": 60.0 + 20.0 * sessions, "drag_s": 10.0 + 5.0 * sessions,
            "ga_s": 60.0 + math.ceil(sessions / slots) * gens * GEN_BUDGET_S}


async def ga_status(page) -> str:
    """The Optimise tab's status line ('' before it is rendered)."""
    loc = page.locator(".wv-ga-status .wv-status")
    return (await loc.first.inner_text()).strip() if await loc.count() else ""


def rss_mib(pid: int, children: bool = False) -> float:
    """Resident memory (MiB) of a process (with ``children``: plus its child processes, e.g. the
    exact-check worker), via psutil; NaN once the process is gone."""
    import psutil

    try:
        proc = psutil.Process(pid)
        procs = [proc, *proc.children(recursive=True)] if children else [proc]
    except psutil.NoSuchProcess:
        return float("nan")
    total = 0
    for p in procs:
        try:
            total += p.memory_info().rss
        except psutil.NoSuchProcess:  # a child that ended meanwhile
            pass
    return total / 2**20


PLATEAU_FROM_ROUND = 3
PLATEAU_TOLERANCE = 0.05
"""Memory criterion (issue 13): after round 3 the server RSS stays within 5 % of round 3's."""


def plateau(rss_after_rounds: list[float]) -> dict:
    """Growth of the server RSS after round ``PLATEAU_FROM_ROUND`` (fraction) and whether it plateaus."""
    if len(rss_after_rounds) <= PLATEAU_FROM_ROUND:
        return {"growth_after_round_3": None, "plateau": None}
    ref = rss_after_rounds[PLATEAU_FROM_ROUND - 1]
    growth = max(rss_after_rounds[PLATEAU_FROM_ROUND:]) / ref - 1.0
    return {"growth_after_round_3": growth, "plateau": growth <= PLATEAU_TOLERANCE}


def memory_table(out: dict) -> str:
    """Markdown table of a load-test report's rounds: sessions ok, GA finished, server RSS after each round."""
    lines = ["| round | sessions ok | GA finished | server RSS after (MiB) | with worker process (MiB) | peak (MiB) |",
             "|---|---|---|---|---|---|"]
    for r in out["rounds"]:
        lines.append(f"| {r['round']} | {r['sessions_ok']}/{r['sessions']} | {r['ga_finished']} | "
                     f"{r['rss_mib_after']:.0f} | {r['rss_mib_after_with_children']:.0f} | {r['rss_mib_peak']:.0f} |")
    if out.get("growth_after_round_3") is not None:
        lines.append(f"\nGrowth after round {PLATEAU_FROM_ROUND}: {100 * out['growth_after_round_3']:+.1f} % "
                     f"(plateau: {'yes' if out['plateau'] else 'no'}, criterion <= {100 * PLATEAU_TOLERANCE:.0f} %).")
    return "\n".join(lines)


class PanelServer:
    """``panel serve APP --port 0`` on 127.0.0.1, run from ``checkout`` (its own ``wecviz``).

    A context manager: ``url`` (browse ``localhost``, Bokeh's default websocket origin), ``pid``,
    ``log_text()``. The log goes to a file, never a pipe (an undrained pipe blocks the server).
    """

    def __init__(self, checkout: Path = REPO, app: str = "app.py", extra: tuple[str, ...] = (),
                 start_timeout_s: float = 120.0) -> None:
        self.checkout = Path(checkout).resolve()
        self.app = app
        self.extra = (*readme_serve_flags(self.checkout), *extra)
        self.start_timeout_s = start_timeout_s
        self.log_path = Path(tempfile.mkdtemp(prefix="wecviz-serve-")) / "panel.log"
        self.url = ""
        self.pid = -1
        self.started_s = float("nan")
        """Seconds from launching the process to its "Bokeh app running" line."""

    def log_text(self) -> str:
        return self.log_path.read_text()

    def exit_code(self) -> int | None:
        """The server's exit status once it has ended (e.g. killed from outside), else None."""
        return self._proc.poll()

    def __enter__(self) -> "PanelServer":
        return self.start()

    def start(self) -> "PanelServer":
        """Launch the server and wait for its URL (idempotent); RuntimeError with the log if it fails."""
        if self.pid >= 0:
            return self
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(
            [str(self.checkout), *filter(None, [os.environ.get("PYTHONPATH", "")])])}
        self._log = open(self.log_path, "w")
        t0 = time.perf_counter()
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "panel", "serve", self.app, "--port", "0", "--address", "127.0.0.1", *self.extra],
            cwd=str(self.checkout), env=env, stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True)
        self.pid = self._proc.pid
        deadline = time.time() + self.start_timeout_s
        while not (m := APP_RE.search(self.log_text())):
            if self._proc.poll() is not None or time.time() > deadline:
                tail = self.log_text()[-2000:]
                self.__exit__(None, None, None)
                raise RuntimeError(f"panel serve {self.app} in {self.checkout} did not start:\n{tail}")
            time.sleep(0.1)
        self.started_s = time.perf_counter() - t0
        self.url = f"http://localhost:{m.group(1)}/{m.group(2)}"
        return self

    def __exit__(self, *exc: object) -> None:
        self._proc.terminate()
        try:
            self._proc.wait(10)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait(5)
        self._log.close()


def spot(index: int) -> tuple[float, float]:
    """Where session ``index`` drops WEC 4 (m): distinct per session, feasible."""
    return 60.0 + 8.0 * index, -40.0 - 9.0 * index


def shows(table_text: str, xy: tuple[float, float], tol: float = 3.0) -> bool:
    """Whether consecutive numbers (x, y) of the layout table lie within ``tol`` m of ``xy``."""
    nums = [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", table_text)]
    return any(abs(a - xy[0]) < tol and abs(b - xy[1]) < tol for a, b in zip(nums, nums[1:]))


async def table_text(page) -> str:
    """Text of the layout table's rows (the Tabulator renders them inside its shadow root)."""
    return await page.locator(".wv-table .tabulator-table").first.inner_text()


async def fast_value(page, key: str) -> str:
    return (await page.locator(f'.wv-card[data-key="{key}"] .wv-fast').first.inner_text()).strip()


EVENT_RE = re.compile(r'"kind":\s*"(\w+)"(?:,\s*"model":\s*\{[^}]*\})?(?:,\s*"attr":\s*"(\w+)")?')
"""One document event of a PATCH-DOC message the page sends: kind and (ModelChanged) attribute."""
DATA_EVENT_RE = re.compile(r"ModelChanged:data|Column(DataChanged|sPatched|sStreamed)")
"""Events that carry a data-source change (a drop), as formatted in an attempt's ``ws_events``."""


async def drag_wec4(page, target: tuple[float, float], wait_s: float, ws_sent: list[tuple[float, str]],
                    step: Callable[[str], None], tries: int = 3, tol: float = 3.0) -> tuple[list[dict], bool]:
    """Drag WEC 4 from its current browser position to ``target`` (m) until the table shows it.

    Each attempt reads WEC 4 from the browser's PointDraw source, drags from there, then polls for
    ``wait_s`` s. Per attempt: where it started (m, and the pixel pressed, the element there, and
    that point's pixel after the attempt, which differs if the layout shifted; the page-side delay
    from press to first move, see ``PRESS_GAP_MS``), whether the browser's source moved to ``target``
    (else the drop was lost in the browser), how many data-change websocket messages the page sent
    after the mouse went down, and when (s after mouse-up) the server's table showed the spot.
    An attempt that times out is checked once more right before the next one (``late_s``).
    """
    log: list[dict] = []
    for attempt in range(tries):
        if log and shows(await table_text(page), target):
            log[-1]["late_s"] = time.perf_counter() - log[-1]["_t_up"]
            break
        sx0, sy0 = await page.evaluate(SOURCE_XY, ["Farm layout", 4])
        sx, sy = await page.evaluate(TO_PX, ["Farm layout", sx0, sy0])
        tx, ty = await page.evaluate(TO_PX, ["Farm layout", *target])
        hit = await page.evaluate(HIT, [sx, sy])
        await page.evaluate(WATCH_PRESS)
        t_down = time.perf_counter()
        await page.mouse.move(sx, sy)
        await page.mouse.down()
        await page.mouse.move(tx, ty, steps=10)
        t_up = time.perf_counter()
        await page.mouse.up()
        gap = await page.evaluate(PRESS_GAP_MS)
        rec = {"attempt": attempt + 1, "from_m": [round(sx0, 2), round(sy0, 2)], "_t_up": t_up,
               "press_to_move_ms": None if gap is None else round(gap, 1),
               "pressed_px": [round(sx, 1), round(sy, 1)], "hit": hit}
        log.append(rec)
        while time.perf_counter() - t_up < wait_s:
            if shows(await table_text(page), target):
                rec["registered_s"] = time.perf_counter() - t_up
                break
            await asyncio.sleep(0.05)
        bx, by = await page.evaluate(SOURCE_XY, ["Farm layout", 4])
        rec["browser_at_m"] = [round(bx, 2), round(by, 2)]
        rec["from_px_now"] = [round(v, 1) for v in await page.evaluate(TO_PX, ["Farm layout", sx0, sy0])]
        rec["browser_moved"] = abs(bx - target[0]) < tol and abs(by - target[1]) < tol
        rec["ws_events"] = [",".join(":".join(filter(None, m.groups())) for m in EVENT_RE.finditer(f))
                            for t, f in ws_sent if t >= t_down and EVENT_RE.search(f)]
        rec["ws_data_msgs"] = sum(bool(DATA_EVENT_RE.search(e)) for e in rec["ws_events"])
        if "registered_s" in rec:
            break
        step(f"drag {attempt + 1} not in table after {wait_s:.0f} s (browser moved: {rec['browser_moved']}, "
             f"data messages sent: {rec['ws_data_msgs']}), retrying")
    else:
        await asyncio.sleep(wait_s)  # last chance for a late registration of the final attempt
        if shows(await table_text(page), target):
            log[-1]["late_s"] = time.perf_counter() - log[-1]["_t_up"]
    for rec in log:
        del rec["_t_up"]
        rec["outcome"] = ("registered" if "registered_s" in rec else "registered late" if "late_s" in rec
                          else "not registered by server" if rec["browser_moved"] else "lost in browser")
    return log, any(r["outcome"].startswith("registered") for r in log)


async def one_session(browser, url: str, index: int, gens: int, report: dict) -> None:
    ctx = await browser.new_context(viewport={"width": 1366, "height": 768})
    page = await ctx.new_page()
    limits = timeouts(report["sessions"], gens, GA_SLOTS_TOTAL)
    page.set_default_timeout(limits["load_s"] * 1e3)
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
    ws_sent: list[tuple[float, str]] = []
    page.on("websocket", lambda ws: ws.on(
        "framesent", lambda f: ws_sent.append((time.perf_counter(), f if isinstance(f, str) else ""))))
    rec: dict = {"session": index, "errors": errors}
    t0 = time.perf_counter()

    def step(what: str) -> None:
        print(f"[{time.perf_counter() - t0:7.1f} s] session {index}: {what}", file=sys.stderr, flush=True)

    try:
        await page.goto(url)
        await page.locator('.wv-card[data-key="p_v"] .wv-fast').first.wait_for()
        await page.wait_for_function(HAS_MAP)
        await page.wait_for_function(IDLE)
        await page.wait_for_timeout(1000)
        rec["load_s"] = time.perf_counter() - t0
        step("loaded")
        target = spot(index)
        attempts, registered = await drag_wec4(page, target, limits["drag_s"], ws_sent, step)
        rec["drag_attempts"] = len(attempts)
        rec["drag_attempt_log"] = attempts
        rec["drag_registered"] = registered
        if "registered_s" in attempts[-1]:
            rec["drag_round_trip_s"] = attempts[-1]["registered_s"]
            step(f"drag round trip {rec['drag_round_trip_s']:.3f} s")
        text = await table_text(page)
        rec["own_layout_shown"] = registered and shows(text, target)
        # short GA
        await page.locator(".bk-tab", has_text="Optimise").first.click()
        inputs = page.locator(".wv-ga-settings input")
        await inputs.nth(0).fill("8")
        await inputs.nth(0).press("Enter")
        await inputs.nth(1).fill(str(gens))
        await inputs.nth(1).press("Enter")
        await page.wait_for_timeout(300)
        t_ga = time.perf_counter()
        await page.locator(".wv-start button").click()
        step("GA started")
        seen: list[str] = []
        while not (status := await ga_status(page)).startswith("Finished after"):
            if status and (not seen or status.split(":")[0] != seen[-1]):
                seen.append(status.split(":")[0])
            if time.perf_counter() - t_ga > limits["ga_s"]:
                raise TimeoutError(f"GA not finished after {limits['ga_s']:.0f} s (status: {status!r})")
            await asyncio.sleep(0.25)
        rec["ga_s"] = time.perf_counter() - t_ga
        rec["ga_queued_seen"] = any(x.startswith("Queued") for x in seen)
        step(f"GA finished in {rec['ga_s']:.1f} s")
        await page.locator(".bk-tab", has_text="Layout").first.click()
        await page.locator('.wv-card[data-key="p_v"] .wv-fast').first.wait_for()
        text = await table_text(page)
        rec["own_layout_still_shown"] = shows(text, target)
        rec["cross_talk"] = any(shows(text, spot(j)) for j in range(report["sessions"]) if j != index)
        rec["ok"] = (rec["own_layout_shown"] and rec["own_layout_still_shown"] and not rec["cross_talk"]
                     and not errors)
    except Exception as exc:  # reported, not raised: the other sessions go on
        rec["ok"] = False
        rec["exception"] = f"{type(exc).__name__}: {exc}"
        rec["ga_status"] = await ga_status(page)
        step(rec["exception"][:300])
    finally:
        await ctx.close()
    report["results"].append(rec)


async def run_round(url: str, sessions: int, gens: int, chromium: str) -> dict:
    from playwright.async_api import async_playwright

    report = {"sessions": sessions, "results": []}
    async with async_playwright() as p:
        browser = await p.chromium.launch(executable_path=chromium, args=[
            "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--disable-background-networking",
            "--disable-component-update", "--host-resolver-rules=MAP localhost 127.0.0.1"])
        tasks = []
        for i in range(sessions):
            tasks.append(asyncio.create_task(one_session(browser, url, i, gens, report)))
            await asyncio.sleep(0.5)  # staggered arrivals
        await asyncio.gather(*tasks)
        await browser.close()
    return report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sessions", type=int, default=10)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--gens", type=int, default=5, help="GA generations per session (population 8)")
    ap.add_argument("--app", default=str(REPO / "app.py"))
    ap.add_argument("--unused-session-lifetime-ms", type=int, default=2000,
                    help="panel serve --unused-session-lifetime (ms); sessions are destroyed this long after closing")
    ap.add_argument("--chromium", default=os.environ.get("CHROMIUM_PATH", "/usr/bin/chromium"))
    args = ap.parse_args(argv)
    server = PanelServer(Path(args.app).resolve().parent, Path(args.app).name, extra=(
        "--unused-session-lifetime", str(args.unused_session_lifetime_ms), "--check-unused-sessions", "1000"))
    try:
        server.start()
    except RuntimeError as exc:
        print(exc, file=sys.stderr)
        return 1
    with server:
        url = server.url
        out = {"url": url, "rss_mib_start": rss_mib(server.pid), "timeouts_s": timeouts(args.sessions, args.gens,
                                                                                      GA_SLOTS_TOTAL),
               "load_average_start": os.getloadavg(), "rounds": []}
        for r in range(args.rounds):
            samples: list[float] = []

            async def sample(stop: asyncio.Event) -> None:
                while not stop.is_set():
                    samples.append(rss_mib(server.pid))
                    await asyncio.sleep(1.0)

            async def go() -> dict:
                stop = asyncio.Event()
                sampler = asyncio.create_task(sample(stop))
                rep = await run_round(url, args.sessions, args.gens, args.chromium)
                stop.set()
                await sampler
                return rep

            t0 = time.perf_counter()
            rep = asyncio.run(go())
            wall = time.perf_counter() - t0
            time.sleep(6.0)  # sessions are destroyed ~2-3 s after their websockets close
            res = rep["results"]
            rt = sorted(x["drag_round_trip_s"] for x in res if "drag_round_trip_s" in x)
            out["rounds"].append({
                "round": r + 1, "wall_s": wall, "sessions_ok": sum(bool(x.get("ok")) for x in res),
                "sessions": len(res), "drags_registered": sum(bool(x.get("drag_registered")) for x in res),
                "drag_attempts": sum(x.get("drag_attempts", 0) for x in res),
                "drag_outcomes": {o: sum(a["outcome"] == o for x in res for a in x.get("drag_attempt_log", []))
                                  for o in ("registered", "registered late", "not registered by server",
                                            "lost in browser")},
                "drag_ws_data_msgs": [a["ws_data_msgs"] for x in res for a in x.get("drag_attempt_log", [])],
                "ga_finished": sum("ga_s" in x for x in res), "console_errors": sum(len(x["errors"]) for x in res),
                "cross_talk": sum(bool(x.get("cross_talk")) for x in res),
                "exceptions": [x["exception"] for x in res if "exception" in x],
                "console_error_samples": sorted({e[:160] for x in res for e in x["errors"]})[:5],
                "per_session": [{k: x.get(k) for k in ("session", "ok", "load_s", "drag_round_trip_s", "ga_s",
                                                       "ga_status", "ga_queued_seen", "drag_attempts", "drag_registered", "drag_attempt_log",
                                                       "own_layout_shown", "own_layout_still_shown")}
                                | {"errors": len(x["errors"])} for x in res],
                "load_s_median": loads[len(loads) // 2] if (loads := sorted(x["load_s"] for x in res if "load_s" in x))
                else None,
                "drag_round_trip_s": {"median": rt[len(rt) // 2] if rt else None, "max": rt[-1] if rt else None},
                "ga_s_max": max((x["ga_s"] for x in res if "ga_s" in x), default=None),
                "rss_mib_peak": max(samples) if samples else None, "rss_mib_after": rss_mib(server.pid),
                "rss_mib_after_with_children": rss_mib(server.pid, children=True),
                "load_average_after": os.getloadavg(),
            })
        errors_in_log = [ln for ln in server.log_text().splitlines() if "Traceback" in ln or " ERROR" in ln]
        out["server_log_errors"] = len(errors_in_log)
        out["rss_mib_after_rounds"] = [r["rss_mib_after"] for r in out["rounds"]]
        out |= plateau(out["rss_mib_after_rounds"])
        print(json.dumps(out, indent=1))
        print(memory_table(out), file=sys.stderr)
        ok = (all(r["sessions_ok"] == r["sessions"] for r in out["rounds"]) and not errors_in_log
              and out["plateau"] is not False)
        return 0 if ok else 1

if __name__ == "__main__":
    sys.exit(main())
