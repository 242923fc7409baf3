"""Malformed-input corpus of the CLI: every case exits 2 with one line naming the culprit, no traceback.

Cases run in-process (``wecviz.cli.main(argv)``): validation happens before anything is
computed, so each takes milliseconds. ``{d}`` in an argument is the corpus folder. Each
case is ``(argv, culprit)``; the culprit (option, file or field) must appear in the message.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from wecviz.cli import MAX_DEVICES, MAX_OMEGA, main
from wecviz.optimize.results import RESULT_SCHEMA

SHIPPED_RESULT = Path(__file__).parents[1] / "docs" / "optimization" / "study-I-NAWC24-ms.json"
"""A real `wecviz optimize` result file (the base of the --from mutations)."""

GOOD = {"radius": 3.0, "draft": 1.0, "x": [0.0, 40.0], "y": [0.0, 0.0], "pto_damping": 1.0e5, "pto_stiffness": 0.0}
"""A feasible two-device design (the base of every design mutation)."""

FIVE_THOUSAND_DIGITS = "9" * 5001


def _with(**changes) -> str:
    data = dict(GOOD)
    for key, value in changes.items():
        if value is _DROP:
            data.pop(key)
        else:
            data[key] = value
    return json.dumps(data)


_DROP = object()


def _raw(field: str, token: str) -> str:
    """GOOD as JSON with ``field``'s value replaced by a raw JSON token (NaN, Infinity, big ints)."""
    text = json.dumps({**GOOD, field: "__TOKEN__"})
    return text.replace('"__TOKEN__"', token)


# -- design files: name -> (content, culprit) ---------------------------------------------------
DESIGNS: dict[str, tuple[str | bytes, str]] = {}
for _field in ("radius", "draft", "pto_damping", "pto_stiffness", "depth", "beta"):
    for _label, _value in (
        ("true", True),
        ("false", False),
        ("null", None),
        ("text", "3"),
        ("list", [3.0]),
        ("object", {"a": 1}),
        ("huge", 1e13),
    ):
        DESIGNS[f"{_field}-{_label}"] = (_with(**{_field: _value}), _field)
    for _label, _token in (
        ("nan", "NaN"),
        ("inf", "Infinity"),
        ("ninf", "-Infinity"),
        ("digits", FIVE_THOUSAND_DIGITS),
        ("1e400", "1e400"),
    ):
        DESIGNS[f"{_field}-{_label}"] = (_raw(_field, _token), _field)
for _field in ("x", "y"):
    for _label, _value, _culprit in (
        ("scalar", 3.0, _field),
        ("text", "0,40", _field),
        ("null-item", [0.0, None], f"{_field}[1]"),
        ("bool-item", [0.0, True], f"{_field}[1]"),
        ("text-item", [0.0, "40"], f"{_field}[1]"),
        ("nested", [0.0, [40.0]], f"{_field}[1]"),
        ("object", {"0": 1}, _field),
    ):
        DESIGNS[f"{_field}-{_label}"] = (_with(**{_field: _value}), _culprit)
    DESIGNS[f"{_field}-nan-item"] = (
        json.dumps(GOOD).replace(f'"{_field}": [0.0,', f'"{_field}": [NaN,'),
        f"{_field}[0]",
    )
