"""Many-body expansion: exact for one and two bodies, formula checks, torch path, 5-body error."""

import math

import numpy as np
import pytest
import torch

from wecviz.design import PRESCRIBED_LAYOUTS
from wecviz.hydro.interaction import solve_array
from wecviz.hydro.mbe import MSTerms, PairTerms, assemble, pair_geometry
from wecviz.waves import wavenumber

OMEGA = np.array([0.5, 0.9, 1.4])
R, D = 3.0, 1.0


def rel(a, b):
    return np.abs(np.asarray(a) - np.asarray(b)).max() / np.abs(np.asarray(b)).max()


@pytest.fixture(scope="module")
def terms():
    return MSTerms()


def test_mbe_equals_ms_for_one_and_two_bodies(terms):
    for x, y, beta in (([4.0], [-2.0], 0.7), ([5.0, 30.0], [2.0, 21.0], 0.3), ([0.0, -10.0], [0.0, 25.0], -2.5)):
        hc = solve_array(R, D, np.array(x), np.array(y), OMEGA, beta=beta)  # its own automatic truncation
        A, B, F = assemble(terms, np.array([R]), np.array([D]), np.array([x]), np.array([y]), beta, OMEGA)
        assert rel(A[0], hc.added_mass) < 1e-10
        assert rel(B[0], hc.radiation_damping) < 1e-10
        assert rel(F[0], hc.excitation_force) < 1e-10


def test_pair_cache_and_symmetries(terms):
    L = 23.0
    before = terms.pair_solves
    pt = terms.pair([R], [D], [[L, L, L]], [[0.4, -0.4, 0.4 - math.pi]], OMEGA)
    assert terms.pair_solves == before + 1  # mirror and partner symmetries: one solve serves all three
    np.testing.assert_allclose(pt.f_self[0, 0], pt.f_self[0, 1], rtol=1e-12)
    # the third entry came from the partner of the first solve: check it against a direct solve at psi - pi
    hc = solve_array(R, D, np.array([0.0, L]), np.array([0.0, 0.0]), OMEGA, beta=0.4 - math.pi,
                     truncation=terms.pair_truncation(R, D, OMEGA, L))
    assert rel(pt.f_self[0, 2], hc.excitation_force[:, 0]) < 1e-10
    np.testing.assert_allclose(pt.a_cross[0, 0], hc.added_mass[:, 0, 1], rtol=1e-10)
    terms.pair([R], [D], [[L]], [[0.4]], OMEGA)
    assert terms.pair_solves == before + 1  # warm cache


class SyntheticTerms:
    """Analytic one- and two-body terms (torch or numpy) to check the assembly formula."""

    def single(self, radius, draft, omega):
        lib = torch if isinstance(radius, torch.Tensor) else np
        w = lib.as_tensor(omega) if lib is torch else np.asarray(omega)
        A1 = 1e4 * radius[:, None] ** 2 * (1 + 0 * w)
        B1 = 1e3 * radius[:, None] * w
        F1 = (1e5 * draft[:, None] + 0j) * lib.exp(-1j * w)
        return A1, B1, F1

    def pair(self, radius, draft, distance, psi, omega):
        lib = torch if isinstance(distance, torch.Tensor) else np
        w = lib.as_tensor(omega) if lib is torch else np.asarray(omega)
        A1, B1, F1 = self.single(radius, draft, omega)
        L = distance[..., None]
        return PairTerms(a_self=A1[:, None] + 1e5 / L, a_cross=-1e5 / L * lib.cos(w * L / 10),
                         b_self=B1[:, None] + 1e3 / L, b_cross=1e4 / L * lib.sin(w * L / 10),
                         f_self=F1[:, None] * (1 + 0.3 * lib.cos(psi[..., None]) / L * lib.exp(1j * w * L / 10)))


