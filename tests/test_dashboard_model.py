"""Dashboard model objects without a browser, against a small layout-sensitive test double.

The double stands in for FarmEvaluator so these tests check the model's logic
(recompute once per change, last good state on invalid input, isolation,
background exact check, GA streaming) quickly; tests/test_dashboard.py runs the
same model against the real evaluator.
"""

from __future__ import annotations

import time

import panel as pn
import pytest
from fakes import CountingEvaluator, evaluator_factory

from wecviz.dashboard.jobs import SessionJobs
from wecviz.dashboard.model import FarmModel


@pytest.fixture
def factory():
    return evaluator_factory()


def new_model(factory, **kw) -> FarmModel:
    kw.setdefault("auto_exact", False)
    kw.setdefault("evaluation", "sync")
    return FarmModel(jobs=SessionJobs(), evaluator_factory=factory, method="ms-mbe", **kw)


def test_parameter_change_recomputes_once(factory):
    m = new_model(factory)
    ev = factory("NAWC24", "hist", "ms-mbe")
    assert m.design is not None and m.message == ""
    calls, pv = ev.calls, m.metrics.p_v_kw_per_m3
    m.param.update(radius=3.5, pto_damping=4e5)  # one batch of two inputs -> one evaluation
    assert ev.calls == calls + 1
    assert m.metrics.p_v_kw_per_m3 != pv and m.design.radius == 3.5
    assert m.design.pto_damping == (4e5,) * 5


def test_drag_changes_metrics_and_keeps_first_wec_fixed(factory):
    m = new_model(factory)
    pv, q = m.metrics.p_v_kw_per_m3, m.metrics.q_factor
    xs, ys = list(m.x), list(m.y)
    xs[3], ys[3] = 100.0, 40.0
    assert m.set_positions(xs, ys)
    assert m.design.x[3] == 100.0 and m.metrics.p_v_kw_per_m3 != pv and m.metrics.q_factor != q
    xs[0] = 5.0  # WEC 0 is fixed: snapped back, with a message
    m.set_positions(xs, ys)
    assert m.x[0] == 0.0 and "fixed at the origin" in m.message


def test_invalid_drag_keeps_last_good_state_and_names_the_violation(factory):
    m = new_model(factory)
    good, metrics = m.design, m.metrics
    xs, ys = list(m.x), list(m.y)
    xs[2], ys[2] = xs[1] + 3.0, ys[1]  # 3 m from WEC 1: closer than 2R + 10 m
    m.set_positions(xs, ys)
    assert m.design is good and m.metrics is metrics
    assert "devices 1 and 2" in m.message and "last valid design" in m.message
    assert m.violators == [1, 2]
    assert list(m.positions_frame()["status"][1:3]) == ["violates", "violates"]
    xs[2] = 400.0  # outside the box
    m.set_positions(xs, ys)
    assert "x[2]" in m.message and m.design is good
    # wrong number of points (a Backspace in the browser) is refused
    assert not m.set_positions(xs[:4], ys[:4])
    assert len(m.x) == 5 and "exactly 5 WECs" in m.message


def test_draft_out_of_range_from_plant_sliders(factory):
    m = new_model(factory)
    good = m.design
    m.param.update(radius=0.6, aspect_ratio=6.0)  # D = 0.1 m < 0.5 m
    assert m.design is good and "draft" in m.message
    m.aspect_ratio = 1.0
    assert m.design is not good and m.design.draft == pytest.approx(0.6)


def test_two_models_are_isolated(factory):
    a, b = new_model(factory), new_model(factory)
    a.radius = 4.0
    xs = list(a.x)
    xs[4] = 120.0
    a.set_positions(xs, list(a.y))
    assert b.radius == 3.0 and b.design.radius == 3.0 and b.x[4] != 120.0
    assert b.metrics.p_v_kw_per_m3 != a.metrics.p_v_kw_per_m3
    assert a.x is not b.x