DESIGNS.update(
    {
        "aspect-ratio-bool": (_with(aspect_ratio=True, draft=_DROP), "aspect_ratio"),
        "aspect-ratio-zero": (_with(aspect_ratio=0, draft=_DROP), "aspect_ratio"),
        "aspect-ratio-negative": (_with(aspect_ratio=-3, draft=_DROP), "aspect_ratio"),
        "aspect-ratio-disagrees": (_with(aspect_ratio=7.0), "aspect_ratio"),
        "draft-zero-with-aspect-ratio": (_with(draft=0, aspect_ratio=3.0), "draft"),
        "draft-zero": (_with(draft=0), "draft"),
        "radius-negative": (_with(radius=-1), "radius"),
        "depth-below-draft": (_with(depth=0.5), "depth"),
        "unknown-field": (_with(colour="red"), "colour"),
        "missing-radius": (_with(radius=_DROP), "radius"),
        "missing-x": (_with(x=_DROP), "'x'"),
        "missing-draft": (_with(draft=_DROP), "draft (or aspect_ratio)"),
        "y-too-short": (_with(y=[0.0]), "y has 1 entries"),
        "damping-too-short": (_with(pto_damping=[1e5]), "pto_damping"),
        "no-devices": (_with(x=[], y=[], pto_damping=[], pto_stiffness=[]), "at least one device"),
        "schema-wrong": (_with(schema="other/9"), "schema"),
        "top-level-text": ('"a design"', "a JSON object"),
        "top-level-number": ("42", "a JSON object"),
        "empty-list": ("[]", "empty"),
        "list-with-number": (f"[{json.dumps(GOOD)}, 7]", "design 1"),
        "list-second-bad": (f"[{json.dumps(GOOD)}, {_with(radius=None)}]", "radius"),
        "invalid-json": ('{"radius": 3,', "not valid JSON"),
        "empty-file": ("", "not valid JSON"),
        "deep-nesting": ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
        "not-utf8": (b"\xff\xfe{\x00", "not a UTF-8"),
        "too-many-devices": (
            _with(x=[40.0 * i for i in range(MAX_DEVICES + 1)], y=[0.0] * (MAX_DEVICES + 1)),
            f"at most {MAX_DEVICES}",
        ),
        "radius-beyond-physics": (_with(radius=1e6, x=[0.0, 3e6]), "radius"),
        "x-beyond-physics": (_with(x=[0.0, 1e11]), "x"),
        "x-1e300": (_with(x=[0.0, 1e300]), "x[1]"),
        "depth-beyond-physics": (_with(depth=1e5), "depth"),
        "result-without-design": (json.dumps({"schema": RESULT_SCHEMA, "settings": {}}), "design"),
        "result-with-bad-design": (json.dumps({"schema": RESULT_SCHEMA, "design": {**GOOD, "radius": None}}), "radius"),
    }
)


# -- CSV sites: name -> (content, culprit) --------------------------------------------------------
def _csv(rows: int = 48, hs: float | str = 1.5, tp: float | str = 8.0, bad_line: int | None = None) -> str:
    lines = ["Hs,Tp"]
    for i in range(rows):
        h, t = (hs, tp) if i + 2 == bad_line else (1.0 + 0.1 * math.sin(i), 8.0 + math.cos(i))
        lines.append(f"{h},{t}")
    return "\n".join(lines) + "\n"


SITES: dict[str, tuple[str | bytes, str]] = {
    "hs-1e300": (_csv(hs=1e300, bad_line=5), "line 5: Hs"),
    "hs-500": (_csv(hs=500, bad_line=6), "line 6: Hs"),
    "hs-31": (_csv(hs=31, bad_line=7), "line 7: Hs"),
    "hs-zero": (_csv(hs=0, bad_line=8), "line 8: Hs"),
    "hs-negative": (_csv(hs=-1, bad_line=9), "line 9: Hs"),
    "hs-nan": (_csv(hs="nan", bad_line=10), "line 10: Hs"),
    "hs-inf": (_csv(hs="inf", bad_line=11), "line 11: Hs"),
    "hs-text": (_csv(hs="big", bad_line=12), "line 12: Hs"),
    "tp-zero": (_csv(tp=0, bad_line=13), "line 13: Tp"),
    "tp-50": (_csv(tp=50, bad_line=14), "line 14: Tp"),
    "tp-empty": (_csv(tp="", bad_line=15), "line 15: Tp"),
    "missing-column": ("Hs,Period\n" + "1,8\n" * 30, "missing column 'Tp'"),
    "empty": ("", "empty"),
    "few-records": (_csv(rows=5), "at least 24"),
    "short-row": ("Hs,Tp\n" + "1,8\n" * 10 + "1\n" + "1,8\n" * 20, "line 12: expected 2 fields"),
    "not-utf8": (b"Hs,Tp\n\xff\xfe,8\n", "not a UTF-8"),
    "bad-time": (
        "time,Hs,Tp\n"
        + "".join(f"2020-01-01T{h:02d}:00,1,8\n" for h in range(23))
        + "soon,1,8\n"
        + "2020-01-02T00:00,1,8\n",
        "line 25: time value",
    ),
}

