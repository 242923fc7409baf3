"""``wecviz bench browser`` plumbing and the load test's memory criterion (no browser needed)."""

from __future__ import annotations

import pytest

from wecviz import bench
from wecviz.bench import browser


def test_browser_section_is_registered_with_its_options():
    sec = bench.SECTIONS["browser"]
    assert sec.func is browser.bench_browser and sec.options == ("against", "wecs", "repeats")


@pytest.mark.parametrize("wecs", [6, 20, 50])
def test_a_large_farm_opens_through_the_link_and_its_cells_are_feasible(wecs):
    from urllib.parse import parse_qs, urlsplit

    from wecviz.dashboard.export import design_from_query

    design, cells = browser.grid_farm(wecs)
    assert design.n == wecs and len(cells) >= 2
    assert all(browser.moved(design, cell).violations() == [] for cell in cells)
    url = browser.page_url("http://localhost:5006/app", wecs)
    context, opened, problem = design_from_query(parse_qs(urlsplit(url).query))
    assert problem == "" and opened == design and context["method"] == "sm-mbe"
    assert browser.page_url("http://localhost:5006/app", 5) == "http://localhost:5006/app"
    assert browser.targets_s(wecs)["drag"] == 0.5 and browser.targets_s()["drag"] == 0.25


def test_the_drag_spots_of_the_50_wec_grid_change_the_p_v_card_each_time():
    from wecviz.dashboard import backend
    from wecviz.dashboard.layout_tab import _fmt

    wec, (a, b) = browser.drag_spots(50)
    design, cells = browser.grid_farm(50)
    assert wec == 49 and {a, b} <= set(cells)
    ev = backend.evaluator("NAWC24", "hist", "sm-mbe", spread=False)
    shown = [_fmt(ev.evaluate(d).p_v_kw_per_m3) for d in (design, browser.moved(design, a), browser.moved(design, b))]
    assert shown[0] != shown[1] != shown[2]


def test_bench_browser_checks_wecs_and_repeats_before_starting():
    with pytest.raises(ValueError, match=r"wecs: .* \[5, 50\]"):
        browser.bench_browser(wecs=51)
    with pytest.raises(ValueError, match="repeats"):
        browser.bench_browser(repeats=0)


def test_wecs_is_refused_for_other_sections(capsys):
    from wecviz.cli import main

    assert main(["bench", "hydro", "--wecs", "50"]) == 2
    assert "--wecs: only with the browser section" in capsys.readouterr().err


def test_against_is_refused_for_sections_that_do_not_take_it():
    with pytest.raises(ValueError, match=r"against: only for the section\(s\) \['browser'\]"):
        bench.run(["hydro"], against="/tmp/elsewhere")


def test_against_must_be_a_checkout_with_app_py(tmp_path):
    with pytest.raises(ValueError, match="against: .* is not a checkout with app.py"):
        browser.bench_browser(quick=True, against=str(tmp_path))


def test_side_by_side_table_gives_median_range_and_target_per_checkout():
    samples = {lab: {k: [] for k in browser.LABELS} for lab in ("base", "new")}
    samples["base"]["drag"] = [1.0, 3.0, 2.0]
    samples["new"]["drag"] = [0.2]
    samples["new"]["warm_wall"] = [2.5]
    table = browser.side_by_side(samples)
    drag_row = next(line for line in table.splitlines() if line.startswith("| drag"))
    assert drag_row == ("| drag (mouse-up) -> p_v card | <= 0.25 s | 2.00 s (1.00-3.00, n = 3) "
                        "| 0.20 s (0.20-0.20, n = 1) |")
    harness_row = next(line for line in table.splitlines() if line.startswith("| warm page load, harness"))
    assert harness_row == "| warm page load, harness clock | - | - | 2.50 s (2.50-2.50, n = 1) |"  # no target
    assert table.count("\n") == 1 + len(browser.LABELS)


def test_memory_plateau_is_judged_against_round_3():
    from wecviz.dashboard.loadtest import plateau

    assert plateau([100.0, 200.0]) == {"growth_after_round_3": None, "plateau": None}
    flat = plateau([100.0, 300.0, 400.0, 410.0, 405.0, 419.0])
    assert flat["plateau"] is True and flat["growth_after_round_3"] == pytest.approx(0.0475)
    growing = plateau([100.0, 300.0, 400.0, 410.0, 430.0])
    assert growing["plateau"] is False and growing["growth_after_round_3"] == pytest.approx(0.075)


def test_memory_table_lists_every_round_and_the_verdict():
    from wecviz.dashboard.loadtest import memory_table, plateau

    rounds = [{"round": i + 1, "sessions_ok": 4, "sessions": 4, "ga_finished": 4, "rss_mib_after": 400.0 + 10 * i,
               "rss_mib_after_with_children": 600.0, "rss_mib_peak": 700.0} for i in range(4)]
    out = {"rounds": rounds} | plateau([r["rss_mib_after"] for r in rounds])
    lines = memory_table(out).splitlines()
    assert lines[2] == "| 1 | 4/4 | 4 | 400 | 600 | 700 |" and lines[5].startswith("| 4 |")
    assert lines[-1] == "Growth after round 3: +2.4 % (plateau: yes, criterion <= 5 %)."


def test_each_checkout_is_served_with_the_flags_its_readme_gives(tmp_path):
    """The bench and the browser tests run `panel serve app.py` as the README says (this one: --warm --reuse-sessions warm)."""
    from wecviz.dashboard.loadtest import REPO, PanelServer, readme_serve_flags

    assert readme_serve_flags(REPO) == ("--warm", "--reuse-sessions", "warm")
    (tmp_path / "README.md").write_text("```bash\npython -m pip install -e . && panel serve app.py\n```\n")
    assert readme_serve_flags(tmp_path) == ()
    (tmp_path / "README.md").write_text("run: panel serve app.py --warm --num-procs 2 && echo done\n")
    assert readme_serve_flags(tmp_path) == ("--warm", "--num-procs", "2")
    assert readme_serve_flags(tmp_path / "missing") == ()
    assert PanelServer(REPO, extra=("--dev",)).extra == ("--warm", "--reuse-sessions", "warm", "--dev")
