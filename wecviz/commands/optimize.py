"""``wecviz optimize``: one GA co-design study at one site, with a progress bar and an atomic result file."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from typing import TYPE_CHECKING

from wecviz.bookkeeping import BOOKKEEPINGS
from wecviz.cli import UsageError
from wecviz.commands._args import choice, integer, n_omega, number, output_folder
from wecviz.design import DesignError
from wecviz.hydro.providers import METHODS
from wecviz.optimize import studies  # run_study, make_evaluator, refine_record: looked up at call time
from wecviz.optimize.baselines import (
    grid_rank_check,
    layout_percentile,
    plot_percentile,
    plot_sensitivity,
    sensitivity_map,
)
from wecviz.optimize.problems import LAYOUT_ENCODINGS, OBJECTIVES, study_spec
from wecviz.optimize.results import jsonable, read_result
from wecviz.optimize.studies import MAX_STUDY_DEVICES, StudyRequest, single_threaded_torch
from wecviz.sites import SCENARIOS, SITE_IDS

if TYPE_CHECKING:
    from wecviz.optimize.results import StudyResult

HELP = "Optimise plant, control and layout at a site (pymoo GA; optional gradient polish and MS check)."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the sub-command's options."""
    parser.add_argument(
        "--study",
        default="III",
        help="I (plant+layout, fixed control), II (+farm control), III (+device control), "
        "or a toolbox P, C, L, LP, PC, PCL (default III)",
    )
    parser.add_argument(
        "--control",
        choices=("farm", "device"),
        default=None,
        help="control level for toolboxes with C (default: farm; I/II/III fix their own)",
    )
    parser.add_argument("--n", default="5", help="number of devices (default 5, the paper's; 2-200)")
    parser.add_argument(
        "--encoding",
        default="auto",
        help="layout variables: xy (per-device x, y), grid (grid plus offsets) or auto "
        f"(default: grid above {XY_ENCODING_MAX_N} devices)",
    )
    parser.add_argument("--site", default="NAWC24", help="site id: NAWC24, NAEC8, PI14, N46229 (default NAWC24)")
    parser.add_argument("--scenario", default="hist", help="climate scenario: hist, rcp45, rcp85 (default hist)")
    parser.add_argument(
        "--method",
        default=None,
        help="hydrodynamics optimised with: sm-mbe (default), ms-mbe, ms; with --from and --refine, the polish's",
    )
    parser.add_argument(
        "--check-method", default="ms", help="method that checks the answer (default ms; 'none' to skip)"
    )
    parser.add_argument("--pop", default="200", help="GA population size (default 200)")
    parser.add_argument("--gens", default="100", help="GA generations (default 100)")
    parser.add_argument("--seed", default="0", help="random seed (default 0)")
    parser.add_argument("--refine", action="store_true", help="gradient polish (SLSQP) of the GA's best")
    parser.add_argument("--refine-iter", default="50", help="SLSQP iterations of the polish (default 50)")
    parser.add_argument("--objective", default="p_v", help="maximised objective: p_v, farm_power, aep (default p_v)")
    parser.add_argument(
        "--heave-limit", default=None, help="constraint: max significant heave amplitude / draft <= this (optional)"
    )
    parser.add_argument(
        "--relative-heave-limit",
        default=None,
        help="constraint: max significant heave relative to the incident wave / draft <= this (optional)",
    )
    parser.add_argument(
        "--stroke-limit", default=None, help="constraint: max significant PTO stroke <= this many m (optional)"
    )
    parser.add_argument(
        "--power-limit-kw",
        default=None,
        help="constraint: each device's delivered mean power <= this many kW (optional)",
    )
    parser.add_argument(
        "--n-omega", default=None, help="frequencies of the grid on 0.3-2.0 rad/s (default 200, the paper's)"
    )
    parser.add_argument(
        "--bookkeeping",
        default=None,
        help="physical (default) or toolbox: optimise the objective as the reference toolbox books it "
        "(p_v: the paper's P over n pi R^2 2D; farm_power: the paper's P in MW); with --from, the record's",
    )
    parser.add_argument("--out", default="results", help="folder of the result file (default ./results)")
    parser.add_argument("--json", action="store_true", help="print the result JSON to stdout")
    base = parser.add_argument_group("baselines (the seed's appendix), evaluated by --baseline-method")
    base.add_argument(
        "--from",
        dest="from_result",
        default=None,
        metavar="RESULT",
        help="skip the GA: take the design of an earlier result file",
    )
    base.add_argument(
        "--percentile",
        default=None,
        metavar="N",
        help="compare with N random feasible layouts (same plant and control); histogram PNG",
    )
    base.add_argument(
        "--sensitivity",
        default=None,
        metavar="DEVICES",
        help="comma-separated device numbers (1-based) for position sensitivity maps (PNG)",
    )
    base.add_argument("--sens-half-width", default="30", help="half-width of the sensitivity grid (m, default 30)")
    base.add_argument("--sens-grid", default="21", help="points per axis of the sensitivity grid (default 21)")
    base.add_argument("--baseline-method", default="ms", help="method of the baselines (default ms)")
    base.add_argument(
        "--baseline-n-omega", default=None, help="frequency count of the baselines' grid (default: the study's, 200)"
    )
    base.add_argument(
        "--rank-check",
        default=None,
        metavar="K",
        help="with --percentile and a smaller --baseline-n-omega: re-evaluate the optimum and the first K random "
        "layouts on the study's grid (default 200) and report the rank correlation of the two grids",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


XY_ENCODING_MAX_N: int = 10
"""Largest farm for which ``--encoding auto`` keeps the per-device x, y encoding."""
MAX_POP: int = 10000
"""Largest GA population the CLI accepts."""
MAX_GENS: int = 100000
"""Most GA generations the CLI accepts (Ctrl-C or SIGTERM stops a run early and keeps its result)."""
MAX_LAYOUTS: int = 100000
"""Most random layouts of --percentile."""
MAX_SENS_GRID: int = 201
"""Most points per axis of --sens-grid."""
LARGE_FARM_BATCH: int = 5
"""Random layouts per checkpoint above XY_ENCODING_MAX_N devices (one MS layout at N = 50 takes 5-18 s on 20
frequencies on a loaded 2-core machine); smaller farms checkpoint every 50."""


def _int(text: str, name: str, minimum: int, maximum: int | None = None) -> int:
    return integer(text, name, minimum, maximum)


def _positive(text: str | None, name: str) -> float | None:
    return None if text is None else number(text, name, 0.0, None)


def request_from_args(args: argparse.Namespace):
    """Validate the options into a :class:`~wecviz.optimize.studies.StudyRequest` (UsageError on bad input)."""
    if args.site not in SITE_IDS:
        raise UsageError("--site", f"{args.site!r} is not one of {', '.join(SITE_IDS)}")
    if args.scenario not in SCENARIOS:
        raise UsageError(f"--scenario: {args.scenario!r} is not one of {', '.join(SCENARIOS)}")
    method = args.method or "sm-mbe"
    if method not in METHODS:
        raise UsageError(f"--method: {method!r} is not one of {', '.join(METHODS)}")
    check = None if str(args.check_method).lower() == "none" else args.check_method
    if check is not None and check not in METHODS:
        raise UsageError(f"--check-method: {check!r} is not one of {', '.join(METHODS)} or none")
    if args.objective not in OBJECTIVES:
        raise UsageError(f"--objective: {args.objective!r} is not one of {', '.join(OBJECTIVES)}")
    bookkeeping = choice(args.bookkeeping or "physical", "--bookkeeping", BOOKKEEPINGS)
    if bookkeeping != "physical" and args.objective == "aep":
        raise UsageError("--objective", f"aep has no {bookkeeping} bookkeeping; choose p_v or farm_power")
    try:
        spec = study_spec(args.study, args.control)
    except ValueError as exc:
        name = "--control" if str(exc).startswith("control") else "--study"
        raise UsageError(name, str(exc).split(": ", 1)[-1]) from None
    if args.control is not None and not spec.has_control:
        raise UsageError("--control", f"study {args.study.upper()} does not optimise the control, so --control "
                         "would be ignored; use a study with C (II, III, C, PC, PCL)")
    limit_kw = _positive(args.power_limit_kw, "--power-limit-kw")
    n_devices = _int(args.n, "--n", 2, MAX_STUDY_DEVICES)
    encoding = args.encoding
    if encoding not in ("auto", *LAYOUT_ENCODINGS):
        raise UsageError("--encoding", f"{encoding!r} is not one of auto, {', '.join(LAYOUT_ENCODINGS)}")
    if encoding == "grid" and not spec.layout:
        raise UsageError("--encoding", f"study {args.study.upper()} does not optimise the layout, so --encoding "
                         "would be ignored; use a study with L (I, II, III, L, LP, PCL)")
    if encoding == "auto":
        encoding = "grid" if spec.layout and n_devices > XY_ENCODING_MAX_N else "xy"
    return StudyRequest(
        site=args.site,
        study=args.study.upper(),
        control=args.control if spec.has_control else None,
        scenario=args.scenario,
        method=method,
        check_method=check,
        pop_size=_int(args.pop, "--pop", 2, MAX_POP),
        n_gen=_int(args.gens, "--gens", 1, MAX_GENS),
        seed=_int(args.seed, "--seed", 0, 2**32 - 1),
        refine=bool(args.refine),
        refine_maxiter=_int(args.refine_iter, "--refine-iter", 0, 10000),
        objective=args.objective,
        heave_limit=_positive(args.heave_limit, "--heave-limit"),
        relative_heave_limit=_positive(args.relative_heave_limit, "--relative-heave-limit"),
        stroke_limit_m=_positive(args.stroke_limit, "--stroke-limit"),
        device_power_limit_w=None if limit_kw is None else 1e3 * limit_kw,
        n_omega=None if args.n_omega is None else n_omega(args.n_omega),
        bookkeeping=bookkeeping,
        n_devices=n_devices,
        layout_encoding=encoding,
    )


def result_path(out_dir: str, request) -> str:
    """``OUT/optimize-<study>-<site>-<scenario>-<method>[-n<N>][-grid][-nw<N>][-<limits>]-pop<P>-gen<G>-seed<S>.json``.

    ``<study>`` carries the control level of toolboxes with C (``PC-device``); a non-default
    objective, the toolbox bookkeeping and the constraints are added (``-aep``, ``-toolbox``,
    ``-heave0.5``, ``-pmax300kW``), so runs with different settings never overwrite each other.
    """
    from pathlib import Path


    extra = "" if request.n_devices == 5 else f"-n{request.n_devices}"
    extra += "-grid" if request.layout_encoding == "grid" else ""
    extra += "" if request.n_omega is None else f"-nw{request.n_omega}"
    extra += "" if request.objective == "p_v" else f"-{request.objective}"
    extra += "" if request.bookkeeping == "physical" else f"-{request.bookkeeping}"
    extra += "" if request.heave_limit is None else f"-heave{request.heave_limit:g}"
    extra += "" if request.device_power_limit_w is None else f"-pmax{request.device_power_limit_w / 1e3:g}kW"
    study = study_spec(request.study, request.control).name
    return str(
        Path(out_dir) / f"optimize-{study}-{request.site}-{request.scenario}-{request.method}"
        f"{extra}-pop{request.pop_size}-gen{request.n_gen}-seed{request.seed}.json"
    )


def _ga_record(args: argparse.Namespace, request) -> tuple[StudyResult, bool]:
    """Run the study with a progress bar (GA in a worker thread: Ctrl-C or SIGTERM stops between generations)."""
    import signal
    import threading


    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(
            total=request.n_gen,
            desc=f"Study {request.study} {request.site} {request.method}",
            unit="gen",
            file=sys.stderr,
            leave=True,
        )

    def on_generation(event) -> None:
        if bar is not None:
            bar.update(1)
            bar.set_postfix(
                best=f"{event.best_p_v:.4g}", mean=f"{event.mean_p_v:.4g}", feasible=f"{event.feasible_fraction:.2f}"
            )

    stop = threading.Event()
    done = threading.Event()
    box: dict = {}

    def work() -> None:
        try:
            box["record"] = studies.run_study(request, on_generation=on_generation, stop_event=stop)
        except BaseException as exc:  # noqa: BLE001 -- re-raised in the main thread
            box["error"] = exc
        finally:
            done.set()

    requested: list[int] = []

    def on_signal(signum, frame) -> None:  # Ctrl-C (SIGINT) or SIGTERM (kill, a batch scheduler)
        requested.append(signum)  # only recorded: an exception raised inside Event.wait could leave its lock held

    in_main = threading.current_thread() is threading.main_thread()
    stop_signals = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, on_signal) for s in stop_signals} if in_main else {}
    thread = threading.Thread(target=work, name="wecviz-optimize", daemon=True)
    thread.start()
    interrupted = False
    try:
        while not done.is_set():  # an Event, not Thread.join, checked for signals every 0.2 s
            done.wait(0.2)
            if requested and not interrupted:
                interrupted = True
                stop.set()
                print("\nwecviz optimize: stopping after the current generation...", file=sys.stderr)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if bar is not None:
        bar.close()
    if "error" in box:
        raise box["error"]
    return box["record"], interrupted


