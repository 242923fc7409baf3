"""The dashboard at large n (issue 14 Deliver 5), the fast-path trust verdict (Deliver 3) and the
motion cards and limits (issue 15 Deliver 3), against the dashboard's test doubles (fast)."""

from __future__ import annotations

import multiprocessing
import threading
import time

import holoviews as hv
import pytest
from fakes import evaluator_factory

from wecviz.dashboard import backend, ga
from wecviz.dashboard.ga import GASession
from wecviz.dashboard.jobs import Cancelled, SessionJobs
from wecviz.dashboard.layout_tab import status_html, trust_html
from wecviz.dashboard.model import FarmModel
from wecviz.dashboard.optimise_tab import OptimiseTab
from wecviz.design import FarmDesign
from wecviz.hydro.trust import fast_path_verdict


@pytest.fixture
def model() -> FarmModel:
    if "bokeh" not in hv.Store.renderers:
        hv.extension("bokeh", logo=False)
    m = FarmModel(jobs=SessionJobs(), evaluator_factory=evaluator_factory(), method="sm-mbe", auto_exact=False,
                  evaluation="sync")
    yield m
    m.jobs.shutdown()


def test_n_goes_to_50_and_the_grid_layouts_fill_a_box_that_grows_with_n(model):
    assert backend.MAX_WECS == 50 and model.param.n_wecs.bounds == (1, 50)
    model.n_wecs = 50
    assert len(model.x) == 50 and model.design is not None and len(model.design.x) == 50 and not model.message
    for name in ("grid", "staggered"):
        model.apply_layout(name)
        assert model.design.x == FarmDesign.from_layout(name, n=50).x and model.violations == []
        assert max(model.x) <= backend.box_half_width(50) and backend.box_half_width(50) == pytest.approx(500.0)
    model.apply_layout("row")  # a 5-WEC layout at 50 WECs: refused with the reason, the grid kept
    assert "defined for 5 WECs" in model.message and len(model.design.x) == 50
    labels = backend.prescribed_layouts()
    assert labels["grid (any n)"] == "grid" and labels["staggered rows (any n)"] == "staggered"
    assert labels["row (5 WECs)"] == "row"


def test_large_farms_are_evaluated_without_the_committee_spread():
    assert backend.with_spread(backend.SPREAD_MAX_WECS) and not backend.with_spread(backend.SPREAD_MAX_WECS + 1)
    ev = backend.custom_evaluator(backend.site("NAWC24"), "ms-mbe", spread=False)
    assert ev.provider.spread is False and ev.method == "ms-mbe"
    assert backend.custom_evaluator(backend.site("NAWC24"), "ms-mbe").provider.spread is True


def test_status_shows_the_fast_path_verdict(model):
    d = model.design
    verdict = fast_path_verdict(d.n, d.smallest_spacing(), d.radius, "sm-mbe")
    assert verdict.trusted and 'data-trusted="true"' in trust_html(model) and verdict.message in status_html(model)
    model.n_wecs = 50
    model.apply_layout("grid")  # 30 m pitch: s/R = 10, N = 50: the MBE truncation error exceeds 1 %
    verdict = fast_path_verdict(50, 30.0, 3.0, "sm-mbe")
    assert not verdict.trusted and verdict.extrapolated
    html = trust_html(model)
    assert 'data-trusted="false"' in html and "check with MS" in html and "smallest spacing 30.0 m" in html
    model.param.update(metrics_method="ms")  # exact numbers need no verdict
    assert trust_html(model) == ""


def test_the_running_exact_check_shows_its_seconds_and_a_newer_design_cancels_it():
    factory = evaluator_factory(delay_s=lambda method: 2.0 if method == "ms" else 0.0)
    m = FarmModel(jobs=SessionJobs(), evaluator_factory=factory, method="sm-mbe", auto_exact=True, evaluation="sync")
    try:
        assert m.exact_status == "running"
        m._exact_t0 -= 3.0
        m.pump()
        assert m.exact_elapsed_s == 3 and "running in the background for 3 s" in status_html(m)
        first = m.jobs._latest["exact"]
        xs = list(m.x)
        xs[4] += 5.0
        m.set_positions(xs, list(m.y))  # a newer design: the old check is superseded, a new one starts
        assert m.jobs._latest["exact"] != first and not m.jobs.is_current("exact", first)
        assert m.exact_status == "running" and m.exact_elapsed_s == 0
    finally:
        m.jobs.shutdown()


def test_a_superseded_cancellable_job_is_told_to_stop_and_reports_nothing():
    jobs = SessionJobs()
    started, flags = threading.Event(), []

    def slow(tag: str, cancelled: threading.Event) -> str:
        flags.append(cancelled)
        started.set()
        if cancelled.wait(10.0):
            raise Cancelled("superseded")
        return tag

    jobs.submit("exact", slow, "old", heavy=False, cancellable=True)
    assert started.wait(5.0)
    jobs.submit("exact", lambda tag, cancelled: tag, "new", heavy=False, cancellable=True)
    jobs.wait("exact", 5.0)
    assert flags[0].is_set()
    deadline = time.monotonic() + 5.0
    results = []
    while not results and time.monotonic() < deadline:
        results = jobs.drain()
        time.sleep(0.02)
    assert [r.value for r in results] == ["new"]
    jobs.shutdown()


def test_a_large_exact_check_runs_in_its_own_process_and_is_ended_when_cancelled():
    design = FarmDesign.from_layout("grid", n=backend.OWN_PROCESS_MIN_WECS)
    cancelled = threading.Event()
    threading.Timer(1.0, cancelled.set).start()
    t0 = time.monotonic()
    with pytest.raises(Cancelled):
        backend.evaluate_cancellable("NAWC24", "hist", "ms", design, cancelled)
    assert time.monotonic() - t0 < 1.0 + 3 * backend.POLL_S + 5.0  # cancel + join, not the MS solve
    assert multiprocessing.active_children() == []


