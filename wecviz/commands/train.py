"""``wecviz train``: retrain the SM-MBE surrogates from scratch with query-by-committee."""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from wecviz.cli import UsageError
from wecviz.hydro.surrogate import DEFAULT_MODEL_DIR
from wecviz.learn.qbc import SMOKE, TrainConfig, _log_to, run_pipeline

HELP = "Train the SM-MBE surrogate committees from MS samples (query-by-committee, Dask)."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default=None,
                        help="output directory for surrogate.safetensors + manifest.json (default: data/models; "
                             "with --smoke a temporary directory)")
    parser.add_argument("--data", default=None,
                        help="sample store directory (resumed if it exists; default: work-cache/learn, "
                             "with --smoke a temporary directory)")
    parser.add_argument("--smoke", action="store_true", help="tiny configuration for CI (never writes data/models)")
    parser.add_argument("--scheduler", default=None, help="dask.distributed scheduler address (default: LocalCluster)")
    parser.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (default 2)")
    parser.add_argument("--rounds", type=int, default=None, help="QBC rounds (default: the configuration's)")
    parser.add_argument("--budget-minutes", type=float, default=None,
                        help="wall-clock budget for MS generation in this call (tasks left stay planned)")
    parser.add_argument("--steps", type=int, default=None, help="final optimiser steps per pair family "
                        "(one-body families get 2.5x; default: the configuration's)")
    parser.add_argument("--hidden", type=int, default=None, help="MLP width (default 64)")
    parser.add_argument("--members", type=int, default=None, help="committee size K (default 5)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument("--json", action="store_true", help="print the manifest as JSON")


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    if args.workers < 1:
        raise UsageError("--workers: must be >= 1")
    if args.rounds is not None and args.rounds < 0:
        raise UsageError("--rounds: must be >= 0")
    if args.budget_minutes is not None and args.budget_minutes <= 0:
        raise UsageError("--budget-minutes: must be > 0")
    cfg = SMOKE if args.smoke else TrainConfig()
    if args.rounds is not None:
        cfg = replace(cfg, qbc_rounds=args.rounds)
    for name in ("steps", "hidden", "members"):
        value = getattr(args, name)
        if value is not None:
            if value < (2 if name == "members" else 1):
                raise UsageError(f"--{name}: must be >= {2 if name == 'members' else 1}")
            cfg = replace(cfg, **{name: value})
    tmp = Path(tempfile.mkdtemp(prefix="wecviz-train-")) if args.smoke else None
    out = Path(args.out) if args.out else (tmp / "models" if args.smoke else DEFAULT_MODEL_DIR)
    if args.smoke and out.resolve() == DEFAULT_MODEL_DIR.resolve():
        raise UsageError("--out: --smoke never writes the shipped models in data/models")
    data = Path(args.data) if args.data else (tmp / "samples" if args.smoke else Path("work-cache") / "learn")
    data.mkdir(parents=True, exist_ok=True)
    log = _log_to(data / "train.log")
    manifest = run_pipeline(data, out, cfg, scheduler=args.scheduler, n_workers=args.workers,
                            progress=not args.no_progress, budget_minutes=args.budget_minutes, log=log)
    if args.json:
        print(json.dumps({"out": str(out), **manifest}, indent=2))
    else:
        errs = manifest["heldout"]["errors"]
        print(f"models written to {out}; {manifest['training_data']['plant_tasks']} plant tasks, "
              f"{manifest['training_data']['pair_samples']} pair samples; held-out error relative to the "
              "isolated body: " + ", ".join(f"{k} {v['rel_to_isolated']:.4f}" for k, v in errs.items()))
    return 0