def test_add_and_remove_wecs_and_device_control(factory):
    m = new_model(factory)
    m.n_wecs = 7
    assert len(m.x) == 7 and m.design.n == 7 and not m.violations
    m.n_wecs = 2
    assert m.design.n == 2
    m.control = "device"
    m.device_damping = [1e5, 2e5]
    assert m.design.pto_damping == (1e5, 2e5)


def test_background_exact_check_supersedes_older_runs(factory):
    slow = {}

    def make(site, scenario, method):
        return slow.setdefault(method, CountingEvaluator(method, delay_s=0.3 if method == "ms" else 0.0))

    m = FarmModel(jobs=SessionJobs(), evaluator_factory=make, method="ms-mbe", auto_exact=True, evaluation="sync")
    for r in (3.1, 3.2, 3.3):
        m.radius = r
    deadline = time.time() + 10
    while m.exact is None and time.time() < deadline:
        m.pump()
        time.sleep(0.05)
    assert m.exact is not None and m.exact_status.startswith("done")
    assert m.summary()["p_v_exact"] == pytest.approx(slow["ms"].evaluate(m.design).p_v_kw_per_m3)
    # at most the running one plus the newest: superseded pending checks were cancelled
    assert slow["ms"].calls <= 4
    m.jobs.shutdown()


def test_exact_worker_answers_a_repeated_check_from_its_cache(monkeypatch):
    """Every new session opens on the same farm: the worker process evaluates it once."""
    from wecviz.dashboard import backend

    ms = CountingEvaluator("ms")
    monkeypatch.setattr(backend, "evaluator", lambda site, scenario, method: ms)
    backend.clear_exact_results()
    m = new_model(evaluator_factory())
    first = backend._evaluate_in_worker("NAWC24", "hist", "ms", m.design)
    again = backend._evaluate_in_worker("NAWC24", "hist", "ms", m.design)
    other = backend._evaluate_in_worker("NAWC24", "hist", "ms", m.design.replace(radius=3.2))
    assert again is first and ms.calls == 2 and other.p_v_kw_per_m3 != first.p_v_kw_per_m3
    backend.clear_exact_results()
    m.jobs.shutdown()


def test_a_new_session_on_a_farm_checked_before_opens_with_its_exact_numbers(monkeypatch):
    """The server keeps the exact results its sessions received: the next session on that farm shows them
    at once (no job in the worker, no update after the page arrives); another farm is checked as usual."""
    from wecviz.dashboard import backend

    doubles = {m: CountingEvaluator(m) for m in ("ms", "ms-mbe")}
    monkeypatch.setattr(backend, "evaluator", lambda site, scenario, method, spread=True: doubles[method])
    monkeypatch.setattr(backend, "evaluate_cancellable", lambda site, scenario, method, design, cancelled,
                        progress=None: doubles[method].evaluate(design))
    backend.clear_exact_results()

    def session_model(**kw) -> FarmModel:
        return FarmModel(jobs=SessionJobs(), method="ms-mbe", auto_exact=True, evaluation="sync", **kw)

    first = session_model()
    deadline = time.time() + 10
    while first.exact is None and time.time() < deadline:
        first.pump()
        time.sleep(0.02)
    assert first.exact is not None and doubles["ms"].calls == 1
    second = session_model()
    assert second.exact is first.exact and second.exact_status == "done (this farm was checked before)"
    assert doubles["ms"].calls == 1 and second.summary()["p_v_exact"] == first.summary()["p_v_exact"]
    other = session_model(radius=3.2)
    assert other.exact is None and other.exact_status == "running"
    for m in (first, second, other):
        m.jobs.shutdown()
    backend.clear_exact_results()


