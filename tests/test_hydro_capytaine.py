"""Agreement with Capytaine 3 (independent BEM) for one cylinder and a close pair.

The mesh (600 immersed panels per cylinder) is coarse for CI speed; the tolerances are the
deviations measured at this mesh in the offline mesh study (python -m
wecviz.hydro._capytaine_study, recorded in docs/hydrodynamics.md) with a 1.5x margin. On the
finest mesh of that study (2400 panels) Capytaine is within 0.3-1 % of MS, approaching it.
"""

import numpy as np
import pytest

cpt = pytest.importorskip("capytaine")

from wecviz.hydro._capytaine_study import capytaine_coefficients, deviations, farm_body
from wecviz.hydro.interaction import solve_array

RADIUS, DRAFT = 2.85, 0.5
# (mesh, max-norm relative deviation of Capytaine from MS measured in the mesh study x 1.5)
FINE = ((10, 50, 4), {"A": 0.010, "B": 0.031, "F": 0.007})  # 600 panels per cylinder
COARSE = ((6, 30, 2), {"A": 0.013, "B": 0.048, "F": 0.018})  # 210 panels per cylinder


@pytest.mark.parametrize("omega,case", [(1.15, FINE), (0.6, COARSE), (1.8, COARSE)])
def test_single_cylinder_agrees_with_capytaine(omega, case):
    mesh, tol = case
    ms = solve_array(RADIUS, DRAFT, [0.0], [0.0], [omega], 0.0)
    dev = deviations(ms, capytaine_coefficients(farm_body(RADIUS, DRAFT, [0.0], [0.0], mesh), omega))
    for key, t in tol.items():
        assert dev[key] < t, (key, dev)


def test_close_pair_agrees_with_capytaine():
    omega = 0.8
    x, y = [0.0, 12.0], [0.0, 0.0]
    mesh, tol = COARSE
    ms = solve_array(RADIUS, DRAFT, x, y, [omega], 0.0)
    body = farm_body(RADIUS, DRAFT, x, y, mesh)
    res = capytaine_coefficients(body, omega)
    dev = deviations(ms, res)
    for key, t in tol.items():
        assert dev[key] < t, (key, dev)
    # the small off-diagonal added mass with the finite-depth Green function (brief §4);
    # study at this mesh: -2.05 % (FinGreen3D), -1.54 % (default); finer meshes approach MS
    fin = deviations(ms, capytaine_coefficients(body, omega, green_function=cpt.FinGreen3D()))
    assert abs(fin["A12"]) < 0.031 and abs(dev["A12"]) < 0.031
    # Capytaine's own reciprocity is approximate; MS's is exact
    A = res[0]
    assert abs(A[0, 1] - A[1, 0]) < 1e-2 * abs(A[0, 1])
    assert np.allclose(ms.added_mass[0], ms.added_mass[0].T, rtol=1e-10)
