"""Free-surface elevation around a farm in one regular wave (exact MS, with the design's PTO motions).

:func:`farm_wave_field` solves the exact multiple-scattering (MS) problem of a design at one
frequency (:func:`wecviz.hydro.interaction.solve_array`), the coupled heave motions with the
design's PTO control (:func:`wecviz.dynamics.solve_motion`), then the total elevation
(incident + scattered + radiated, :func:`wecviz.hydro.interaction.wave_field`) on a grid around
the bodies, all with one explicit truncation so that the motions and the field come from the
same MS solution. It returns a labelled :class:`xarray.DataArray` (dims ``y``, ``x``).

Layer: uses hydro and dynamics, like :mod:`wecviz.evaluate`; imports no GUI toolkit.
"""

from __future__ import annotations

import math
import time

import numpy as np
import xarray as xr

from wecviz.conventions import CONVENTIONS_BLOCK, OMEGA_MAX, OMEGA_MIN, Environment
from wecviz.design import FarmDesign
from wecviz.dynamics import body_mass, hydrostatic_stiffness, solve_motion
from wecviz.hydro.cylinder import Truncation
from wecviz.hydro.interaction import solve_array, wave_field
from wecviz.hydro.providers import MSProvider
from wecviz.waves import wavenumber

__all__ = ["GRID_POINTS", "MIN_PAD", "PERIOD_RANGE", "check_omega", "device_motions", "farm_wave_field", "field_grid"]

GRID_POINTS = 80
"""Default number of points along the longer side of the grid (the shorter side keeps the spacing)."""
MIN_PAD = 30.0
"""Smallest margin (m) of the grid around the outermost bodies; it is half a wavelength when longer."""
PERIOD_RANGE = (math.ceil(20 * math.pi / OMEGA_MAX) / 10, math.floor(20 * math.pi / OMEGA_MIN) / 10)
"""Wave periods accepted (s): the evaluators' frequency grid [OMEGA_MIN, OMEGA_MAX] rad/s, to 0.1 s."""


def check_omega(omega: float) -> float:
    """``omega`` (rad/s) if its period lies in :data:`PERIOD_RANGE`, else a ValueError naming the period."""
    lo, hi = 2 * math.pi / PERIOD_RANGE[1], 2 * math.pi / PERIOD_RANGE[0]
    if not (math.isfinite(omega) and lo <= omega <= hi):
        period = 2 * math.pi / omega if omega else float("inf")
        raise ValueError(f"wave period: T = {period:.3g} s is outside [{PERIOD_RANGE[0]}, {PERIOD_RANGE[1]}] s")
    return float(omega)


def field_grid(design: FarmDesign, omega: float, n_points: int = GRID_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Grid axes x (nx,), y (ny,) in m with equal spacing: the bodies' extent plus a margin.

    The margin is half a wavelength at ``omega`` (rad/s), at least :data:`MIN_PAD`, plus the
    radius; the longer side has ``n_points`` points.
    """
    if n_points < 2:
        raise ValueError(f"n_points: must be >= 2, got {n_points}")
    wavelength = 2 * math.pi / float(wavenumber(omega, design.depth))
    pad = max(MIN_PAD, 0.5 * wavelength) + design.radius
    x, y = np.asarray(design.x, float), np.asarray(design.y, float)
    (x0, x1), (y0, y1) = (x.min() - pad, x.max() + pad), (y.min() - pad, y.max() + pad)
    step = max(x1 - x0, y1 - y0) / (n_points - 1)
    nx, ny = (round((hi - lo) / step) + 1 for lo, hi in ((x0, x1), (y0, y1)))
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    return cx + step * (np.arange(nx) - 0.5 * (nx - 1)), cy + step * (np.arange(ny) - 0.5 * (ny - 1))


def device_motions(design: FarmDesign, omega: float, env: Environment, truncation: Truncation) -> np.ndarray:
    """Coupled complex heave amplitudes (n,) in m per m of wave amplitude (MS, the design's PTO)."""
    hc = solve_array(design.radius, design.draft, design.x, design.y, [omega], design.beta, env, truncation)
    xi = solve_motion(hc.omega, body_mass(design.radius, design.draft, env), hydrostatic_stiffness(design.radius, env),
                      hc.added_mass, hc.radiation_damping, hc.excitation_force,
                      np.asarray(design.pto_damping, float), np.asarray(design.pto_stiffness, float))
    return np.asarray(xi)[0]


def farm_wave_field(design: FarmDesign, omega: float, n_points: int = GRID_POINTS) -> xr.DataArray:
    """Total complex elevation eta (m per m of incident amplitude) of ``design`` at ``omega`` (rad/s).

    Returns a DataArray with dims ``(y, x)`` (coords in m), NaN inside the bodies, and attrs:
    ``units``, ``omega`` (rad/s), ``period`` (s), ``heave_motions`` (n,) complex (m/m),
    ``design`` (the design's JSON), ``elapsed_s`` (wall time, s) and the conventions block
    (``convention_*``).
    """
    t0 = time.perf_counter()
    omega = check_omega(float(omega))
    env = Environment(depth=design.depth)
    x, y = np.asarray(design.x, float), np.asarray(design.y, float)
    truncation = MSProvider(env).layout_truncation(design.radius, design.draft, x, y, np.array([omega]))
    motions = device_motions(design, omega, env, truncation)
    gx, gy = field_grid(design, omega, n_points)
    eta = wave_field(design.radius, design.draft, x, y, omega, design.beta, motions, gx[None, :], gy[:, None],
                     env, truncation)
    attrs = {f"convention_{k}": v for k, v in CONVENTIONS_BLOCK.items()}
    attrs.update(long_name="free-surface elevation per unit incident amplitude (incident + scattered + radiated)",
                 units="m/m", omega=omega, period=2 * math.pi / omega, heave_motions=motions,
                 design=design.to_json(indent=None), elapsed_s=time.perf_counter() - t0)
    coords = {"x": ("x", gx, {"units": "m", "long_name": "x (towards beta = 0)"}),
              "y": ("y", gy, {"units": "m", "long_name": "y"})}
    return xr.DataArray(eta, dims=("y", "x"), coords=coords, name="eta", attrs=attrs)
