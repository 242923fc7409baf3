"""Site climates: packaged data, probabilities, lifetime weights, CSV sites, build script, CLI."""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from wecviz.cli import main
from wecviz.conventions import Environment, default_omega
from wecviz.sites import (
    SCENARIOS,
    SITE_IDS,
    SiteDataError,
    _series,
    load_csv_site,
    load_site,
)
from wecviz.waves import energy_flux, frequency_weights, jonswap_spectrum

# Mean Hs (m) of the historical series: the data README's rounded value and the value measured
# from the raw USGS files over all their hours.
README_MEAN_HS = {"NAWC24": 2.35, "NAEC8": 1.52, "PI14": 2.61, "N46229": 2.08}
RAW_MEAN_HS = {"NAWC24": 2.34758, "NAEC8": 1.52258, "PI14": 2.61337, "N46229": 2.08500}
RAW_DIR = Path(os.environ.get("WECVIZ_USGS_RAW", Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "usgs"))
"""The raw USGS .mat files (not in the repository); ``WECVIZ_USGS_RAW`` overrides."""
RAW_PI14_RCP85_PERIOD_SHA256 = "42862de5b74b09da5a31e228c2a8342e1e804381b8bb677dd72d42785acc9758"
"""sha256 of USGS_PI14_gfdlrcp85_mid_period.mat's ``period`` series as little-endian float64 (105,532 hours)."""


@pytest.mark.parametrize("site", SITE_IDS)
def test_mean_hs_matches_raw_data(site):
    hs_all, tp_all = _series(site, "hist")
    assert hs_all.size == tp_all.size == 262_896
    assert abs(hs_all.mean() - RAW_MEAN_HS[site]) < 1e-3
    climate = load_site(site)
    assert climate.years == 30 and climate.hs_hourly.size == 30 * 8760
    assert round(float(climate.hs_hourly.mean()), 2) == README_MEAN_HS[site]
    assert round(float(hs_all.mean()), 2) == README_MEAN_HS[site]


def _period_digest(period: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(period, dtype="<f8").tobytes()).hexdigest()


def test_packaged_copy_is_the_raw_data():
    # the packaged PI14 rcp85 periods decode to exactly the raw USGS values (digest recorded from the raw file)
    assert _period_digest(_series("PI14", "rcp85")[1]) == RAW_PI14_RCP85_PERIOD_SHA256


@pytest.mark.raw_data
def test_recorded_digest_is_the_raw_file():
    if not RAW_DIR.is_dir():
        pytest.skip(f"raw USGS folder {RAW_DIR} absent (fresh clone; set WECVIZ_USGS_RAW): "
                    "test_packaged_copy_is_the_raw_data checked its recorded digest")
    from scipy.io import loadmat

    raw = loadmat(RAW_DIR / "USGS_PI14_gfdlrcp85_mid_period.mat")["period"].ravel()
    assert _period_digest(raw) == RAW_PI14_RCP85_PERIOD_SHA256
    assert np.array_equal(_series("PI14", "rcp85")[1], raw)


def test_projection_scenarios_have_twelve_years():
    for scenario in ("rcp45", "rcp85"):
        climate = load_site("NAEC8", scenario)
        assert climate.years == 12
        assert climate.hours_in_source == 105_532


@pytest.mark.parametrize("method", ["gauss-kde", "scatter"])
def test_probabilities_sum_to_one_per_year(method):
    climate = load_site("N46229", "rcp45", method=method)
    p = climate.sea_states.probability
    assert p.shape[0] == 12
    assert np.all(p >= 0)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-12)
    if method == "gauss-kde":
        assert p.shape[1] == 400


def test_scatter_is_hour_counts_over_hours():
    climate = load_site("PI14", method="scatter")
    ss = climate.sea_states
    sl = climate.year_slice(4)
    hs, tp = climate.hs_hourly[sl], climate.tp_hourly[sl]
    # the bin 2.5 <= Hs < 3.0 m, 9 <= Tp < 10 s
    count = np.count_nonzero((hs >= 2.5) & (hs < 3.0) & (tp >= 9.0) & (tp < 10.0))
    k = int(np.nonzero((np.isclose(ss.hs, 2.75)) & (np.isclose(ss.tp, 9.5)))[0][0])
    assert ss.probability[4, k] == pytest.approx(count / 8760, abs=1e-15)