def test_a_server_warm_up_waits_for_the_opening_farms_exact_check():
    """``panel serve --warm``'s page waits for the check (then kept by the server) so that the first visitors'
    pages do not share the CPU with it; a check that takes too long is left running."""
    slow = evaluator_factory(delay_s=lambda method: 0.3 if method == "ms" else 0.0)
    m = FarmModel(jobs=SessionJobs(), evaluator_factory=slow, method="ms-mbe", auto_exact=True, evaluation="sync")
    assert m.exact_status == "running" and not m.wait_for_exact(0.01)
    assert m.wait_for_exact(10.0) and m.exact_status.startswith("done")
    m.jobs.shutdown()


def test_background_evaluation_for_slow_methods(factory):
    """ms-mbe / ms evaluate in the session worker; the page keeps the last good metrics meanwhile."""
    m = new_model(factory, evaluation="auto")  # ms-mbe -> background
    assert not m.synchronous()

    def settle():
        deadline = time.time() + 10
        while (m.evaluating or m.metrics is None) and time.time() < deadline:
            m.pump()
            time.sleep(0.02)

    settle()
    first = m.metrics
    assert first is not None and not m.evaluating
    m.radius = 3.4
    assert m.evaluating and m.metrics is first  # not blocked: old metrics until the worker is done
    settle()
    assert m.design.radius == 3.4 and m.metrics is not first
    xs, ys = list(m.x), list(m.y)
    m.radius = 3.6
    xs[2], ys[2] = xs[1], ys[1] + 2.0  # and then an invalid layout before the result arrives
    m.set_positions(xs, ys)
    settle()
    assert m.design.radius == 3.4 and "devices 1 and 2" in m.message  # the stale result was dropped
    m.jobs.shutdown()


def test_ga_session_streams_generations_and_stops(factory):
    from wecviz.dashboard.ga import GASession

    ga = GASession(evaluator_factory=factory, method="ms-mbe", pop_size=8, n_gen=500, seed=3)
    assert ga.start()
    deadline = time.time() + 30
    while ga.generation < 3 and time.time() < deadline:
        ga.drain()
        time.sleep(0.02)
    assert ga.generation >= 3 and ga.running and ga.best_design is not None
    gens = [e.generation for e in ga.history]
    assert gens == list(range(1, len(gens) + 1))  # in order, none lost
    ga.stop()
    assert ga.stop_generation >= 3  # what the worker had finished when Stop arrived
    ga.join(30)
    ga.drain()
    assert not ga.running and ga.result is not None and ga.result.stopped
    assert ga.result.n_gen - ga.stop_generation <= 1  # Stop takes effect within one generation
    assert ("I", "NAWC24", "hist") in ga.results
    assert ga.status.startswith(f"Stopped after {ga.result.n_gen} generations")
    assert f"Stop pressed after generation {ga.stop_generation}" in ga.status
    assert ga.start(), ga.status  # a new run can start after a stop
    assert ga.running and ga.generation == 0 and ga.result is None and ga.stop_generation is None
    ga.stop()
    ga.join(30)


def test_ga_session_runs_the_librarys_optimise_pipeline(factory):
    """The Optimise tab's GA is ``wecviz.optimize.pipeline.optimise``: same problem and seed, same answer."""
    from wecviz.dashboard.ga import GASession
    from wecviz.optimize.pipeline import optimise
    from wecviz.optimize.problems import make_problem
    from wecviz.optimize.runner import GASettings

    ga = GASession(evaluator_factory=factory, method="ms-mbe", study="I", pop_size=6, n_gen=3, seed=7)
    events = []
    ga.param.watch(lambda e: events.append(len(e.new)), "history")
    assert ga.start()
    ga.join(60)
    ga.drain()
    assert not ga.running and ga.result is not None and ga.history and events
    direct = optimise(make_problem(factory("NAWC24", "hist", "ms-mbe"), "I", heave_limit=None),
                      GASettings(pop_size=6, n_gen=3, seed=7))
    assert ga.result.best_design == direct.ga.best_design
    assert [e.best_p_v for e in ga.history] == [e.best_p_v for e in direct.ga.history]


