"""``wecviz evaluate DESIGN.json``: lifetime power metrics of farm designs at a site.

Exit codes: 0 success; 1 runtime failure (e.g. sm-mbe models missing); 2 bad
arguments or an infeasible design (its violations are printed; evaluate anyway
with ``--allow-infeasible``). A JSON list of designs is evaluated as one batch
and prints a list. Motions outside linear theory (worst significant relative heave / draft > 1)
add a line to ``warnings`` (JSON) and a WARNING line (text). JSON field names: docs/dynamics.md.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

HELP = "Lifetime power, p_v, q-factor, AEP and heave of farm designs (a JSON design or list of designs)."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the sub-command's options."""
    parser.add_argument("design", metavar="DESIGN.json", help="a design (JSON object) or a JSON list of designs; "
                        "'-' reads standard input")
    parser.add_argument("--site", default=None, help="site id (NAWC24, NAEC8, PI14, N46229) or a CSV file of Hs, Tp; "
                        "required unless --regular")
    parser.add_argument("--scenario", default="hist", help="hist (default), rcp45 or rcp85")
    parser.add_argument("--method", default="ms-mbe", help="hydrodynamics: ms, ms-mbe (default) or sm-mbe")
    parser.add_argument("--probability", default="gauss-kde", help="sea-state probabilities: gauss-kde (default) "
                        "or scatter")
    parser.add_argument("--regular", default=None, metavar="OMEGA",
                        help="unit-amplitude regular wave of this frequency (rad/s) instead of the site climate")
    parser.add_argument("--n-omega", default="200", help="frequencies in [0.3, 2.0] rad/s (default 200)")
    parser.add_argument("--power-limit", default=None, metavar="W",
                        help="per-device limit on each sea state's mean absorbed power (W)")
    parser.add_argument("--allow-infeasible", action="store_true", help="evaluate designs that violate the bounds")
    parser.add_argument("--json", action="store_true", help="print JSON (fields in docs/dynamics.md)")
    parser.add_argument("--netcdf", default=None, metavar="FILE",
                        help="also write the metrics as NetCDF (xarray Dataset; a list of designs gets a design dim)")