OK_DESIGN = "{d}/ok.json"
OK_SITE = "{d}/site-ok.csv"


def _evaluate_cases() -> list:
    cases = [
        pytest.param(
            ["evaluate", f"{{d}}/design-{name}.json", "--regular", "1"],
            [f"design-{name}.json", culprit],
            id=f"file-{name}",
        )
        for name, (_, culprit) in DESIGNS.items()
    ]
    options = {
        "method": (["--regular", "1", "--method", "bem"], "--method"),
        "probability": (["--site", "NAWC24", "--probability", "magic"], "--probability"),
        "scenario": (["--site", "NAWC24", "--scenario", "rcp99"], "--scenario"),
        "regular-zero": (["--regular", "0"], "--regular"),
        "regular-negative": (["--regular", "-1"], "--regular"),
        "regular-text": (["--regular", "fast"], "--regular"),
        "regular-inf": (["--regular", "inf"], "--regular"),
        "regular-nan": (["--regular", "nan"], "--regular"),
        "regular-huge": (["--regular", "1e9"], "--regular"),
        "regular-sm-mbe": (["--regular", "5", "--method", "sm-mbe"], "--regular"),
        "n-omega-one": (["--regular", "1", "--n-omega", "1"], "--n-omega"),
        "n-omega-zero": (["--regular", "1", "--n-omega", "0"], "--n-omega"),
        "n-omega-1e8": (["--regular", "1", "--n-omega", "1e8"], "--n-omega"),
        "n-omega-cap": (["--regular", "1", "--n-omega", str(MAX_OMEGA + 1)], "--n-omega"),
        "n-omega-fraction": (["--regular", "1", "--n-omega", "2.5"], "--n-omega"),
        "n-omega-text": (["--regular", "1", "--n-omega", "many"], "--n-omega"),
        "power-limit-zero": (["--regular", "1", "--power-limit", "0"], "--power-limit"),
        "power-limit-negative": (["--regular", "1", "--power-limit", "-5"], "--power-limit"),
        "power-limit-text": (["--regular", "1", "--power-limit", "lots"], "--power-limit"),
        "no-site": ([], "--site"),
        "unknown-site": (["--site", "MARS"], "--site"),
        "missing-csv": (["--site", "{d}/nowhere.csv"], "nowhere.csv"),
        "bad-csv": (["--site", "{d}/site-hs-500.csv"], "site-hs-500.csv"),
        "missing-design": (["--regular", "1"], "missing.json"),
        "x-1e300-allow-infeasible": (["--regular", "1", "--allow-infeasible"], "x[1]"),
        "design-is-folder": (["--regular", "1"], "{d}"),
    }
    for name, (extra, culprit) in options.items():
        design = {
            "missing-design": "{d}/missing.json",
            "design-is-folder": "{d}",
            "x-1e300-allow-infeasible": "{d}/design-x-1e300.json",
        }.get(name, OK_DESIGN)
        cases.append(pytest.param(["evaluate", design, *extra], [culprit], id=f"option-{name}"))
    cases.append(
        pytest.param(
            ["evaluate", "{d}/design-depth-100.json", "--regular", "1", "--method", "sm-mbe"],
            ["depth"],
            id="sm-mbe-depth-100",
        )
    )
    return cases


