"""One browser session: its models, tabs, the periodic pump and the template.

``create_app()`` is called by ``app.py`` for every session; nothing mutable is
shared between sessions (site data and evaluators are read-only process caches).
"""

from __future__ import annotations

import contextlib
import functools
import logging
from pathlib import Path
from typing import Any

import holoviews as hv
import panel as pn
from bokeh.document import Document
from bokeh.settings import settings as bokeh_settings
from panel.io.callbacks import PeriodicCallback
from panel.io.resources import CDN_DIST, LOCAL_DIST

from wecviz.dashboard import backend, compare_tab, export, page_resources, site_tab
from wecviz.dashboard.compare_tab import CompareTab
from wecviz.dashboard.controls import Controls
from wecviz.dashboard.ga import GASession
from wecviz.dashboard.jobs import SessionJobs
from wecviz.dashboard.layout_tab import LayoutTab
from wecviz.dashboard.model import FarmModel
from wecviz.dashboard.optimise_tab import OptimiseTab
from wecviz.dashboard.site_tab import SiteTab
from wecviz.dashboard.tabs import TabDeferrer
from wecviz.dashboard.validation_tab import validation_view

ASSETS = backend.REPO_ROOT / "assets"
TITLE = "wecviz · WEC farm designer"
PUMP_PERIOD_MS = 200
WARM_EXACT_TIMEOUT_S = 180.0
"""How long the server's warm-up page waits for the opening farm's exact check (s): the worker's start and
one MS evaluation of the default 5-WEC farm (about 4 s on this 2-core machine)."""

if logging.getLogger("wecviz.dashboard").level == logging.NOTSET:  # GA queue/slot timings in the server log
    logging.getLogger("wecviz.dashboard").setLevel(logging.INFO)


class Page(pn.template.VanillaTemplate):
    """Panel's Vanilla template without its Google-hosted web font (the page works offline).

    Vanilla rather than Fast: the same header, sidebar and main area without Fast's web components
    (0.89 MB of JavaScript that each new browser parses, about 0.15 s of a warm page load).
    """

    _resources = {"css": {}}


LAZY_TABS = (("Sites", "site"), ("Optimise", "optimise"), ("Site comparison", "compare"), ("Validation", "validation"))
"""The tabs after Layout (name, session attribute): each is built when first shown or used, so a page
that is opened and closed builds the Layout tab only."""