def test_assembly_formula_on_synthetic_terms():
    x = np.array([[0.0, 30.0, 10.0], [0.0, -20.0, 40.0]])
    y = np.array([[0.0, 5.0, -25.0], [0.0, 30.0, 12.0]])
    radius, draft, beta = np.array([2.0, 3.0]), np.array([1.0, 2.0]), 0.35
    A, B, F = assemble(SyntheticTerms(), radius, draft, x, y, beta, OMEGA)
    k = wavenumber(OMEGA, 50.0)
    for P in range(2):
        A1, _B1, F1 = SyntheticTerms().single(radius[P:P + 1], draft[P:P + 1], OMEGA)
        for p in range(3):
            expected_app, expected_fp = A1[0].copy(), F1[0].copy()
            for q in range(3):
                if q == p:
                    continue
                L = math.hypot(x[P, q] - x[P, p], y[P, q] - y[P, p])
                psi = beta - math.atan2(y[P, q] - y[P, p], x[P, q] - x[P, p])
                expected_app += 1e5 / L
                expected_fp += F1[0] * 0.3 * math.cos(psi) / L * np.exp(1j * OMEGA * L / 10)
                np.testing.assert_allclose(A[P, :, p, q], -1e5 / L * np.cos(OMEGA * L / 10), rtol=1e-12)
            np.testing.assert_allclose(A[P, :, p, p], expected_app, rtol=1e-12)
            phase = np.exp(1j * k * (x[P, p] * math.cos(beta) + y[P, p] * math.sin(beta)))
            np.testing.assert_allclose(F[P, :, p], expected_fp * phase, rtol=1e-12)
    np.testing.assert_allclose(A, A.swapaxes(-1, -2), rtol=1e-14)
    np.testing.assert_allclose(B, B.swapaxes(-1, -2), rtol=1e-14)


def test_assembly_in_torch_matches_numpy_and_has_gradients():
    x = np.array([[0.0, 30.0, 10.0]])
    y = np.array([[0.0, 5.0, -25.0]])
    A, B, F = assemble(SyntheticTerms(), np.array([2.0]), np.array([1.0]), x, y, 0.2, OMEGA)
    xt = torch.tensor(x, requires_grad=True)
    At, Bt, Ft = assemble(SyntheticTerms(), torch.tensor([2.0]), torch.tensor([1.0]), xt, torch.tensor(y), 0.2, OMEGA)
    np.testing.assert_allclose(At.detach().numpy(), A, rtol=1e-13)
    np.testing.assert_allclose(Bt.detach().numpy(), B, rtol=1e-13)
    np.testing.assert_allclose(Ft.detach().numpy(), F, rtol=1e-13)
    (At.sum() + Ft.abs().sum()).backward()
    assert torch.all(torch.isfinite(xt.grad)) and torch.any(xt.grad[0, 1:] != 0)


def test_pair_geometry_angles():
    p, q, L, psi = pair_geometry(np.array([[0.0, 0.0]]), np.array([[0.0, 10.0]]), 0.0)
    assert list(p) == [0, 1] and list(q) == [1, 0]
    np.testing.assert_allclose(L, [[10.0, 10.0]])
    np.testing.assert_allclose(psi, [[-math.pi / 2, math.pi / 2]])


def test_five_body_mbe_truncation_error_is_within_the_stated_bound(terms):
    # near-symmetrical layout, R = 3 m, D = 1 m (gap >= 24 m); measured on the full grid in docs/dynamics.md
    x, y = (np.array(v) for v in PRESCRIBED_LAYOUTS["near-symmetrical"])
    hc = solve_array(R, D, x, y, OMEGA, beta=0.0)
    A, B, F = assemble(terms, np.array([R]), np.array([D]), x[None], y[None], 0.0, OMEGA)
    A1, B1, F1 = terms.single([R], [D], OMEGA)
    dA = np.abs(A[0] - hc.added_mass).max(axis=(1, 2)) / A1[0]
    dB = np.abs(B[0] - hc.radiation_damping).max(axis=(1, 2)) / B1[0]
    dF = np.abs(F[0] - hc.excitation_force).max(axis=1) / np.abs(F1[0])
    assert dA.max() < 0.02 and dB.max() < 0.05 and dF.max() < 0.05
    assert dA.max() > 1e-6  # the expansion is not exact for five bodies


def test_providers_single_layout_coefficients_match_the_solver():
    from wecviz.conventions import Environment
    from wecviz.hydro.providers import get_provider

    x, y = np.array([0.0, 24.0]), np.array([0.0, 7.0])
    hc = solve_array(R, D, x, y, OMEGA, beta=0.2)
    for name in ("ms", "ms-mbe"):
        c = get_provider(name).coefficients(R, D, x, y, OMEGA, 0.2, env=Environment())
        assert rel(c.added_mass, hc.added_mass) < 1e-10 and rel(c.excitation_force, hc.excitation_force) < 1e-10
    with pytest.raises(ValueError, match="env"):
        get_provider("ms").coefficients(R, D, x, y, OMEGA, 0.2, env=Environment(depth=30.0))