def _site_cases() -> list:
    cases = [
        pytest.param(["site", f"{{d}}/site-{name}.csv"], [f"site-{name}.csv", culprit], id=f"csv-{name}")
        for name, (_, culprit) in SITES.items()
    ]
    options = {
        "unknown-id": (["MARS"], "MARS: unknown site id"),
        "missing-csv": (["{d}/none.csv"], "none.csv"),
        "method": ([OK_SITE, "--method", "magic"], "--method"),
        "n-gq-one": ([OK_SITE, "--n-gq", "1"], "--n-gq"),
        "n-gq-huge": ([OK_SITE, "--n-gq", "201"], "--n-gq"),
        "n-gq-text": ([OK_SITE, "--n-gq", "abc"], "--n-gq"),
        "n-gq-1e9": ([OK_SITE, "--n-gq", "1e9"], "--n-gq"),
        "bins-zero": ([OK_SITE, "--bins", "0,1"], "--bins"),
        "bins-tiny": ([OK_SITE, "--bins", "1e-6,1e-6"], "--bins"),
        "bins-text": ([OK_SITE, "--bins", "a,b"], "--bins"),
        "bins-one": ([OK_SITE, "--bins", "1"], "--bins"),
        "bins-three": ([OK_SITE, "--bins", "1,2,3"], "--bins"),
        "bins-negative": ([OK_SITE, "--bins=-1,1"], "--bins"),
        "bins-dash": ([OK_SITE, "--bins", "-1,1"], "--bins"),
        "unknown-option": ([OK_SITE, "--colour", "red"], "--colour"),
        "bins-inf": ([OK_SITE, "--bins", "inf,1"], "--bins"),
        "bins-huge": ([OK_SITE, "--bins", "100,1"], "--bins"),
        "scenario": (["NAWC24", "--scenario", "rcp99"], "--scenario"),
        "year-text": ([OK_SITE, "--year", "last"], "--year"),
        "year-missing": ([OK_SITE, "--year", "1999"], "--year"),
        "year-huge": ([OK_SITE, "--year", FIVE_THOUSAND_DIGITS], "--year"),
    }
    cases += [
        pytest.param(["site", *argv], [culprit], id=f"option-{name}") for name, (argv, culprit) in options.items()
    ]
    cases += [
        pytest.param(["sites", "--depth", value], ["--depth"], id=f"sites-depth-{value}")
        for value in ("0", "-5", "deep", "inf", "nan", "1e9")
    ]
    return cases


