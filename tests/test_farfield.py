"""Far-field pair terms beyond the surrogates' trained distance, batch memory caps, trust rule."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.special as sp
import torch

from wecviz.conventions import default_omega
from wecviz.hydro.farfield import continuation, hankel0
from wecviz.hydro.mbe import MSTerms, population_chunk
from wecviz.hydro.surrogate import load_default_terms
from wecviz.hydro.trust import fast_path_verdict, surrogate_error, truncation_error
from wecviz.waves import wavenumber

REPO = Path(__file__).resolve().parents[1]
OMEGA = default_omega(60)
PSI = np.array([0.0, 0.8, 1.6, 2.4, 3.1])
FAMILIES = ("pair_cross", "pair_self", "pair_exc")


@pytest.fixture(scope="module")
def terms():
    return load_default_terms()


def corrections(pt, A1, B1, F1):
    """Complex pair corrections per family: cross i A - B/omega, self the same minus A1, B1, exc f - F1."""
    return {"pair_cross": 1j * pt.a_cross - pt.b_cross / OMEGA,
            "pair_self": 1j * (pt.a_self - A1[:, None]) - (pt.b_self - B1[:, None]) / OMEGA,
            "pair_exc": pt.f_self - F1[:, None]}


def rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def test_hankel_series_matches_scipy():
    x = np.linspace(5.0, 3000.0, 5000)
    re, im = hankel0(x, np)
    assert np.max(np.abs(re + 1j * im - sp.hankel1(0, x)) / np.abs(sp.hankel1(0, x))) < 3e-5


def test_continuation_is_one_inside_and_the_hankel_ratio_outside():
    k = wavenumber(OMEGA, 50.0, 9.81)
    Lb = 360.0
    for fam in FAMILIES:
        cr, ci = continuation(fam, k, np.array([[200.0], [Lb]]), np.array(Lb), np.array(0.3), np)
        assert np.array_equal(cr, np.ones_like(cr)) and np.array_equal(ci, np.zeros_like(ci))
    L = 3 * Lb
    h = sp.hankel1(0, k * L) / sp.hankel1(0, k * Lb)
    cp = np.cos(0.7)
    want = {"pair_cross": h, "pair_self": h**2, "pair_exc": h * np.exp(1j * k * (L - Lb) * cp)}
    for fam in FAMILIES:
        cr, ci = continuation(fam, k, np.array(L), np.array(Lb), np.array(cp), np)
        np.testing.assert_allclose(cr + 1j * ci, want[fam], rtol=1e-4)
    # torch: the same numbers and a gradient with respect to the distance
    Lt = torch.tensor(L, dtype=torch.float64, requires_grad=True)
    cr, ci = continuation("pair_cross", torch.as_tensor(k), Lt, torch.tensor(Lb, dtype=torch.float64),
                          torch.tensor(cp), torch)
    np.testing.assert_allclose(cr.detach().numpy() + 1j * ci.detach().numpy(), h, rtol=1e-4)
    cr.sum().backward()
    assert torch.isfinite(Lt.grad) and Lt.grad != 0


@pytest.mark.parametrize("R, D", [(3.0, 0.5), (8.0, 2.0)])
def test_pair_terms_are_continuous_at_the_boundary(terms, R, D):
    Lb = float(terms.distance_boundary("pair_exc", R))
    assert Lb == pytest.approx(float(terms.distance_boundary("pair_cross", R)))
    delta = 1e-4  # m: 3 float32 ulps of L; the genuine change over 2 delta is < 2e-4 of the term
    sides = [terms.pair([R], [D], np.full((1, PSI.size), Lb + s * delta), PSI[None], OMEGA) for s in (-1, 1)]
    single = terms.single([R], [D], OMEGA)
    left, right = (corrections(pt, *single) for pt in sides)
    for fam in FAMILIES:
        assert rel(right[fam], left[fam]) < 1e-3, fam


def test_far_field_against_exact_pair_terms(terms):
    """sm-mbe beyond the boundary vs exact MS pair terms at 1.5 and 3 L_b (R 3 m, D 0.5 m).

    Measured (docs/validation.md): the far-field law applied to exact terms at L_b is within
    0.15 % (cross), 0.3 % (self) and 7 % (exc) of the exact terms at 1.5 and 3 L_b; the surrogate
    keeps its boundary error (cross 2.7 %, self 8 %, exc 17 % of the term, <= 3e-3 of F1), where
    plain clamping of the input grew the cross error to 4.2 % and 6 %.
    """
    R, D = 3.0, 0.5
    Lb = float(terms.distance_boundary("pair_cross", R))
    ms = MSTerms()
    e1, s1 = ms.single([R], [D], OMEGA), terms.single([R], [D], OMEGA)
    exact_b = corrections(ms.pair([R], [D], np.full((1, PSI.size), Lb), PSI[None], OMEGA), *e1)
    k = wavenumber(OMEGA, 50.0, 9.81)
    form_tol = {"pair_cross": 0.003, "pair_self": 0.005, "pair_exc": 0.1}
    sm_tol = {"pair_cross": 0.035, "pair_self": 0.1, "pair_exc": 0.2}
    for factor in (1.5, 3.0):
        L = factor * Lb
        exact = corrections(ms.pair([R], [D], np.full((1, PSI.size), L), PSI[None], OMEGA), *e1)
        sm = corrections(terms.pair([R], [D], np.full((1, PSI.size), L), PSI[None], OMEGA), *s1)
        for fam in FAMILIES:
            cr, ci = continuation(fam, k, np.array(L), np.array(Lb), np.cos(PSI)[None, :, None], np)
            assert rel(exact_b[fam] * (cr + 1j * ci), exact[fam]) < form_tol[fam], (fam, factor)
            assert rel(sm[fam], exact[fam]) < sm_tol[fam], (fam, factor)
        assert np.max(np.abs(sm["pair_exc"] - exact["pair_exc"])) < 4e-3 * np.max(np.abs(e1[2]))


def test_chunked_pair_terms_equal_one_chunk(terms):
    rng = np.random.default_rng(3)
    n = 7
    x, y = rng.uniform(0, 400, (2, n)), rng.uniform(-400, 400, (2, n))
    from wecviz.hydro.mbe import pair_geometry

    _, _, L, psi = pair_geometry(x, y, 0.4)
    R, D = np.array([3.0, 6.0]), np.array([0.5, 2.0])
    whole = terms.pair(R, D, L, psi, OMEGA)
    small = load_default_terms()
    small.chunk_bytes = 1  # one pair column per chunk
    assert small.chunk_rows(OMEGA.size, budget_bytes=small.chunk_bytes) == 1
    parts = small.pair(R, D, L, psi, OMEGA)
    for name in ("a_self", "a_cross", "b_self", "b_cross", "f_self"):
        # float32 networks: a GEMM sums its 64-wide layers in an order that depends on the shape and the CPU
        # (one column per chunk against 42), so the curves agree to round-off of their own size, not per value
        # (a value near a zero crossing has no relative precision): 4e-6 of each curve's largest magnitude,
        # 60 float32 ulps; a chunk mixed up with another pair's would be off by O(1).
        got, want = np.asarray(getattr(parts, name)), np.asarray(getattr(whole, name))
        scale = np.abs(want).max(axis=-1, keepdims=True)
        assert np.all(np.abs(got - want) <= 4e-6 * scale), (name, float((np.abs(got - want) / scale).max()))


def test_chunk_sizes_follow_the_budget(terms):
    rows = terms.chunk_rows(200)
    assert 1000 < rows < 10**5
    assert terms.chunk_rows(400) < rows and terms.chunk_rows(200, per_member=True) < rows
    assert terms.chunk_rows(200, budget_bytes=2 * 64 * 2**20) in (2 * rows, 2 * rows + 1)
    assert population_chunk(5, 200) > 512  # small farms: the evaluator's own chunk of 512 designs applies
    assert population_chunk(100, 200, 6) == 1
    assert population_chunk(60, 200, 6) == 4
    assert population_chunk(50, 200, 6, budget_bytes=10**12) > population_chunk(50, 200, 6)
    with pytest.raises(ValueError, match="coefficient_sets"):
        population_chunk(5, 200, 0)


MEMORY_SCRIPT = """
import sys, tracemalloc, numpy as np
from wecviz.evaluate import FarmEvaluator
from wecviz.learn.truncation import grid_layout
from wecviz.sites import load_site
ev = FarmEvaluator(load_site("N46229"), method="sm-mbe")
def peak_mb(n, P, budget):
    ev.memory_bytes = budget
    x, y = grid_layout(n, 20.0)
    tracemalloc.reset_peak()
    base = tracemalloc.get_traced_memory()[0]
    ev.evaluate_population(np.full(P, 3.0), np.full(P, 0.5), np.repeat(x[None], P, 0), np.repeat(y[None], P, 0),
                           np.full((P, n), 5e5), np.full((P, n), -5e3))
    return (tracemalloc.get_traced_memory()[1] - base) / 2**20
