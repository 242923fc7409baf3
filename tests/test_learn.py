"""Surrogate learning: sampling, the resumable MS store on Dask, the smoke QBC pipeline, validation."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from wecviz.cli import main as cli_main
from wecviz.cluster import open_client
from wecviz.hydro.surrogate import SurrogateTerms, load_models
from wecviz.learn.qbc import SMOKE, run_pipeline
from wecviz.learn.space import DOMAIN, sobol
from wecviz.learn.training_data import PlantTask, SampleStore, StoreError, plan_tasks, run_tasks
from wecviz.learn.validation import ExactMBETerms, error_stats, random_designs

OMEGA = np.linspace(0.3, 2.0, 6)
COARSE = {"n_modes": 24, "n_angular": 3, "n_exchange": 2}


def test_plans_are_inside_the_domain():
    tasks = plan_tasks(sobol(64, 2, 1), 5, 0, "initial", 3)
    R = np.array([t.radius for t in tasks])
    D = np.array([t.draft for t in tasks])
    assert np.all(DOMAIN.contains(R, D))
    for t in tasks:
        assert np.all(DOMAIN.contains(np.full(5, t.radius), np.full(5, t.draft), np.array(t.distances)))
        assert all(0 <= p <= math.pi for p in t.psi_random)
    # space filling: both ends of the radius range are reached
    assert R.min() < 0.7 and R.max() > 7.0
    assert DOMAIN.max_distance == pytest.approx(math.hypot(158.11, 316.23), rel=1e-4)


def _tasks(n: int) -> list[PlantTask]:
    return plan_tasks(sobol(n, 2, 5), 2, 0, "initial", 9)


def test_store_resumes_after_interruption_without_loss_or_duplicates(tmp_path):
    store = SampleStore(tmp_path / "s")
    tasks = _tasks(6)
    store.add_tasks(tasks)
    seen = []

    def interrupt(rec):
        seen.append(rec["task_id"])
        if len(seen) == 3:
            raise KeyboardInterrupt

    client = open_client(n_workers=1, processes=False)
    try:
        with pytest.raises(KeyboardInterrupt):
            run_tasks(store, tasks, omega=OMEGA, client=client, batch_size=2, progress=False, truncation=COARSE,
                      on_record=interrupt)
        done = store.completed_ids()
        assert sorted(done) == sorted(seen)  # what arrived was flushed on the interrupt
        (store.batch_dir / ".tmp_crashed.nc").write_bytes(b"partial")  # a write cut by a crash is ignored
        n = run_tasks(store, tasks, omega=OMEGA, client=client, batch_size=2, progress=False, truncation=COARSE)
    finally:
        client.close()
    assert n == 6 - 3
    ids = store.completed_ids()
    assert sorted(ids) == list(range(6)) and len(ids) == len(set(ids))
    data = store.load()
    assert data["distance"].size == 12 and data["f_self"].shape == (12, 13 + 8, OMEGA.size)
    assert np.all(np.isfinite(data["A1"])) and np.all(data["B1"] >= 0)


def test_hard_kill_then_rerun(tmp_path):
    """SIGKILL half-way (no chance to flush): nothing on disk is lost or duplicated, the rerun completes."""
    root = tmp_path / "k"
    cmd = [sys.executable, "-m", "wecviz.learn.qbc", "generate", "--root", str(root), "--smoke", "--workers", "1"]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    try:
        t0 = time.time()
        while time.time() - t0 < 60 and not list((root / "batches").glob("batch_*.nc")) if (root / "batches").exists() \
                else time.time() - t0 < 60:
            time.sleep(0.05)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    store = SampleStore(root)
    before = store.completed_ids()
    planned = [t.task_id for t in store.load_plan()]
    assert 0 < len(before) and len(before) == len(set(before))
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, timeout=120)
    after = SampleStore(root).completed_ids()
    assert sorted(after) == sorted(planned) and len(after) == len(set(after))
    assert set(before) <= set(after)


def test_malformed_plan(tmp_path):
    store = SampleStore(tmp_path)
    store.plan_path.write_text("{]")
    with pytest.raises(StoreError, match="malformed plan"):
        store.load_plan()
    store.plan_path.unlink()
    store.add_tasks(_tasks(1))
    with pytest.raises(StoreError, match="already planned"):
        store.add_tasks(_tasks(1))


def test_smoke_pipeline_end_to_end_and_resume(tmp_path):
    data, out = tmp_path / "samples", tmp_path / "models"
    logs = []
    manifest = run_pipeline(data, out, SMOKE, n_workers=1, processes=False, progress=False, log=logs.append)
    models = load_models(out)
    assert models.manifest["sha256"] == manifest["sha256"] if "sha256" in manifest else True
    m = json.loads((out / "manifest.json").read_text())
    assert m["training_data"]["plant_tasks"] == SMOKE.n_initial + SMOKE.qbc_batch
    assert m["heldout"]["plant_tasks"] == SMOKE.n_heldout
    assert set(m["heldout"]["errors"]) == {"single_a", "single_b", "single_f", "pair_self", "pair_cross", "pair_exc"}
    assert "versions" in m and "date" in m
    terms = SurrogateTerms(models)
    pt = terms.pair(np.array([2.0]), np.array([1.0]), np.array([[30.0]]), np.array([[0.5]]), OMEGA)
    assert np.all(np.isfinite(pt.f_self))
    # rerun: every task is on disk, nothing is recomputed
    n_before = len(SampleStore(data).completed_ids())
    logs.clear()
    run_pipeline(data, tmp_path / "models2", SMOKE, n_workers=1, processes=False, progress=False, log=logs.append)
    assert len(SampleStore(data).completed_ids()) == n_before
    assert any("initial design: 0 new tasks" in line for line in logs)
    assert any("qbc-1: 0 new tasks" in line for line in logs)


def test_exact_mbe_terms_match_the_pair_solver():
    from wecviz.hydro.cylinder import Truncation, clear_cache
    from wecviz.hydro.interaction import solve_array

    R, D, L, psi = 5.0, 2.5, 33.0, 2.2
    pt = ExactMBETerms(truncation={"n_modes": 40}).pair(np.array([R]), np.array([D]), np.array([[L, 90.0]]), np.array([[-psi, 0.1]]), OMEGA)
    clear_cache()
    hc = solve_array(R, D, [0.0, L], [0.0, 0.0], OMEGA, beta=psi, truncation=Truncation(n_modes=40))  # mirror: f(-psi) = f(psi)
    np.testing.assert_allclose(pt.a_cross[0, 0], hc.added_mass[:, 0, 1], rtol=1e-10)
    np.testing.assert_allclose(pt.b_self[0, 0], hc.radiation_damping[:, 0, 0], rtol=1e-10)
    np.testing.assert_allclose(pt.f_self[0, 0], hc.excitation_force[:, 0], rtol=1e-10)


def test_random_designs_and_error_stats():
    designs = random_designs(6, seed=3)
    assert len(designs) == 6 and all(d.is_feasible() for d in designs) and all(d.n == 5 for d in designs)
    assert len({d.radius for d in designs}) == 6
    s = error_stats(np.array([1.0, 2.2, 2.7]), np.array([1.0, 2.0, 3.0]))
    assert s["n"] == 3 and s["max"] == pytest.approx(0.1) and s["median"] == pytest.approx(0.1)
    assert s["worst_index"] in (1, 2)


def test_cli_usage_errors(capsys):
    from wecviz.hydro.surrogate import DEFAULT_MODEL_DIR

    assert cli_main(["train", "--smoke", "--out", str(DEFAULT_MODEL_DIR)]) == 2
    assert "--out" in capsys.readouterr().err
    assert cli_main(["validate", "--samples", "0"]) == 2
    assert cli_main(["validate", "--samples", "5", "--ms-samples", "9"]) == 2
    assert "--ms-samples" in capsys.readouterr().err
    assert cli_main(["validate", "--samples", "5", "--site", "NOWHERE"]) == 2
    assert "--site: one of NAWC24, NAEC8, PI14, N46229, got 'NOWHERE'" in capsys.readouterr().err
