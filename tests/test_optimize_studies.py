"""Single-study runs, result files and the Dask batch runner (analytical evaluator)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fakes import FakeEvaluator, fake_make_evaluator

from wecviz.design import FarmDesign
from wecviz.optimize.results import StudyResult, read_result, write_json_atomic
from wecviz.optimize.studies import StudyRequest, run_batch, run_study, study_tables


def _fake_run(request_dict):
    request = StudyRequest(**request_dict)
    return run_study(request, evaluator=FakeEvaluator(), check_evaluator=FakeEvaluator(scale=0.9, method="fake-check"))


def test_run_study_record_and_round_trip(tmp_path):
    req = StudyRequest(site="NAWC24", study="II", pop_size=16, n_gen=4, seed=2, refine=True, refine_maxiter=20)
    rec = run_study(req, evaluator=FakeEvaluator(), check_evaluator=FakeEvaluator(scale=0.9, method="fake-check"))
    assert isinstance(rec, StudyResult)
    for key in ("design", "p_v_kw_per_m3", "history", "settings", "versions", "timings", "check", "refinement"):
        assert key in rec.to_dict()
    assert len(rec.history) == 4 and rec.settings["pop_size"] == 16
    design = rec.design
    assert design.is_feasible() and rec.feasible
    assert rec.p_v_kw_per_m3 == pytest.approx(FakeEvaluator().evaluate(design).p_v_kw_per_m3, rel=1e-12)
    assert rec.p_v_kw_per_m3 >= rec.ga.p_v_kw_per_m3  # refinement never worse
    assert rec.check.p_v_kw_per_m3 == pytest.approx(0.9 * rec.p_v_kw_per_m3, rel=1e-9)
    path = rec.write(tmp_path / "out" / "result.json")
    back = read_result(path)
    assert back.design == design
    assert back.history == json.loads(json.dumps(rec.history))
    assert back == StudyResult.from_json(rec.to_json()) and back.to_dict() == rec.to_dict()
    assert not list((tmp_path / "out").glob("*.tmp"))


def test_study_result_keeps_todays_json_keys_and_rejects_unknown_ones(tmp_path):
    from pathlib import Path

    for path in sorted((Path(__file__).parents[1] / "docs" / "optimization").rglob("*.json")):
        data = json.loads(path.read_text())
        if data.get("schema") != "wecviz.optimize-result/1":
            continue
        result = read_result(path)
        assert result.design.is_feasible() and result.timings.total_s == data["timings"]["total_s"]
        assert result.to_dict() == data  # same keys, same nesting, same values
    rec = _fake_run(StudyRequest(site="NAWC24", study="I", pop_size=10, n_gen=2).to_dict()).to_dict()
    assert set(rec) == {"schema", "design", "p_v_kw_per_m3", "method", "objective", "feasible", "metrics", "ga",
                        "refinement", "check", "history", "settings", "versions", "timings", "stopped"}
    assert set(rec["ga"]) == {"design", "p_v_kw_per_m3", "objective", "feasible", "metrics", "n_gen", "n_evals",
                              "stopped"}
    assert set(rec["check"]) == {"method", "metrics", "ga_metrics", "p_v_kw_per_m3"}
    with pytest.raises(ValueError, match="unknown keys \\['typo'\\]"):
        StudyResult.from_dict(rec | {"typo": 1})
    with pytest.raises(ValueError, match="timings: unknown keys \\[\\], missing keys \\['ga_s'\\]"):
        StudyResult.from_dict(rec | {"timings": {k: v for k, v in rec["timings"].items() if k != "ga_s"}})


def test_atomic_write_leaves_the_old_file_on_failure(tmp_path):
    path = write_json_atomic({"schema": "x", "a": 1}, tmp_path / "r.json")
    with pytest.raises(TypeError):
        write_json_atomic({"bad": object()}, path)
    assert json.loads(path.read_text()) == {"schema": "x", "a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]
    with pytest.raises(ValueError, match="schema"):
        read_result(path)


def test_batch_on_a_local_cluster_writes_tables_and_layouts(tmp_path):
    from dask.distributed import Client, LocalCluster

    with (
        LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=":0") as cluster,
        Client(cluster) as client,
    ):
        res = run_batch(
            sites="NAWC24,PI14",
            studies="I,III",
            out_dir=tmp_path,
            client=client,
            task=_fake_run,
            pop_size=12,
            n_gen=3,
            seed=1,
        )
    assert len(res.records) == 4
    assert [(r.settings["study"], r.settings["site"]) for r in res.records] == [
        ("I", "NAWC24"),
        ("I", "PI14"),
        ("III", "NAWC24"),
        ("III", "PI14"),
    ]
    t2 = (tmp_path / "table2_study_I.csv").read_text()
    assert "q fake," in t2 and "q fake-check" in t2 and "p_v fake (kW/m3)" in t2 and "NAWC24" in t2
    md = (tmp_path / "table4_study_III.md").read_text()
    assert md.count("\n| ") == 3 and "B (kN s/m)" in md
    assert len(list((tmp_path / "layouts").glob("*.png"))) == 4
    assert read_result(tmp_path / "runs" / "study-I-PI14.json").design.is_feasible()
    tables = study_tables(res.records)
    assert set(tables) == {"I", "III"}
    np.testing.assert_allclose(
        tables["I"]["p_v fake (kW/m3)"].to_numpy(), [r.p_v_kw_per_m3 for r in res.records[:2]]
    )


def test_bad_requests_are_rejected():
    with pytest.raises(ValueError, match="study"):
        StudyRequest(site="NAWC24", study="IV")
    with pytest.raises(ValueError, match="sites"):
        run_batch(sites="MARS", studies="I", task=_fake_run)


def test_cli_optimize_json_and_result_file(tmp_path, monkeypatch, capsys):
    from wecviz.cli import main
    from wecviz.optimize import studies

    made = []
    monkeypatch.setattr(studies, "make_evaluator", fake_make_evaluator(check_scale=0.95, made=made))
    rc = main(
        [
            "optimize",
            "--study",
            "I",
            "--site",
            "PI14",
            "--pop",
            "12",
            "--gens",
            "3",
            "--seed",
            "4",
            "--refine",
            "--out",
            str(tmp_path),
            "--json",
            "--no-progress",
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("design", "p_v_kw_per_m3", "history", "settings"):
        assert key in out
    assert out["settings"]["site"] == "PI14" and out["settings"]["n_gen"] == 3 and len(out["history"]) == 3
    assert out["design"]["pto_damping"] == [5e5] * 5 and out["design"]["pto_stiffness"] == [-5e3] * 5
    assert set(made) == {("PI14", "hist", "sm-mbe"), ("PI14", "hist", "ms")}
    assert out["check"]["method"] == "ms" and out["refinement"]["gradient"] == "finite-difference"
    path = tmp_path / "optimize-I-PI14-hist-sm-mbe-pop12-gen3-seed4.json"
    assert read_result(path).design == FarmDesign.from_dict(out["design"])


def test_cli_rejects_bad_arguments(capsys):
    from wecviz.cli import main

    assert main(["optimize", "--study", "IV"]) == 2
    assert "--study" in capsys.readouterr().err
    assert main(["optimize", "--pop", "1"]) == 2
    assert "--pop" in capsys.readouterr().err
    assert main(["optimize", "--method", "bem"]) == 2
    assert main(["study", "--sites", "MARS"]) == 2
    assert "--sites" in capsys.readouterr().err


def test_cli_study_names_an_unreachable_scheduler(tmp_path, capsys, monkeypatch):
    """A bad or dead --scheduler is bad input (exit 2, one line naming it), not a bug report."""
    from wecviz.cli import main

    monkeypatch.setenv("DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT", "1s")
    for address in ("nonsense", "tcp://127.0.0.1:9"):
        assert main(["study", "--sites", "NAWC24", "--studies", "I", "--scheduler", address, "--out", str(tmp_path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()[-1]
        assert err.startswith("wecviz study: error: --scheduler: cannot reach a Dask scheduler at") and address in err
        assert "bug" not in err and "Traceback" not in err


def _short_ga(study: str, out) -> list[str]:
    """``wecviz optimize`` arguments: a 10 x 2 GA of ``study``, no check, result file in ``out``."""
    return ["optimize", "--study", study, "--pop", "10", "--gens", "2", "--out", str(out), "--check-method", "none",
            "--no-progress"]


def test_cli_baselines_from_a_result_file(tmp_path, monkeypatch, capsys):
    from wecviz.cli import main
    from wecviz.optimize import studies

    monkeypatch.setattr(studies, "make_evaluator", fake_make_evaluator())
    assert main(_short_ga("II", tmp_path)) == 0
    first = tmp_path / "optimize-II-NAWC24-hist-sm-mbe-pop10-gen2-seed0.json"
    capsys.readouterr()
    assert (
        main(
            [
                "optimize",
                "--from",
                str(first),
                "--percentile",
                "60",
                "--sensitivity",
                "2,3",
                "--sens-grid",
                "5",
                "--out",
                str(tmp_path / "b"),
                "--no-progress",
                "--json",
            ]
        )
        == 0
    )
    rec = json.loads(capsys.readouterr().out)
    b = rec["baselines"]
    assert b["method"] == "ms" and b["percentile"]["n_layouts"] == 60
    assert 0.0 <= b["percentile"]["percentile"] <= 100.0
    assert [m["device"] for m in b["sensitivity"]] == [1, 2]
    assert (tmp_path / "b" / "optimize-II-NAWC24-hist-sm-mbe-pop10-gen2-seed0-percentile.png").exists()
    assert len(list((tmp_path / "b").glob("*sensitivity-wec*.png"))) == 2
    assert read_result(tmp_path / "b" / first.name).design == read_result(first).design
    assert read_result(tmp_path / "b" / first.name).baselines == b
    assert main(["optimize", "--from", str(tmp_path / "missing.json"), "--percentile", "5"]) == 2


def test_cli_rank_check_of_the_baseline_grid(tmp_path, monkeypatch, capsys):
    from wecviz.cli import main
    from wecviz.optimize import studies

    made: list = []
    monkeypatch.setattr(studies, "make_evaluator", fake_make_evaluator(check_scale=0.9, made=made))
    assert main(_short_ga("I", tmp_path)) == 0
    first = str(tmp_path / "optimize-I-NAWC24-hist-sm-mbe-pop10-gen2-seed0.json")
    quick = ["optimize", "--from", first, "--percentile", "8", "--baseline-n-omega", "20", "--rank-check", "4",
             "--out", str(tmp_path / "b"), "--no-progress"]
    capsys.readouterr()
    made.clear()
    assert main([*quick, "--json"]) == 0
    b = json.loads(capsys.readouterr().out)["baselines"]
    rc = b["rank_check"]
    assert made == [("NAWC24", "hist", "ms")] * 2  # the baseline grid's evaluator, then the study's
    assert rc["n_layouts"] == 4 and len(rc["p_v_fine_kw_per_m3"]) == 5
    assert rc["p_v_coarse_kw_per_m3"][0] == b["percentile"]["p_v_optimum_kw_per_m3"]
    assert rc["spearman_rho"] == pytest.approx(1.0) and rc["max_relative_change"] == pytest.approx(0.0, abs=1e-12)
    assert b["percentile"]["p90_kw_per_m3"] <= b["percentile"]["p99_kw_per_m3"]
    assert (tmp_path / "b" / "optimize-I-NAWC24-hist-sm-mbe-pop10-gen2-seed0-bnw20-rank-check.npz").exists()
    assert main(quick) == 0
    assert "rank check, " in capsys.readouterr().out
    for bad, name in ((["--rank-check", "4"], "--percentile"), (["--percentile", "8", "--rank-check", "4"],
                      "--baseline-n-omega"), (["--percentile", "3", "--baseline-n-omega", "20", "--rank-check", "4"],
                      "--rank-check")):
        assert main(["optimize", "--from", first, *bad, "--out", str(tmp_path / "c")]) == 2
        assert name in capsys.readouterr().err


def test_cli_refines_an_earlier_result_with_another_method(tmp_path, monkeypatch, capsys):
    from wecviz.cli import main
    from wecviz.optimize import studies

    monkeypatch.setattr(studies, "make_evaluator", fake_make_evaluator(check_scale=0.9))
    assert main(_short_ga("I", tmp_path)) == 0
    first = read_result(tmp_path / "optimize-I-NAWC24-hist-sm-mbe-pop10-gen2-seed0.json")
    capsys.readouterr()
    assert (
        main(
            [
                "optimize",
                "--from",
                str(tmp_path / "optimize-I-NAWC24-hist-sm-mbe-pop10-gen2-seed0.json"),
                "--refine",
                "--method",
                "ms",
                "--refine-iter",
                "15",
                "--check-method",
                "none",
                "--out",
                str(tmp_path / "r"),
                "--no-progress",
                "--json",
            ]
        )
        == 0
    )
    rec = json.loads(capsys.readouterr().out)
    assert rec["method"] == "ms" and rec["refinement"]["method"] == "ms"
    assert rec["p_v_kw_per_m3"] >= 0.9 * first.p_v_kw_per_m3 - 1e-12  # never worse by the polishing method
    assert FarmDesign.from_dict(rec["design"]).is_feasible()
    assert rec["ga"]["p_v_kw_per_m3"] == first.ga.p_v_kw_per_m3
    assert (tmp_path / "r" / "optimize-I-NAWC24-hist-ms-pop10-gen2-seed0.json").exists()


_INTERRUPTIBLE = """
import sys, time
sys.path.insert(0, {tests!r})
import wecviz.optimize.studies as studies
from fakes import FakeEvaluator