def baseline_options(args: argparse.Namespace, n_devices: int) -> dict | None:
    """The baseline options, checked before the GA runs (None when no baseline is asked for)."""
    if args.percentile is None and args.sensitivity is None and args.rank_check is None:
        return None
    choice(args.baseline_method, "--baseline-method", METHODS)
    opts: dict = {"n_omega": None if args.baseline_n_omega is None else n_omega(args.baseline_n_omega,
                                                                               "--baseline-n-omega")}
    if args.percentile is not None:
        opts["percentile"] = _int(args.percentile, "--percentile", 1, MAX_LAYOUTS)
    if args.sensitivity is not None:
        opts["half_width"] = _positive(args.sens_half_width, "--sens-half-width")
        opts["grid"] = _int(args.sens_grid, "--sens-grid", 2, MAX_SENS_GRID)
        devices = [_int(text.strip(), "--sensitivity", 1) for text in str(args.sensitivity).split(",")]
        for device in devices:
            if device > n_devices:
                raise UsageError("--sensitivity", f"device {device} does not exist (the design has {n_devices}; "
                                 f"give numbers in 1..{n_devices})")
        opts["devices"] = devices
    if args.rank_check is not None:
        if "percentile" not in opts:
            raise UsageError("--rank-check", "needs --percentile N (it re-evaluates the first K of those layouts)")
        if opts["n_omega"] is None:
            raise UsageError("--rank-check", "needs --baseline-n-omega (a grid other than the study's, which it "
                             "checks against)")
        opts["rank_check"] = _int(args.rank_check, "--rank-check", 2, opts["percentile"])
    return opts


