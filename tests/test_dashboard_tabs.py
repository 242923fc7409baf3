"""Optimise, Sites and Validation tabs without a browser: input rails, safe uploads, shown settings."""

from __future__ import annotations

import html
import math

import holoviews as hv
import pytest
from fakes import evaluator_factory

from wecviz import sites
from wecviz.dashboard.ga import GASession
from wecviz.dashboard.jobs import SessionJobs
from wecviz.dashboard.model import FarmModel
from wecviz.dashboard.optimise_tab import OptimiseTab
from wecviz.dashboard.site_tab import CSV_KEY, MAX_CSV_BYTES, SiteTab


@pytest.fixture
def model() -> FarmModel:
    if "bokeh" not in hv.Store.renderers:
        hv.extension("bokeh", logo=False)
    return FarmModel(jobs=SessionJobs(), evaluator_factory=evaluator_factory(), method="ms-mbe", auto_exact=False,
                     evaluation="sync")


def csv_text(hs: float = 1.5, rows: int = 48) -> str:
    return "Hs,Tp\n" + "".join(f"{hs + 0.01 * (i % 7)},{8 + 0.1 * (i % 5)}\n" for i in range(rows))


def upload(tab: SiteTab, filename: str, data: bytes) -> str:
    """Upload through the FileInput, let the worker parse, pump; the message as the page shows it."""
    tab.upload.param.update(filename=filename, value=data)
    tab.model.jobs.wait(CSV_KEY, 30)
    tab.model.pump()
    return tab.upload_msg.object


# --------------------------------------------------------------------------- Sites tab uploads
def test_upload_names_are_escaped_and_a_good_file_becomes_the_site(model):
    tab = SiteTab(model)
    shown = upload(tab, "<img src=x onerror=alert(1)>.csv", csv_text().encode())
    assert "<img" not in shown and "&lt;img src=x onerror=alert(1)&gt;.csv" in shown and "Loaded" in shown
    assert model.site.startswith("csv:")


def test_error_text_quoting_cells_is_escaped(model):
    tab = SiteTab(model)
    shown = upload(tab, "cells.csv", (csv_text() + "<script>x</script>,9\n").encode())
    assert "<script>" not in shown and "&lt;script&gt;" in shown and "Not loaded: cells.csv" in shown


def test_empty_file_replaces_the_previous_error(model):
    tab = SiteTab(model)
    assert "Not loaded: bad.csv" in upload(tab, "bad.csv", b"Hs,Tp\n1,0\n")
    shown = html.unescape(upload(tab, "empty.csv", b""))
    assert "Not loaded: empty.csv" in shown and "empty" in shown.split("empty.csv", 1)[1] and "bad.csv" not in shown


def test_binary_file_is_named_not_utf8(model):
    tab = SiteTab(model)
    shown = html.unescape(upload(tab, "logo.png", b"\x89PNG\r\n\x1a\n\x00\x00"))
    assert "not a UTF-8 text CSV file (byte 0 is 0x89)" in shown and "codec" not in shown


