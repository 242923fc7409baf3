"""``wecviz hydro``: heave added mass, damping and excitation forces of a cylinder array."""

from __future__ import annotations

import argparse
import json
import math
import sys

HELP = "Heave A, B and excitation forces of an array of truncated cylinders (exact multiple scattering)."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the sub-command's options."""
    parser.add_argument("--radius", required=True, help="cylinder radius R (m), > 0")
    parser.add_argument("--draft", required=True, help="cylinder draft D (m), 0 < D < depth")
    parser.add_argument("--x", required=True, help="comma-separated x of the centres (m)")
    parser.add_argument("--y", required=True, help="comma-separated y of the centres (m)")
    grid = parser.add_mutually_exclusive_group()
    grid.add_argument("--omega", help="comma-separated frequencies (rad/s)")
    grid.add_argument("--omega-range", help="START:STOP:COUNT uniform grid (rad/s), default 0.3:2.0:200")
    parser.add_argument("--beta", default="0", help="wave direction (rad), 0 = towards +x (default 0)")
    parser.add_argument("--depth", default="50", help="water depth (m), default 50")
    parser.add_argument("--method", default="ms", help="hydrodynamic method: ms (exact multiple scattering)")
    out = parser.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print JSON to stdout")
    out.add_argument("--netcdf", metavar="FILE", help="write a Capytaine-layout NetCDF file")


def _number(text: str, name: str) -> float:
    from wecviz.cli import UsageError

    try:
        value = float(text)
    except (TypeError, ValueError):
        raise UsageError(f"{name}: expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise UsageError(f"{name}: expected a finite number, got {text!r}")
    return value


def _numbers(text: str, name: str) -> list[float]:
    from wecviz.cli import UsageError

    parts = [p.strip() for p in str(text).split(",")]
    if not parts or any(p == "" for p in parts):
        raise UsageError(f"{name}: expected a comma-separated list of numbers, got {text!r}")
    return [_number(p, name) for p in parts]


def parse_omega(args: argparse.Namespace) -> list[float]:
    """The frequency grid (rad/s) from --omega or --omega-range."""
    from wecviz.cli import UsageError
    from wecviz.conventions import default_omega

    if args.omega is not None:
        omega = _numbers(args.omega, "--omega")
    elif args.omega_range is not None:
        parts = str(args.omega_range).split(":")
        if len(parts) != 3:
            raise UsageError(f"--omega-range: expected START:STOP:COUNT, got {args.omega_range!r}")
        start, stop = _number(parts[0], "--omega-range"), _number(parts[1], "--omega-range")
        count = _number(parts[2], "--omega-range")
        if count != int(count) or count < 1:
            raise UsageError(f"--omega-range: COUNT must be a positive integer, got {parts[2]!r}")
        if not (0 < start <= stop):
            raise UsageError(f"--omega-range: need 0 < START <= STOP, got {args.omega_range!r}")
        omega = list(default_omega(int(count), start, stop))
    else:
        omega = list(default_omega())
    if any(w <= 0 for w in omega):
        raise UsageError("--omega: frequencies must be > 0 rad/s")
    return omega


def run(args: argparse.Namespace) -> int:
    """Solve and print (or export) the coefficients."""
    import numpy as np

    from wecviz.cli import UsageError
    from wecviz.conventions import CONVENTIONS_BLOCK, Environment

    radius = _number(args.radius, "--radius")
    draft = _number(args.draft, "--draft")
    depth = _number(args.depth, "--depth")
    beta = _number(args.beta, "--beta")
    x = _numbers(args.x, "--x")
    y = _numbers(args.y, "--y")
    omega = parse_omega(args)
    if args.method != "ms":
        raise UsageError(f"--method: only 'ms' is available here, got {args.method!r}")
    if radius <= 0:
        raise UsageError(f"--radius: must be > 0 m, got {radius:g}")
    if depth <= 0:
        raise UsageError(f"--depth: must be > 0 m, got {depth:g}")
    if not (0 < draft < depth):
        raise UsageError(f"--draft: must be in (0, depth={depth:g}) m, got {draft:g}")
    if len(x) != len(y):
        raise UsageError(f"--y: expected {len(x)} values to match --x, got {len(y)}")
    xa, ya = np.asarray(x), np.asarray(y)
    dist = np.hypot(xa[:, None] - xa[None, :], ya[:, None] - ya[None, :])
    iu = np.triu_indices(len(x), 1)
    if iu[0].size and dist[iu].min() <= 2 * radius:
        k = int(np.argmin(dist[iu]))
        raise UsageError(
            f"--x/--y: cylinders {iu[0][k]} and {iu[1][k]} overlap (centre distance {dist[iu][k]:.4g} m "
            f"<= 2 radius = {2 * radius:.4g} m)"
        )

    from wecviz.hydro.interaction import solve_array

    hc = solve_array(radius, draft, xa, ya, np.asarray(omega), beta, Environment(depth=depth))
    if args.netcdf:
        from wecviz.hydro.interaction import export_netcdf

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
