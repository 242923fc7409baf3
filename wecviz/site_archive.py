"""Build the project's compact copy of the USGS wave series (``data/sites/``).

Usage::

    python -m wecviz.site_archive build --from ../shared/data/usgs [--out data/sites]

This is the only module that reads the external USGS MATLAB files; the shipped
package (:mod:`wecviz.sites`) reads only what this script writes:

* ``data/sites/usgs_series.npz``: for each series ``<SITE>_<scenario>_hs_cm``
  and ``<SITE>_<scenario>_tp_ds``, the hourly significant wave height in
  centimetres and peak period in deciseconds as ``uint16`` (compressed). The
  source values are exactly representable at 0.01 m / 0.1 s, so the copy is
  lossless: ``hs_cm / 100.0`` and ``tp_ds / 10.0`` reproduce the source
  float64 values bit for bit (checked at build time). Every hour of the source
  is kept, including the partial last year.
* ``data/sites/sites.json``: site ids, regions, scenarios, hours, whole years,
  the source citation and the sha256 of the ``.npz``.

Latitude/longitude of the model output points are not included: they were not
found in public USGS documentation.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from wecviz.conventions import HOURS_PER_YEAR
from wecviz.files import atomic_path, write_text_atomic
from wecviz.resources import data_path

SITES: dict[str, str] = {
    "NAWC24": "Alaskan coast",
    "NAEC8": "East Coast",
    "PI14": "Pacific Islands",
    "N46229": "West Coast",
}
"""Site id -> region name (the seed paper's four candidate sites)."""

SCENARIOS: dict[str, tuple[str, str]] = {
    "hist": ("gfdlrcp_hist", "historical GFDL-driven hindcast, model climate 1976-2005"),
    "rcp45": ("gfdlrcp45_mid", "RCP4.5 mid-century projection"),
    "rcp85": ("gfdlrcp85_mid", "RCP8.5 mid-century projection"),
}
"""Scenario id -> (file-stem fragment, description)."""

VARIABLES: dict[str, tuple[str, str, float]] = {
    "hs": ("height", "cm", 100.0),
    "tp": ("period", "ds", 10.0),
}
"""Variable -> (MATLAB variable/file suffix, stored unit, scale from SI to stored integer)."""

CITATION = (
    "C. D. Storlazzi, J. B. Shope, L. H. Erikson, C. A. Hegermiller, P. L. Barnard (2015), "
    "Future wave and wind projections for United States and United-States-affiliated Pacific Islands, "
    "U.S. Geological Survey Open-File Report 2015-1001. WaveWatch III driven by the GFDL climate model. "
    "USGS data: public domain."
)

NPZ_NAME = "usgs_series.npz"
META_NAME = "sites.json"
DEFAULT_OUT = data_path("sites")
"""Where :func:`build` writes by default: the checkout's ``data/sites`` (what :mod:`wecviz.sites` reads)."""


def series_key(site: str, scenario: str, variable: str) -> str:
    """Array name inside the ``.npz``, e.g. ``NAWC24_hist_hs_cm``."""
    return f"{site}_{scenario}_{variable}_{VARIABLES[variable][1]}"


def encode(values: np.ndarray, scale: float, label: str) -> np.ndarray:
    """Encode float values (SI) as ``uint16`` integers of ``1/scale`` units; raise if lossy."""
    values = np.asarray(values, dtype=float).ravel()
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{label}: non-finite values in the source")
    q = np.round(values * scale)
    if q.min() < 0 or q.max() > np.iinfo(np.uint16).max:
        raise ValueError(f"{label}: values outside the uint16 range after scaling by {scale}")
    encoded = q.astype(np.uint16)
    if not np.array_equal(decode(encoded, scale), values):
        raise ValueError(f"{label}: values are not exact multiples of 1/{scale:g}; the copy would be lossy")
    return encoded


def decode(encoded: np.ndarray, scale: float) -> np.ndarray:
    """Inverse of :func:`encode`: ``uint16`` integers -> float64 SI values (division, bit-exact)."""
    return np.asarray(encoded, dtype=float) / scale


def _load_mat(path: Path, variable: str) -> np.ndarray:
    from scipy.io import loadmat

    content = loadmat(path)
    if variable not in content:
        raise ValueError(f"{path}: no MATLAB variable {variable!r}")
    return np.asarray(content[variable], dtype=float).ravel()


def build(source: Path, out: Path = DEFAULT_OUT, sites: Sequence[str] | None = None) -> dict:
    """Convert the USGS ``.mat`` series in ``source`` into ``out/usgs_series.npz`` + ``out/sites.json``.

    Args:
        source: folder with ``USGS_<SITE>_<stem>_{height,period}.mat``.
        out: output folder (created).
        sites: subset of site ids (default: all four).

    Returns:
        The metadata dictionary written to ``sites.json``.
    """
    source, out = Path(source), Path(out)
    sites = list(SITES) if sites is None else list(sites)
    arrays: dict[str, np.ndarray] = {}
    series_meta = []
    for site in sites:
        if site not in SITES:
            raise ValueError(f"unknown site {site!r}; known: {', '.join(SITES)}")
        for scenario, (stem, description) in SCENARIOS.items():
            lengths = {}
            for var, (matname, unit, scale) in VARIABLES.items():
                path = source / f"USGS_{site}_{stem}_{matname}.mat"
                if not path.exists():
                    raise FileNotFoundError(f"missing source file {path}")
                values = _load_mat(path, matname)
                arrays[series_key(site, scenario, var)] = encode(values, scale, path.name)
                lengths[var] = values.size
            if lengths["hs"] != lengths["tp"]:
                raise ValueError(f"{site} {scenario}: {lengths['hs']} heights but {lengths['tp']} periods")
            hours = lengths["hs"]
            series_meta.append(
                {
                    "site": site,
                    "scenario": scenario,
                    "description": description,
                    "hours": int(hours),
                    "years": int(hours // HOURS_PER_YEAR),
                    "source_files": [f"USGS_{site}_{stem}_{m}.mat" for m, _, _ in VARIABLES.values()],
                }
            )
    out.mkdir(parents=True, exist_ok=True)
    npz_path = out / NPZ_NAME
    with atomic_path(npz_path) as tmp, open(tmp, "wb") as fh:  # a file object: savez adds no suffix
        np.savez_compressed(fh, **arrays)
    meta = {
        "format": "wecviz-sites-1",
        "npz": NPZ_NAME,
        "npz_sha256": hashlib.sha256(npz_path.read_bytes()).hexdigest(),
        "encoding": {
            var: {"unit": unit, "scale": scale, "dtype": "uint16", "decode": f"value_si = stored / {scale:g}"}
            for var, (_, unit, scale) in VARIABLES.items()
        },
        "sampling": "hourly; no timestamps: a year is a consecutive block of 8760 hours, the partial last block is dropped",
        "citation": CITATION,
        "sites": [{"site": s, "region": SITES[s]} for s in sites],
        "series": series_meta,
    }
    write_text_atomic(out / META_NAME, json.dumps(meta, indent=2) + "\n")
    return meta


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m wecviz.site_archive build --from DIR [--out DIR]``."""
    parser = argparse.ArgumentParser(prog="python -m wecviz.site_archive", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="action", required=True)
    b = sub.add_parser("build", help="convert the USGS .mat series into data/sites/")
    b.add_argument("--from", dest="source", required=True, type=Path, help="folder of USGS_*.mat files")
    b.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    args = parser.parse_args(argv)
    if not args.source.is_dir():
        print(f"--from: {args.source} is not a folder", file=sys.stderr)
        return 2
    try:
        meta = build(args.source, args.out)
    except (OSError, ValueError) as exc:
        print(f"build failed: {exc}", file=sys.stderr)
        return 1
    size = (args.out / NPZ_NAME).stat().st_size
    print(f"wrote {len(meta['series'])} series to {args.out / NPZ_NAME} ({size / 1e6:.2f} MB) and {META_NAME}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
