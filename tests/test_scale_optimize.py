"""Optimisation at scale (issue 14): the grid encoding, ``wecviz optimize --n`` and the evaluate trust line."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fakes import FakeEvaluator, fake_make_evaluator

from wecviz.cli import main
from wecviz.commands.evaluate import fast_path
from wecviz.design import PAPER_BOUNDS, FarmDesign
from wecviz.optimize.grid_encoding import GridEncoding, grid_baseline_layout
from wecviz.optimize.problems import FarmProblem, study_spec
from wecviz.optimize.studies import StudyRequest, study_baseline

DESIGN = "tests/data/design_near_symmetrical.json"


def _layout_violations(design: FarmDesign) -> list[str]:
    return [v.field for v in design.violations() if v.field.startswith(("x[", "y[", "spacing["))]


@pytest.mark.parametrize("n", [2, 5, 20, 50])
def test_every_grid_vector_decodes_to_a_feasible_layout_of_n_devices_in_the_box(n):
    enc = GridEncoding(n)
    lo, hi = (np.array([rng[k] for _, rng in enc.variables]) for k in (0, 1))
    rng = np.random.default_rng(n)
    u = lo + rng.random((300, enc.n_var)) * (hi - lo)
    u[:4] = np.array([lo, hi, (lo + hi) / 2, np.where(np.arange(enc.n_var) % 2, lo, hi)])  # the corners too
    radius = rng.uniform(*PAPER_BOUNDS.radius, 300)
    x, y = enc.positions(u, radius)
    assert x.shape == y.shape == (300, n)
    assert np.all(x[:, 0] == 0.0) and np.all(y[:, 0] == 0.0)
    for i in range(0, 300, 25):
        design = FarmDesign(radius=radius[i], draft=1.0, x=tuple(x[i]), y=tuple(y[i]),
                            pto_damping=(5e5,) * n, pto_stiffness=(-5e3,) * n)
        assert _layout_violations(design) == [], (i, radius[i])
    w = PAPER_BOUNDS.half_width(n)
    assert x.min() >= 0.0 and x.max() <= w and np.abs(y).max() <= w


def test_grid_variables_move_the_layout_as_named():
    enc = GridEncoding(20)
    u = np.zeros(enc.n_var)
    u[0] = 0.5  # a middle column count (u[0] = 0: one column of 20 rows)
    x0, y0 = enc.positions(u, 3.0)
    assert np.ptp(x0) > 0 and np.ptp(y0) > 0
    wide = u.copy()
    wide[1] = 1.0  # largest column pitch
    x1, _ = enc.positions(wide, 3.0)
    assert x1.max() > 2 * x0.max()
    more = u.copy()
    more[0] = 1.0  # most columns: a single row fits 20 devices of R 3 m in a 316 m box
    _, y2 = enc.positions(more, 3.0)
    assert np.ptp(y2) < np.ptp(y0)
    staggered = u.copy()
    staggered[3] = 0.5
    x3, _ = enc.positions(staggered, 3.0)
    assert not np.allclose(x3, x0)


def test_a_box_too_small_for_the_devices_is_a_clear_error():
    with pytest.raises(ValueError, match="radius"):
        GridEncoding(50).positions(np.zeros(GridEncoding(50).n_var), 60.0)
    with pytest.raises(ValueError, match="n:"):
        GridEncoding(1)


def test_grid_problem_has_few_layout_variables_and_only_feasible_individuals():
    spec = study_spec("L")
    problem = FarmProblem(FakeEvaluator(), spec, baseline=study_baseline(spec, 50), layout_encoding="grid")
    assert problem.n_devices == 50 and problem.n_var == 4 + 2 * 49
    X = problem.xl + np.random.default_rng(1).random((40, problem.n_var)) * (problem.xu - problem.xl)
    res = problem.evaluate_metrics(X)
    assert res["evaluated"].all() and np.all(res["G"] <= 0.0)
    assert not problem.supports_autograd()
    with pytest.raises(ValueError, match="grid encoding"):
        problem.encode(problem.baseline)


def test_grid_baseline_is_a_feasible_near_square_grid():
    x, y = grid_baseline_layout(20)
    assert len(set(np.round(x, 6))) == 5  # ceil(sqrt(20)) columns
    design = FarmDesign(radius=3.0, draft=0.5, x=tuple(x), y=tuple(y), pto_damping=(5e5,) * 20,
                        pto_stiffness=(-5e3,) * 20)
    assert design.violations() == []


@pytest.mark.parametrize("value", ["0", "1", "201", "five", "2.5"])
def test_bad_n_exits_2_naming_n_before_the_ga(value, monkeypatch, capsys):
    from wecviz.optimize import studies

    def no_ga(*args, **kwargs):
        raise AssertionError("the GA ran")

    monkeypatch.setattr(studies, "run_study", no_ga)
    assert main(["optimize", "--study", "L", "--n", value, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "--n" in err and "[2, 200]" in err


def test_bad_encoding_exits_2(capsys):
    assert main(["optimize", "--study", "L", "--encoding", "polar"]) == 2
    assert "--encoding" in capsys.readouterr().err
    assert main(["optimize", "--study", "P", "--encoding", "grid"]) == 2
    assert "--encoding" in capsys.readouterr().err


def test_cli_optimize_n20_uses_the_grid_encoding(tmp_path, monkeypatch, capsys):
    from wecviz.optimize import studies

    monkeypatch.setattr(studies, "make_evaluator", fake_make_evaluator())
    rc = main(["optimize", "--study", "LP", "--n", "20", "--pop", "8", "--gens", "2", "--check-method", "none",
               "--out", str(tmp_path), "--json", "--no-progress"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["design"]["x"]) == 20 and out["settings"]["layout_encoding"] == "grid"
    assert "pitch_x" in out["settings"]["variables"]
    assert FarmDesign.from_dict(out["design"]).violations() == []
    assert (tmp_path / "optimize-LP-NAWC24-hist-sm-mbe-n20-grid-pop8-gen2-seed0.json").exists()


def test_study_request_checks_n_devices_and_encoding():
    with pytest.raises(ValueError, match="n_devices"):
        StudyRequest(site="NAWC24", n_devices=1)
    with pytest.raises(ValueError, match="layout_encoding"):
        StudyRequest(site="NAWC24", layout_encoding="hex")


def test_fast_path_verdict_of_a_large_close_farm_advises_ms():
    x, y = grid_baseline_layout(40)
    design = FarmDesign(radius=3.0, draft=0.5, x=tuple(x), y=tuple(y), pto_damping=(5e5,) * 40,
                        pto_stiffness=(-5e3,) * 40)
    verdict = fast_path(design, "sm-mbe")
    assert verdict["trusted"] is False and verdict["estimated_error"] > verdict["tolerance"]
    assert "use --method ms" in verdict["message"] and verdict["min_spacing_m"] == pytest.approx(21.0, abs=1e-3)
    assert fast_path(design, "ms")["trusted"] is True


def test_evaluate_prints_the_trust_line_and_json(capsys):
    assert main(["evaluate", DESIGN, "--site", "NAWC24", "--method", "ms-mbe", "--n-omega", "20"]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if "fast path:" in line]
    assert len(lines) == 1 and "ms-mbe trusted: estimated p_v error" in lines[0]
    assert main(["evaluate", DESIGN, "--site", "NAWC24", "--method", "ms-mbe", "--n-omega", "20", "--json"]) == 0
    verdict = json.loads(capsys.readouterr().out)["fast_path"]
    assert verdict["trusted"] is True and 0 < verdict["estimated_error"] < verdict["tolerance"]
    assert verdict["min_spacing_m"] == pytest.approx(30.0) and verdict["method"] == "ms-mbe"


def test_refine_polishes_a_grid_problem_by_finite_differences():
    from wecviz.optimize.refine import refine

    spec = study_spec("L")
    problem = FarmProblem(FakeEvaluator(), spec, baseline=study_baseline(spec, 20), layout_encoding="grid")
    x0 = (problem.xl + problem.xu) / 2
    res = refine(problem, x0, maxiter=3)
    assert res.gradient == "finite-difference" and res.feasible
    assert res.p_v_refined >= res.p_v_ga
