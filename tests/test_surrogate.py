"""SM-MBE surrogates: safe loading, shapes and spread, batching, gradients, accuracy vs MS."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from wecviz.conventions import Environment, default_omega
from wecviz.hydro.surrogate import (
    COMPLEX,
    DEFAULT_MODEL_DIR,
    FAMILIES,
    N_INPUTS,
    Committee,
    SurrogateLoadError,
    SurrogateModels,
    SurrogateTerms,
    excitation_from_targets,
    load_default_terms,
    load_models,
    pair_targets,
    radiation_from_targets,
    save_models,
    scale_inputs,
    single_targets,
    spline_matrix,
)
from wecviz.learn.training_data import OMEGA_TRAIN, PlantTask, solve_task
from wecviz.waves import wavenumber

OMEGA = np.linspace(0.3, 2.0, 16)


def _random_models(members: int = 3, hidden: int = 8, nw: int = 16, seed: int = 0) -> SurrogateModels:
    gen = torch.Generator().manual_seed(seed)
    committees = {}
    for name in FAMILIES:
        n_in, n_out = N_INPUTS[name], (2 if COMPLEX[name] else 1) * nw
        sizes = [n_in, hidden, n_out]
        W = [torch.randn(members, a, b, generator=gen) * 0.3 for a, b in zip(sizes[:-1], sizes[1:])]
        b = [torch.randn(members, 1, s, generator=gen) * 0.1 for s in sizes[1:]]
        committees[name] = Committee(W, b, torch.full((n_in,), -1.0), torch.full((n_in,), 6.0),
                                     torch.zeros(n_out), torch.full((n_out,), 0.05))
    return SurrogateModels(committees, np.linspace(0.3, 2.0, nw), {"note": "random test weights"})


@pytest.fixture()
def model_dir(tmp_path):
    save_models(_random_models(), tmp_path / "m")
    return tmp_path / "m"


# --- safe loading -----------------------------------------------------------------------------


def test_roundtrip_and_weights_are_safetensors(model_dir):
    models = load_models(model_dir)
    assert set(models.committees) == set(FAMILIES)
    assert models.members == 3
    raw = (model_dir / "surrogate.safetensors").read_bytes()
    header_len = int.from_bytes(raw[:8], "little")
    header = json.loads(raw[8:8 + header_len])  # safetensors: a JSON header, no pickle opcodes
    assert "pair_exc.W0" in header
    manifest = json.loads((model_dir / "manifest.json").read_text())
    assert manifest["format"] == "wecviz-surrogate/1" and len(manifest["sha256"]) == 64


def test_tampered_weights_give_clear_error(model_dir):
    path = model_dir / "surrogate.safetensors"
    raw = bytearray(path.read_bytes())
    raw[-5] ^= 0xFF
    path.write_bytes(bytes(raw))
    with pytest.raises(SurrogateLoadError, match="SHA-256"):
        load_models(model_dir)


def test_malformed_weights_give_clear_error(model_dir):
    import hashlib

    path = model_dir / "surrogate.safetensors"
    path.write_bytes(b"\x80\x04garbage, e.g. a pickle")
    manifest = json.loads((model_dir / "manifest.json").read_text())
    manifest["sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()  # consistent hash, bad content
    (model_dir / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(SurrogateLoadError, match="not a valid safetensors"):
        load_models(model_dir)


def test_missing_or_wrong_manifest(tmp_path, model_dir):
    with pytest.raises(SurrogateLoadError, match="no surrogate manifest"):
        load_models(tmp_path / "nowhere")
    manifest = json.loads((model_dir / "manifest.json").read_text())
    manifest["format"] = "something-else"
    (model_dir / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(SurrogateLoadError, match="format"):
        load_models(model_dir)
    (model_dir / "manifest.json").write_text("{not json")
    with pytest.raises(SurrogateLoadError, match="malformed JSON"):
        load_models(model_dir)


def test_missing_family_tensor(tmp_path):
    models = _random_models()
    models.committees["pair_cross"].weights[0] = torch.zeros(3, 2, 8)  # wrong input count
    save_models(models, tmp_path / "bad")
    with pytest.raises(SurrogateLoadError, match="pair_cross"):
        load_models(tmp_path / "bad")


# --- shapes, spread, batching, gradients (random weights: structure only) ----------------------


def test_shapes_and_spread(model_dir):
    terms = SurrogateTerms(load_models(model_dir))
    R, D = np.array([1.0, 3.0, 6.0]), np.array([1.0, 2.0, 4.0])
    L = np.array([[15.0, 40.0], [30.0, 200.0], [25.0, 80.0]])
    psi = np.array([[0.0, 1.0], [-2.0, 3.1], [0.5, -0.5]])
    A1, B1, F1 = terms.single(R, D, OMEGA)
    assert A1.shape == B1.shape == F1.shape == (3, OMEGA.size) and np.iscomplexobj(F1)
    pt = terms.pair(R, D, L, psi, OMEGA)
    for name in ("a_self", "a_cross", "b_self", "b_cross", "f_self"):
        assert getattr(pt, name).shape == (3, 2, OMEGA.size)
    sp = terms.spread(R, D, OMEGA, L, psi)
    for name, v in sp.items():
        assert np.all(np.isfinite(v)) and np.all(v >= 0), name
    assert sp["A1"].max() > 0  # distinct members disagree
    members = terms.members()
    assert len(members) == 3
    # the committee mean is the mean of the members (every transform is linear in the outputs)
    a = np.mean([m.single(R, D, OMEGA)[0] for m in members], axis=0)
    np.testing.assert_allclose(a, A1, rtol=1e-5)
    f = np.mean([m.pair(R, D, L, psi, OMEGA).f_self for m in members], axis=0)
    np.testing.assert_allclose(f, pt.f_self, rtol=1e-4, atol=1e-6 * np.abs(pt.f_self).max())
    # the spread is the members' standard deviation
    np.testing.assert_allclose(sp["A1"], np.std([m.single(R, D, OMEGA)[0] for m in members], axis=0, ddof=1),
                               rtol=1e-4)


def test_single_cache_reused_until_cleared(model_dir):
    terms = SurrogateTerms(load_models(model_dir))
    R, D = np.array([1.0, 3.0]), np.array([1.0, 2.0])
    first = terms.single(R, D, OMEGA)
    assert terms.single(R, D, OMEGA)[0] is first[0]  # same plants: the last result is reused
    terms.clear_single_cache()
    again = terms.single(R, D, OMEGA)
    assert again[0] is not first[0]
    np.testing.assert_array_equal(again[0], first[0])


def test_scale_inputs_maps_the_box_to_unit_range_and_clamps():
    lo, hi = torch.tensor([-1.0, 0.0]), torch.tensor([6.0, 2.0])
    x = torch.tensor([[-1.0, 0.0], [6.0, 2.0], [2.5, 1.0], [-9.0, 5.0]])
    np.testing.assert_allclose(scale_inputs(x, lo, hi).numpy(), [[-1, -1], [1, 1], [0, 0], [-1, 1]], atol=1e-7)


def test_batched_equals_per_design(model_dir):
    terms = SurrogateTerms(load_models(model_dir))
    R, D = np.array([0.7, 2.0, 9.0]), np.array([0.6, 1.0, 5.0])
    L = np.array([[12.0, 30.0], [30.0, 100.0], [40.0, 350.0]])
    psi = np.array([[0.0, 1.0], [-2.0, 3.1], [0.5, -0.5]])
    pt = terms.pair(R, D, L, psi, OMEGA)
    for p in range(3):
        one = terms.pair(R[p:p + 1], D[p:p + 1], L[p:p + 1], psi[p:p + 1], OMEGA)
        np.testing.assert_allclose(one.f_self[0], pt.f_self[p], rtol=1e-5, atol=1e-9 * np.abs(pt.f_self).max())
        np.testing.assert_allclose(one.a_cross[0], pt.a_cross[p], rtol=1e-5, atol=1e-9 * np.abs(pt.a_cross).max())
    # the ordered pairs of a layout (radiation evaluated once per unordered pair) == column by column
    from wecviz.hydro.mbe import pair_geometry

    x = np.array([[0.0, 30.0, 10.0, 60.0], [0.0, 25.0, 80.0, 40.0], [0.0, 40.0, 100.0, 20.0]])
    y = np.array([[0.0, 5.0, -40.0, 20.0], [0.0, 30.0, -10.0, -60.0], [0.0, 0.0, 50.0, 90.0]])
    _, _, Lg, pg = pair_geometry(x, y, 0.3)
    full = terms.pair(R, D, Lg, pg, OMEGA)
    for j in range(Lg.shape[1]):
        col = terms.pair(R, D, Lg[:, j:j + 1], pg[:, j:j + 1], OMEGA)
        for name in ("a_self", "b_cross", "f_self"):
            # float32 networks and physics: agreement to float32 round-off of the array's scale
            np.testing.assert_allclose(getattr(col, name)[:, 0], getattr(full, name)[:, j], rtol=1e-5,
                                       atol=1e-6 * np.abs(getattr(full, name)).max())
    # mirror symmetry is built in (psi enters through cos psi)
    mirrored = terms.pair(R, D, L, -psi, OMEGA)
    np.testing.assert_allclose(mirrored.f_self, pt.f_self)


def test_gradients_flow(model_dir):
    terms = SurrogateTerms(load_models(model_dir))
    R = torch.tensor([2.0, 4.0], dtype=torch.float64, requires_grad=True)
    D = torch.tensor([1.0, 2.0], dtype=torch.float64, requires_grad=True)
    L = torch.tensor([[20.0, 60.0], [30.0, 90.0]], dtype=torch.float64, requires_grad=True)
    psi = torch.tensor([[0.3, 2.0], [1.0, -1.0]], dtype=torch.float64, requires_grad=True)
    pt = terms.pair(R, D, L, psi, OMEGA)
    assert isinstance(pt.f_self, torch.Tensor) and pt.f_self.dtype == torch.complex128
    (pt.f_self.abs().sum() + pt.a_cross.sum() / 1e3 + pt.b_self.sum() / 1e3).backward()
    for t in (R, D, L, psi):
        assert t.grad is not None and torch.all(torch.isfinite(t.grad)) and t.grad.abs().sum() > 0
    # numpy in -> numpy out, the same numbers to float32 round-off (numpy's float32 cos and sin outside autograd)
    pn = terms.pair(R.detach().numpy(), D.detach().numpy(), L.detach().numpy(), psi.detach().numpy(), OMEGA)
    np.testing.assert_allclose(pn.f_self, pt.f_self.detach().numpy(), rtol=1e-6)


def test_bad_grid_and_environment(model_dir):
    models = load_models(model_dir)
    terms = SurrogateTerms(models)
    with pytest.raises(ValueError, match="omega"):
        terms.single(np.array([1.0]), np.array([1.0]), np.linspace(0.1, 2.0, 5))
    with pytest.raises(ValueError, match="depth"):
        SurrogateTerms(models, Environment(depth=30.0))
    SurrogateTerms(models, Environment(rho=1000.0))  # rho scales out of the targets


# --- transforms + interpolation vs MS on the 200-point grid (no network involved) ---------------


def test_target_interpolation_vs_ms_200_points():
    """The 64-point training grid + phase-factored targets + cubic spline reproduce MS on 200 points."""
    env = Environment()
    R, D = 5.0, 2.5
    task = PlantTask(0, R, D, (2 * R + 30.0, 350.0), ()).to_dict()
    w2 = default_omega()
    a, b = solve_task(task, OMEGA_TRAIN), solve_task(task, w2)
    n, nw = 2, OMEGA_TRAIN.size
    rep = lambda v: np.repeat(v[None], n, 0)
    t = pair_targets(np.full(n, R), a["distance"], OMEGA_TRAIN, rep(a["A1"]), rep(a["B1"]), rep(a["F1"]),
                     a["a_self"], a["a_cross"], a["b_self"], a["b_cross"], a["psi"], a["f_self"], env)
    S = spline_matrix(OMEGA_TRAIN, w2).T
    k = wavenumber(w2, env.depth, env.g)
    sa, sf = env.rho * math.pi * R**3, env.rho * env.g * math.pi * R**2
    L = a["distance"][:, None]
    dA, dB = radiation_from_targets("pair_self", t["pair_self"][:, :nw] @ S, t["pair_self"][:, nw:] @ S, k, L, w2, sa)
    assert np.abs(dA - (b["a_self"] - b["A1"])).max() < 1e-4 * b["A1"].max()
    assert np.abs(dB - (b["b_self"] - b["B1"])).max() < 1e-3 * b["B1"].max()
    A, B = radiation_from_targets("pair_cross", t["pair_cross"][:, :nw] @ S, t["pair_cross"][:, nw:] @ S, k, L, w2, sa)
    assert np.abs(A - b["a_cross"]).max() < 1e-3 * b["A1"].max()
    assert np.abs(B - b["b_cross"]).max() < 3e-3 * b["B1"].max()
    te = t["pair_exc"]
    f = b["F1"] + excitation_from_targets(te[..., :nw] @ S, te[..., nw:] @ S, k, L[:, :, None],
                                          np.cos(a["psi"])[:, :, None], sf)
    assert np.abs(f - b["f_self"]).max() < 5e-3 * np.abs(b["F1"]).max()
    st = single_targets(np.array([R]), OMEGA_TRAIN, a["A1"][None], a["B1"][None], a["F1"][None], env)
    assert np.abs(st["single_a"] @ S * sa - b["A1"]).max() < 1e-5 * b["A1"].max()


# --- the shipped models against MS (points never trained on) ------------------------------------


@pytest.mark.parametrize("R, D, distances, psi", [(5.3, 2.1, (24.0, 140.0), (0.0, 2.4)),
                                                  (1.7, 3.3, (18.0, 77.0), (1.1, 3.0))])
def test_shipped_models_vs_ms(R, D, distances, psi):
    """Shipped committees vs MS at new points, on a 12-point grid (so the spline interpolation is in).

    Documented held-out RMS errors (docs/surrogates.md) are 0.1-0.8 % of the isolated-body
    values; the bounds here are on the worst frequency of each term at these points.
    """
    assert (DEFAULT_MODEL_DIR / "manifest.json").exists(), "the trained models must ship in data/models"
    terms = load_default_terms()
    w = np.linspace(0.3, 2.0, 12)
    rec = solve_task(PlantTask(0, R, D, distances, psi).to_dict(), w)
    A1, B1, F1 = terms.single(np.array([R]), np.array([D]), w)
    a_ref, b_ref, f_ref = np.abs(rec["A1"]).max(), np.abs(rec["B1"]).max(), np.abs(rec["F1"]).max()
    assert np.abs(A1[0] - rec["A1"]).max() < 0.01 * a_ref
    assert np.abs(B1[0] - rec["B1"]).max() < 0.02 * b_ref
    assert np.abs(F1[0] - rec["F1"]).max() < 0.01 * f_ref
    L = np.array([list(distances)])
    j = [int(np.argmin(np.abs(rec["psi"][0] - p))) for p in psi]  # the stored angles equal to psi
    pt = terms.pair(np.array([R]), np.array([D]), L, np.array([list(psi)]), w)
    for i in range(2):
        assert np.abs((pt.a_self[0, i] - A1[0]) - (rec["a_self"][i] - rec["A1"])).max() < 0.01 * a_ref
        assert np.abs((pt.b_self[0, i] - B1[0]) - (rec["b_self"][i] - rec["B1"])).max() < 0.02 * b_ref
        assert np.abs(pt.a_cross[0, i] - rec["a_cross"][i]).max() < 0.02 * a_ref
        assert np.abs(pt.b_cross[0, i] - rec["b_cross"][i]).max() < 0.03 * b_ref
        assert np.abs((pt.f_self[0, i] - F1[0]) - (rec["f_self"][i, j[i]] - rec["F1"])).max() < 0.03 * f_ref
    # the committee spread is a usable error bar: non-zero and of the order of the error
    sd = terms.spread(np.array([R]), np.array([D]), w, L, np.array([list(psi)]))
    assert 0 < sd["A1"].max() < 0.01 * a_ref


def test_gradients_flow_through_the_sm_mbe_provider():
    from wecviz.hydro.providers import get_provider

    provider = get_provider("sm-mbe")
    R = torch.tensor([3.0, 2.0], dtype=torch.float64, requires_grad=True)
    D = torch.tensor([1.0, 1.5], dtype=torch.float64, requires_grad=True)
    x = torch.tensor([[0.0, 20.0, 40.0], [0.0, 30.0, 15.0]], dtype=torch.float64, requires_grad=True)
    y = torch.tensor([[0.0, 5.0, -12.0], [0.0, 0.0, 40.0]], dtype=torch.float64, requires_grad=True)
    c = provider.batch(R, D, x, y, OMEGA, 0.2)
    assert c.members is not None and len(c.members) == 5  # committee members for the p_v spread
    loss = c.radiation_damping.sum() / 1e4 + c.excitation_force.abs().sum() / 1e5 + c.added_mass.sum() / 1e5
    loss.backward()
    for t in (R, D, x, y):
        assert t.grad is not None and torch.all(torch.isfinite(t.grad))
    assert R.grad.abs().min() > 0 and x.grad[:, 1:].abs().max() > 0