def test_a_large_exact_check_sends_its_progress_through_the_pipe_and_none_after_the_cancel():
    design = FarmDesign.from_layout("grid", n=20)  # MS of 20 WECs: seconds, long after the first frequencies
    cancelled, reports = threading.Event(), []

    def progress(done: int, total: int) -> None:
        reports.append((done, total))
        if done >= 3:
            cancelled.set()  # superseded while it runs

    with pytest.raises(Cancelled):
        backend.evaluate_cancellable("NAWC24", "hist", "ms", design, cancelled, progress=progress)
    assert reports and all(total == 200 for _, total in reports) and reports[-1][0] < 200
    assert [d for d, _ in reports] == sorted(d for d, _ in reports)
    assert reports[-1][0] >= 3 and len([d for d, _ in reports if d >= 3]) == 1  # nothing after the cancel
    assert multiprocessing.active_children() == []


def test_a_small_exact_check_in_the_shared_worker_reports_its_progress():
    design = FarmDesign.from_layout("row").replace(x=(0.0, 40.0), y=(0.0, 0.0), pto_damping=(5e5,) * 2,
                                                        pto_stiffness=(-5e3,) * 2)
    reports = []
    metrics = backend.evaluate_cancellable("NAWC24", "hist", "ms", design, threading.Event(),
                                           progress=lambda done, total: reports.append((done, total)))
    assert metrics.method == "ms" and metrics.n_devices == 2
    assert reports and all(total == 200 for _, total in reports) and [d for d, _ in reports] == sorted(
        d for d, _ in reports)
    assert backend._job_progress == {}  # nothing kept for a job nobody waits for


def test_the_running_exact_check_shows_its_frequencies_and_a_superseded_one_stops_and_is_not_shown():
    factory = evaluator_factory(delay_s=lambda method: 2.0 if method == "ms" else 0.0)
    m = FarmModel(jobs=SessionJobs(), evaluator_factory=factory, method="sm-mbe", auto_exact=True, evaluation="sync")
    ms = factory("NAWC24", "hist", "ms")
    try:
        first_design = m.design
        deadline = time.monotonic() + 5.0
        while len(ms.progress_reports) < 3 and time.monotonic() < deadline:
            time.sleep(0.02)
        m._exact_t0 -= 3.0
        m.pump()
        assert m.exact_total == 20 and 3 <= m.exact_done < 20
        assert f"exact MS of 5 WECs: {m.exact_done}/20 frequencies, 3 s" in status_html(m)
        old_check = m._exact_check
        xs = list(m.x)
        xs[4] += 5.0
        m.set_positions(xs, list(m.y))  # a newer design supersedes the running check
        m._exact_progress = (old_check, 19, 20)  # a late report of the old check
        m._exact_t0 -= 1.0
        m.pump()
        assert m.exact_status == "running" and m.exact_done == 0 and m.exact_total == 0
        assert "running in the background for 1 s" in status_html(m)
        m.jobs.wait("exact", 10.0)
        old = [done for d, done in ms.progress_reports if d is first_design]
        assert old and max(old) < 20  # stopped at its next report, long before its end
        deadline = time.monotonic() + 5.0
        while m.exact_status == "running" and time.monotonic() < deadline:
            m.pump()
            time.sleep(0.02)
        assert m.exact_status.startswith("done") and m.exact is not None
        assert [done for d, done in ms.progress_reports if d is m.design][-1] == 20
    finally:
        m.jobs.shutdown()


def test_the_optimise_tab_offers_the_relative_heave_and_stroke_limits_the_ga_honours(model, monkeypatch):
    made = []
    real = ga.make_problem

    def recording(*args, **kwargs):
        made.append(real(*args, **kwargs))
        return made[-1]

    monkeypatch.setattr(ga, "make_problem", recording)
    session = GASession(evaluator_factory=evaluator_factory(), method="ms-mbe", pop_size=4, n_gen=1)
    opt = OptimiseTab(session, model)
    assert "no relative-heave limit, no stroke limit" in opt.uses.object
    opt.numbers["relative_heave_limit"].value = 0.8
    opt.numbers["stroke_limit_m"].value = 2.5
    assert session.relative_heave_limit == 0.8 and session.stroke_limit_m == 2.5
    assert "relative heave / D ≤ <b>0.8</b>" in opt.uses.object and "stroke ≤ <b>2.5</b> m" in opt.uses.object
    assert "n = <b>5</b>" in opt.uses.object
    opt.numbers["stroke_limit_m"].value = 0.0  # outside its bounds: refused, the last good value kept
    assert session.stroke_limit_m == 2.5 and "0.01–100 or blank (off)" in opt.settings_msg.object
    assert session.start()
    session.stop()
    problem = made[-1]
    assert problem.relative_heave_limit == 0.8 and problem.stroke_limit_m == 2.5
    assert {"relative_heave_over_draft", "pto_stroke"} <= set(problem.constraint_names)


def test_a_design_of_another_size_moves_the_number_of_wecs_slider():
    from wecviz.dashboard.session import DashboardSession

    s = DashboardSession(evaluator_factory=evaluator_factory(), method="sm-mbe", auto_exact=False, evaluation="sync")
    try:
        slider = s.controls.farm._widgets["n_wecs"]
        grid = FarmDesign.from_layout("grid", n=50)
        revision = s.model.revision
        s.model.apply_design(grid)  # e.g. a shared link's design
        assert s.model.n_wecs == 50 and slider.value == 50
        assert s.model.design.x == grid.x and s.model.revision == revision + 1  # one recompute, the design's own
    finally:
        s.close()
