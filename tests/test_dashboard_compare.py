"""Site comparison tab: loading result files (no browser), against a small evaluator double."""

from __future__ import annotations

import copy
import html
import json
import pickle
import time
from pathlib import Path
from types import SimpleNamespace

import holoviews as hv
import pytest
from fakes import evaluator_factory

from wecviz.dashboard.compare_tab import (
    CHECKING,
    RECHECK_KEY,
    SESSION_SOURCE,
    CompareTab,
    ResultFileError,
    parse_result_file,
)
from wecviz.dashboard.ga import GASession
from wecviz.dashboard.jobs import SessionJobs
from wecviz.dashboard.model import FarmModel

GOOD = Path(__file__).resolve().parents[1] / "docs" / "optimization" / "study-I-NAWC24-ms.json"


@pytest.fixture
def tab() -> CompareTab:
    if "bokeh" not in hv.Store.renderers:
        hv.extension("bokeh", logo=False)
    factory = evaluator_factory()
    model = FarmModel(jobs=SessionJobs(), evaluator_factory=factory, method="ms-mbe", auto_exact=False,
                      evaluation="sync")
    ga = GASession(evaluator_factory=factory, method="ms-mbe")
    return CompareTab(model, ga)


def good_record() -> dict:
    return json.loads(GOOD.read_text())


def encode(record: dict) -> bytes:
    return json.dumps(record).encode()


def message(tab: CompareTab) -> str:
    """The load message as text (it is HTML-escaped in the page)."""
    return html.unescape(tab.load_msg.object)


def rows(tab: CompareTab, site: str):
    df = tab.optima.value
    return df[df["Site"] == site]


def recheck(tab: CompareTab) -> None:
    """Let the worker re-evaluate the loaded designs and deliver the result (the session pump's part)."""
    tab.model.jobs.wait(RECHECK_KEY, 60)
    tab.model.pump()


def test_good_file_appears_in_the_table_and_maps(tab):
    record = good_record()
    tab.load_files([(GOOD.name, GOOD.read_bytes())])
    row = rows(tab, "NAWC24")
    assert list(row["Source"]) == [GOOD.name] and list(row["p_v (kW/m³)"]) == [CHECKING]
    assert row["p_v claimed in file (kW/m³)"].iloc[0] == f"{record['p_v_kw_per_m3']:.4f} (ms)"
    assert row["R (m)"].iloc[0] == round(record["design"]["radius"], 2)
    assert row["generations"].iloc[0] == record["ga"]["n_gen"]
    other = rows(tab, "PI14")  # other sites: a "no run" row, no NaN
    assert list(other["Source"]) == ["no run"] and set(other.drop(columns=["Site", "Source"]).iloc[0]) == {"-"}
    recheck(tab)
    row = rows(tab, "NAWC24")
    own = tab.model.evaluator("ms-mbe", "NAWC24", "hist").evaluate(parse_result_file("x", GOOD.read_bytes()).design)
    assert list(row["Method"]) == ["ms-mbe"] and row["p_v (kW/m³)"].iloc[0] == round(own.p_v_kw_per_m3, 4)
    assert f"Loaded {GOOD.name}" in message(tab) and "wv-alert" not in tab.load_msg.object
    thumbs = tab._thumbs["NAWC24"].object  # current design + the loaded optimum
    assert isinstance(thumbs, hv.Layout) and len(thumbs) == 2
    assert not isinstance(tab._thumbs["PI14"].object, hv.Layout)


def test_loaded_optimum_sits_beside_this_sessions_run(tab):
    record = good_record()
    run = SimpleNamespace(best_design=parse_result_file("x.json", GOOD.read_bytes()).design.replace(radius=2.0),
                          best_p_v=1.234, n_gen=3, elapsed_s=6.0)
    tab.ga.results = {("I", "NAWC24", "hist"): run}
    tab.load_files([(GOOD.name, encode(record))])
    row = rows(tab, "NAWC24")
    assert list(row["Source"]) == [SESSION_SOURCE, GOOD.name]
    assert list(row["p_v (kW/m³)"]) == [1.234, CHECKING]
    assert len(tab._thumbs["NAWC24"].object) == 2


def test_file_of_another_study_is_loaded_but_says_where_it_is(tab):
    record = good_record()
    record["settings"]["study"] = "II"
    tab.load_files([("study-II.json", encode(record))])
    assert list(rows(tab, "NAWC24")["Source"]) == ["no run"]
    assert "select Study II" in message(tab)
    tab.study.value = "II"
    assert list(rows(tab, "NAWC24")["Source"]) == ["study-II.json"]


def _set(path: str, value):
    def change(rec: dict) -> dict:
        node = rec
        *parents, last = path.split(".")
        for p in parents:
            node = node[p]
        if value is _DELETE:
            del node[last]
        else:
            node[last] = value
        return rec
    return change


