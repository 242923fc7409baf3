"""``wecviz site ID``: the per-year sea-state probability matrices of one site and their nodes."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from wecviz.cli import UsageError
from wecviz.commands._args import choice, integer, number
from wecviz.sites import METHODS, SCENARIOS, SITE_IDS, SiteDataError, load_csv_site, load_site

HELP = "Per-year sea-state probability matrix (Hs x Tp nodes) of a site (an id or a CSV file of Hs, Tp)."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the sub-command's options."""
    parser.add_argument("id", metavar="ID", help="site id (NAWC24, NAEC8, PI14, N46229) or a CSV file with Hs, Tp")
    parser.add_argument("--scenario", default="hist", help="hist, rcp45 or rcp85 (default hist)")
    parser.add_argument("--method", default="gauss-kde", help="gauss-kde (default) or scatter")
    parser.add_argument("--n-gq", default="20", help="Legendre-Gauss nodes per axis for gauss-kde (default 20)")
    parser.add_argument("--bins", default="0.5,1.0", help="scatter bin widths HS_M,TP_S (default 0.5,1.0)")
    parser.add_argument("--year", default=None, help="print only this year (1-based block or calendar year)")
    parser.add_argument("--json", action="store_true", help="print JSON (field names in docs/sites.md)")


def _load(args: argparse.Namespace):
    """The site climate of ``args.id`` (a site id or a CSV file); every option checked first.

    ``args._id_option`` / ``args._method_option`` name the options in messages when another
    command (evaluate: ``--site`` / ``--probability``) calls this.
    """
    id_option = getattr(args, "_id_option", "ID")
    choice(args.method, getattr(args, "_method_option", "--method"), METHODS)
    n_gq = integer(args.n_gq, "--n-gq", 2, 200)
    parts = str(args.bins).split(",")
    if len(parts) != 2:
        raise UsageError("--bins", f"expected two widths HS_M,TP_S, got {args.bins!r}")
    bins = (number(parts[0], "--bins", 0.1, 30.0, lo_open=False, unit="m (Hs width)"),
            number(parts[1], "--bins", 0.1, 40.0, lo_open=False, unit="s (Tp width)"))
    if args.id in SITE_IDS:
        choice(args.scenario, "--scenario", SCENARIOS)
        return load_site(args.id, args.scenario, args.method, n_gq, bins)
    path = Path(args.id)
    if path.suffix.lower() == ".csv" or path.is_file():
        try:
            return load_csv_site(path, name=path.stem, method=args.method, n_gq=n_gq, bins=bins)
        except SiteDataError as exc:
            raise UsageError(str(path), str(exc)) from None
    if id_option == "ID":  # the site command: the value is the culprit
        raise UsageError(str(args.id), f"unknown site id; known: {', '.join(SITE_IDS)} (or a CSV file path)")
    raise UsageError(id_option, f"unknown site {args.id!r}; known: {', '.join(SITE_IDS)} (or a CSV file path)")


def run(args: argparse.Namespace) -> int:
    """Print the probability matrices."""
    climate = _load(args)
    record = climate.probability_record()
    if args.year is not None:
        label = integer(args.year, "--year", -(10**6), 10**6)
        if label not in climate.year_labels:
            raise UsageError(f"--year: must be one of {climate.year_labels[0]}..{climate.year_labels[-1]}, got {label}")
        k = climate.year_labels.index(label)
        record["year_labels"] = [label]
        record["probability"] = [record["probability"][k]]
    if args.json:
        print(json.dumps(record))
        return 0
    print(
        f"{record['site']} ({record['region']}), scenario {record['scenario']}, method {record['method']}, "
        f"{record['years']} year{'s' if record['years'] != 1 else ''}; rows Hs (m), columns Tp (s); each year's probabilities sum to 1"
    )
    if record["dropped_partial_years"]:
        print("partial calendar years dropped (not counted as years): "
              + ", ".join(str(y) for y in record["dropped_partial_years"]))
    corner = "Hs\\Tp"
    tp_head = " ".join(f"{t:>6.2f}" for t in record["tp_nodes_s"])
    for label, matrix in zip(record["year_labels"], record["probability"]):
        print(f"\nyear {label}")
        print(f"{corner:>6} {tp_head}")
        for hs, row in zip(record["hs_nodes_m"], matrix):
            print(f"{hs:>6.2f} " + " ".join(f"{p:>6.4f}" for p in row))
    return 0
