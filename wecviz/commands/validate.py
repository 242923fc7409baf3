"""``wecviz validate``: p_v of random designs by sm-mbe, ms-mbe and ms; error distributions and plots."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from wecviz.cli import UsageError
from wecviz.learn.validation import SUMMARY_DIR, run_validation
from wecviz.sites import SITE_IDS

HELP = "Validate the SM-MBE surrogates: p_v errors vs ms-mbe and ms on random feasible 5-WEC designs."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--samples", type=int, default=2000, help="random designs evaluated by sm-mbe (default 2000)")
    parser.add_argument("--ms-mbe-samples", type=int, default=None,
                        help="first designs also evaluated by ms-mbe (default: all --samples)")
    parser.add_argument("--ms-samples", type=int, default=None,
                        help="first designs also evaluated by ms (default: min(--samples, 300))")
    parser.add_argument("--site", default="N46229", help="site id (NAWC24, NAEC8, PI14, N46229; default N46229)")
    parser.add_argument("--seed", type=int, default=7, help="random seed of the designs (default 7)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--plots", default=None, help="directory for validation.png and validation.html")
    parser.add_argument("--out", default=None,
                        help="summary directory (default: the shipped data/validation, read by the dashboard)")
    parser.add_argument("--work", default="work-cache/validate", help="resumable results directory")
    parser.add_argument("--models", default=None, help="surrogate model directory (default data/models)")
    parser.add_argument("--scheduler", default=None, help="dask.distributed scheduler address (default: LocalCluster)")
    parser.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (default 2)")
    parser.add_argument("--minutes", type=float, default=None,
                        help="stop waiting for MS results after this many minutes (rerun resumes)")
    parser.add_argument("--summary-only", action="store_true",
                        help="run no new MS evaluation: summarise the results already in --work")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    if args.samples < 1:
        raise UsageError("--samples: must be >= 1")
    ms_mbe = args.samples if args.ms_mbe_samples is None else args.ms_mbe_samples
    ms = min(args.samples, 300) if args.ms_samples is None else args.ms_samples
    for name, v in (("--ms-mbe-samples", ms_mbe), ("--ms-samples", ms)):
        if not 0 <= v <= args.samples:
            raise UsageError(f"{name}: must be in [0, --samples={args.samples}]")
    if args.workers < 1:
        raise UsageError("--workers: must be >= 1")
    if args.site not in SITE_IDS:
        raise UsageError(f"--site: one of {', '.join(SITE_IDS)}, got {args.site!r}")
    deadline = None if args.minutes is None else time.time() + 60.0 * args.minutes
    out = SUMMARY_DIR if args.out is None else Path(args.out)
    summary = run_validation(args.samples, ms_mbe, ms, site_id=args.site, seed=args.seed, work=Path(args.work),
                             out=out, plots=Path(args.plots) if args.plots else None,
                             scheduler=args.scheduler, n_workers=args.workers, progress=not args.no_progress,
                             models=args.models, deadline=deadline, summary_only=args.summary_only)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"site {summary['site']}: designs {summary['n_designs']}")
        for name, e in summary["errors"].items():
            if e.get("n"):
                print(f"  {name:18s} n={e['n']:5d}  |rel err| median {e['median']:.2e}  p95 {e['p95']:.2e}  "
                      f"p99 {e['p99']:.2e}  max {e['max']:.2e}")
            else:
                print(f"  {name:18s} n=0")
    return 0