class Slow(FakeEvaluator):
    calls = 0

    def evaluate_population(self, *a, **k):
        time.sleep(0.05)
        Slow.calls += 1
        if Slow.calls == 3:  # the GA is running: generations have been evaluated
            print("running", file=sys.stderr, flush=True)
        return super().evaluate_population(*a, **k)

studies.make_evaluator = lambda *a, **k: Slow(method="sm-mbe")
from wecviz.cli import main
print("ready", file=sys.stderr, flush=True)
sys.exit(main(["optimize", "--study", "II", "--pop", "10", "--gens", "100000", "--out", {out!r},
               "--check-method", "none", "--no-progress"]))
"""


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_cli_ctrl_c_stops_between_generations_and_writes_the_result(tmp_path, signame):
    import signal
    import subprocess
    import sys
    from pathlib import Path

    script = _INTERRUPTIBLE.format(tests=str(Path(__file__).parent), out=str(tmp_path))
    proc = subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert proc.stderr.readline().strip() == "ready"
    seen = []
    while not seen or seen[-1] != "running":  # wait on the GA's state, not for a fixed time
        line = proc.stderr.readline()
        assert line, f"the CLI ended before its GA ran: {seen}"
        seen.append(line.strip())
    proc.send_signal(getattr(signal, signame))
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    rec = read_result(tmp_path / "optimize-II-NAWC24-hist-sm-mbe-pop10-gen100000-seed0.json")
    assert rec.stopped and 1 <= len(rec.history) < 100000
    assert rec.design.is_feasible() and "stopping after the current generation" in err


def test_single_threaded_torch_restores_the_thread_count():
    import torch

    from wecviz.hydro._threads import set_torch_threads, single_threaded_torch

    before = set_torch_threads(2)
    try:
        with single_threaded_torch():
            assert torch.get_num_threads() == 1
        assert torch.get_num_threads() == 2
        with pytest.raises(ValueError, match="n: torch intra-op threads must be >= 1"):
            set_torch_threads(0)
    finally:
        set_torch_threads(before)
