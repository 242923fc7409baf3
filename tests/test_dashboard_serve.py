"""How a served session is built (issue 13, warm page load): at once for a page request, in steps on the
event loop for a session whose page came from another session's HTML (``--reuse-sessions``)."""

from __future__ import annotations

import asyncio
import html
from collections import Counter
from types import SimpleNamespace

import holoviews as hv
import panel as pn
import pytest
from bokeh.document import Document
from fakes import evaluator_factory
from panel.io.state import set_curdoc

from wecviz.dashboard import session as dashboard_session
from wecviz.dashboard.session import DashboardSession, build_in_steps, create_app, page_came_from_another_session

PARAMS = {"method": "sm-mbe", "auto_exact": False, "evaluation": "sync"}


@pytest.fixture(autouse=True, scope="module")
def bokeh_plotting() -> None:
    """The HoloViews figures need the Bokeh backend, loaded by a session or here (a test run alone)."""
    if "bokeh" not in hv.Store.renderers:
        hv.extension("bokeh", logo=False)


def model_census(doc: Document) -> Counter:
    """How many Bokeh models of each type ``doc`` holds."""
    return Counter(type(m).__name__ for m in doc.models)


def texts(doc: Document) -> list[str]:
    """The text of every HTML model in ``doc``."""
    return [html.unescape(m.text) for m in doc.models if isinstance(getattr(m, "text", None), str)]


def test_a_session_built_in_steps_has_every_part_and_yields_between_them():
    session, steps = DashboardSession.in_steps(evaluator_factory=evaluator_factory(), **PARAMS)
    parts = ("model", "controls", "layout")
    seen = [tuple(p for p in parts if p in vars(session)) for _ in steps]
    assert seen == [("model",), ("model", "controls")]  # then the Layout tab, the last part
    assert all(p in vars(session) for p in parts)
    lazy = [attribute for _, attribute in dashboard_session.LAZY_TABS]
    assert not any(a in vars(session) for a in lazy)  # the other tabs wait until they are shown
    session.close()


def test_a_tab_is_built_when_first_shown_and_kept():
    page = create_app(evaluator_factory=evaluator_factory(), **PARAMS)
    session = page._wecviz_session
    assert [len(slot.objects) for slot in session.tabs.objects[1:]] == [0, 0, 0, 0]
    session.tabs.active = 3
    assert "compare" in vars(session) and len(session.tabs.objects[3].objects) == 1  # the tab's view
    assert "site" not in vars(session) and "optimise" not in vars(session)
    view = session.tabs.objects[3].objects[0]
    session.tabs.active = 0
    session.tabs.active = 3
    assert session.tabs.objects[3].objects == [view]  # not rebuilt
    session.close()


def test_the_page_built_in_steps_is_the_page_built_at_once():
    at_once = Document()
    with set_curdoc(at_once):  # as Panel runs app.py for a page request
        page = create_app(evaluator_factory=evaluator_factory(), **PARAMS)
        page.server_doc(at_once, title=dashboard_session.TITLE, location=True)
    page._wecviz_session.close()

    stepwise = Document()
    built = asyncio.run(build_in_steps(stepwise, {"evaluator_factory": evaluator_factory(), **PARAMS}))
    built._wecviz_session.close()
    assert model_census(stepwise) == model_census(at_once)
    assert stepwise.title == dashboard_session.TITLE
    cards = [t for t in texts(stepwise) if "wv-cards" in t]
    assert cards and 'data-key="p_v"' in cards[0]


def test_the_event_loop_runs_other_work_between_the_steps(monkeypatch):
    """What the steps are for: a request that arrives while a session is built (the page's scripts) is
    served before the build ends. A ticker task stands in for it and counts the turns it got."""
    monkeypatch.setattr(dashboard_session, "STEP_PAUSE_S", 0.0)
    turns_during_build: list[int] = []

    async def main() -> None:
        turns = 0
        done = False

        async def ticker() -> None:
            nonlocal turns
            while not done:
                turns += 1
                await asyncio.sleep(0)

        task = asyncio.create_task(ticker())
        await asyncio.sleep(0)
        start = turns
        page = await build_in_steps(Document(), {"evaluator_factory": evaluator_factory(), **PARAMS})
        turns_during_build.append(turns - start)
        done = True
        await task
        page._wecviz_session.close()

    asyncio.run(main())
    assert turns_during_build[0] >= 3  # a turn at least after each part and before the page's models


def test_a_failed_build_says_so_in_the_page(monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("layout <unreadable>")

    monkeypatch.setattr(dashboard_session, "LayoutTab", broken)
    doc = Document()
    with pytest.raises(RuntimeError, match="unreadable"):
        asyncio.run(build_in_steps(doc, {"evaluator_factory": evaluator_factory(), **PARAMS}))
    assert any("could not be built" in t and "&lt;unreadable&gt;" in t for t in texts(doc))  # escaped once more


def fake_request(path: str = "/app") -> SimpleNamespace:
    return SimpleNamespace(path=path, arguments={})


def doc_with_request(request) -> Document:
    doc = Document()
    doc._session_context = lambda: SimpleNamespace(request=request)  # what Bokeh keeps: a weak reference
    return doc


@pytest.fixture
def reuse(monkeypatch):
    """Panel's records of ``--reuse-sessions``: one session kept for the path /app."""
    kept = SimpleNamespace(document=Document())
    monkeypatch.setattr(pn.config, "reuse_sessions", "warm")
    monkeypatch.setattr(pn.state, "_session_key_funcs", {"/app": lambda r: (r.path, "default")})
    monkeypatch.setattr(pn.state, "_sessions", {("/app", "default"): kept})
    return kept


def test_a_visitor_of_a_reused_page_is_recognised(reuse):
    assert page_came_from_another_session(doc_with_request(fake_request()))


def test_the_session_whose_page_is_rendered_is_built_at_once(reuse, monkeypatch):
    doc = doc_with_request(fake_request())
    monkeypatch.setattr(reuse, "document", doc)  # this session is the kept one: its HTML is the page
    assert not page_came_from_another_session(doc)
    assert not page_came_from_another_session(doc_with_request(fake_request("/other")))  # no page kept there
    assert not page_came_from_another_session(doc_with_request(SimpleNamespace(arguments={})))  # no path
    assert not page_came_from_another_session(Document())  # not served


def test_without_reuse_every_session_is_built_at_once(reuse, monkeypatch):
    monkeypatch.setattr(pn.config, "reuse_sessions", False)
    assert not page_came_from_another_session(doc_with_request(fake_request()))
    monkeypatch.setattr(pn.config, "reuse_sessions", "warm")
    monkeypatch.delattr(pn.state, "_sessions")  # a Panel that keeps no such record
    assert not page_came_from_another_session(doc_with_request(fake_request()))