def _positive(name: str, text: str | None, integer: bool = False) -> float | int | None:
    from wecviz.cli import UsageError

    if text is None:
        return None
    try:
        value = int(text) if integer else float(text)
    except ValueError:
        raise UsageError(f"{name}: expected a positive {'integer' if integer else 'number'}, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise UsageError(f"{name}: must be > 0, got {text!r}")
    return value


def _read_designs(path: str):
    from wecviz.cli import UsageError
    from wecviz.design import DesignError, designs_from_json

    try:
        text = sys.stdin.read() if path == "-" else Path(path).read_text()
    except OSError as exc:
        raise UsageError(f"DESIGN.json: cannot read {path}: {exc.strerror}") from None
    try:
        designs = designs_from_json(text)
    except json.JSONDecodeError as exc:
        raise UsageError(f"DESIGN.json: not valid JSON ({exc})") from None
    except DesignError as exc:
        raise UsageError(f"DESIGN.json: {exc}") from None
    if not designs:
        raise UsageError("DESIGN.json: the list of designs is empty")
    return designs, text.lstrip().startswith("[")


def _load_site(args: argparse.Namespace):
    from wecviz.commands.site import _load

    ns = argparse.Namespace(id=args.site, scenario=args.scenario, method=args.probability, n_gq="20",
                            bins="0.5,1.0")
    return _load(ns)


def motion_warnings(metrics) -> list[str]:
    """Warnings on motions outside linear theory: worst significant relative heave / draft above the limit."""
    from wecviz.metrics import RELATIVE_HEAVE_LIMIT, emergence_probability

    ratio = metrics.max_significant_relative_heave_over_draft
    if not (math.isfinite(ratio) and ratio > RELATIVE_HEAVE_LIMIT):
        return []
    share = float(emergence_probability(ratio))
    message = (f"worst significant relative heave / draft = {ratio:.3g} > {RELATIVE_HEAVE_LIMIT:g}: the float's "
               f"bottom leaves the water in about {100 * share:.2g} % of the wave cycles of the worst sea state; the "
               "motion is outside linear theory and the power is not physical")
    return [message]


def _print_text(metrics, index: int | None) -> None:
    """The schema's scalar metrics (display units), then one row per device of its per-device metrics."""
    from wecviz.schema import METRICS

    head = f"design {index}: " if index is not None else ""
    m = metrics
    print(f"{head}{m.n_devices} devices, {m.method}, {m.climate}")
    if m.violations:
        print("  INFEASIBLE: " + "; ".join(v.message for v in m.violations))
    for warning in motion_warnings(m):
        print(f"  WARNING: {warning}")
    for metric in METRICS:
        value = getattr(m, metric.name)
        if metric.dims or value is None:
            continue
        print(f"  {metric.label:<26} {metric.display(value):12.5g} {metric.shown_unit}".rstrip())
    columns = [metric for metric in METRICS if metric.dims == ("device",)]
    heads = [f"{c.label} ({c.shown_unit})" if c.shown_unit else c.label for c in columns]
    print("  device  " + "  ".join(heads))
    for i in range(m.n_devices):
        cells = [f"{c.display(getattr(m, c.name)[i]):>{len(h)}.5g}" for c, h in zip(columns, heads)]
        print(f"  {i:6d}  " + "  ".join(cells))


def run(args: argparse.Namespace) -> int:
    """Evaluate the designs and print the metrics."""
    from wecviz.cli import UsageError
    from wecviz.conventions import Environment, default_omega
    from wecviz.evaluate import FarmEvaluator, batch_to_xarray, write_netcdf
    from wecviz.hydro.providers import METHODS

    if args.method not in METHODS:
        raise UsageError(f"--method: must be one of {', '.join(METHODS)}, got {args.method!r}")
    regular = _positive("--regular", args.regular)
    n_omega = _positive("--n-omega", args.n_omega, integer=True)
    if n_omega is not None and n_omega < 2:
        raise UsageError(f"--n-omega: must be >= 2, got {n_omega}")
    power_limit = _positive("--power-limit", args.power_limit)
    if regular is None and args.site is None:
        raise UsageError("--site: required unless --regular OMEGA is given")
    designs, is_list = _read_designs(args.design)
    depths = {d.depth for d in designs}
    if len(depths) > 1:
        raise UsageError("DESIGN.json: all designs of one batch must share the same depth")
    infeasible = [(i, d.violations()) for i, d in enumerate(designs) if d.violations()]
    if infeasible and not args.allow_infeasible:
        if args.json:
            report = [{"design": i, "violations": [v.to_dict() for v in vs]} for i, vs in infeasible]
            print(json.dumps(report if is_list else {"violations": report[0]["violations"]}))
        for i, vs in infeasible:
            label = f"design {i}" if is_list else "design"
            for v in vs:
                print(f"wecviz evaluate: {label}: {v.message}", file=sys.stderr)
        print("wecviz evaluate: infeasible design (use --allow-infeasible to evaluate it anyway)", file=sys.stderr)
        return 2
    env = Environment(depth=depths.pop())
    site = None if regular is not None else _load_site(args)
    try:
        evaluator = FarmEvaluator(site, method=args.method, omega=default_omega(n_omega), env=env,
                                  power_limit_w=power_limit)
    except RuntimeError as exc:
        print(f"wecviz evaluate: {exc}", file=sys.stderr)
        return 1
    if regular is not None:
        results = [evaluator.evaluate_regular(d, regular) for d in designs]
    else:
        results = evaluator.evaluate_designs(designs)
    if args.netcdf is not None:
        try:
            write_netcdf(batch_to_xarray(results) if is_list else results[0].to_xarray(), args.netcdf)
        except OSError as exc:
            raise UsageError(f"--netcdf: cannot write {args.netcdf}: {exc.strerror or exc}") from None
    if args.json:
        dicts = [r.to_dict() | {"warnings": motion_warnings(r)} for r in results]
        print(json.dumps(dicts if is_list else dicts[0]))
    else:
        for i, r in enumerate(results):
            _print_text(r, i if is_list else None)
    return 0
