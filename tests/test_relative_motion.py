"""Relative heave (heave minus the incident wave at the device), PTO stroke and their constraint (issue 15)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from fakes import analytic_evaluator

from wecviz.cli import main
from wecviz.design import FarmDesign
from wecviz.evaluate import ClimateGrid, FarmEvaluator
from wecviz.hydro.interaction import wave_field
from wecviz.metrics import RELATIVE_HEAVE_LIMIT, emergence_probability
from wecviz.optimize.problems import FarmProblem
from wecviz.waves import incident_elevation, wavenumber

SIG = 4 * math.sqrt(0.5)  # 4 sqrt(m0) of a unit-amplitude regular wave (m)


@pytest.fixture(scope="module")
def ms():
    return FarmEvaluator(None, method="ms")


def one_body(x: float = 0.0, y: float = 0.0, damping: float = 1.0, stiffness: float = 0.0) -> FarmDesign:
    return FarmDesign(1.0, 0.5, (x,), (y,), (damping,), (stiffness,))


def test_incident_elevation_is_the_incident_part_of_the_wave_field():
    x, y, beta, w = np.array([[0.0, 40.0, -25.0]]), np.array([[0.0, 10.0, 60.0]]), 0.4, 0.9
    eta = incident_elevation(np.array([w]), x, y, beta)
    assert eta.shape == (1, 1, 3)
    k = wavenumber(w, 50.0)
    np.testing.assert_allclose(eta[0, 0], np.exp(1j * k * (x[0] * math.cos(beta) + y[0] * math.sin(beta))), rtol=1e-14)
    field = wave_field(1.0, 0.5, [200.0], [0.0], w, beta, [0.0], x[0], y[0], parts="incident")
    np.testing.assert_allclose(eta[0, 0], field, rtol=1e-12)


def test_free_floating_body_follows_a_long_wave(ms):
    """K = 0, B small: the body rides the surface, so the relative heave tends to 0 as the wave lengthens."""
    ratios = [ms.evaluate_regular(one_body(), w).device_max_significant_relative_heave_m[0] / SIG
              for w in (0.4, 0.2, 0.1)]
    assert ratios[0] > ratios[1] > ratios[2] and ratios[2] < 0.005
    # the heave itself stays at the wave amplitude: only the relative metric goes to 0
    assert ms.evaluate_regular(one_body(), 0.1).device_max_significant_heave_m[0] == pytest.approx(SIG, rel=1e-3)


def test_relative_heave_does_not_depend_on_where_the_lone_body_sits(ms):
    """The incident wave is phased at the device: moving a lone body changes the phase of xi, not |xi - eta|."""
    here = ms.evaluate_regular(one_body(damping=2e4), 0.8)
    there = ms.evaluate_regular(one_body(137.0, -41.0, damping=2e4), 0.8)
    assert here.device_max_significant_relative_heave_m[0] > 0.1
    assert there.device_max_significant_relative_heave_m[0] == pytest.approx(
        here.device_max_significant_relative_heave_m[0], rel=1e-9)


def test_body_held_fixed_sees_the_incident_amplitude(ms):
    held = ms.evaluate_regular(one_body(30.0, 5.0, stiffness=1e13), 0.8)
    assert held.device_max_significant_heave_m[0] < 1e-6
    assert held.device_max_significant_relative_heave_m[0] == pytest.approx(SIG, rel=1e-6)
    assert held.max_significant_relative_heave_over_draft == pytest.approx(SIG / 0.5, rel=1e-6)


def test_stroke_identities_and_the_population_path():
    """Fixed-reference PTO: stroke = heave; the GA's path gives the same motion metrics as one design."""
    ev = analytic_evaluator()
    d = FarmDesign.from_layout("near-symmetrical", radius=2.0, draft=1.0, pto_damping=1e5, pto_stiffness=-1e4)
    m = ev.evaluate(d)
    assert m.max_significant_pto_stroke_m == pytest.approx(m.device_max_significant_heave_m.max(), rel=1e-14)
    assert m.max_significant_pto_stroke_m == pytest.approx(m.max_significant_heave_over_draft * d.draft, rel=1e-14)
    mask = m.sea_state_probability >= 1 / 8760
    np.testing.assert_allclose(m.device_max_significant_relative_heave_m,
                               m.significant_relative_heave_m[mask].max(axis=0), rtol=1e-12)
    assert m.max_significant_relative_heave_over_draft == pytest.approx(
        m.device_max_significant_relative_heave_m.max() / d.draft, rel=1e-14)
    assert abs(m.max_significant_relative_heave_over_draft - m.max_significant_heave_over_draft) > 1e-3
    pop = ev.evaluate_population([d.radius], [d.draft], [d.x], [d.y], [d.pto_damping], [d.pto_stiffness])
    for name in ("max_significant_relative_heave_over_draft", "max_significant_pto_stroke_m"):
        assert getattr(pop, name)[0] == pytest.approx(getattr(m, name), rel=1e-10), name
    data = m.to_dict()
    assert data["max_significant_pto_stroke_m"] == pytest.approx(m.max_significant_pto_stroke_m)
    assert np.shape(data["significant_relative_heave_m"]) == np.shape(m.significant_relative_heave_m)
    assert "max_significant_relative_heave_over_draft" in m.to_xarray()