def _hydro_cases() -> list:
    base = {"--radius": "2", "--draft": "1", "--x": "0,12", "--y": "0,5", "--omega": "1"}
    changes = {
        "radius-zero": ({"--radius": "0"}, "--radius"),
        "radius-negative": ({"--radius": "-1"}, "--radius"),
        "radius-huge": ({"--radius": "1e6"}, "--radius"),
        "radius-text": ({"--radius": "big"}, "--radius"),
        "radius-nan": ({"--radius": "nan"}, "--radius"),
        "radius-inf": ({"--radius": "inf"}, "--radius"),
        "draft-zero": ({"--draft": "0"}, "--draft"),
        "draft-depth": ({"--draft": "50"}, "--draft"),
        "draft-below-bottom": ({"--draft": "60"}, "--draft"),
        "draft-text": ({"--draft": "x"}, "--draft"),
        "depth-zero": ({"--depth": "0"}, "--depth"),
        "depth-huge": ({"--depth": "1e5"}, "--depth"),
        "depth-text": ({"--depth": "deep"}, "--depth"),
        "beta-text": ({"--beta": "north"}, "--beta"),
        "beta-inf": ({"--beta": "inf"}, "--beta"),
        "beta-huge": ({"--beta": "100"}, "--beta"),
        "x-empty": ({"--x": ""}, "--x"),
        "x-gap": ({"--x": "0,,12"}, "--x"),
        "x-text": ({"--x": "0,a"}, "--x"),
        "x-huge": ({"--x": "0,1e300"}, "--x"),
        "y-mismatch": ({"--y": "0"}, "--y"),
        "overlap": ({"--x": "0,3", "--y": "0,0"}, "--x/--y"),
        "coincident": ({"--x": "0,0", "--y": "0,0"}, "--x/--y"),
        "too-many-devices": (
            {
                "--x": ",".join(str(20 * i) for i in range(MAX_DEVICES + 1)),
                "--y": ",".join("0" for _ in range(MAX_DEVICES + 1)),
            },
            "--x",
        ),
        "omega-zero": ({"--omega": "0"}, "--omega"),
        "omega-negative": ({"--omega": "-1"}, "--omega"),
        "omega-huge": ({"--omega": "11"}, "--omega"),
        "omega-text": ({"--omega": "1,x"}, "--omega"),
        "omega-gap": ({"--omega": "1,,2"}, "--omega"),
        "omega-too-many": ({"--omega": ",".join(["1"] * (MAX_OMEGA + 1))}, "--omega"),
        "method": ({"--method": "bem"}, "--method"),
    }
    ranges = {
        "two-parts": ("1:2", "--omega-range"),
        "start-zero": ("0:1:5", "--omega-range"),
        "reversed": ("1:0.5:3", "--omega-range"),
        "count-1e9": ("0.3:2:1e9", "--omega-range"),
        "count-zero": ("0.3:2:0", "--omega-range"),
        "count-fraction": ("0.3:2:2.5", "--omega-range"),
        "text": ("a:b:c", "--omega-range"),
        "stop-huge": ("0.3:1e6:5", "--omega-range"),
    }
    cases = []
    for name, (change, culprit) in changes.items():
        opts = {**base, **change}
        cases.append(pytest.param(["hydro", *[v for kv in opts.items() for v in kv]], [culprit], id=name))
    for name, (text, culprit) in ranges.items():
        opts = {k: v for k, v in base.items() if k != "--omega"} | {"--omega-range": text}
        cases.append(pytest.param(["hydro", *[v for kv in opts.items() for v in kv]], [culprit], id=f"range-{name}"))
    flat = [v for kv in base.items() for v in kv]
    cases.append(
        pytest.param(
            ["hydro", *flat, "--netcdf", "{d}/no/such/folder/out.nc"], ["--netcdf"], id="netcdf-missing-folder"
        )
    )
    cases.append(pytest.param(["hydro", *flat, "--netcdf", "{d}"], ["--netcdf"], id="netcdf-is-folder"))
    cases.append(pytest.param(["hydro", "--draft", "1", "--x", "0", "--y", "0"], ["--radius"], id="radius-missing"))
    cases.append(pytest.param(["hydro", *flat, "--json", "--netcdf", "{d}/a.nc"], ["--netcdf"], id="json-and-netcdf"))
    return cases


