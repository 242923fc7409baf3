"""``wecviz optimize``: one GA co-design study at one site, with a progress bar and an atomic result file."""

from __future__ import annotations

import argparse
import json
import math
import sys

HELP = "Optimise plant, control and layout at a site (pymoo GA; optional gradient polish and MS check)."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the sub-command's options."""
    parser.add_argument("--study", default="III",
                        help="I (plant+layout, fixed control), II (+farm control), III (+device control), "
                             "or a toolbox P, C, L, LP, PC, PCL (default III)")
    parser.add_argument("--control", choices=("farm", "device"), default=None,
                        help="control level for toolboxes with C (default: farm; I/II/III fix their own)")
    parser.add_argument("--site", default="NAWC24", help="site id: NAWC24, NAEC8, PI14, N46229 (default NAWC24)")
    parser.add_argument("--scenario", default="hist", help="climate scenario: hist, rcp45, rcp85 (default hist)")
    parser.add_argument("--method", default="sm-mbe", help="hydrodynamics optimised with: sm-mbe, ms-mbe, ms")
    parser.add_argument("--check-method", default="ms",
                        help="method that checks the answer (default ms; 'none' to skip)")
    parser.add_argument("--pop", default="200", help="GA population size (default 200)")
    parser.add_argument("--gens", default="100", help="GA generations (default 100)")
    parser.add_argument("--seed", default="0", help="random seed (default 0)")
    parser.add_argument("--refine", action="store_true", help="gradient polish (SLSQP) of the GA's best")
    parser.add_argument("--refine-iter", default="50", help="SLSQP iterations of the polish (default 50)")
    parser.add_argument("--objective", default="p_v", help="maximised objective: p_v, farm_power, aep (default p_v)")
    parser.add_argument("--heave-limit", default=None,
                        help="constraint: max significant heave amplitude / draft <= this (optional)")
    parser.add_argument("--power-limit-kw", default=None,
                        help="constraint: each device's delivered mean power <= this many kW (optional)")
    parser.add_argument("--n-omega", default=None,
                        help="frequencies of the grid on 0.3-2.0 rad/s (default 200, the paper's)")
    parser.add_argument("--out", default="results", help="folder of the result file (default ./results)")
    parser.add_argument("--json", action="store_true", help="print the result JSON to stdout")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _int(text: str, name: str, minimum: int) -> int:
    from wecviz.cli import UsageError

    try:
        value = int(str(text))
    except ValueError:
        raise UsageError(f"{name}: expected an integer, got {text!r}") from None
    if value < minimum:
        raise UsageError(f"{name}: must be >= {minimum}, got {value}")
    return value


def _positive(text: str | None, name: str) -> float | None:
    from wecviz.cli import UsageError

    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"{name}: expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise UsageError(f"{name}: must be a finite number > 0, got {text!r}")
    return value


def request_from_args(args: argparse.Namespace):
    """Validate the options into a :class:`~wecviz.optimize.studies.StudyRequest` (UsageError on bad input)."""
    from wecviz.cli import UsageError
    from wecviz.hydro.providers import METHODS
    from wecviz.optimize.problems import OBJECTIVES, study_spec
    from wecviz.optimize.studies import StudyRequest
    from wecviz.sites import SCENARIOS, SITE_IDS

    if args.site not in SITE_IDS:
        raise UsageError(f"--site: {args.site!r} is not one of {', '.join(SITE_IDS)}")
    if args.scenario not in SCENARIOS:
        raise UsageError(f"--scenario: {args.scenario!r} is not one of {', '.join(SCENARIOS)}")
    if args.method not in METHODS:
        raise UsageError(f"--method: {args.method!r} is not one of {', '.join(METHODS)}")
    check = None if str(args.check_method).lower() == "none" else args.check_method
    if check is not None and check not in METHODS:
        raise UsageError(f"--check-method: {check!r} is not one of {', '.join(METHODS)} or none")
    if args.objective not in OBJECTIVES:
        raise UsageError(f"--objective: {args.objective!r} is not one of {', '.join(OBJECTIVES)}")
    try:
        spec = study_spec(args.study, args.control)
    except ValueError as exc:
        name = "--control" if str(exc).startswith("control") else "--study"
        raise UsageError(f"{name}: {str(exc).split(': ', 1)[-1]}") from None
    limit_kw = _positive(args.power_limit_kw, "--power-limit-kw")
    return StudyRequest(
        site=args.site, study=args.study.upper(), control=args.control if spec.has_control else None,
        scenario=args.scenario, method=args.method, check_method=check, pop_size=_int(args.pop, "--pop", 2),
        n_gen=_int(args.gens, "--gens", 1), seed=_int(args.seed, "--seed", 0), refine=bool(args.refine),
        refine_maxiter=_int(args.refine_iter, "--refine-iter", 0),
        objective=args.objective, heave_limit=_positive(args.heave_limit, "--heave-limit"),
        device_power_limit_w=None if limit_kw is None else 1e3 * limit_kw,
        n_omega=None if args.n_omega is None else _int(args.n_omega, "--n-omega", 2))