def test_regular_stroke_is_the_heave_amplitude(ms):
    m = ms.evaluate_regular(one_body(damping=2e4), 0.8)
    assert m.max_significant_pto_stroke_m == pytest.approx(m.device_max_significant_heave_m[0], rel=1e-14)
    assert m.max_significant_pto_stroke_m == pytest.approx(m.max_significant_heave_over_draft * 0.5, rel=1e-14)


def test_relative_heave_constraint_switches_feasibility():
    ev = analytic_evaluator()
    rng = np.random.default_rng(4)
    loose = FarmProblem(ev, "II", relative_heave_limit=1e6)
    X = loose.xl + rng.random((40, loose.n_var)) * (loose.xu - loose.xl)
    ok = np.all(loose.geometric_constraints(X) <= 0, axis=1)
    assert ok.sum() >= 5
    col = loose.constraint_names.index("relative_heave_over_draft")
    assert loose.evaluate_metrics(X[ok])["G"][:, col].max() <= 0
    tight = FarmProblem(ev, "II", relative_heave_limit=1e-3, heave_limit=1e6)
    assert tight.constraint_names[-2:] == ("heave_over_draft", "relative_heave_over_draft")
    out = tight.evaluate_metrics(X[ok])
    assert np.all(out["G"][:, -1] > 0) and np.all(out["G"][:, -2] <= 0)
    for i, x in enumerate(X[ok][:3]):
        m = ev.evaluate(tight.to_design(x))
        assert out["G"][i, -1] == pytest.approx(m.max_significant_relative_heave_over_draft - 1e-3, rel=1e-10)
    with pytest.raises(ValueError, match="relative_heave_limit"):
        FarmProblem(ev, "II", relative_heave_limit=0.0)


def test_stroke_constraint_is_the_stroke_minus_the_limit():
    ev = analytic_evaluator()
    problem = FarmProblem(ev, "II", stroke_limit_m=0.5, relative_heave_limit=1e6)
    assert problem.constraint_names[-2:] == ("relative_heave_over_draft", "pto_stroke")
    x = problem.encode(FarmDesign.from_layout("near-symmetrical", radius=2.0, draft=1.0, pto_damping=1e5,
                                              pto_stiffness=-1e4))
    G = problem.evaluate_metrics(x[None])["G"][0]
    assert G[-1] == pytest.approx(ev.evaluate(problem.to_design(x)).max_significant_pto_stroke_m - 0.5, rel=1e-10)
    with pytest.raises(ValueError, match="stroke_limit_m"):
        FarmProblem(ev, "II", stroke_limit_m=-1.0)


