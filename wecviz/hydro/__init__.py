"""Heave hydrodynamics of arrays of identical truncated vertical cylinders.

* :mod:`wecviz.hydro.cylinder`: isolated body by eigenfunction matching
  (:func:`isolated_coefficients`, :func:`single_body_operators`, :class:`Truncation`).
* :mod:`wecviz.hydro.interaction`: exact multiple scattering (:func:`solve_array`,
  :class:`HydroCoefficients`, :func:`wave_field`; :func:`solve_array_motion`: the heave of a
  given design with one GMRES right-hand side per direction).

Conventions: :mod:`wecviz.conventions` (Capytaine's). Method, truncation rule and
accuracy: docs/hydrodynamics.md.
"""

from wecviz.hydro.cylinder import (
    SingleBodyOperators,
    Truncation,
    froude_krylov_force,
    isolated_coefficients,
    resolve_truncation,
    single_body_operators,
)
from wecviz.hydro.interaction import HydroCoefficients, solve_array, solve_array_motion, wave_field

__all__ = [
    "HydroCoefficients",
    "SingleBodyOperators",
    "Truncation",
    "froude_krylov_force",
    "isolated_coefficients",
    "resolve_truncation",
    "single_body_operators",
    "solve_array",
    "solve_array_motion",
    "wave_field",
]