class DashboardSession:
    """Everything one browser session owns."""

    def __init__(self, evaluator_factory=None, **model_params: Any) -> None:
        if "bokeh" not in hv.Store.renderers:
            hv.extension("bokeh", logo=False)
        self._pcb = None
        self.jobs = SessionJobs()
        self.model = FarmModel(jobs=self.jobs, evaluator_factory=evaluator_factory, **model_params)
        factory = evaluator_factory or backend.evaluator
        self.ga = GASession(evaluator_factory=factory, baseline_factory=lambda: self.model.design,
                            site=self.model.site if self.model.site in backend.SITES else backend.SITES[0],
                            method=self.model.method)
        self.defer = TabDeferrer()
        self.controls = Controls(self.model)
        self.layout = LayoutTab(self.model, self.defer)

    @functools.cached_property
    def site(self) -> SiteTab:
        """The Sites tab, built when first shown or used (like the other tabs after Layout)."""
        return SiteTab(self.model, on_upload=self.controls.refresh_sites, defer=self.defer)

    @functools.cached_property
    def optimise(self) -> OptimiseTab:
        """The Optimise tab."""
        return OptimiseTab(self.ga, self.model, self.defer)

    @functools.cached_property
    def compare(self) -> CompareTab:
        """The Site comparison tab."""
        return CompareTab(self.model, self.ga, self.defer)

    @functools.cached_property
    def validation(self) -> pn.viewable.Viewable:
        """The Validation tab (its figures are shared by every session)."""
        return validation_view()

    def _show_tab(self, event: Any) -> None:
        """Build a tab the first time it is shown (its slot in the tabs is empty until then)."""
        if event.new < 1 or event.new > len(LAZY_TABS):
            return
        slot = self.tabs.objects[event.new]
        if not slot.objects:
            slot.objects = [getattr(self, LAZY_TABS[event.new - 1][1])]

    def pump(self) -> None:
        """Drain background results into the views (event loop only)."""
        with pn.io.hold():
            for res in self.model.pump():
                if res.error:
                    if res.key == "compare":
                        self.defer.set(self.compare.msg, f'<div class="wv-alert">Site comparison failed: {res.error}</div>',
                                       compare_tab.TAB)
                    elif res.key == "site":
                        self.defer.set(self.site.cards, f'<div class="wv-alert">Site statistics failed: {res.error}</div>',
                                       site_tab.TAB)
                    continue
                if res.key == "site":
                    self.site.apply(res.value)
                elif res.key == "compare":
                    self.compare.apply(res.value, res.elapsed_s)
            self.ga.drain()

    def start(self) -> None:
        """Start the periodic pump, follow the URL and register clean-up (inside a server session): once
        the session is destroyed and collected, the server returns the freed heap to the OS
        (:func:`backend.release_freed_memory_soon`).

        The pump is a *background* periodic callback: it does not count as busy, so the header's
        busy indicator spins only while a user action is processed, not five times a second.

        The page ``panel serve --warm`` builds while the server starts (a session without a server
        context) waits for the opening farm's exact check, which the server then keeps
        (:func:`backend.known_exact`): the first visitors' pages open with it, and the worker is not
        computing it beside their page loads.
        """
        if pn.state.curdoc is not None and pn.state.curdoc.session_context is not None:
            self._pcb = PeriodicCallback(callback=self.pump, period=PUMP_PERIOD_MS, background=True)
            self._pcb.start()
            pn.state.on_session_destroyed(lambda ctx: self.close())
            pn.state.on_session_destroyed(lambda ctx: backend.release_freed_memory_soon())
            with contextlib.suppress(RuntimeError):  # no running loop: not served
                backend.quiet_closed_page_writes()
            self.open_query(pn.state.session_args)
            self.model.param.watch(self._to_url, ["design", "site", "scenario", "method"])
            self._to_url()  # a link copied before any change opens this farm too
            if pn.state.curdoc.session_context.server_context is None:  # `panel serve --warm`'s page
                self.model.wait_for_exact(WARM_EXACT_TIMEOUT_S)

    def open_query(self, args: dict[str, Any]) -> None:
        """Apply a shared link's site, scenario, method and design (:mod:`wecviz.dashboard.export`)."""
        context, design, problem = export.design_from_query(args)
        m = self.model
        context = {k: v for k, v in context.items() if v in m.param[k].objects}
        method = context.pop("method", None)
        if method is not None and method in backend.available_methods():
            m.method = method
        if design is not None:
            m.apply_design(design, **context)
        elif context:
            m.param.update(**context)
        if problem:
            m.refuse(f"the link's design was not opened ({problem})")

    def query(self) -> dict[str, str]:
        """The URL query parameters of the shown farm."""
        m = self.model
        return export.query_state(m.site, m.scenario, m.method, m.design)

    def _to_url(self, *_: Any) -> None:
        """Put the shown farm into the page's address, after the cards have gone out (next tick)."""
        if pn.state.location is not None and not self.model.site.startswith("csv:"):
            pn.state.execute(lambda: pn.state.location.update_query(**self.query()), schedule=True)

    def close(self) -> None:
        """Stop the GA and drop pending jobs."""
        self.ga.shutdown()
        self.jobs.shutdown()
        if self._pcb is not None:
            self._pcb.stop()

    def template(self) -> Page:
        """The page."""
        tabs = pn.Tabs(
            ("Layout", self.layout),
            *((name, pn.Column(sizing_mode="stretch_width", margin=0)) for name, _ in LAZY_TABS),
            dynamic=True, sizing_mode="stretch_width", css_classes=["wv-tabs"])
        self.tabs = tabs
        tabs.param.watch(self._show_tab, "active")  # before the deferrer's: a tab is built, then updated
        self.defer.attach(tabs)
        css = (ASSETS / "wecviz.css").read_text() if (ASSETS / "wecviz.css").exists() else ""
        logo = ASSETS / "logo.svg"
        return Page(
            title=TITLE, logo=str(logo) if logo.exists() else "", favicon=str(logo) if logo.exists() else None,
            sidebar=[self.controls], main=[tabs], header_background="#0b3c5d", sidebar_width=300, raw_css=[css])


def ensure_dist_url(doc: Document) -> None:
    """Give ``doc`` the URL of this server's Panel static files if its HTML page was never rendered.

    Panel records ``dist_url`` in a document's template variables when it renders the
    session's page, and styles models built or updated later (tab switches, hidden-tab
    updates) with it, falling back to cdn.holoviz.org (broken offline) when it is missing.
    It is missing when the server creates the session as the websocket connects: the
    session of the page request was discarded as unused (``--unused-session-lifetime``)
    before a slow browser connected. Same rule as ``panel.io.server.server_html_page_for_session``.
    """
    if bokeh_settings.resources(default="server") == "server":
        dist_url = f"{pn.state.rel_path}/{LOCAL_DIST}" if pn.state.rel_path else LOCAL_DIST
    else:
        dist_url = CDN_DIST
    doc.template_variables.setdefault("dist_url", dist_url)


def create_app(**kwargs: Any) -> Page:
    """Build the dashboard for the current session (call once per session, e.g. from app.py)."""
    page_resources.load_mathjax_only_for_tex()  # no 1.8 MB MathJax bundle: nothing on the page is TeX
    page_resources.leave_out_the_esm_shim()  # nor the ES-module shim: nothing on it is an ESM component
    if pn.state.curdoc is not None:
        ensure_dist_url(pn.state.curdoc)
    session = DashboardSession(**kwargs)
    session.start()
    page = session.template()
    page._wecviz_session = session  # for tests and the load test
    return page


def serve_app(**kwargs: Any) -> None:
    """Build the dashboard (:func:`create_app`, same ``kwargs``) into the current server session's document
    (``app.py``), with one recomputation of Bokeh's model graph for the whole page instead of one per root;
    later sessions' builds wait for their pages' static files (:class:`page_resources.StaticFilesFirst`)."""
    page = create_app(**kwargs)
    doc = pn.state.curdoc
    page_resources.serve_static_files_first(doc)
    with doc.models.freeze() if doc is not None else contextlib.nullcontext():
        page.servable()


def asset_path(name: str) -> Path:
    """Path of a file under assets/."""
    return ASSETS / name