def _optimize_cases() -> list:
    options = {
        "study": (["--study", "IV"], "--study"),
        "control-with-study-I": (["--study", "I", "--control", "device"], "--control"),
        "control-disagrees": (["--study", "II", "--control", "device"], "--control"),
        "site": (["--site", "MARS"], "--site"),
        "scenario": (["--scenario", "rcp99"], "--scenario"),
        "method": (["--method", "bem"], "--method"),
        "check-method": (["--check-method", "bem"], "--check-method"),
        "objective": (["--objective", "beauty"], "--objective"),
        "pop-one": (["--pop", "1"], "--pop"),
        "pop-text": (["--pop", "many"], "--pop"),
        "pop-huge": (["--pop", "1e9"], "--pop"),
        "gens-zero": (["--gens", "0"], "--gens"),
        "gens-text": (["--gens", "x"], "--gens"),
        "gens-huge": (["--gens", "1e12"], "--gens"),
        "seed-negative": (["--seed", "-1"], "--seed"),
        "seed-text": (["--seed", "lucky"], "--seed"),
        "refine-iter": (["--refine-iter", "-1"], "--refine-iter"),
        "heave-limit-zero": (["--heave-limit", "0"], "--heave-limit"),
        "heave-limit-text": (["--heave-limit", "low"], "--heave-limit"),
        "power-limit": (["--power-limit-kw", "-5"], "--power-limit-kw"),
        "n-omega-one": (["--n-omega", "1"], "--n-omega"),
        "n-omega-1e8": (["--n-omega", "1e8"], "--n-omega"),
        "out-is-a-file": (["--out", "{d}/ok.json"], "--out"),
        "out-under-a-file": (["--out", "{d}/ok.json/sub"], "--out"),
        "percentile-zero": (["--percentile", "0"], "--percentile"),
        "percentile-text": (["--percentile", "half"], "--percentile"),
        "percentile-huge": (["--percentile", "1e9"], "--percentile"),
        "sensitivity-9": (["--sensitivity", "9"], "--sensitivity"),
        "sensitivity-zero": (["--sensitivity", "0"], "--sensitivity"),
        "sensitivity-text": (["--sensitivity", "2,x"], "--sensitivity"),
        "sens-grid": (["--sensitivity", "2", "--sens-grid", "1"], "--sens-grid"),
        "sens-grid-huge": (["--sensitivity", "2", "--sens-grid", "1e6"], "--sens-grid"),
        "sens-half-width": (["--sensitivity", "2", "--sens-half-width", "0"], "--sens-half-width"),
        "baseline-method": (["--percentile", "5", "--baseline-method", "bem"], "--baseline-method"),
        "baseline-n-omega": (["--percentile", "5", "--baseline-n-omega", "1"], "--baseline-n-omega"),
        "rank-check-text": (["--percentile", "5", "--baseline-n-omega", "20", "--rank-check", "few"], "--rank-check"),
        "rank-check-one": (["--percentile", "5", "--baseline-n-omega", "20", "--rank-check", "1"], "--rank-check"),
        "from-missing": (["--from", "{d}/missing.json"], "missing.json"),
        "from-list": (["--from", "{d}/result-list.json"], "result-list.json"),
        "from-no-design": (["--from", "{d}/result-no-design.json"], "result-no-design.json"),
        "from-no-settings": (["--from", "{d}/result-no-settings.json"], "settings"),
        "from-bad-settings": (["--from", "{d}/result-bad-settings.json"], "settings"),
        "from-bad-design": (["--from", "{d}/result-bad-design.json"], "radius"),
        "from-not-json": (["--from", "{d}/design-invalid-json.json"], "design-invalid-json.json"),
        "from-not-utf8": (["--from", "{d}/design-not-utf8.json"], "design-not-utf8.json"),
        "from-deep": (["--from", "{d}/design-deep-nesting.json"], "design-deep-nesting.json"),
        "from-sensitivity-9": (["--from", "{d}/result-ok.json", "--sensitivity", "9"], "--sensitivity"),
    }
    return [
        pytest.param(["optimize", "--no-progress", *argv], [culprit], id=name)
        for name, (argv, culprit) in options.items()
    ]


CASES = {"evaluate": _evaluate_cases(), "site": _site_cases(), "hydro": _hydro_cases(), "optimize": _optimize_cases()}


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> Path:
    """The corpus folder: design files, CSV sites and result files named in the cases."""

    d = tmp_path_factory.mktemp("corpus")
    (d / "ok.json").write_text(json.dumps(GOOD))
    (d / "design-depth-100.json").write_text(_with(depth=100.0))
    for name, (content, _) in DESIGNS.items():
        path = d / f"design-{name}.json"
        path.write_bytes(content) if isinstance(content, bytes) else path.write_text(content)
    (d / "site-ok.csv").write_text(_csv())
    for name, (content, _) in SITES.items():
        path = d / f"site-{name}.csv"
        path.write_bytes(content) if isinstance(content, bytes) else path.write_text(content)
    full = json.loads(SHIPPED_RESULT.read_text())  # a complete result written by `wecviz optimize`
    five, settings = full["design"], full["settings"]
    results = {
        "list": [1, 2],
        "no-design": {k: v for k, v in full.items() if k != "design"},
        "no-settings": {k: v for k, v in full.items() if k != "settings"},
        "bad-settings": {**full, "settings": {**settings, "study": "IV"}},
        "bad-design": {**full, "design": {**five, "radius": None}},
        "ok": full,
    }
    for name, data in results.items():
        (d / f"result-{name}.json").write_text(json.dumps(data))
    return d