_DELETE = object()


def _radius(value: float):
    def change(rec: dict) -> dict:
        rec["design"]["radius"] = value
        del rec["design"]["aspect_ratio"]  # else R/D would disagree with the stored AR
        return rec
    return change


def _x1(value: float):
    def change(rec: dict) -> dict:
        rec["design"]["x"][1] = value
        return rec
    return change


BAD = {
    "malformed JSON": (lambda rec: b'{"schema": "wecviz.optimize-result/1", ', "malformed JSON at line 1"),
    "not UTF-8": (lambda rec: b"\xff\xfe\x00garbage", "not UTF-8"),
    "pickle, never unpickled": (lambda rec: pickle.dumps(rec), "not UTF-8"),
    "JSON list": (lambda rec: b"[1, 2, 3]", "expected a JSON object, got a list"),
    "wrong format": (_set("schema", "wecviz.farm-design/1"), "field 'schema' = 'wecviz.farm-design/1'"),
    "unknown site": (_set("settings.site", "ATLANTIS"), "field 'settings.site' = 'ATLANTIS' is not one of NAWC24"),
    "wrong site type": (_set("settings.site", 24), "field 'settings.site' = 24 is not one of"),
    "missing site": (_set("settings.site", _DELETE), "missing field 'settings.site'"),
    "unknown scenario": (_set("settings.scenario", "rcp99"), "field 'settings.scenario' = 'rcp99'"),
    "unknown study": (_set("settings.study", "IV"), "field 'settings.study' = 'IV'"),
    "radius out of bounds": (_radius(12.0), "'design.radius': radius = 12 m is outside [0.5, 10] m"),
    "device outside the box": (_x1(-30.0), "'design.x[1]': x[1] = -30 m is outside [0, 158.114] m"),
    "missing design field": (_set("design.x", _DELETE), "field 'design.x'"),
    "design not an object": (_set("design", [1, 2]), "field 'design'"),
    "markup in a field is escaped": (_set("settings.site", "<b>x</b>"), "field 'settings.site' = '<b>x</b>'"),
    "p_v not a number": (_set("p_v_kw_per_m3", "high"), "field 'p_v_kw_per_m3' = 'high' must be a finite number"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_each_malformed_file_gives_its_message_and_keeps_the_table(tab, case):
    tab.load_files([(GOOD.name, GOOD.read_bytes())])
    before = tab.optima.value.copy()
    make, expected = BAD[case]
    content = make(copy.deepcopy(good_record()))
    content = content if isinstance(content, bytes) else encode(content)
    with pytest.raises(ResultFileError) as err:
        parse_result_file("bad.json", content)
    assert str(err.value).startswith("bad.json: ") and expected in str(err.value)
    tab.load_files([("bad.json", content)])
    assert "wv-alert" in tab.load_msg.object and expected in message(tab)
    assert "<b>" not in tab.load_msg.object  # file content never becomes markup
    assert tab.optima.value.equals(before)
    assert [o.source for o in tab.loaded] == [GOOD.name]


def test_file_input_with_a_good_and_a_bad_file(tab):
    bad = encode(_set("settings.site", "ATLANTIS")(good_record()))
    tab.files.param.update(filename=["bad.json", GOOD.name], value=[bad, GOOD.read_bytes()])
    assert list(rows(tab, "NAWC24")["Source"]) == [GOOD.name]
    msg = message(tab)
    assert "Not loaded: bad.json: field 'settings.site'" in msg and f"Loaded {GOOD.name}" in msg


def test_reloading_a_file_replaces_its_row(tab):
    record = good_record()
    tab.load_files([(GOOD.name, encode(record))])
    record["p_v_kw_per_m3"] = 9.5
    tab.load_files([(GOOD.name, encode(record))])
    assert list(rows(tab, "NAWC24")["p_v claimed in file (kW/m³)"]) == ["9.5000 (ms)"]


def test_a_fake_p_v_is_shown_as_claimed_beside_this_sessions_number(tab):
    record = good_record()
    record["p_v_kw_per_m3"] = 999.0
    tab.load_files([("fake.json", encode(record))])
    assert "as claimed in the file" in message(tab)
    recheck(tab)
    row = rows(tab, "NAWC24")
    p_v = row["p_v (kW/m³)"].iloc[0]
    assert isinstance(p_v, float) and p_v < 100  # the table's number is this session's, not the file's 999
    assert row["p_v claimed in file (kW/m³)"].iloc[0].startswith("999.0000 (ms), Δ +")


def test_current_design_results_are_marked_stale_after_the_design_changes(tab):
    tab.run_current()
    tab.model.jobs.wait("compare", 60)
    res = next(r for r in tab.model.pump() if r.key == "compare")
    tab.apply(res.value, res.elapsed_s)
    assert set(tab.current.value["Design"]) == {"current"} and not tab.stale
    tab.model.beta_deg = 30.0
    assert tab.stale and set(tab.current.value["Design"]) == {"stale (changed since)"}
    assert "stale" in tab.msg.object and "stale" in tab._names["NAWC24"].object


def test_a_newer_worse_run_does_not_replace_a_better_one():
    from wecviz.dashboard.ga import GASession

    ga = GASession(method="ms-mbe")
    key = ("I", "NAWC24", "hist")
    good = SimpleNamespace(best_design=None, best_p_v=2.0, feasible=True, stopped=False, n_gen=3, n_evals=9,
                           elapsed_s=1.0)
    worse = SimpleNamespace(**{**vars(good), "best_p_v": 1.0})
    ga.param.update(**ga._finished(good, None, key))
    ga.param.update(**ga._finished(worse, None, key))
    assert ga.results[key] is good and "keeps this session's earlier, better run" in ga.status
    better = SimpleNamespace(**{**vars(good), "best_p_v": 3.0})
    ga.param.update(**ga._finished(better, None, key))
    assert ga.results[key] is better


# --------------------------------------------------------------------------- the shared GA slots
# (they decide what the comparison's batch and the load test see; ga.py's worker, without a browser)

def fake_optimise(fail: bool = False):
    """Stands in for the bound optimise pipeline: optional failure, one generation, a result."""

    def run(on_generation, stop_event):
        if fail:
            raise RuntimeError("boom")
        design = parse_result_file("x.json", GOOD.read_bytes()).design
        on_generation(SimpleNamespace(generation=1, best_p_v=1.0, feasible_fraction=1.0, elapsed_s=0.1,
                                      best_design=design))
        return SimpleNamespace(ga=SimpleNamespace(best_design=design, best_p_v=1.0, stopped=stop_event.is_set(),
                                                  n_gen=1, n_evals=8, elapsed_s=0.1, feasible=True))

    return run


def free_slots() -> int:
    from wecviz.dashboard import ga as ga_mod

    n = 0
    while ga_mod.GA_SLOTS.acquire(blocking=False):
        n += 1
    for _ in range(n):
        ga_mod.GA_SLOTS.release()
    return n


def run_worker(ga: GASession, run, stop=None):
    import threading

    stop = stop or threading.Event()
    t = threading.Thread(target=GASession._work, args=(run, ga._queue, stop, ("I", "NAWC24", "hist"), "test"))
    t.start()
    return t, stop


def test_queued_run_shows_queued_and_leaves_on_stop_without_a_slot():
    from wecviz.dashboard import ga as ga_mod

    ga = GASession(method="ms-mbe")
    assert free_slots() == ga_mod.GA_SLOTS_TOTAL
    for _ in range(ga_mod.GA_SLOTS_TOTAL):  # every slot busy
        ga_mod.GA_SLOTS.acquire()
    try:
        ga.running = True
        t, stop = run_worker(ga, fake_optimise())
        deadline = time.time() + 10
        while not ga.status.startswith("Queued") and time.time() < deadline:
            ga.drain()
        assert ga.status.startswith("Queued: all 2 GA slots")
        stop.set()
        t.join(5)
        assert not t.is_alive()
        ga.drain()
        assert not ga.running and ga.status.startswith("Stopped while queued")
    finally:
        for _ in range(ga_mod.GA_SLOTS_TOTAL):
            ga_mod.GA_SLOTS.release()
    assert free_slots() == ga_mod.GA_SLOTS_TOTAL


@pytest.mark.parametrize("fail", [False, True])
def test_slot_released_after_finish_and_error_with_one_view_update(fail):
    from wecviz.dashboard import ga as ga_mod

    ga = GASession(method="ms-mbe")
    ga.running = True
    calls = []
    ga.param.watch(lambda *e: calls.append([x.name for x in e]), ["best_design", "status", "running"])
    t, _ = run_worker(ga, fake_optimise(fail=fail))
    t.join(10)
    assert free_slots() == ga_mod.GA_SLOTS_TOTAL
    ga.drain()  # started + generation + result arrive together: one update, each view rebuilds once
    assert len(calls) == 1 and not ga.running
    assert ga.status.startswith("GA failed: RuntimeError: boom" if fail else "Finished after 1 generations")


def test_optima_table_of_a_hidden_tab_waits_until_shown():
    from wecviz.dashboard.session import DashboardSession

    s = DashboardSession(evaluator_factory=evaluator_factory(), method="ms-mbe",
                         auto_exact=False, evaluation="sync")
    s.template()
    s.compare.load_files([(GOOD.name, GOOD.read_bytes())])
    assert GOOD.name not in list(s.compare.optima.value["Source"])  # Layout tab shown: deferred
    s.tabs.active = 3
    assert GOOD.name in list(s.compare.optima.value["Source"])
    s.close()
