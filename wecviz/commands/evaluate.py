"""``wecviz evaluate DESIGN.json``: lifetime power metrics of farm designs at a site.

Exit codes: 0 success; 2 bad arguments, a bad design file, sm-mbe models missing
or an infeasible design (its violations are printed; evaluate anyway with
``--allow-infeasible``). A JSON list of designs is evaluated as one batch and
prints a list; a ``wecviz optimize`` result file evaluates the design inside it.
Motions outside linear theory (worst significant relative heave / draft > 1), designs not
evaluated and an undefined q-factor add a line to ``warnings`` (JSON) and a WARNING line (text).
JSON field names: docs/dynamics.md.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from wecviz.cli import UsageError
from wecviz.commands._args import (
    COORDINATE_LIMIT_M,
    DEPTH_RANGE_M,
    LOCAL_SCHEDULER,
    OMEGA_RANGE,
    RADIUS_RANGE_M,
    choice,
    device_count,
    integer,
    n_omega,
    number,
    output_file,
    scheduler_client,
)
from wecviz.commands.site import _load
from wecviz.conventions import DEPTH, OMEGA_MAX, OMEGA_MIN, Environment, default_omega
from wecviz.design import DesignError, designs_from_data, parse_json
from wecviz.evaluate import FarmEvaluator, batch_to_xarray, write_netcdf
from wecviz.hydro.providers import METHODS, MSProvider, overlapping
from wecviz.hydro.trust import DEFAULT_TOLERANCE, fast_path_verdict
from wecviz.metrics import RELATIVE_HEAVE_LIMIT, emergence_probability
from wecviz.optimize.results import RESULT_SCHEMA
from wecviz.schema import METRICS
from wecviz.sites import METHODS as PROBABILITIES
from wecviz.sites import SCENARIOS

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
    parser.add_argument("--n-omega", default="200", help="frequencies in [0.3, 2.0] rad/s (default 200, at most 2000)")
    parser.add_argument("--power-limit", default=None, metavar="W",
                        help="per-device limit on each sea state's mean absorbed power (W)")
    parser.add_argument("--bookkeeping", default="physical", choices=("physical", "toolbox"),
                        help="physical (default) or toolbox: also report objective_toolbox_mw, the paper's P "
                        "booked as the reference toolbox does (docs/optimization.md)")
    parser.add_argument("--allow-infeasible", action="store_true", help="evaluate designs that violate the bounds")
    parser.add_argument("--json", action="store_true", help="print JSON (fields in docs/dynamics.md)")
    parser.add_argument("--netcdf", default=None, metavar="FILE",
                        help="also write the metrics as NetCDF (xarray Dataset; a list of designs gets a design dim)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="--method ms only: solve each design's frequencies in chunks on the Dask cluster at "
                        f"ADDRESS (tcp://host:8786), or on a new local cluster with '{LOCAL_SCHEDULER}'")
    parser.add_argument("--workers", default="2", help=f"worker processes of --scheduler {LOCAL_SCHEDULER} (default 2)")


def _read_designs(path: str):
    """The designs of a design file, a JSON list of designs or a ``wecviz optimize`` result file."""
    label = "standard input" if path == "-" else path
    try:
        raw = sys.stdin.buffer.read() if path == "-" else Path(path).read_bytes()
    except OSError as exc:
        raise UsageError(label, f"cannot read the design file: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise UsageError(label, "not a UTF-8 text file; expected a JSON design") from None
    try:
        data = parse_json(text)
        if isinstance(data, dict) and data.get("schema") == RESULT_SCHEMA:
            if not isinstance(data.get("design"), dict):
                raise UsageError(f"{label}: design", "this optimisation result has no design object")
            data = data["design"]
        designs = designs_from_data(data)
    except DesignError as exc:
        raise UsageError(label, "; ".join(v.message for v in exc.violations[:5])) from None
    if not designs:
        raise UsageError(label, "the list of designs is empty")
    for i, d in enumerate(designs):
        where = f"{label}: design {i}" if isinstance(data, list) else label
        device_count(d.n, where)
        checks = (("radius", d.radius, RADIUS_RANGE_M[1]), ("depth", d.depth, DEPTH_RANGE_M[1]),
                  ("x", max(map(abs, d.x)), COORDINATE_LIMIT_M), ("y", max(map(abs, d.y)), COORDINATE_LIMIT_M))
        for name, value, limit in checks:
            if value > limit:
                raise UsageError(f"{where}: {name}", f"{value:g} m is beyond the physical limit {limit:g} m "
                                 "(even with --allow-infeasible)")
    return designs, isinstance(data, list), label


def _load_site(args: argparse.Namespace):
    ns = argparse.Namespace(id=args.site, scenario=args.scenario, method=args.probability, n_gq="20",
                            bins="0.5,1.0", _id_option="--site", _method_option="--probability")
    return _load(ns)


def motion_warnings(metrics) -> list[str]:
    """Warnings on motions outside linear theory: worst significant relative heave / draft above the limit."""
    ratio = metrics.max_significant_relative_heave_over_draft
    if not (math.isfinite(ratio) and ratio > RELATIVE_HEAVE_LIMIT):
        return []
    share = float(emergence_probability(ratio))
    message = (f"worst significant relative heave / draft = {ratio:.3g} > {RELATIVE_HEAVE_LIMIT:g}: the float's "
               f"bottom leaves the water in about {100 * share:.2g} % of the wave cycles of the worst sea state; the "
               "motion is outside linear theory and the power is not physical")
    return [message]


def plausibility(metrics, design) -> tuple[list[str], str | None]:
    """Warnings on results outside linear theory or not evaluated, and why q_factor is undefined (or None)."""
    import numpy as np


    if overlapping(np.array([design.radius]), np.array([design.x]), np.array([design.y]))[0]:
        note = "q_factor is null: the design was not evaluated (its cylinders overlap; see violations)"
        return ["not evaluated: the cylinders overlap, so no method gives a physical answer (metrics are null)"], note
    warnings = motion_warnings(metrics)
    note = None
    if not math.isfinite(metrics.q_factor):
        note = ("q_factor is undefined: the isolated devices absorb no power (e.g. B_pto = 0), "
                "so q = P_farm / (n P_isolated) is 0/0")
        warnings.append(note)
    return warnings, note


def fast_path(design, method: str) -> dict | None:
    """The fast-path verdict (:func:`wecviz.hydro.trust.fast_path_verdict`) of ``design`` by ``method`` as JSON.

    Keys: ``method``, ``trusted``, ``estimated_error``, ``truncation_error``, ``surrogate_error``
    (fractions of p_v), ``tolerance`` (fraction), ``extrapolated``, ``min_spacing_m`` (m; null for
    one device) and ``message`` (with "use --method ms" advice when not trusted). ``None`` when the
    cylinders overlap (nothing was evaluated).
    """
    import numpy as np


    pos = design.positions()
    spacing = None
    if design.n > 1:
        gaps = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
        spacing = float(gaps[np.triu_indices(design.n, k=1)].min())
        if spacing <= 2 * design.radius:
            return None
    verdict = fast_path_verdict(design.n, spacing or 0.0, design.radius, method)
    message = verdict.message if verdict.trusted else f"{verdict.message}; use --method ms for the exact answer"
    return {"method": method, "trusted": verdict.trusted, "estimated_error": verdict.estimated_error,
            "truncation_error": verdict.truncation_error, "surrogate_error": verdict.surrogate_error,
            "tolerance": DEFAULT_TOLERANCE, "extrapolated": verdict.extrapolated, "min_spacing_m": spacing,
            "message": message}


def _print_text(metrics, design, index: int | None) -> None:
    """The warnings, the schema's scalar metrics (display units), then one row per device of its per-device metrics."""
    head = f"design {index}: " if index is not None else ""
    m = metrics
    print(f"{head}{m.n_devices} devices, {m.method}, {m.climate}")
    for text in plausibility(m, design)[0]:
        print(f"  WARNING: {text}")
    if m.violations:
        print("  INFEASIBLE: " + "; ".join(v.message for v in m.violations))
    verdict = fast_path(design, m.method) if m.method != "ms" else None
    if verdict is not None:
        print(f"  fast path: {verdict['message']}")
    if not math.isfinite(m.p_v_kw_per_m3):  # not evaluated (overlapping cylinders): the warning says why
        return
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