def _check(argv: list[str], culprits: list[str], corpus: Path, capsys) -> None:
    argv = [a.replace("{d}", str(corpus)) for a in argv]
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's own errors (unknown option, missing value)
        rc = exc.code
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert rc == 2, f"exit {rc}; stderr: {err}"
    assert "Traceback" not in err and "bug" not in err.split(": error: ")[0]
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"wecviz {argv[0]}: error: "), err
    for culprit in culprits:
        assert culprit.replace("{d}", str(corpus)) in err, err


@pytest.mark.parametrize(("argv", "culprits"), CASES["evaluate"])
def test_evaluate_rejects(argv, culprits, corpus, capsys):
    _check(argv, culprits, corpus, capsys)


@pytest.mark.parametrize(("argv", "culprits"), CASES["site"])
def test_site_rejects(argv, culprits, corpus, capsys):
    _check(argv, culprits, corpus, capsys)


@pytest.mark.parametrize(("argv", "culprits"), CASES["hydro"])
def test_hydro_rejects(argv, culprits, corpus, capsys):
    _check(argv, culprits, corpus, capsys)


@pytest.mark.parametrize(("argv", "culprits"), CASES["optimize"])
def test_optimize_rejects(argv, culprits, corpus, capsys, monkeypatch):
    from wecviz.optimize import studies

    def never(*args, **kwargs):  # validation must stop every case before the first evaluator is built
        raise AssertionError("an evaluator was built before the options were checked")

    monkeypatch.setattr(studies, "make_evaluator", never)
    _check(argv, culprits, corpus, capsys)


def test_corpus_size():
    sizes = {name: len(cases) for name, cases in CASES.items()}
    assert sum(sizes.values()) >= 150 and min(sizes.values()) >= 25, sizes


# -- valid controls -----------------------------------------------------------------------------
def test_controls_still_pass(corpus, capsys):
    assert main(["evaluate", str(corpus / "ok.json"), "--regular", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_devices"] == 2 and out["p_v_kw_per_m3"] > 0 and isinstance(out["warnings"], list)
    assert main(["site", str(corpus / "site-ok.csv"), "--method", "scatter", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["years"] == 1 and record["dropped_partial_years"] == []
    assert main(["hydro", "--radius", "2", "--draft", "1", "--x", "0,12", "--y", "0,5", "--omega", "1", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["omega"]) == 1


def test_evaluate_accepts_an_optimize_result_file(corpus, capsys):
    assert main(["evaluate", str(corpus / "result-ok.json"), "--regular", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["design"]["x"] == json.loads((corpus / "result-ok.json").read_text())["design"]["x"]


def test_heave_beyond_linear_theory_warns(corpus, capsys):
    assert main(["evaluate", str(corpus / "ok.json"), "--regular", "1"]) == 0
    text = capsys.readouterr().out
    assert "WARNING: worst significant relative heave / draft" in text  # the motion that matters (issue 15)
    assert main(["evaluate", str(corpus / "ok.json"), "--regular", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["max_significant_relative_heave_over_draft"] > 1 and "linear theory" in out["warnings"][0]


def test_q_factor_without_damping_is_null_with_a_reason(corpus, capsys):
    path = corpus / "no-damping.json"
    path.write_text(_with(pto_damping=0.0))
    assert main(["evaluate", str(path), "--regular", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["q_factor"] is None and "B_pto = 0" in out["q_factor_note"]


def test_infeasible_design_names_each_violation(corpus, capsys):
    path = corpus / "close.json"
    path.write_text(_with(x=[0.0, 12.0]))
    assert main(["evaluate", str(path), "--regular", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"wecviz evaluate: error: {path}: infeasible design: spacing[0,1]: devices 0 and 1")
    assert len(err.splitlines()) == 1 and "Traceback" not in err
