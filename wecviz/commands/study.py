"""``wecviz study``: the seed's study grid (sites x Studies I-III) on Dask, written as Tables 2-4."""

from __future__ import annotations

import argparse
import sys

from wecviz.bookkeeping import BOOKKEEPINGS
from wecviz.cli import UsageError
from wecviz.commands._args import choice, scheduler_client
from wecviz.commands.optimize import _int
from wecviz.hydro.providers import METHODS
from wecviz.optimize.studies import _expand, run_batch
from wecviz.sites import SCENARIOS

HELP = "Run Studies I-III at the sites on Dask; write Tables 2-4 (CSV + Markdown) and layout plots."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the sub-command's options."""
    parser.add_argument("--sites", default="all", help="comma-separated site ids or 'all' (default all)")
    parser.add_argument("--studies", default="I,II,III", help="comma-separated studies (default I,II,III)")
    parser.add_argument(
        "--scheduler", default=None, help="address of a running Dask scheduler, or 'local' (default: start a LocalCluster)"
    )
    parser.add_argument("--workers", default="2", help="LocalCluster worker processes (default 2)")
    parser.add_argument("--scenario", default="hist", help="climate scenario (default hist)")
    parser.add_argument("--method", default="sm-mbe", help="hydrodynamics optimised with (default sm-mbe)")
    parser.add_argument("--check-method", default="ms", help="method of the check column (default ms; 'none')")
    parser.add_argument("--pop", default="200", help="GA population size (default 200)")
    parser.add_argument("--gens", default="100", help="GA generations (default 100)")
    parser.add_argument("--seed", default="0", help="random seed (default 0)")
    parser.add_argument("--refine", action="store_true", help="gradient polish of each GA answer")
    parser.add_argument("--n-omega", default=None, help="frequencies of the grid (default 200)")
    parser.add_argument(
        "--bookkeeping",
        default="physical",
        help="physical (default) or toolbox: optimise p_v as the reference toolbox books it (the paper's P "
        "over n pi R^2 2D); tables and run files gain a -toolbox suffix",
    )
    parser.add_argument("--out", default="results/studies", help="output folder (default ./results/studies)")



def run(args: argparse.Namespace) -> int:
    """Validate, run the grid and report the files written."""
    try:
        sites, studies = _expand(args.sites, args.studies)
    except ValueError as exc:
        name = "--sites" if str(exc).startswith("sites") else "--studies"
        raise UsageError(f"{name}: {str(exc).split(': ', 1)[-1]}") from None
    if args.scenario not in SCENARIOS:
        raise UsageError(f"--scenario: {args.scenario!r} is not one of {', '.join(SCENARIOS)}")
    if args.method not in METHODS:
        raise UsageError(f"--method: {args.method!r} is not one of {', '.join(METHODS)}")
    check = None if str(args.check_method).lower() == "none" else args.check_method
    if check is not None and check not in METHODS:
        raise UsageError(f"--check-method: {check!r} is not one of {', '.join(METHODS)} or none")
    workers = _int(args.workers, "--workers", 1)
    bookkeeping = choice(args.bookkeeping, "--bookkeeping", BOOKKEEPINGS)

    def done(rec) -> None:
        s = rec.settings
        print(
            f"  done: Study {s['study']} at {s['site']}: p_v = {rec.p_v_kw_per_m3:.4g} kW/m^3 "
            f"({rec.timings.total_s:.1f} s)",
            file=sys.stderr,
        )

    print(
        f"wecviz study: {len(sites) * len(studies)} runs on {args.scheduler or f'a LocalCluster of {workers} workers'}",
        file=sys.stderr,
    )
    client = scheduler_client(args.scheduler, workers) if args.scheduler else None
    try:
        res = run_batch(
            sites,
            studies,
            out_dir=args.out,
            client=client,
            cluster_kwargs={"n_workers": workers},
            on_done=done,
            scenario=args.scenario,
            method=args.method,
            check_method=check,
            pop_size=_int(args.pop, "--pop", 2),
            n_gen=_int(args.gens, "--gens", 1),
            seed=_int(args.seed, "--seed", 0),
            refine=args.refine,
            n_omega=None if args.n_omega is None else _int(args.n_omega, "--n-omega", 2),
            bookkeeping=bookkeeping,
        )
    finally:
        if client is not None:
            client.close()
    for path in res.files:
        if path.suffix == ".md":
            print(path.read_text(encoding="utf-8"))
    print(f"wecviz study: {len(res.records)} runs in {res.elapsed_s:.1f} s; files in {args.out}", file=sys.stderr)
    return 0