def _check_options(args: argparse.Namespace) -> dict:
    """Every option, checked before anything is read or computed."""
    choice(args.method, "--method", METHODS)
    choice(args.probability, "--probability", PROBABILITIES)
    choice(args.scenario, "--scenario", SCENARIOS)
    regular = None if args.regular is None else number(args.regular, "--regular", *OMEGA_RANGE, unit="rad/s")
    if regular is not None and args.method == "sm-mbe" and not OMEGA_MIN <= regular <= OMEGA_MAX:
        raise UsageError("--regular", f"sm-mbe is trained on [{OMEGA_MIN:g}, {OMEGA_MAX:g}] rad/s, got {regular:g} "
                         "(use --method ms or ms-mbe)")
    if regular is None and args.site is None:
        raise UsageError("--site", "required unless --regular OMEGA is given")
    power_limit = None if args.power_limit is None else number(args.power_limit, "--power-limit", 0, None, unit="W")
    if args.netcdf is not None:
        output_file(args.netcdf, "--netcdf")
    if args.scheduler is not None and args.method != "ms":
        raise UsageError("--scheduler", f"solves the exact MS problem on a cluster: use it with --method ms, "
                         f"not {args.method}")
    workers = integer(args.workers, "--workers", 1, 256)
    return {"regular": regular, "n_omega": n_omega(args.n_omega), "power_limit": power_limit, "workers": workers}


