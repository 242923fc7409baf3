"""Dashboard features without a browser: the Layout tab's wave-field map and the Optimise tab's
refinement and "Apply + MS check" (small grids and populations)."""

from __future__ import annotations

import math
import threading
import time
from types import SimpleNamespace

import param
import pytest
from fakes import CountingEvaluator, evaluator_factory

from wecviz.dashboard import backend, wavefield
from wecviz.dashboard.jobs import SessionJobs
from wecviz.dashboard.model import FarmModel
from wecviz.dashboard.wavefield import WaveFieldView
from wecviz.wavefield import PERIOD_RANGE, farm_wave_field

SMALL_GRID = 21


@pytest.fixture(autouse=True, scope="module")
def bokeh():
    import holoviews as hv

    if "bokeh" not in hv.Store.renderers:
        hv.extension("bokeh", logo=False)


@pytest.fixture
def factory():
    return evaluator_factory()


def fake_model(factory, **kw) -> FarmModel:
    kw.setdefault("evaluation", "sync")
    return FarmModel(jobs=SessionJobs(), evaluator_factory=factory, method=kw.pop("method", "ms-mbe"),
                     auto_exact=kw.pop("auto_exact", False), **kw)


def settle(model: FarmModel, done, timeout: float = 30.0) -> None:
    """Pump the model's background results until ``done()`` (as the session's periodic callback does)."""
    deadline = time.time() + timeout
    while not done() and time.time() < deadline:
        model.pump()
        time.sleep(0.02)
    assert done(), "background job did not finish in time"


def moved(model: FarmModel, dx: float) -> None:
    xs, ys = list(model.x), list(model.y)
    xs[4] += dx
    assert model.set_positions(xs, ys) and model.message == ""


# ------------------------------------------------------------------ the view


@pytest.fixture
def counted(monkeypatch):
    """farm_wave_field wrapped: counts calls; ``gate`` (when set) blocks each call until released."""
    state = SimpleNamespace(calls=0, started=threading.Event(), gate=None)

    def fn(design, omega, n_points):
        state.calls += 1
        state.started.set()
        if state.gate is not None:
            assert state.gate.wait(30)
        return farm_wave_field(design, omega, n_points)

    monkeypatch.setattr(wavefield, "farm_wave_field", fn)
    return state


def test_hidden_field_computes_nothing_shown_field_follows_the_design(factory, counted):
    m = fake_model(factory)
    view = WaveFieldView(m, n_points=SMALL_GRID)
    lo, hi = PERIOD_RANGE
    assert lo <= view.period.value <= hi and "energy period Te" in view.status.object
    for k in range(3):  # drags while hidden: nothing computed
        moved(m, 1.0 + k)
    assert counted.calls == 0 and view.field is None and not view.map.visible
    view.toggle.value = True
    assert view.map.visible and view.computing and "Computing the wave field" in view.status.object
    settle(m, lambda: view.field is not None)
    assert counted.calls == 1 and view.field_design == m.design and not view.stale
    assert view.map.object is not None and "computed in" in view.status.object
    first = view.field
    moved(m, 5.0)  # shown: the field is stale and recomputed
    assert view.stale and view.field is first and "recomputing" in view.status.object
    settle(m, lambda: view.field is not first)
    assert counted.calls == 2 and view.field_design == m.design
    shown = view.map.object
    view.quantity.value = "real"  # another quantity of the same field: no new computation
    assert counted.calls == 2 and view.map.object is not shown
    with param.edit_constant(view.period):  # a released slider, as the browser sends it
        view.period.param.update(value=12.0, value_throttled=12.0)
    settle(m, lambda: view.field.attrs["omega"] == pytest.approx(2 * math.pi / 12.0))
    assert counted.calls == 3
    xs, ys = list(m.x), list(m.y)
    xs[2], ys[2] = xs[1], ys[1] + 2.0  # an invalid drop keeps the design: the field is still current
    m.set_positions(xs, ys)
    assert m.violators and not view.stale and not view.computing
    m.jobs.shutdown()


