"""The cost-versus-N benchmark section (issue 14, Deliver 7): quick run, registration, table."""

from __future__ import annotations

import numpy as np

from wecviz import bench
from wecviz.bench.scaling import PATHS, bench_scaling, cost_table


def test_quick_run_times_every_path_and_fits_exponents():
    rows = bench_scaling(quick=True)["rows"]
    values = {r["name"]: r["value"] for r in rows}
    for label in ("MS direct", "MS iterative", "MS motion", "ms-mbe", "sm-mbe"):
        assert np.isfinite(values[f"{label}: fitted exponent p (CPU = c N^p)"]), label
        assert values[f"{label}, N = 3, 2 omega: CPU"] >= 0.0
    assert values["ms-mbe vs dense, N = 3: max deviation"] < 0.5  # the MBE misses 3-body terms only
    assert values["iterative vs dense, N = 3: max deviation"] < 1e-3
    assert values["motion vs dense, N = 3: max deviation"] < 1e-3
    assert "MS direct, N = 4, 2 omega: wall" not in values and "MS direct, N = 4: extrapolated CPU" in values


def test_scaling_section_is_registered_but_not_in_the_default_run():
    sec = bench.SECTIONS["scaling"]
    assert sec.title == "Cost versus N" and sec.default is False
    assert all(s.default for n, s in bench.SECTIONS.items() if n != "scaling")


def test_cost_table_scales_times_and_fits_exponents():
    timed = {p: ([5, 10], [1.0, 4.0], [0.5, 2.0]) for p in PATHS}
    table = cost_table(timed, scale=10.0).splitlines()
    assert table[2].startswith("| 5 | 5 (10) |") and table[-1].count("| 2.00") == len(PATHS)
