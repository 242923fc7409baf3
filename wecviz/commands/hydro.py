"""``wecviz hydro``: heave added mass, damping and excitation forces of a cylinder array."""

from __future__ import annotations

import argparse
import json
import math
import sys

from wecviz.cli import MAX_OMEGA, UsageError
from wecviz.commands._args import (
    COORDINATE_LIMIT_M,
    DEPTH_RANGE_M,
    OMEGA_RANGE,
    RADIUS_RANGE_M,
    device_count,
    integer,
    number,
    output_file,
)
from wecviz.conventions import CONVENTIONS_BLOCK, Environment, default_omega
from wecviz.hydro.interaction import export_netcdf, solve_array

HELP = "Heave A, B and excitation forces of an array of truncated cylinders (exact multiple scattering)."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the sub-command's options."""
    parser.add_argument("--radius", required=True, help="cylinder radius R (m), in (0, 50]")
    parser.add_argument("--draft", required=True, help="cylinder draft D (m), 0 < D < depth")
    parser.add_argument("--x", required=True, help="comma-separated x of the centres (m), at most 200 devices")
    parser.add_argument("--y", required=True, help="comma-separated y of the centres (m)")
    grid = parser.add_mutually_exclusive_group()
    grid.add_argument("--omega", help="comma-separated frequencies (rad/s)")
    grid.add_argument("--omega-range", help="START:STOP:COUNT uniform grid (rad/s), default 0.3:2.0:200; "
                      "frequencies in (0, 10] rad/s, at most 2000")
    parser.add_argument("--beta", default="0", help="wave direction (rad), 0 = towards +x (default 0)")
    parser.add_argument("--depth", default="50", help="water depth (m) in (0, 1000], default 50")
    parser.add_argument("--method", default="ms", help="hydrodynamic method: ms (exact multiple scattering)")
    out = parser.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print JSON to stdout")
    out.add_argument("--netcdf", metavar="FILE", help="write a Capytaine-layout NetCDF file")


def _numbers(text: str, name: str, limit: float | None = None) -> list[float]:
    parts = [p.strip() for p in str(text).split(",")]
    if any(p == "" for p in parts):
        raise UsageError(name, f"expected a comma-separated list of numbers, got {text!r}")
    if limit is None:
        return [number(p, name) for p in parts]
    return [number(p, name, -limit, limit, lo_open=False, unit="m") for p in parts]


def parse_omega(args: argparse.Namespace) -> list[float]:
    """The frequency grid (rad/s) from --omega or --omega-range (at most MAX_OMEGA frequencies)."""
    if args.omega is not None:
        if str(args.omega).count(",") >= MAX_OMEGA:
            raise UsageError("--omega", f"more than {MAX_OMEGA} frequencies")
        return [number(p, "--omega", *OMEGA_RANGE, unit="rad/s") for p in _numbers(args.omega, "--omega")]
    if args.omega_range is None:
        return list(default_omega())
    parts = str(args.omega_range).split(":")
    if len(parts) != 3:
        raise UsageError("--omega-range", f"expected START:STOP:COUNT, got {args.omega_range!r}")
    start = number(parts[0], "--omega-range", *OMEGA_RANGE, unit="rad/s (START)")
    stop = number(parts[1], "--omega-range", *OMEGA_RANGE, unit="rad/s (STOP)")
    count = integer(parts[2], "--omega-range", 1, MAX_OMEGA)
    if stop < start:
        raise UsageError("--omega-range", f"need START <= STOP, got {args.omega_range!r}")
    return list(default_omega(count, start, stop))


def run(args: argparse.Namespace) -> int:
    """Solve and print (or export) the coefficients."""
    import numpy as np

    if args.method != "ms":
        raise UsageError("--method", f"only 'ms' is available here, got {args.method!r}")
    radius = number(args.radius, "--radius", *RADIUS_RANGE_M, unit="m")
    depth = number(args.depth, "--depth", *DEPTH_RANGE_M, unit="m")
    draft = number(args.draft, "--draft", 0.0, depth, unit="m (below the depth)")
    if draft == depth:
        raise UsageError("--draft", f"must be < depth = {depth:g} m, got {args.draft!r}")
    beta = number(args.beta, "--beta", -2 * math.pi, 2 * math.pi, lo_open=False, unit="rad")
    x = _numbers(args.x, "--x", COORDINATE_LIMIT_M)
    device_count(len(x), "--x")
    y = _numbers(args.y, "--y", COORDINATE_LIMIT_M)
    omega = parse_omega(args)
    if len(x) != len(y):
        raise UsageError("--y", f"expected {len(x)} values to match --x, got {len(y)}")
    if args.netcdf:
        output_file(args.netcdf, "--netcdf")
    xa, ya = np.asarray(x), np.asarray(y)
    dist = np.hypot(xa[:, None] - xa[None, :], ya[:, None] - ya[None, :])
    iu = np.triu_indices(len(x), 1)
    if iu[0].size and dist[iu].min() <= 2 * radius:
        k = int(np.argmin(dist[iu]))
        raise UsageError(
            "--x/--y",
            f"cylinders {iu[0][k]} and {iu[1][k]} overlap (centre distance {dist[iu][k]:.4g} m "
            f"<= 2 radius = {2 * radius:.4g} m)",
        )


    hc = solve_array(radius, draft, xa, ya, np.asarray(omega), beta, Environment(depth=depth))
    if args.netcdf:
        export_netcdf(hc, args.netcdf)
        print(f"wrote {args.netcdf}", file=sys.stderr)
        return 0
    doc = {
        "omega": hc.omega.tolist(),
        "added_mass": hc.added_mass.tolist(),
        "radiation_damping": hc.radiation_damping.tolist(),
        "excitation_force": {"re": hc.excitation_force.real.tolist(), "im": hc.excitation_force.imag.tolist()},
        "beta": beta,
        "depth": depth,
        "method": "ms",
        "conventions": CONVENTIONS_BLOCK,
    }
    if args.json:
        json.dump(doc, sys.stdout)
        sys.stdout.write("\n")
    else:
        n = len(x)
        print(f"{'omega':>8} " + " ".join(f"{'A' + str(i) + str(i):>11} {'B' + str(i) + str(i):>11}" for i in range(n)))
        for k, w in enumerate(hc.omega):
            row = " ".join(
                f"{hc.added_mass[k, i, i]:11.4e} {hc.radiation_damping[k, i, i]:11.4e}" for i in range(n)
            )
            print(f"{w:8.4f} {row}")
    return 0
