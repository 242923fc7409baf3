"""What the dashboard's page loads (issue 13, warm page load): no MathJax bundle, as nothing on it is TeX, no
ES-module shim, as nothing on it is an ESM component, and its static files before a reused page's session build."""

from __future__ import annotations

import asyncio
import time
from concurrent.futures import ThreadPoolExecutor
from types import SimpleNamespace

import holoviews as hv
import panel as pn
import panel.io.resources as panel_resources
import pytest
from bokeh.document import Document
from bokeh.resources import Resources
from fakes import evaluator_factory
from panel.models.esm import ReactiveESM
from panel.models.markup import HTML

from wecviz.dashboard import page_resources
from wecviz.dashboard.session import create_app


def page_scripts(models) -> list[str]:
    """The script URLs of Panel's page bundle for ``models`` (as roots: Panel and Bokeh look at the roots only)."""
    return [str(url) for url in panel_resources.bundle_resources(list(models), Resources(mode="server")).js_files]


def loads_mathjax(models) -> bool:
    """Whether Panel's page bundle for ``models`` has MathJax."""
    return any("bokeh-mathjax" in url for url in page_scripts(models))


@pytest.fixture(autouse=True, scope="module")
def bokeh_plotting() -> None:
    """The HoloViews figures need the Bokeh backend, loaded by a session or here (a test run alone)."""
    if "bokeh" not in hv.Store.renderers:
        hv.extension("bokeh", logo=False)


@pytest.fixture(scope="module")
def page():
    page = create_app(evaluator_factory=evaluator_factory(), method="sm-mbe", auto_exact=False, evaluation="sync")
    yield page
    page._wecviz_session.close()


def test_the_page_leaves_out_mathjax_and_no_tab_needs_it(page):
    doc = Document()
    page.server_doc(doc)
    # Panel's own rule adds MathJax for any Panel HTML root; the template's js_area and busy indicator are such roots
    assert any(isinstance(root, HTML) for root in doc.roots)
    assert panel_resources._panel_use_mathjax is page_resources.needs_mathjax
    assert not loads_mathjax(doc.roots)
    tabs = page._wecviz_session.tabs  # dynamic tabs: built as each is opened, so each is checked in full here
    assert tabs._names == ["Layout", "Sites", "Optimise", "Site comparison", "Validation"]
    for index, name in enumerate(tabs._names):
        tabs.active = index  # a tab after Layout is built when first shown
        view = tabs.objects[index]
        models = view.get_root(Document()).references()
        assert sum(isinstance(m, HTML) for m in models) >= 1, name
        assert not loads_mathjax(models), name  # neither a pane (ours) nor a Bokeh model (Bokeh's rule) has TeX
        assert not any(isinstance(m, ReactiveESM) for m in models), name  # the page has no ES-module shim for it


def test_the_page_leaves_out_the_es_module_shim(page):
    doc = Document()
    page.server_doc(doc)
    scripts = page_scripts(doc.roots)
    assert any("panel.min.js" in url for url in scripts) and any("tabulator" in url for url in scripts)
    assert not any("es-module-shims" in url for url in scripts)
    resources = page.resolve_resources(cdn=False)
    css = [str(url) for url in resources["css"].values()]
    assert any("vanilla.css" in url for url in css)  # the template's own styles, from this server
    assert not [url for kind in ("css", "js", "js_modules") for url in map(str, resources[kind].values())
                if "//" in url]  # no web font or script from another host: the page works offline


def session_context(path: str | None):
    """A stand-in for Bokeh's session context of a session created from a request to ``path`` (None: no request)."""
    return SimpleNamespace(request=None if path is None else SimpleNamespace(path=path))


@pytest.mark.parametrize("reuse, path, held", [
    ("warm", "/app", True),  # Panel answered the page and builds the visitor's session: static files first
    ("warm", "/app/ws", False),  # made when the websocket connects: needed at once
    ("warm", None, False),
    (False, "/app", False),  # the page request itself waits for this build
])
def test_a_reused_pages_session_build_waits_for_its_static_files(monkeypatch, reuse, path, held):
    monkeypatch.setattr(pn.config, "reuse_sessions", reuse)
    monkeypatch.setattr(page_resources, "STATIC_HEADSTART_S", 0.2)
    t0 = time.perf_counter()
    with ThreadPoolExecutor(1) as pool:  # a loop of its own: another test may have left one running here
        pool.submit(asyncio.run, page_resources.StaticFilesFirst().on_session_created(session_context(path))).result()
    assert (time.perf_counter() - t0 >= 0.2) is held