def _baselines(args: argparse.Namespace, opts: dict, request, record: StudyResult, out_dir: str) -> dict:
    """Random-layout percentile and sensitivity maps of the record's design (files in out_dir)."""
    from pathlib import Path

    design = record.design
    n_omega = request.n_omega if opts["n_omega"] is None else opts["n_omega"]
    evaluator = studies.make_evaluator(request.site, request.scenario, args.baseline_method, n_omega)
    stem = Path(result_path(out_dir, request)).stem + ("" if n_omega is None else f"-bnw{n_omega}")
    out: dict = {"method": args.baseline_method, "n_omega": n_omega}
    if "percentile" in opts:
        n = opts["percentile"]

        def progress(done: int, total: int) -> None:
            if not args.no_progress:
                print(f"  random layouts: {done}/{total}", file=sys.stderr)

        res = layout_percentile(
            evaluator,
            design,
            n_layouts=n,
            seed=request.seed or 0,
            batch=50 if design.n <= XY_ENCODING_MAX_N else LARGE_FARM_BATCH,
            checkpoint=Path(out_dir) / f"{stem}-percentile.npz",
            progress=progress,
        )
        png = plot_percentile(
            res,
            Path(out_dir) / f"{stem}-percentile.png",
            title=f"Study {request.study} at {request.site}: optimum vs {n} random layouts",
        )
        out["percentile"] = res.to_dict() | {"png": str(png)}
        if "rank_check" in opts:
            fine = studies.make_evaluator(request.site, request.scenario, args.baseline_method, request.n_omega)

            def rank_progress(done: int, total: int) -> None:
                if not args.no_progress:
                    print(f"  rank check on the study's grid: {done}/{total}", file=sys.stderr)

            check = grid_rank_check(fine, res, opts["rank_check"], Path(out_dir) / f"{stem}-rank-check.npz",
                                    rank_progress)
            out["rank_check"] = check.to_dict()
    if "devices" in opts:
        maps = []
        for device in opts["devices"]:
            smap = sensitivity_map(evaluator, design, device=device - 1, half_width=opts["half_width"],
                                   n_grid=opts["grid"], batch=50)
            png = plot_sensitivity(smap, Path(out_dir) / f"{stem}-sensitivity-wec{device}.png")
            maps.append(smap.to_dict() | {"png": str(png)})
        out["sensitivity"] = maps
    return out


