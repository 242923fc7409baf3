"""``wecviz sites``: every packaged site and scenario with its mean wave climate and energy flux."""

from __future__ import annotations

import argparse
import json

from wecviz.commands._args import DEPTH_RANGE_M, number
from wecviz.conventions import Environment
from wecviz.sites import SCENARIOS, SITE_IDS, load_site

HELP = "List the packaged sites and scenarios: years, mean Hs/Tp, mean energy flux J (full JONSWAP spectra)."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the sub-command's options."""
    parser.add_argument("--json", action="store_true", help="print a JSON list (field names in docs/sites.md)")
    parser.add_argument("--depth", default="50", help="water depth for the group velocity (m), default 50")
    parser.add_argument(
        "--normalise", action="store_true", help="renormalise each JONSWAP spectrum to m0 = Hs^2/16 exactly"
    )


def run(args: argparse.Namespace) -> int:
    """Compute and print the site summaries."""
    depth = number(args.depth, "--depth", *DEPTH_RANGE_M, unit="m")
    env = Environment(depth=depth)
    rows = [
        load_site(site, scenario, normalise=args.normalise).summary(env) for site in SITE_IDS for scenario in SCENARIOS
    ]
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"Mean wave climate per site (J from each hourly record's full JONSWAP spectrum, depth {depth:g} m;")
    print(
        f"in-grid: fraction of m0 inside {rows[0]['omega_grid_rad_per_s'][0]:g}-"
        f"{rows[0]['omega_grid_rad_per_s'][1]:g} rad/s)"
    )
    header = (
        f"{'site':<7} {'region':<16} {'scen.':<6} {'years':>5} {'Hs m':>6} {'Tp s':>6} "
        f"{'J kW/m':>7} {'J min/max by year':>18} {'in-grid':>7}"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        span = f"{r['energy_flux_kw_per_m_min_year']:.1f} / {r['energy_flux_kw_per_m_max_year']:.1f}"
        print(
            f"{r['site']:<7} {r['region']:<16} {r['scenario']:<6} {r['years']:>5} {r['mean_hs_m']:>6.2f} "
            f"{r['mean_tp_s']:>6.2f} {r['mean_energy_flux_kw_per_m']:>7.2f} {span:>18} "
            f"{r['in_grid_energy_fraction']:>7.3f}"
        )
    return 0