def test_the_application_gets_the_static_files_first_handler_once():
    from bokeh.application import Application

    application = Application()
    server_context = SimpleNamespace(application_context=SimpleNamespace(application=application))
    doc = SimpleNamespace(session_context=SimpleNamespace(server_context=server_context))
    assert page_resources.serve_static_files_first(doc) and page_resources.serve_static_files_first(doc)
    assert sum(isinstance(h, page_resources.StaticFilesFirst) for h in application.handlers) == 1
    assert application.static_path is None  # the handler serves no files of its own
    warm_page = SimpleNamespace(session_context=SimpleNamespace(server_context=None))  # `panel serve --warm`
    assert not page_resources.serve_static_files_first(warm_page) and not page_resources.serve_static_files_first(None)


@pytest.mark.parametrize("pane, text, disable_math, needed", [
    (pn.pane.Markdown, "$$P = \\frac{1}{2} \\rho g H^2$$", False, True),
    (pn.pane.HTML, "inline <b>\\(a < b\\)</b> in a sentence", False, True),  # Markdown would unescape the \(
    (pn.pane.HTML, "$$x^2$$", True, False),  # the HTML pane's default; Markdown's disable_math stays in Python
    (pn.pane.Markdown, "p_v 1.55 kW/m³, costs in $ and $", False, False),
])
def test_a_pane_with_tex_still_brings_mathjax(page, pane, text, disable_math, needed):
    nested = pn.Column(pn.Row(pane(text, disable_math=disable_math))).get_root(Document())
    assert page_resources.needs_mathjax([nested]) is needed
    assert loads_mathjax(nested.references()) is needed


def test_a_panel_without_the_predicate_is_left_as_it_is(monkeypatch):
    monkeypatch.delattr(panel_resources, page_resources.PANEL_PREDICATE)
    assert page_resources.load_mathjax_only_for_tex() is False
    assert not hasattr(panel_resources, page_resources.PANEL_PREDICATE)


def test_sessions_share_the_comparison_thumbnails_and_a_new_design_gets_its_own():
    from wecviz.dashboard.compare_tab import CompareTab
    from wecviz.dashboard.ga import GASession
    from wecviz.dashboard.jobs import SessionJobs
    from wecviz.dashboard.model import FarmModel

    def tab() -> CompareTab:
        factory = evaluator_factory()
        model = FarmModel(jobs=SessionJobs(), evaluator_factory=factory, method="ms-mbe", auto_exact=False,
                          evaluation="sync")
        return CompareTab(model, GASession(evaluator_factory=factory, method="ms-mbe"))

    first, second = tab(), tab()
    shown = {s: pane.object for s, pane in first._thumbs.items()}
    assert len({id(o) for o in shown.values()}) == 1  # one opening design at the four sites: built once
    assert all(second._thumbs[s].object is o for s, o in shown.items())  # and once for every session
    m = second.model
    m.set_positions([*m.x[:-1], m.x[-1] + 10.0], list(m.y))
    moved = second._thumb("NAWC24")
    assert moved is not shown["NAWC24"]
    assert list(moved.get(len(moved) - 1).data["x"]) == list(m.design.x)  # the points are the moved design's
    assert first._thumbs["NAWC24"].object is shown["NAWC24"]


def test_sessions_share_the_validation_figures_until_the_study_files_change(tmp_path):
    import json
    import os
    import shutil

    from wecviz.dashboard import backend
    from wecviz.dashboard.validation_tab import validation_view

    for name in ("summary.json", "designs.csv"):
        shutil.copy(backend.VALIDATION_DIR / name, tmp_path / name)
    first, second = validation_view(tmp_path), validation_view(tmp_path)
    assert first is not second and first[1] is not second[1]  # panes are per session
    assert [p.object for p in first[1]] and all(a.object is b.object for a, b in zip(first[1], second[1]))
    summary = json.loads((tmp_path / "summary.json").read_text())
    summary["site"] = "PI14"  # a new study written in place (`wecviz validate`), then a page reload
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    stat = (tmp_path / "summary.json").stat()
    os.utime(tmp_path / "summary.json", ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))
    third = validation_view(tmp_path)
    assert "site PI14" in third[0].object and "site PI14" not in first[0].object
