"""How a session's page is built (issue 13, warm page load): the tabs after Layout are built when first shown."""

from __future__ import annotations

import holoviews as hv
import pytest
from fakes import evaluator_factory

from wecviz.dashboard import session as dashboard_session
from wecviz.dashboard.session import DashboardSession, create_app

PARAMS = {"method": "sm-mbe", "auto_exact": False, "evaluation": "sync"}


@pytest.fixture(autouse=True, scope="module")
def bokeh_plotting() -> None:
    """The HoloViews figures need the Bokeh backend, loaded by a session or here (a test run alone)."""
    if "bokeh" not in hv.Store.renderers:
        hv.extension("bokeh", logo=False)


def test_a_new_session_builds_the_layout_tab_only():
    session = DashboardSession(evaluator_factory=evaluator_factory(), **PARAMS)
    assert all(part in vars(session) for part in ("model", "controls", "layout"))
    assert not any(attribute in vars(session) for _, attribute in dashboard_session.LAZY_TABS)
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


def test_a_tab_used_before_it_is_shown_is_built_once(monkeypatch):
    built = []

    class CountedCompareTab(dashboard_session.CompareTab):
        def __init__(self, *args, **kwargs):
            built.append(1)
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(dashboard_session, "CompareTab", CountedCompareTab)
    page = create_app(evaluator_factory=evaluator_factory(), **PARAMS)
    session = page._wecviz_session
    compare = session.compare  # used by the session (e.g. a comparison result) while the tab is hidden
    session.tabs.active = 3
    assert built == [1] and session.compare is compare and len(session.tabs.objects[3].objects) == 1
    session.close()