def test_dashboard_session_builds_without_a_browser(factory):
    from wecviz.dashboard.session import DashboardSession

    s = DashboardSession(evaluator_factory=factory, method="ms-mbe", auto_exact=False, evaluation="sync")
    page = s.template()
    assert page.title.startswith("wecviz")
    views = (s.controls, s.layout, s.layout.wavefield, s.site, s.optimise, s.compare)
    assert all(isinstance(v, pn.viewable.Viewer) and v.model is s.model for v in views)  # one state object
    assert s.optimise.ga is s.compare.ga is s.ga
    assert all(isinstance(v.__panel__(), pn.viewable.Viewable) for v in views)
    html0 = s.layout.cards.object
    assert 'data-key="p_v"' in html0 and "kW/m³" in html0
    # a simulated drop on the map goes through the map's data source into the model
    xs, ys = list(s.model.x), list(s.model.y)
    xs[4], ys[4] = 110.0, -95.0
    s.layout.layout_map.drop(xs, ys)
    assert s.model.design.x[4] == 110.0 and s.layout.cards.object != html0
    assert s.layout.table.value["x (m)"].iloc[4] == 110.0
    s.compare.run_current()
    s.jobs.wait("compare", 30)
    s.pump()
    assert len(s.compare.current.value) == 4
    assert "evaluated at 4 sites" not in s.compare.msg.object  # hidden tab: deferred until shown
    s.tabs.active = 3
    assert "evaluated at 4 sites" in s.compare.msg.object
    s.close()


def test_dashboard_constants_come_from_the_library():
    from wecviz.dashboard import backend
    from wecviz.design import FIXED_PTO_DAMPING, FIXED_PTO_STIFFNESS, PAPER_BOUNDS, FarmDesign
    from wecviz.hydro.providers import METHODS
    from wecviz.sites import SCENARIOS, SITE_IDS

    assert backend.SITES == SITE_IDS and tuple(backend.SCENARIOS) == SCENARIOS
    assert sorted(backend.METHODS) == sorted(METHODS) and backend.EXACT_METHOD in METHODS
    p = FarmModel.param
    assert (p.radius.bounds, p.aspect_ratio.bounds) == (PAPER_BOUNDS.radius, PAPER_BOUNDS.aspect_ratio)
    assert (p.pto_damping.bounds, p.pto_stiffness.bounds) == (PAPER_BOUNDS.pto_damping, PAPER_BOUNDS.pto_stiffness)
    assert (p.pto_damping.default, p.pto_stiffness.default) == (FIXED_PTO_DAMPING, FIXED_PTO_STIFFNESS)
    layout = FarmDesign.from_layout("near-symmetrical")
    assert set(layout.pto_damping) == {FIXED_PTO_DAMPING} and set(layout.pto_stiffness) == {FIXED_PTO_STIFFNESS}


def test_server_torch_threads_pinned_once_through_the_library_context():
    torch = pytest.importorskip("torch")
    from wecviz.dashboard import backend

    before = torch.get_num_threads()
    try:
        backend.torch_single_threaded_for_process()
        backend.torch_single_threaded_for_process()  # idempotent
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


def test_ga_worker_thread_runs_nicer_than_the_server_loop():
    """The GA thread lowers its own CPU priority (Linux: nice per thread), so a Stop click is served."""
    import os
    import threading

    from wecviz.dashboard.ga import GA_THREAD_NICE, lower_thread_priority

    if not hasattr(os, "getpriority"):
        pytest.skip("no per-thread priorities on this platform")
    seen = {}

    def worker():
        tid = threading.get_native_id()
        before = os.getpriority(os.PRIO_PROCESS, tid)
        seen["changed"] = lower_thread_priority()
        seen["delta"] = os.getpriority(os.PRIO_PROCESS, tid) - before

    t = threading.Thread(target=worker)
    t.start()
    t.join(10)
    main = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    assert seen["changed"] and seen["delta"] == min(GA_THREAD_NICE, 19 - main)
    assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == main  # the caller's thread untouched
