"""The GA's fast path reuses per-shape workspaces: same results as fresh evaluators, no aliasing."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from wecviz.arrays import Workspace
from wecviz.evaluate import FarmEvaluator
from wecviz.hydro.mbe import pair_geometry
from wecviz.hydro.providers import MBEProvider
from wecviz.hydro.surrogate import (
    TransformBuffers,
    _cos_sin,
    _multiplier,
    _squared,
    _unordered_columns,
    excitation_from_targets,
    load_student_terms,
    radiation_from_targets,
)
from wecviz.learn.validation import design_arrays, random_designs
from wecviz.sites import load_site
from wecviz.waves import wavenumber


def test_workspace_reuses_grows_and_drops_buffers_by_shape():
    ws = Workspace()
    ws.begin((2, 3))
    a = ws.get("x", (4, 5), torch.float32)
    assert a.shape == (4, 5) and ws.nbytes == 80
    assert ws.get("x", (2, 5), torch.float32).data_ptr() == a.data_ptr()  # smaller: the same storage
    bigger = ws.get("x", (8, 5), torch.float32)
    assert ws.nbytes == 160 and bigger.shape == (8, 5)
    ws.begin((2, 3))  # same shape key: kept
    assert ws.get("x", (8, 5), torch.float32).data_ptr() == bigger.data_ptr()
    ws.begin((7, 3))  # a new shape: the last one's buffers are freed
    assert ws.nbytes == 0


@pytest.mark.parametrize("family", ["pair_self", "pair_cross", "pair_exc"])
def test_buffered_transforms_equal_the_allocating_ones_bit_for_bit(family):
    gen = torch.Generator().manual_seed(3)
    P, c, nw = 4, 3, 11
    omega = torch.linspace(0.3, 2.0, nw)
    k = torch.as_tensor(wavenumber(omega.double().numpy(), 50.0, 9.81)).float()
    tr, ti = torch.randn(P, c, nw, generator=gen), torch.randn(P, c, nw, generator=gen)
    L = (10 + 40 * torch.rand(P, c, 1, generator=gen))
    cos_psi = torch.cos(torch.rand(P, c, 1, generator=gen) * 6)
    scale = 1e3 * (1 + torch.rand(P, 1, 1, generator=gen))
    ws = Workspace()
    ws.begin((P, c, nw))
    re, im = torch.empty(P, c, nw), torch.empty(P, c, nw)
    buffers = TransformBuffers.of(ws, (P, c, nw), re, im)
    if family == "pair_exc":
        expected = excitation_from_targets(tr, ti, k, L, cos_psi, scale, torch)
        result = torch.empty(P, c, nw, dtype=torch.complex64)
        got = excitation_from_targets(tr, ti, k, L, cos_psi, scale, torch, out=buffers, result=result)
        assert got.data_ptr() == result.data_ptr() and torch.equal(got, expected)
        return
    expected = radiation_from_targets(family, tr, ti, k, L, omega, scale, torch)
    got = radiation_from_targets(family, tr, ti, k, L, omega, scale, torch, out=buffers)
    assert got[0].data_ptr() == im.data_ptr() and got[1].data_ptr() == re.data_ptr()
    assert all(torch.equal(g, e) for g, e in zip(got, expected))


def test_cos_sin_by_numpy_matches_torch_and_keeps_autograd():
    phase = 300 * torch.rand(7, 5, 33, generator=torch.Generator().manual_seed(4))
    c, s = _cos_sin(phase, torch)  # float32, no autograd: numpy's kernels on the tensor's memory
    torch.testing.assert_close(c, torch.cos(phase), rtol=0, atol=2e-6)
    torch.testing.assert_close(s, torch.sin(phase), rtol=0, atol=2e-6)
    ws = Workspace()
    buffers = TransformBuffers.of(ws, tuple(phase.shape), None, None)
    bc, bs = _cos_sin(phase, torch, buffers)
    assert bc.data_ptr() == buffers.c.data_ptr() and torch.equal(bc, c) and torch.equal(bs, s)
    wanted = phase.clone().requires_grad_()
    gc, _ = _cos_sin(wanted, torch)
    gc.sum().backward()
    torch.testing.assert_close(wanted.grad, -torch.sin(phase))


def test_self_multiplier_is_the_square_of_the_cross_one_inside_and_beyond_the_boundary():
    gen = torch.Generator().manual_seed(5)
    k = torch.as_tensor(wavenumber(np.linspace(0.3, 2.0, 17), 50.0, 9.81)).float()
    L = 10 + 300 * torch.rand(6, 4, 1, generator=gen)
    for boundary in (None, torch.full((6, 1, 1), 150.0)):  # the second: some pairs beyond L_b (far-field law)
        amp, c, s = _multiplier("pair_self", k, L, None, torch, boundary)
        sq_amp, sq_c, sq_s = _squared(*_multiplier("pair_cross", k, L, None, torch, boundary), torch)
        torch.testing.assert_close(sq_amp, amp, rtol=1e-6, atol=0)
        torch.testing.assert_close(sq_c, c, rtol=0, atol=1e-5)
        torch.testing.assert_close(sq_s, s, rtol=0, atol=1e-5)


def test_unordered_columns_map_every_ordered_pair_to_its_unordered_one():
    x, y = np.array([[0.0, 30.0, 10.0, -20.0]]), np.array([[0.0, 5.0, 40.0, 25.0]])
    p, q, L, _ = pair_geometry(x, y, 0.0)
    first, back = _unordered_columns(torch.as_tensor(L))
    assert first.tolist() == [k for k in range(12) if p[k] < q[k]]
    for k in range(12):
        j = int(back[k])
        assert {p[first[j]], q[first[j]]} == {p[k], q[k]}
    L[0, 1] += 1e-9  # L_pq != L_qp: every column evaluated
    assert _unordered_columns(torch.as_tensor(L)) == (slice(None), None)


@pytest.fixture(scope="module")
def student():
    terms = load_student_terms()
    if terms is None:
        pytest.skip("no distilled students shipped")
    return terms


def _evaluator(terms):
    return FarmEvaluator(load_site("N46229"), omega="adaptive", provider=MBEProvider(terms, "sm-mbe", spread=False))


def test_successive_populations_of_other_sizes_match_fresh_evaluators(student):
    populations = [design_arrays(random_designs(n, seed=seed)) for n, seed in ((12, 1), (7, 2), (12, 3))]
    reused = _evaluator(student)
    first = [reused.evaluate_population(*arrays) for arrays in populations]
    kept = [(m.p_v_kw_per_m3.copy(), m.q_factor.copy()) for m in first]
    for arrays, got, (pv, q) in zip(populations, first, kept):
        fresh = _evaluator(load_student_terms()).evaluate_population(*arrays)
        np.testing.assert_array_equal(got.p_v_kw_per_m3, fresh.p_v_kw_per_m3)
        np.testing.assert_array_equal(got.q_factor, fresh.q_factor)
        # the later calls (other populations, same workspace) left the earlier results alone
        np.testing.assert_array_equal(got.p_v_kw_per_m3, pv)
        np.testing.assert_array_equal(got.q_factor, q)


def test_pair_terms_do_not_alias_the_workspace(student):
    omega = np.linspace(0.4, 1.8, 9)
    results = []
    for seed in (4, 5):
        R, D, x, y, _, _ = design_arrays(random_designs(6, seed=seed))
        _, _, L, psi = pair_geometry(x, y, 0.0)
        results.append(student.pair(R, D, L, psi, omega))
    snapshot = [v.copy() for v in results[0].__dict__.values()]
    R, D, x, y, _, _ = design_arrays(random_designs(6, seed=6))
    _, _, L, psi = pair_geometry(x, y, 0.0)
    student.pair(R, D, L, psi, omega)
    assert student.workspace.nbytes > 0
    for before, now in zip(snapshot, results[0].__dict__.values()):
        np.testing.assert_array_equal(before, now)


def test_ga_call_times_counts_each_new_population_and_its_faults(student):
    from wecviz.bench.ga_calls import compare_markdown, ga_call_times

    out = ga_call_times(calls=3, n_designs=4, warmup=1)
    assert len(out["cpu_s"]) == len(out["wall_s"]) == len(out["minflt"]) == 3
    assert 0 < out["cpu_s_best"] <= out["cpu_s_median"] and min(out["minflt"]) >= 0
    table = compare_markdown([{"ref": "this tree", "label": "test"} | out])
    assert table.count("\n") == 2 and f"{1e3 * out['cpu_s_median']:.1f}" in table


def test_a_claimed_workspace_is_not_shared_by_a_second_call():
    ws = Workspace()
    with ws.claimed() as first, ws.claimed() as second:  # e.g. another thread meanwhile: it allocates its own
        assert first is ws and second is None
    with ws.claimed(False) as unwanted:
        assert unwanted is None
    with ws.claimed() as again:
        assert again is ws
