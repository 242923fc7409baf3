"""``wecviz bench``: timings of the named benchmark sections (see :mod:`wecviz.bench`)."""

from __future__ import annotations

import argparse

from wecviz import bench
from wecviz.cli import UsageError
from wecviz.commands._args import integer

HELP = "Run benchmark sections (e.g. hydro), print a table or JSON, optionally update docs/benchmarks.md."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the sub-command's options."""
    parser.add_argument("sections", nargs="*", metavar="SECTION", help="section names (default: all but scaling, which runs for minutes)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument("--write-docs", action="store_true", help="rewrite the sections in docs/benchmarks.md")
    parser.add_argument("--quick", action="store_true",
                        help="small configuration of each section (seconds; a smoke test, not for the docs)")
    parser.add_argument("--against", metavar="REF",
                        help="browser section: also measure this checkout folder (with app.py), side by side")
    parser.add_argument("--wecs", default=None, metavar="N",
                        help="browser section: open the page with a grid of N WECs (5-50; default the 5-WEC layout)")
    parser.add_argument("--repeats", default=None, metavar="N",
                        help="browser section: repetitions per checkout, each on a fresh server (default 3)")


def run(args: argparse.Namespace) -> int:
    """Run the requested sections."""
    unknown = [s for s in args.sections if s not in bench.SECTIONS]
    if unknown:
        raise UsageError(f"SECTION: unknown section(s) {', '.join(unknown)}; available: {', '.join(bench.SECTIONS)}")
    if args.quick and args.write_docs:
        raise UsageError("--quick: cannot be combined with --write-docs (the docs hold the full measurements)")
    for option, value in (("--against", args.against), ("--wecs", args.wecs), ("--repeats", args.repeats)):
        if value is not None and args.sections != ["browser"]:
            raise UsageError(f"{option}: only with the browser section (wecviz bench browser {option} ...)")
    wecs = None if args.wecs is None else integer(args.wecs, "--wecs", 5, 50)
    repeats = None if args.repeats is None else integer(args.repeats, "--repeats", 1, 100)
    bench.run(args.sections or None, as_json=args.json, docs=args.write_docs, quick=args.quick,
              against=args.against, wecs=wecs, repeats=repeats)
    return 0