def _read_from(path: str) -> StudyResult:
    """The record of ``--from RESULT``, every field the command uses checked (UsageError names it)."""
    try:
        record = read_result(path)
    except OSError as exc:
        raise UsageError(path, f"cannot read the result file: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise UsageError(path, "not a UTF-8 text file; expected a wecviz optimize result (JSON)") from None
    except DesignError as exc:
        raise UsageError(f"{path}: design", "; ".join(v.message for v in exc.violations[:5])) from None
    except (ValueError, RecursionError) as exc:
        raise UsageError(path, str(exc).removeprefix(f"{path}: ")) from None
    except (TypeError, AttributeError, KeyError) as exc:  # a field of the wrong JSON type
        raise UsageError(path, f"malformed wecviz optimize result ({exc})") from None
    if not isinstance(record.settings, dict):
        raise UsageError(f"{path}: settings", "missing or not an object; expected a wecviz optimize result")
    return record


def run(args: argparse.Namespace) -> int:
    """Run the study (or load one with --from), then the requested baselines; write the result file."""
    request = request_from_args(args)
    output_folder(args.out, "--out")
    record = None
    if args.from_result is not None:
        record = _read_from(args.from_result)
        s = record.settings
        keep = ("site", "scenario", "study", "control", "seed", "n_omega", "pop_size", "n_gen", "n_devices",
                "layout_encoding")
        keep += () if args.method else ("method",)
        keep += () if args.bookkeeping else ("bookkeeping",)
        try:
            request = dataclasses.replace(request, **{k: s[k] for k in keep if k in s})
        except (TypeError, ValueError) as exc:
            raise UsageError(f"{args.from_result}: settings", str(exc)) from None
    n_devices = record.design.n if record else request.n_devices
    baselines = baseline_options(args, n_devices)
    interrupted = False
    if record is None:
        record, interrupted = _ga_record(args, request)
    elif args.refine:
        with single_threaded_torch():
            record = studies.refine_record(record, request)
    if baselines is not None and not interrupted:
        record = record.replace(baselines=jsonable(_baselines(args, baselines, request, record, args.out)))
    path = record.write(result_path(args.out, request))
    if args.json:
        print(record.to_json(indent=1))
    else:
        d = record.design
        print(
            f"Study {request.study} at {request.site} ({request.scenario}), {record.method}: "
            f"p_v = {record.p_v_kw_per_m3:.4g} kW/m^3, R = {d.radius:.3f} m, D = {d.draft:.3f} m"
        )
        if record.check:
            print(f"  check by {record.check.method}: p_v = {record.check.p_v_kw_per_m3:.4g} kW/m^3")
        if record.refinement:
            r = record.refinement
            print(
                f"  refinement ({r['gradient']}): GA {r['p_v_ga_kw_per_m3']:.4g} -> "
                f"{r['p_v_refined_kw_per_m3']:.4g} kW/m^3 by {r['method']}"
            )
        t = record.timings
        print(f"  GA {t.ga_s:.1f} s ({t.per_generation_s:.3f} s/gen), total {t.total_s:.1f} s")
        b = record.baselines or {}
        if "percentile" in b:
            pc = b["percentile"]
            print(
                f"  vs {pc['n_layouts']} random layouts by {b['method']}: percentile {pc['percentile']:.1f} "
                f"(90th pct {pc['p90_kw_per_m3']:.4g}, 99th pct {pc['p99_kw_per_m3']:.4g}, "
                f"optimum {pc['p_v_optimum_kw_per_m3']:.4g} kW/m^3)"
            )
        if "rank_check" in b:
            rc = b["rank_check"]
            print(
                f"  rank check, {rc['n_omega_coarse']} vs {rc['n_omega_fine']} frequencies, optimum + "
                f"{rc['n_layouts']} layouts: Spearman {rc['spearman_rho']:.3f}, p_v change <= "
                f"{100 * rc['max_relative_change']:.2f} %, optimum ranked {rc['optimum_rank_coarse']} / "
                f"{rc['optimum_rank_fine']}"
            )
        for m in b.get("sensitivity", []):
            print(
                f"  sensitivity WEC {m['device'] + 1}: best grid point {m['distance_to_best_m']:.1f} m away, "
                f"p_v {m['p_v_best']:.4g} vs {m['p_v_design']:.4g} kW/m^3"
            )
        print(f"  result: {path}")
    return 130 if interrupted or record.stopped else 0
