"""Offline Capytaine 3 mesh study against the MS solver (test-only dependency).

``python -m wecviz.hydro._capytaine_study [--quick]`` prints, for a single cylinder and a
pair, the relative deviation of Capytaine's A, B and F from MS on a sequence of meshes;
docs/hydrodynamics.md records the result and the CI tolerances derived from it. Also
used by tests/test_hydro_capytaine.py (``farm_body``, ``capytaine_coefficients``).
"""

from __future__ import annotations

import argparse
import logging
import time

import numpy as np

from wecviz.conventions import Environment
from wecviz.hydro.interaction import solve_array


def farm_body(radius: float, draft: float, x, y, resolution: tuple[int, int, int]):
    """Capytaine FloatingBody of heaving cylinders (a closed cylinder of length 2D cut at z = 0).

    ``resolution`` = (nr, ntheta, nz) of :func:`capytaine.mesh_vertical_cylinder` for the full
    length 2D; the immersed part keeps nz/2 rows on the wall.
    """
    import capytaine as cpt

    bodies = []
    for i, (xi, yi) in enumerate(zip(np.atleast_1d(x), np.atleast_1d(y))):
        mesh = cpt.mesh_vertical_cylinder(length=2 * draft, radius=radius, center=(float(xi), float(yi), 0.0),
                                          resolution=resolution).immersed_part()
        bodies.append(cpt.FloatingBody(mesh=mesh, dofs=cpt.rigid_body_dofs(only=["Heave"]), name=f"wec{i}"))
    farm = bodies[0]
    for b in bodies[1:]:
        farm = farm + b
    return farm


_SOLVERS: dict = {}


def capytaine_coefficients(body, omega: float, beta: float = 0.0, env: Environment = Environment(),
                           green_function=None):
    """(A (n, n), B (n, n), F (n,) complex, seconds) from Capytaine at one frequency."""
    import capytaine as cpt

    logging.getLogger("capytaine").setLevel(logging.ERROR)
    key = type(green_function).__name__
    solver = _SOLVERS.get(key)
    if solver is None:  # the solver's tabulation takes seconds to build: keep one per Green function
        solver = cpt.BEMSolver(green_function=green_function) if green_function is not None else cpt.BEMSolver()
        _SOLVERS[key] = solver
    kw = {"omega": omega, "water_depth": env.depth, "rho": env.rho, "g": env.g}
    dofs = list(body.dofs)
    problems = [cpt.RadiationProblem(body=body, radiating_dof=d, **kw) for d in dofs]
    problems.append(cpt.DiffractionProblem(body=body, wave_direction=beta, **kw))
    t0 = time.perf_counter()
    results = [solver.solve(p, keep_details=False) for p in problems]
    seconds = time.perf_counter() - t0
    ds = cpt.assemble_dataset(results, hydrostatics=False)
    sel = {"radiating_dof": dofs, "influenced_dof": dofs}
    A = ds.added_mass.sel(**sel).values.reshape(len(dofs), len(dofs))
    B = ds.radiation_damping.sel(**sel).values.reshape(len(dofs), len(dofs))
    F = (ds.diffraction_force + ds.Froude_Krylov_force).sel(influenced_dof=dofs).values.reshape(-1)
    return A, B, F, seconds


def deviations(ms, cpt_result, k: int = 0) -> dict:
    """Max-norm relative deviations of Capytaine from MS (A, B, F) and of the A12 term."""
    A, B, F, _ = cpt_result
    out = {
        "A": float(np.max(np.abs(A - ms.added_mass[k])) / np.max(np.abs(ms.added_mass[k]))),
        "B": float(np.max(np.abs(B - ms.radiation_damping[k])) / np.max(np.abs(ms.radiation_damping[k]))),
        "F": float(np.max(np.abs(F - ms.excitation_force[k])) / np.max(np.abs(ms.excitation_force[k]))),
    }
    if A.shape[0] > 1:
        out["A12"] = float(A[0, 1] / ms.added_mass[k, 0, 1] - 1)
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the mesh study."""
    parser = argparse.ArgumentParser(description="Capytaine mesh study vs MS")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    import capytaine as cpt

    radius, draft = 2.85, 0.5
    meshes = [(6, 30, 2), (8, 40, 4), (10, 50, 4), (12, 64, 4), (16, 80, 6), (20, 100, 8)]
    if args.quick:
        meshes = meshes[:3]
    cases = [("single", [0.0], [0.0], 0.6), ("single", [0.0], [0.0], 1.15), ("single", [0.0], [0.0], 1.8),
             ("pair L=12", [0.0, 12.0], [0.0, 0.0], 0.8), ("pair L=12", [0.0, 12.0], [0.0, 0.0], 1.5)]
    for name, x, y, omega in cases:
        ms = solve_array(radius, draft, x, y, [omega], 0.0)
        for res in meshes:
            body = farm_body(radius, draft, x, y, res)
            dev = deviations(ms, capytaine_coefficients(body, omega))
            line = (f"{name:10} omega={omega:4.2f} mesh={res} panels={body.mesh.nb_faces:5d} "
                    f"dA={dev['A']:.4f} dB={dev['B']:.4f} dF={dev['F']:.4f}")
            if len(x) > 1:
                fin = deviations(ms, capytaine_coefficients(body, omega, green_function=cpt.FinGreen3D()))
                line += f" A12 {dev['A12']:+.4f} (FinGreen3D {fin['A12']:+.4f}, dA {fin['A']:.4f})"
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