def test_gauss_kde_matches_a_direct_kernel_sum():
    climate = load_site("NAEC8", "rcp85", n_gq=8)
    ss = climate.sea_states
    sl = climate.year_slice(2)
    hs, tp = climate.hs_hourly[sl], climate.tp_hourly[sl]
    mad = lambda v: np.median(np.abs(v - np.median(v))) / 0.6745
    bh, bt = mad(hs) * hs.size ** (-1 / 6), mad(tp) * tp.size ** (-1 / 6)
    np.testing.assert_allclose(ss.bandwidth[2], [bh, bt], rtol=1e-12)
    t, w = np.polynomial.legendre.leggauss(8)
    lo_h, hi_h = max(hs_min := climate.hs_hourly.min() - 0.5, 0.0), climate.hs_hourly.max() + 0.5
    assert hs_min < 0 and lo_h == 0.0  # NAEC8 has Hs below 0.5 m: the lower limit is clipped at 0
    lo_t, hi_t = climate.tp_hourly.min() - 0.5, climate.tp_hourly.max() + 0.5
    h_nodes, h_w = (hi_h - lo_h) / 2 * t + (hi_h + lo_h) / 2, (hi_h - lo_h) / 2 * w
    t_nodes, t_w = (hi_t - lo_t) / 2 * t + (hi_t + lo_t) / 2, (hi_t - lo_t) / 2 * w
    direct = np.empty((8, 8))
    for i in range(8):
        for j in range(8):
            k = np.exp(-0.5 * ((h_nodes[i] - hs) / bh) ** 2 - 0.5 * ((t_nodes[j] - tp) / bt) ** 2)
            direct[i, j] = k.sum() / (2 * math.pi * bh * bt * hs.size) * h_w[i] * t_w[j]
    np.testing.assert_allclose(ss.matrix(2), direct / direct.sum(), rtol=1e-10, atol=1e-300)


@pytest.mark.parametrize("method", ["gauss-kde", "scatter"])
def test_lifetime_weights_reproduce_a_direct_sum(method):
    climate = load_site("NAWC24", "rcp85", method=method)
    omega = default_omega()
    ss = climate.sea_states
    dw = frequency_weights(omega)
    direct = np.zeros_like(omega)
    for y in range(climate.years):
        for s in np.nonzero(ss.probability[y])[0]:
            spectrum = jonswap_spectrum(omega, ss.hs[s], ss.tp[s])  # gamma from the Tp/sqrt(Hs) rule
            direct += ss.probability[y, s] * 2 * spectrum * dw
    direct /= climate.years
    w = climate.lifetime_weights(omega)
    np.testing.assert_allclose(w, direct, rtol=1e-11, atol=1e-14 * direct.max())
    # a linear power P_unit(omega): lifetime mean power = sum P W = mean over years and sea states
    p_unit = np.random.default_rng(0).uniform(1e3, 1e5, omega.size)
    per_state = climate.sea_state_weights(omega) @ p_unit
    assert float(p_unit @ w) == pytest.approx(float(np.mean(ss.probability @ per_state)), rel=1e-12)
    assert climate.lifetime_weights(omega) is w  # cached per grid
    assert not w.flags.writeable


def test_load_site_is_cached_and_validates():
    assert load_site("PI14") is load_site("PI14", "hist", "gauss-kde", 20, (0.5, 1.0))
    with pytest.raises(ValueError, match="site_id"):
        load_site("XX")
    with pytest.raises(ValueError, match="scenario"):
        load_site("PI14", "rcp26")
    with pytest.raises(ValueError, match="method"):
        load_site("PI14", method="histogram")
    with pytest.raises(ValueError, match="n_gq"):
        load_site("PI14", n_gq=1)


def test_summary_energy_flux_is_the_mean_of_full_spectra():
    climate = load_site("NAEC8", "rcp45")
    env = Environment()
    summary = climate.summary(env)
    flux = climate.hourly_energy_flux(env)
    assert summary["mean_energy_flux_kw_per_m"] == pytest.approx(flux.mean() / 1e3, rel=1e-12)
    assert len(summary["energy_flux_kw_per_m_by_year"]) == 12
    assert summary["energy_flux_kw_per_m_min_year"] <= summary["mean_energy_flux_kw_per_m"]
    assert 0.9 < summary["in_grid_energy_fraction"] < 1.0
    # one record against its own spectrum on a wide, fine grid
    k = 1234
    omega = np.linspace(0.01, 60.0, 300_000)
    spectrum = jonswap_spectrum(omega, climate.hs_hourly[k], climate.tp_hourly[k])
    assert flux[k] == pytest.approx(float(energy_flux(omega, spectrum, env.depth)), rel=1e-6)