def _close(client) -> None:
    """Close a Dask client, and its LocalCluster when it started one (``--scheduler local``)."""
    cluster = client.cluster  # None for a client of a scheduler address
    client.close()
    if cluster is not None:
        cluster.close()


def run(args: argparse.Namespace) -> int:
    """Evaluate the designs and print the metrics."""
    import numpy as np

    opts = _check_options(args)
    designs, is_list, label = _read_designs(args.design)
    depths = {d.depth for d in designs}
    if len(depths) > 1:
        raise UsageError(f"{label}: depth", "all designs of one batch must share the same depth")
    depth = depths.pop()
    if args.method == "sm-mbe" and depth != DEPTH:
        raise UsageError(f"{label}: depth", f"sm-mbe is trained for depth = {DEPTH:g} m, got {depth:g} m "
                         "(use --method ms or ms-mbe)")
    infeasible = [(i, d.violations()) for i, d in enumerate(designs) if d.violations()]
    if infeasible and not args.allow_infeasible:
        if args.json:
            report = [{"design": i, "violations": [v.to_dict() for v in vs]} for i, vs in infeasible]
            print(json.dumps(report if is_list else {"violations": report[0]["violations"]}))
        found = [f"{f'design {i}: ' if is_list else ''}{v.field}: {v.message}" for i, vs in infeasible for v in vs]
        more = f" (+{len(found) - 5} more)" if len(found) > 5 else ""
        raise UsageError(label, f"infeasible design: {'; '.join(found[:5])}{more} "
                         "(use --allow-infeasible to evaluate it anyway)")
    site = None if opts["regular"] is not None else _load_site(args)
    env = Environment(depth=depth)
    client = None if args.scheduler is None else scheduler_client(args.scheduler, opts["workers"])
    try:
        try:
            evaluator = FarmEvaluator(site, method=args.method, omega=default_omega(opts["n_omega"]), env=env,
                                      power_limit_w=opts["power_limit"], bookkeeping=args.bookkeeping,
                                      provider=None if client is None else MSProvider(env, client=client))
        except (RuntimeError, ValueError) as exc:  # models missing or incompatible
            raise UsageError("--method", f"{args.method}: {exc}") from None
        with np.errstate(invalid="ignore", divide="ignore"):  # overlapping designs come back as NaN, by design
            if opts["regular"] is not None:
                results = [evaluator.evaluate_regular(d, opts["regular"]) for d in designs]
            else:
                results = evaluator.evaluate_designs(designs)
    finally:
        if client is not None:
            _close(client)
    if args.netcdf is not None:
        try:
            write_netcdf(batch_to_xarray(results) if is_list else results[0].to_xarray(), args.netcdf)
        except OSError as exc:
            raise UsageError("--netcdf", f"cannot write {args.netcdf}: {exc.strerror or exc}") from None
    if args.json:
        dicts = []
        for r, d in zip(results, designs):
            warnings, note = plausibility(r, d)
            dicts.append(r.to_dict() | {"warnings": warnings, "q_factor_note": note,
                                        "fast_path": fast_path(d, r.method)})
        print(json.dumps(dicts if is_list else dicts[0], allow_nan=False))
    else:
        for i, (r, d) in enumerate(zip(results, designs)):
            _print_text(r, d, i if is_list else None)
    return 0