tracemalloc.start()
peak_mb(30, 1, 2**40)  # models loaded, caches warm
print(peak_mb(30, 8, 64 * 2**20), peak_mb(30, 8, 2**40))
"""


def test_population_memory_is_capped():
    """Eight 30-device designs (spread on, 200 frequencies) within a 64 MB population budget.

    The budget gives chunks of 2 designs; the same population in one chunk (no cap) needs
    several times more. The peak is that of the traced (numpy and Python) allocations, which,
    unlike the process's peak RSS, does not depend on what ran before. RSS, measured by hand: at
    N = 100 with the default 0.5 GB budget, 3 designs grow the peak RSS by 345 MB (608 MB in one chunk).
    """
    out = subprocess.run([sys.executable, "-c", MEMORY_SCRIPT], capture_output=True, text=True, cwd=REPO,
                         timeout=300, check=True)
    capped, uncapped = (float(v) for v in out.stdout.split())  # peak numpy/Python allocations (tracemalloc), MB
    assert capped < 64, (capped, uncapped)
    assert uncapped > 2 * capped, (capped, uncapped)


def test_trust_rule_covers_the_measurements():
    data = json.loads((REPO / "data" / "validation" / "mbe_truncation.json").read_text())
    rows = data["table"]
    assert {r["n"] for r in rows} >= {5, 10, 20, 40} and len({r["pitch_m"] for r in rows}) >= 2
    for r in rows:
        R = data["radius_m"]
        assert abs(r["ms-mbe_error"]) <= truncation_error(r["n"], r["pitch_m"], R), r
        sm = fast_path_verdict(r["n"], r["pitch_m"], R, "sm-mbe")
        assert abs(r["sm-mbe_error"]) <= sm.estimated_error, r
    # 64 vs 200 frequencies: the same relative error
    by = {(r["n"], r["pitch_m"], r["omega_points"]): r for r in rows}
    pairs = [(v, by[(n, p, 200)]) for (n, p, pts), v in by.items() if pts == 64 and (n, p, 200) in by]
    assert len(pairs) >= 4
    for a, b in pairs:
        assert abs(a["ms-mbe_error"] - b["ms-mbe_error"]) < 2e-5 and abs(a["sm-mbe_error"] - b["sm-mbe_error"]) < 2e-5


def test_trust_verdicts_and_errors():
    close = fast_path_verdict(40, 20.0, 3.0, "ms-mbe")
    assert not close.trusted and close.estimated_error > 0.02 and "check with MS" in close.message
    spread = fast_path_verdict(10, 80.0, 3.0, "sm-mbe")
    assert spread.trusted and spread.estimated_error < 0.01 and not spread.extrapolated
    assert spread.estimated_error == pytest.approx(spread.truncation_error + spread.surrogate_error)
    big = fast_path_verdict(100, 80.0, 3.0)
    assert big.extrapolated and "extrapolated" in big.message
    assert truncation_error(1, 0.0, 3.0) == 0.0 and fast_path_verdict(1, 0.0, 3.0, "ms-mbe").trusted
    assert surrogate_error(5, 9.0) > surrogate_error(5, 3.0)
    assert fast_path_verdict(100, 7.0, 3.0, "ms").trusted
    with pytest.raises(ValueError, match="min_spacing_m"):
        fast_path_verdict(5, 5.0, 3.0)
    with pytest.raises(ValueError, match="tolerance"):
        fast_path_verdict(5, 30.0, 3.0, tolerance=2.0)
    with pytest.raises(ValueError, match="method"):
        fast_path_verdict(5, 30.0, 3.0, method="bem")