# -- CSV sites ---------------------------------------------------------------


def _csv(n=48, with_time=True, start="2019-12-31T00:00", step_h=1):
    t0 = np.datetime64(start)
    rows = ["time,Hs,Tp"] if with_time else ["hs,tp"]
    for i in range(n):
        hs, tp = 1.0 + 0.5 * math.sin(i / 5), 8.0 + 2 * math.cos(i / 7)
        stamp = t0 + np.timedelta64(i * step_h, "h")
        rows.append(f"{stamp},{hs:.2f},{tp:.1f}" if with_time else f"{hs:.2f},{tp:.1f}")
    return "\n".join(rows) + "\n"


def test_csv_site_loads_with_calendar_years():
    climate = load_csv_site(io.StringIO(_csv()), name="buoy")
    assert climate.site == "buoy" and climate.scenario == "csv"
    # 24 h of 2019 and 24 h of 2020: shorter than one calendar year, so one year of record
    assert climate.year_labels == (2019,) and climate.dropped_years == ()
    assert list(np.diff(climate.year_offsets)) == [48]
    np.testing.assert_allclose(climate.sea_states.probability.sum(axis=1), 1.0, atol=1e-12)
    no_time = load_csv_site(io.StringIO(_csv(with_time=False)), method="scatter")
    assert no_time.years == 1 and no_time.hs_hourly.size == 48


def test_csv_partial_calendar_years_are_dropped_not_counted():
    # 12 h of 2018, the whole of 2019 (8760 h), 30 h of 2020: only 2019 is a year of record
    climate = load_csv_site(io.StringIO(_csv(n=12 + 8760 + 30, start="2018-12-31T12:00")), method="scatter")
    assert climate.year_labels == (2019,) and climate.dropped_years == (2018, 2020)
    assert climate.hs_hourly.size == 8760 and list(climate.year_offsets) == [0, 8760]
    assert climate.probability_record()["dropped_partial_years"] == [2018, 2020]


def test_cli_site_says_which_partial_years_were_dropped(tmp_path, capsys):
    path = tmp_path / "buoy.csv"
    path.write_text(_csv(n=12 + 8760 + 30, start="2018-12-31T12:00"))
    assert main(["site", str(path), "--method", "scatter"]) == 0
    assert "partial calendar years dropped (not counted as years): 2018, 2020" in capsys.readouterr().out


def _replace_line(text: str, line: int, new: str) -> str:
    lines = text.splitlines()
    lines[line - 1] = new
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda t: t.replace("time,Hs,Tp", "time,Hsig,Tp"), "line 1: missing column 'Hs'"),
        (lambda t: _replace_line(t, 5, "2019-12-31T03:00,abc,8.0"), "line 5: Hs value 'abc' is not a number"),
        (lambda t: _replace_line(t, 6, "2019-12-31T04:00,1.2,nan"), "line 6: Tp is NaN or empty"),
        (lambda t: _replace_line(t, 7, "2019-12-31T05:00,,8.0"), "line 7: Hs is NaN or empty"),
        (lambda t: _replace_line(t, 8, "2019-12-31T06:00,0,8.0"), "line 8: Hs = 0 m is outside (0, 30] m"),
        (lambda t: _replace_line(t, 9, "2019-12-31T07:00,1.0,30"), "line 9: Tp = 30 s is outside (1, 30) s"),
        (lambda t: _replace_line(t, 10, "2019-12-31T08:00,1.0,0.5"), "line 10: Tp = 0.5 s is outside (1, 30) s"),
        (lambda t: "\n".join(t.splitlines()[:11]) + "\n", "line 11: only 10 records; at least 24 are needed"),
        (lambda t: _replace_line(t, 12, "2019-12-31T10:30,1.0,8.0"), "line 12: irregular time step of 1.5 h"),
        (lambda t: _replace_line(t, 13, "yesterday,1.0,8.0"), "line 13: time value 'yesterday' is not an ISO"),
        (lambda t: _replace_line(t, 14, "2019-12-31T12:00,1.0"), "line 14: expected 3 fields, found 2"),
        (lambda t: _replace_line(t, 15, "2019-12-31T13:00,inf,8.0"), "line 15: Hs value 'inf' is not finite"),
        (lambda t: _replace_line(t, 3, "2019-12-31T00:00,1.0,8.0"), "line 3: time does not increase"),
    ],
)
def test_csv_errors_name_the_line(mutate, message):
    bad = mutate(_csv())
    with pytest.raises(SiteDataError) as info:
        load_csv_site(io.StringIO(bad))
    assert str(info.value).startswith(message)
    assert isinstance(info.value, ValueError)