def result_path(out_dir: str, request) -> str:
    """``OUT/optimize-<study>-<site>-<scenario>-<method>[-nw<N>]-seed<N>.json``."""
    from pathlib import Path

    grid = "" if request.n_omega is None else f"-nw{request.n_omega}"
    return str(Path(out_dir) / f"optimize-{request.study}-{request.site}-{request.scenario}-{request.method}"
                                f"{grid}-seed{request.seed}.json")


def run(args: argparse.Namespace) -> int:
    """Run the study (GA in a worker thread so Ctrl-C stops cleanly between generations)."""
    import threading

    from wecviz.optimize.results import write_json_atomic
    from wecviz.optimize.studies import run_study

    request = request_from_args(args)
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=request.n_gen, desc=f"Study {request.study} {request.site} {request.method}",
                   unit="gen", file=sys.stderr, leave=True)

    def on_generation(event) -> None:
        if bar is not None:
            bar.update(1)
            bar.set_postfix(best=f"{event.best_p_v:.4g}", mean=f"{event.mean_p_v:.4g}",
                            feasible=f"{event.feasible_fraction:.2f}")

    stop = threading.Event()
    box: dict = {}

    def work() -> None:
        try:
            box["record"] = run_study(request, on_generation=on_generation, stop_event=stop)
        except BaseException as exc:  # reported in the main thread
            box["error"] = exc

    thread = threading.Thread(target=work, name="wecviz-optimize", daemon=True)
    thread.start()
    interrupted = False
    while thread.is_alive():
        try:
            thread.join(0.2)
        except KeyboardInterrupt:
            interrupted = True
            stop.set()
            print("\nwecviz optimize: stopping after the current generation...", file=sys.stderr)
    if bar is not None:
        bar.close()
    if "error" in box:
        exc = box["error"]
        if isinstance(exc, (RuntimeError, ValueError)):
            print(f"wecviz optimize: error: {exc}", file=sys.stderr)
            return 1
        raise exc
    record = box["record"]
    path = write_json_atomic(record, result_path(args.out, request))
    if args.json:
        print(json.dumps(record, indent=1))
    else:
        d = record["design"]
        print(f"Study {request.study} at {request.site} ({request.scenario}), {record['method']}: "
              f"p_v = {record['p_v_kw_per_m3']:.4g} kW/m^3, R = {d['radius']:.3f} m, D = {d['draft']:.3f} m")
        if record.get("check"):
            print(f"  check by {record['check']['method']}: p_v = {record['check']['p_v_kw_per_m3']:.4g} kW/m^3")
        if record.get("refinement"):
            r = record["refinement"]
            print(f"  refinement ({r['gradient']}): GA {r['p_v_ga_kw_per_m3']:.4g} -> "
                  f"{r['p_v_refined_kw_per_m3']:.4g} kW/m^3 by {r['method']}")
        t = record["timings"]
        print(f"  GA {t['ga_s']:.1f} s ({t['per_generation_s']:.3f} s/gen), total {t['total_s']:.1f} s")
        print(f"  result: {path}")
    return 130 if interrupted or record.get("stopped") else 0