def test_toggling_off_cancels_and_drops_the_running_field(factory, counted):
    m = fake_model(factory)
    view = WaveFieldView(m, n_points=SMALL_GRID)
    counted.gate = threading.Event()
    view.toggle.value = True
    assert counted.started.wait(30)  # the first request is running (blocked)
    moved(m, 3.0)  # a newer request supersedes it; the session's second worker thread takes it
    deadline = time.time() + 30
    while counted.calls < 2 and time.time() < deadline:
        time.sleep(0.01)
    assert counted.calls == 2
    moved(m, 3.0)  # both workers busy: this request is pending
    view.toggle.value = False
    assert not view.computing and "Wave field off" in view.status.object
    counted.gate.set()
    m.jobs.wait(wavefield.JOB_KEY, 30)
    time.sleep(0.2)
    m.pump()
    assert counted.calls == 2  # the pending request was cancelled, never ran
    assert view.field is None and view.map.object is None  # the running ones' results were dropped
    moved(m, 2.0)  # hidden again: no new computation
    assert counted.calls == 2 and "Wave field off" in view.status.object
    m.jobs.shutdown()


def test_field_error_is_shown_and_the_last_field_kept(factory, monkeypatch):
    m = fake_model(factory)
    view = WaveFieldView(m, n_points=SMALL_GRID)
    view.toggle.value = True
    settle(m, lambda: view.field is not None)
    good = view.field

    def broken(design, omega, n_points):
        raise ValueError("wave period: T = 99 s is outside [3.2, 20.9] s")

    monkeypatch.setattr(wavefield, "farm_wave_field", broken)
    moved(m, 4.0)
    settle(m, lambda: not view.computing)
    assert view.field is good and "Wave field failed: wave period" in view.status.object
    m.jobs.shutdown()


def test_session_pump_delivers_the_field_to_the_layout_tab(factory):
    from wecviz.dashboard.session import DashboardSession

    s = DashboardSession(evaluator_factory=factory, method="ms-mbe", auto_exact=False, evaluation="sync")
    s.template()
    wf = s.layout.wavefield
    wf.toggle.value = True
    deadline = time.time() + 30
    while wf.field is None and time.time() < deadline:
        s.pump()
        time.sleep(0.02)
    assert wf.field is not None and wf.field_design == s.model.design and wf.map.object is not None
    s.close()


# ------------------------------------------------------------------ Optimise tab


def run_ga(ga, timeout: float = 120.0) -> None:
    assert ga.start()
    deadline = time.time() + timeout
    while ga.running and time.time() < deadline:
        ga.drain()
        time.sleep(0.02)
    assert not ga.running and ga.best_design is not None


def buttons(tab) -> dict[str, bool]:
    return {name: getattr(tab, name).disabled for name in ("start", "stop", "refine", "apply", "check")}


@pytest.mark.skipif(not backend.surrogate_available(), reason="refinement needs the sm-mbe models (data/models/)")
def test_refine_keeps_or_improves_pv_and_feasibility_and_apply_uses_it():
    from wecviz.dashboard.ga import GASession
    from wecviz.dashboard.optimise_tab import OptimiseTab, same_design

    model = FarmModel(jobs=SessionJobs(), auto_exact=False, method="sm-mbe")
    ga = GASession(method="sm-mbe", study="I", pop_size=8, n_gen=2, seed=2)
    tab = OptimiseTab(ga, model)
    assert buttons(tab) == {"start": False, "stop": True, "refine": True, "apply": True, "check": True}
    run_ga(ga)
    assert buttons(tab) == {"start": False, "stop": True, "refine": False, "apply": False, "check": False}
    tab.refine.clicks += 1
    assert tab.refining and "Refining" in tab.refine_md.object
    assert buttons(tab) == {"start": True, "stop": True, "refine": True, "apply": True, "check": True}
    settle(model, lambda: not tab.refining, timeout=120)
    r = tab.refined
    assert r is not None and tab.refine_error == ""
    assert r.p_v_refined >= r.p_v_ga and r.feasible and r.refined_design.violations() == []
    assert r.p_v_ga == pytest.approx(ga.best_p_v, rel=1e-6)  # it started from the GA's best
    assert f"{r.p_v_ga:.4g}" in tab.refine_md.object and f"{r.p_v_refined:.4g}" in tab.refine_md.object
    assert buttons(tab)["refine"] is False and buttons(tab)["start"] is False
    tab.apply.clicks += 1
    assert same_design(model.design, r.refined_design)
    # the layout path evaluates in double precision, the optimiser's in single (complex64 solve, <= 1.3e-7 on p_v)
    assert model.metrics.p_v_kw_per_m3 == pytest.approx(r.p_v_refined, rel=1e-6)
    model.jobs.shutdown()


