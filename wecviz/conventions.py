"""Physical constants, defaults and sign conventions: stated once, used everywhere.

The project follows Capytaine's conventions so that numbers compare directly:

* Time factor ``exp(-i omega t)``: a physical quantity is ``Re[q_hat exp(-i omega t)]``.
* Axes: z points up, the free surface is z = 0, the flat sea bed z = -depth.
* Heave is positive up.
* Incident wave of unit amplitude travelling in direction ``beta`` (radians,
  0 = towards +x, pi/2 = towards +y), free-surface elevation
  ``eta_I = Re[a exp(i k (x cos beta + y sin beta) - i omega t)]``.
* Excitation forces are phased with respect to the **global origin** (the
  incident crest passes x = y = 0 at t = 0).
* Radiation force ``F_R = (omega^2 A + i omega B) xi`` for a body displacement
  ``xi``; the equation of motion is
  ``[-omega^2 (M + A) - i omega (B + B_pto) + (G + K_pto)] xi = F_e``.
* SI units everywhere: m, s, kg, N, W, rad/s. Derived display units (kW, MWh/yr,
  kW/m^3) are converted at the presentation boundary only.

See ``docs/conventions.md`` for the full statement and the differences with the
seed paper and its reference toolbox.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RHO: float = 1025.0
"""Sea-water density (kg/m^3), the seed paper's Table 1."""

GRAVITY: float = 9.81
"""Gravitational acceleration (m/s^2), the seed paper's Table 1."""

DEPTH: float = 50.0
"""Default water depth (m), shared by the four sites in the seed paper."""

OMEGA_MIN: float = 0.3
"""Lower end of the default frequency grid (rad/s)."""

OMEGA_MAX: float = 2.0
"""Upper end of the default frequency grid (rad/s)."""

N_OMEGA: int = 200
"""Number of points of the default frequency grid."""

BETA: float = 0.0
"""Default wave direction (rad): travelling towards +x."""

HOURS_PER_YEAR: float = 8760.0
"""Hours in one (non-leap) year, used to split series and to compute AEP."""


@dataclass(frozen=True)
class Environment:
    """Fluid and sea-bed properties shared by every computation.

    Attributes:
        rho: water density (kg/m^3).
        g: gravitational acceleration (m/s^2).
        depth: water depth (m), flat sea bed.
    """

    rho: float = RHO
    g: float = GRAVITY
    depth: float = DEPTH

    def __post_init__(self) -> None:
        for name, value in (("rho", self.rho), ("g", self.g), ("depth", self.depth)):
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"Environment.{name} must be a finite positive number, got {value!r}")


def default_omega(n: int = N_OMEGA, omega_min: float = OMEGA_MIN, omega_max: float = OMEGA_MAX) -> np.ndarray:
    """The default uniform frequency grid (rad/s): 200 points from 0.3 to 2.0 rad/s."""
    if n < 1 or not (0 < omega_min <= omega_max):
        raise ValueError(f"invalid frequency grid: n={n}, omega_min={omega_min}, omega_max={omega_max}")
    return np.linspace(omega_min, omega_max, n)


CONVENTIONS_BLOCK: dict[str, str] = {
    "time_factor": "exp(-i omega t)",
    "heave": "positive up",
    "wave_direction": "beta in radians, 0 = travelling towards +x",
    "incident_wave": "eta = Re[a exp(i k (x cos beta + y sin beta) - i omega t)], unit amplitude",
    "phase_reference": "global origin (x = y = 0)",
    "radiation_force": "F_R = (omega^2 A + i omega B) xi",
    "units": "SI: omega rad/s, added_mass kg, radiation_damping N s/m, excitation_force N per m of wave amplitude",
}
"""Machine-readable statement of the conventions, embedded in exported files."""


def convention_attrs() -> dict[str, str]:
    """:data:`CONVENTIONS_BLOCK` as NetCDF global attributes (``convention_<name>``)."""
    return {f"convention_{k}": v for k, v in CONVENTIONS_BLOCK.items()}