def test_relative_heave_constraint_gradient_by_autograd():
    pytest.importorskip("torch")
    ev = analytic_evaluator()
    ev.differentiable = True
    problem = FarmProblem(ev, "II", relative_heave_limit=2.0)
    x = problem.encode(FarmDesign.from_layout("near-symmetrical", radius=2.0, draft=1.0, pto_damping=1e5,
                                              pto_stiffness=-1e4))
    _, G, _, dG = problem.value_and_grad(x)
    m = ev.evaluate(problem.to_design(x))
    assert G[-1] == pytest.approx(m.max_significant_relative_heave_over_draft - 2.0, rel=1e-9)
    j = problem.variable_names.index("pto_damping")
    step = 1.0
    up = ev.evaluate(problem.to_design(x + step * np.eye(problem.n_var)[j])).max_significant_relative_heave_over_draft
    assert dG[-1, j] == pytest.approx((up - m.max_significant_relative_heave_over_draft) / step, rel=1e-3)


def test_emergence_probability():
    assert float(emergence_probability(1.0)) == pytest.approx(math.exp(-8), rel=1e-14)
    assert float(emergence_probability(0.0)) == 0.0
    assert np.all(np.diff(emergence_probability(np.array([0.5, 1.0, 2.0, 4.0]))) > 0)


def test_evaluate_warns_on_relative_heave_above_the_limit(tmp_path, capsys):
    path = tmp_path / "d.json"
    path.write_text(json.dumps({"radius": 1.0, "draft": 0.5, "x": [0.0], "y": [0.0], "pto_damping": 1.0,
                                "pto_stiffness": 1e9}))
    assert main(["evaluate", str(path), "--regular", "0.8", "--method", "ms", "--allow-infeasible", "--json"]) == 0
    held = json.loads(capsys.readouterr().out)
    assert held["max_significant_relative_heave_over_draft"] > RELATIVE_HEAVE_LIMIT
    assert len(held["warnings"]) == 1 and "relative heave / draft" in held["warnings"][0]
    path.write_text(json.dumps({"radius": 1.0, "draft": 0.5, "x": [0.0], "y": [0.0], "pto_damping": 1.0,
                                "pto_stiffness": 0.0}))
    assert main(["evaluate", str(path), "--regular", "0.3", "--method", "ms", "--json"]) == 0
    riding = json.loads(capsys.readouterr().out)
    assert riding["max_significant_relative_heave_over_draft"] < RELATIVE_HEAVE_LIMIT and riding["warnings"] == []
    assert main(["evaluate", str(path), "--regular", "0.3", "--method", "ms"]) == 0
    assert "WARNING" not in capsys.readouterr().out


def test_optimize_rejects_a_bad_relative_heave_limit(capsys):
    assert main(["optimize", "--relative-heave-limit", "-1", "--no-progress"]) == 2
    assert "--relative-heave-limit" in capsys.readouterr().err
    assert main(["optimize", "--stroke-limit", "0", "--no-progress"]) == 2
    assert "--stroke-limit" in capsys.readouterr().err


def test_wall_check_agrees_for_a_small_body_and_sees_diffraction_on_a_large_one(ms):
    """Exact MS surface at the wall: equal to the incident-wave metric when k0 R is small, larger when not."""
    small = one_body(stiffness=1e13)
    long_wave = ClimateGrid.regular_wave(0.3)  # k0 R = 0.01
    metric = ms.evaluate_regular(small, 0.3).device_max_significant_relative_heave_m
    np.testing.assert_allclose(ms.wall_relative_heave(small, long_wave, n_points=12), metric, rtol=0.02)
    large = FarmDesign(4.0, 1.0, (0.0,), (0.0,), (1.0,), (1e13,))
    short_wave = ClimateGrid.regular_wave(1.5)  # k0 R = 0.92: standing wave on the weather side
    metric = ms.evaluate_regular(large, 1.5).device_max_significant_relative_heave_m[0]
    assert metric == pytest.approx(SIG, rel=1e-6)
    assert ms.wall_relative_heave(large, short_wave, n_points=12)[0] > 1.2 * metric
