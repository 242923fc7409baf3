"""``wecviz distill``: one student network per surrogate family, trained on the committee mean (the GA's fast path)."""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

from wecviz.cli import UsageError
from wecviz.hydro.surrogate import DEFAULT_MODEL_DIR, SurrogateLoadError, load_models, save_student
from wecviz.learn.distill import QUICK, DistillConfig, distill
from wecviz.learn.qbc import _log_to

HELP = ("Distil the SM-MBE committees into one network per family (trained on the committee mean; "
        "used only by the GA's fast path).")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--models", default=None,
                        help="committee directory; the students are written next to it (default: data/models; "
                             "with --quick a temporary copy)")
    parser.add_argument("--work", default=None,
                        help="checkpoint directory (resumed if it holds checkpoints of the same settings; "
                             "default work-cache/distill, with --quick a temporary directory)")
    parser.add_argument("--quick", action="store_true", help="smoke configuration for tests (never writes data/models)")
    parser.add_argument("--steps", type=int, default=None, help="optimiser steps per family (default 7000)")
    parser.add_argument("--budget-minutes", type=float, default=None,
                        help="stop after this many minutes of training (checkpointed; rerun resumes)")
    parser.add_argument("--json", action="store_true", help="print the manifest's student entry as JSON")


def run(args: argparse.Namespace) -> int:
    cfg = QUICK if args.quick else DistillConfig()
    if args.steps is not None:
        if args.steps < 1:
            raise UsageError(f"--steps: must be >= 1, got {args.steps}")
        cfg = replace(cfg, steps=args.steps)
    if args.budget_minutes is not None and not args.budget_minutes > 0:
        raise UsageError(f"--budget-minutes: must be > 0, got {args.budget_minutes}")
    source = Path(args.models) if args.models else DEFAULT_MODEL_DIR
    try:
        load_models(source)
    except SurrogateLoadError as exc:
        raise UsageError(f"--models: {exc}") from exc
    tmp = Path(tempfile.mkdtemp(prefix="wecviz-distill-")) if args.quick else None
    if tmp is not None:  # the students go next to a copy of the committees, never into data/models
        out = tmp / "models"
        out.mkdir()
        for name in ("manifest.json", "surrogate.safetensors"):
            (out / name).write_bytes((source / name).read_bytes())
    else:
        out = source
    work = Path(args.work) if args.work else (tmp / "work" if tmp else Path("work-cache") / "distill")
    work.mkdir(parents=True, exist_ok=True)
    log = _log_to(work / "distill.log", sys.stderr)  # stdout holds the result (--json)
    models = load_models(out)
    students, info = distill(models, cfg, work, log, args.budget_minutes)
    if students is None:
        log(f"budget spent after {info['wall_s']:.0f} s; rerun the same command to resume from {work}")
        return 0
    path = save_student(students, out, info)
    entry = json.loads((out / "manifest.json").read_text())["student"]
    if args.json:
        print(json.dumps({"out": str(path), **entry}, indent=2))
    else:
        print(f"students written to {path} ({sum(info['training_s'].values()):.0f} s of training); RMS error against the committee mean "
              "(standardised outputs, student / one member): "
              + ", ".join(f"{f} {e['student']:.4f}/{e['member']:.4f}" for f, e in entry["errors"].items()))
    return 0