def test_csv_from_path(tmp_path):
    path = tmp_path / "mysite.csv"
    path.write_text(_csv(n=30, with_time=False))
    assert load_csv_site(path).hs_hourly.size == 30
    with pytest.raises(SiteDataError, match="cannot read"):
        load_csv_site(tmp_path / "missing.csv")


# -- data build script -------------------------------------------------------


def test_build_script_round_trips_losslessly(tmp_path):
    from scipy.io import savemat

    from wecviz import site_archive

    rng = np.random.default_rng(1)
    src = tmp_path / "usgs"
    src.mkdir()
    written = {}
    for scenario, (stem, _) in site_archive.SCENARIOS.items():
        n = 100 + len(written)
        hs = np.round(rng.uniform(0.2, 12.0, n) * 100) / 100
        tp = np.round(rng.uniform(2.0, 25.0, n) * 10) / 10
        savemat(src / f"USGS_PI14_{stem}_height.mat", {"height": hs[:, None]})
        savemat(src / f"USGS_PI14_{stem}_period.mat", {"period": tp[:, None]})
        written[scenario] = (hs, tp)
    out = tmp_path / "out"
    # the command line builds all four sites: here the other sites' files are missing
    assert site_archive.main(["build", "--from", str(src), "--out", str(out)]) == 1
    assert not (out / site_archive.NPZ_NAME).exists()  # nothing half-written
    meta = site_archive.build(src, out, sites=["PI14"])
    assert {s["scenario"] for s in meta["series"]} == set(SCENARIOS)
    with np.load(out / site_archive.NPZ_NAME) as z:
        for scenario, (hs, tp) in written.items():
            stored = z[site_archive.series_key("PI14", scenario, "hs")]
            assert stored.dtype == np.uint16
            assert np.array_equal(site_archive.decode(stored, 100.0), hs)
            assert np.array_equal(site_archive.decode(z[site_archive.series_key("PI14", scenario, "tp")], 10.0), tp)
    saved = json.loads((out / site_archive.META_NAME).read_text())
    assert saved["series"][0]["hours"] == 100 and saved["series"][0]["years"] == 0
    # a value finer than the 0.01 m resolution cannot be stored losslessly
    savemat(src / "USGS_PI14_gfdlrcp_hist_height.mat", {"height": np.array([[1.234]])})
    with pytest.raises(ValueError, match="lossy"):
        site_archive.build(src, tmp_path / "out2", sites=["PI14"])


# -- CLI -----------------------------------------------------------------------


def test_cli_sites_json(capsys):
    assert main(["sites", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 12
    keys = {
        "site",
        "scenario",
        "years",
        "mean_hs_m",
        "mean_tp_s",
        "mean_energy_flux_kw_per_m",
        "energy_flux_kw_per_m_by_year",
        "in_grid_energy_fraction",
    }
    assert all(keys <= set(r) for r in rows)
    hist = {r["site"]: r for r in rows if r["scenario"] == "hist"}
    for site, hs in README_MEAN_HS.items():
        assert round(hist[site]["mean_hs_m"], 2) == hs
        assert hist[site]["years"] == 30
        assert hist[site]["mean_energy_flux_kw_per_m"] > 5.0
    # the energetic sites are more energetic than the East Coast
    assert hist["NAWC24"]["mean_energy_flux_kw_per_m"] > 3 * hist["NAEC8"]["mean_energy_flux_kw_per_m"]


def test_cli_site(capsys):
    assert main(["site", "NAWC24", "--scenario", "rcp45", "--method", "scatter", "--year", "2", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    matrix = np.array(record["probability"][0])
    assert matrix.shape == (len(record["hs_nodes_m"]), len(record["tp_nodes_s"]))
    assert matrix.sum() == pytest.approx(1.0, abs=1e-12)
    assert main(["site", "NOPE"]) == 2
    assert "wecviz site: error: NOPE: unknown site id" in capsys.readouterr().err
    assert main(["site", "PI14", "--scenario", "rcp99"]) == 2