def test_refine_needs_sm_mbe_and_says_so(factory):
    from wecviz.dashboard.ga import GASession
    from wecviz.dashboard.optimise_tab import OptimiseTab

    model = fake_model(factory)
    ga = GASession(evaluator_factory=factory, method="ms-mbe", pop_size=6, n_gen=2, seed=1)
    tab = OptimiseTab(ga, model)
    run_ga(ga)
    tab.refine.clicks += 1
    assert not tab.refining and tab.refined is None
    assert "Cannot refine: method: refinement needs sm-mbe autograd gradients" in tab.refine_md.object
    assert buttons(tab)["refine"] is False  # nothing started: still available
    model.jobs.shutdown()


def test_buttons_while_the_ga_runs(factory):
    from wecviz.dashboard.ga import GASession
    from wecviz.dashboard.optimise_tab import OptimiseTab

    model = fake_model(factory)
    ga = GASession(evaluator_factory=factory, method="ms-mbe", pop_size=6, n_gen=1000, seed=1)
    tab = OptimiseTab(ga, model)
    tab.start.clicks += 1
    assert ga.running and buttons(tab)["start"] and not buttons(tab)["stop"] and buttons(tab)["refine"]
    deadline = time.time() + 30
    while ga.best_design is None and time.time() < deadline:
        ga.drain()
        time.sleep(0.02)
    assert buttons(tab)["refine"] and not buttons(tab)["apply"]  # best so far can be applied, not refined
    tab.stop.clicks += 1
    ga.join(30)
    ga.drain()
    assert not ga.running and buttons(tab) == {"start": False, "stop": True, "refine": False, "apply": False,
                                               "check": False}
    model.jobs.shutdown()


@pytest.mark.parametrize("evaluation", ["sync", "background"])
def test_apply_and_ms_check_checks_the_applied_design(evaluation):
    from wecviz.dashboard.ga import GASession
    from wecviz.dashboard.optimise_tab import OptimiseTab, same_design

    evaluators: dict = {}

    def make(site, scenario, method):  # a slow "exact" check, as in the page
        return evaluators.setdefault((site, scenario, method), CountingEvaluator(method, 0.2 if method == "ms" else 0.0))

    model = fake_model(make, evaluation=evaluation)
    settle(model, lambda: model.design is not None)
    ga = GASession(evaluator_factory=make, method="ms-mbe", site="NAEC8", pop_size=6, n_gen=2, seed=4)
    tab = OptimiseTab(ga, model)
    run_ga(ga)
    tab.check.clicks += 1
    assert model.site == "NAEC8"  # the GA's site comes with its design
    assert "running" in tab.check_md.object or "Evaluating" in tab.check_md.object
    settle(model, lambda: model.exact is not None)
    assert same_design(model.design, ga.best_design)
    exact_pv = make("NAEC8", "hist", "ms").evaluate(model.design).p_v_kw_per_m3
    assert model.summary()["p_v_exact"] == pytest.approx(exact_pv, rel=1e-12)
    assert "Exact MS check (done" in tab.check_md.object and f"{exact_pv:.4g}" in tab.check_md.object
    model.jobs.shutdown()