def test_upload_size_is_capped_and_said(model):
    tab = SiteTab(model)
    shown = upload(tab, "huge.csv", b"Hs,Tp\n" + b"1.5,8\n" * (MAX_CSV_BYTES // 6 + 1))
    assert f"more than the {MAX_CSV_BYTES / 1e6:.0f} MB allowed" in shown and model.site == "NAWC24"


def test_upload_is_parsed_in_the_worker_not_in_the_callback(model):
    tab = SiteTab(model)
    tab.upload.param.update(filename="ok.csv", value=csv_text().encode())
    assert "Checking ok.csv" in tab.upload_msg.object and model.site == "NAWC24"  # nothing parsed yet
    model.jobs.wait(CSV_KEY, 30)
    model.pump()
    assert model.site == "csv:ok"


@pytest.mark.skipif(not hasattr(sites, "CSV_HS_MAX"), reason="wecviz.sites.CSV_HS_MAX (the CLI's Hs bound) not here yet")
def test_absurd_hs_is_refused_with_the_librarys_bound(model):
    tab = SiteTab(model)
    shown = html.unescape(upload(tab, "tsunami.csv", csv_text(hs=1e6).encode()))
    assert "Not loaded: tsunami.csv" in shown and "Hs" in shown and model.site == "NAWC24"


# --------------------------------------------------------------------------- Optimise tab
@pytest.fixture
def opt(model) -> OptimiseTab:
    return OptimiseTab(GASession(evaluator_factory=evaluator_factory(), method="ms-mbe"), model)


@pytest.mark.parametrize("name, value, allowed", [
    ("heave_limit", 0.0, "0.01–100 or blank (off)"), ("heave_limit", -3.0, "0.01–100 or blank (off)"),
    ("pop_size", 0, "4–400"), ("pop_size", 100000, "4–400"), ("n_gen", 0, "1–1000")])
def test_out_of_range_ga_numbers_are_refused_with_their_bounds(opt, name, value, allowed):
    before = getattr(opt.ga, name)
    opt.numbers[name].value = value
    assert getattr(opt.ga, name) == before and opt.numbers[name].value == before  # last good value kept
    msg = html.unescape(opt.settings_msg.object)
    assert "wv-alert" in msg and allowed in msg and f"kept {'off' if before is None else before}" in msg


def test_good_ga_numbers_are_taken_and_the_heave_limit_is_shown(opt):
    opt.numbers["heave_limit"].value = 1.5
    opt.numbers["pop_size"].value = 12
    assert opt.ga.heave_limit == 1.5 and opt.ga.pop_size == 12 and opt.settings_msg.object == ""
    assert "≤ <b>1.5</b>" in opt.uses.object
    opt.numbers["heave_limit"].value = None
    assert opt.ga.heave_limit is None and "no heave limit" in opt.uses.object
    opt.ga.n_gen = 7  # set elsewhere: the box follows
    assert opt.numbers["n_gen"].value == 7


def test_the_tab_shows_the_n_and_beta_the_ga_takes(opt, model):
    model.param.update(n_wecs=7, beta_deg=80.0)
    assert model.design is not None and len(model.design.x) == 7
    uses = opt.uses.object
    assert "n = <b>7</b>" in uses and "β = <b>80°</b>" in uses


def test_best_layout_is_patched_not_rebuilt_and_true_scale(opt):
    ga = opt.ga
    ga.param.update(pop_size=6, n_gen=3, seed=2)
    assert ga.start()
    ga.join(60)
    ga.drain()
    dmap = opt.best.object
    assert isinstance(dmap, hv.DynamicMap) and ga.best_design is not None
    moved = ga.best_design.replace(x=(0.0, *[v + 1.0 for v in ga.best_design.x[1:]]))
    ga.best_design = moved
    assert opt.best.object is dmap  # same figure, new data
    el = dmap[()]
    o = el.opts.get("plot").kwargs
    (x0, x1), (y0, y1) = o["xlim"], o["ylim"]
    assert o["frame_width"] == o["frame_height"] >= 250
    assert math.isclose(x1 - x0, y1 - y0, rel_tol=1e-9)  # equal metres per pixel on both axes
    assert all(x0 < x < x1 for x in moved.x) and all(y0 < y < y1 for y in moved.y)


def test_the_shown_optimise_tab_ends_in_the_final_state():
    from wecviz.dashboard import optimise_tab
    from wecviz.dashboard.session import DashboardSession

    s = DashboardSession(evaluator_factory=evaluator_factory(), method="ms-mbe", auto_exact=False, evaluation="sync")
    s.template()
    s.tabs.active = optimise_tab.TAB
    tab = s.optimise
    s.ga.param.update(pop_size=6, n_gen=3, seed=4)
    tab.start.clicks += 1
    assert tab.start.disabled and not tab.stop.disabled
    s.ga.join(60)
    s.pump()  # the session's periodic callback
    assert "Finished after 3 generations" in tab.status.object and "wv-idle" in tab.status.object
    assert not tab.start.disabled and tab.stop.disabled
    assert isinstance(tab.best.object, hv.DynamicMap)
    s.close()


def test_validation_view_escapes_the_records_strings(tmp_path):
    import json
    import shutil

    from wecviz.dashboard import backend
    from wecviz.dashboard.validation_tab import validation_view

    summary = json.loads((backend.VALIDATION_DIR / "summary.json").read_text())
    summary["site"] = "<b>x</b>"
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    shutil.copy(backend.VALIDATION_DIR / "designs.csv", tmp_path / "designs.csv")
    head = validation_view(tmp_path)[0].object
    assert "<b>x</b>" not in head and "&lt;b&gt;x&lt;/b&gt;" in head
