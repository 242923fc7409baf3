"""The MS solve's progress hook (solve_array(progress=...)) and its frequency chunks on a Dask cluster."""

import threading

import numpy as np
import pytest

from wecviz.evaluate import FarmEvaluator
from wecviz.hydro.cylinder import Truncation
from wecviz.hydro.dask_solve import frequency_chunks, solve_array_on_cluster
from wecviz.hydro.interaction import solve_array
from wecviz.hydro.providers import MSProvider

TRUNC = Truncation(60, None, 4, 4)
OMEGA = np.linspace(0.4, 1.9, 12)
GRID_X = np.array([0.0, 20.0, 40.0, 0.0, 20.0, 40.0, 0.0, 20.0, 40.0, 0.0, 20.0])
GRID_Y = np.array([0.0, 0.0, 0.0, 20.0, 20.0, 20.0, 40.0, 40.0, 40.0, 60.0, 60.0])


class Recorder:
    """A progress callback that records its calls (and the threads they came from)."""

    def __init__(self, stop_at: int | None = None):
        self.calls: list[tuple[int, int]] = []
        self.threads: set[str] = set()
        self.stop_at = stop_at

    def __call__(self, done: int, total: int) -> None:
        self.calls.append((done, total))
        self.threads.add(threading.current_thread().name)
        if self.stop_at is not None and done >= self.stop_at:
            raise KeyboardInterrupt("stop")  # not an Exception: nothing in between may swallow it


def assert_same(a, b, rtol=0.0):
    for name in ("added_mass", "radiation_damping", "excitation_force"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=rtol, atol=0.0, err_msg=name)


@pytest.mark.parametrize("n, solver", [(1, "direct"), (3, "direct"), (11, "iterative")])
def test_progress_is_monotone_ends_at_total_and_changes_nothing(n, solver, monkeypatch):
    monkeypatch.setenv("WECVIZ_THREADS", "2")
    x, y = GRID_X[:n], GRID_Y[:n]
    plain = solve_array(3.0, 1.0, x, y, OMEGA, 0.3, truncation=TRUNC, solver=solver)
    rec = Recorder()
    hooked = solve_array(3.0, 1.0, x, y, OMEGA, 0.3, truncation=TRUNC, solver=solver, progress=rec)
    assert_same(hooked, plain)
    done = [d for d, _ in rec.calls]
    assert rec.calls and all(t == OMEGA.size for _, t in rec.calls)
    assert done == sorted(done) and done[-1] == OMEGA.size and done[0] > 0
    if solver == "iterative":  # one call per frequency
        assert done == list(range(1, OMEGA.size + 1))


def test_raising_progress_cancels_the_solve(monkeypatch):
    monkeypatch.setenv("WECVIZ_THREADS", "2")
    rec = Recorder(stop_at=3)
    with pytest.raises(KeyboardInterrupt, match="stop"):
        solve_array(3.0, 1.0, GRID_X, GRID_Y, OMEGA, 0.0, truncation=TRUNC, solver="iterative", progress=rec)
    # the callback is not called again once it raised, and the frequencies not yet started never ran
    assert rec.calls[-1][0] == 3 and len(rec.calls) == 3


def test_ms_provider_and_evaluator_report_progress_per_layout():
    provider = MSProvider(truncation=TRUNC)
    x = np.stack([GRID_X[:3], GRID_X[:3] + 1.0])
    y = np.stack([GRID_Y[:3], GRID_Y[:3]])
    rec = Recorder()
    provider.batch([3.0, 3.0], [1.0, 1.0], x, y, OMEGA, 0.0, progress=rec)
    done = [d for d, _ in rec.calls]
    assert all(t == 2 * OMEGA.size for _, t in rec.calls)
    assert done == sorted(done) and done[-1] == 2 * OMEGA.size and OMEGA.size in done
    again = Recorder()  # cached layouts: all frequencies done at once, per layout
    provider.batch([3.0, 3.0], [1.0, 1.0], x, y, OMEGA, 0.0, progress=again)
    assert again.calls == [(OMEGA.size, 2 * OMEGA.size), (2 * OMEGA.size, 2 * OMEGA.size)]

    from wecviz.design import FarmDesign

    design = FarmDesign(radius=3.0, draft=1.0, x=tuple(GRID_X[:3]), y=tuple(GRID_Y[:3]),
                        pto_damping=(5e5,) * 3, pto_stiffness=(-5e3,) * 3)
    from wecviz.sites import load_site

    evaluator = FarmEvaluator(load_site("NAWC24"), provider=MSProvider(truncation=TRUNC), omega=OMEGA)
    rec = Recorder()
    hooked = evaluator.evaluate(design, progress=rec)
    assert rec.calls[-1] == (OMEGA.size, OMEGA.size)
    assert hooked.p_v_kw_per_m3 == evaluator.evaluate(design).p_v_kw_per_m3


def test_frequency_chunks_cover_the_grid_in_order():
    chunks = frequency_chunks(10, 3)
    assert [(s.start, s.stop) for s in chunks] == [(0, 3), (3, 7), (7, 10)]
    assert len(frequency_chunks(2, 5)) == 2
    with pytest.raises(ValueError, match="chunks"):
        frequency_chunks(10, 0)


@pytest.fixture(scope="module")
def client():
    from wecviz.cluster import open_client

    c = open_client(n_workers=1, processes=False)
    yield c
    c.close()
    c.cluster.close()


@pytest.mark.parametrize("n", [3, 11])
def test_chunked_solve_on_a_local_cluster_equals_the_local_solve(client, n):
    x, y = GRID_X[:n], GRID_Y[:n]
    local = solve_array(3.0, 1.0, x, y, OMEGA, 0.2)  # automatic truncation: chosen once for the whole grid
    rec = Recorder()
    chunked = solve_array_on_cluster(client, 3.0, 1.0, x, y, OMEGA, 0.2, chunks=3, progress=rec)
    np.testing.assert_array_equal(chunked.omega, OMEGA)
    for name in ("added_mass", "radiation_damping", "excitation_force"):
        ref, got = getattr(local, name), getattr(chunked, name)
        assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref)), name
    assert (local.iterations is None) == (chunked.iterations is None)
    assert sorted(t for _, t in rec.calls) == [OMEGA.size] * 3 and rec.calls[-1][0] == OMEGA.size


def test_chunked_solve_checks_its_inputs_before_sending(client):
    with pytest.raises(ValueError, match="overlap"):
        solve_array_on_cluster(client, 3.0, 1.0, [0.0, 5.0], [0.0, 0.0], OMEGA)


def test_ms_provider_on_a_cluster_gives_the_local_numbers(client):
    x, y = GRID_X[:3][None], GRID_Y[:3][None]
    local = MSProvider().batch([3.0], [1.0], x, y, OMEGA, 0.0)
    remote = MSProvider(client=client).batch([3.0], [1.0], x, y, OMEGA, 0.0)
    for name in ("added_mass", "radiation_damping", "excitation_force"):
        ref, got = getattr(local, name), getattr(remote, name)
        assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref)), name


def _design_file(tmp_path):
    from wecviz.design import FarmDesign

    design = FarmDesign(radius=3.0, draft=1.0, x=(0.0, 30.0, 60.0), y=(0.0, 10.0, 0.0), pto_damping=(5e5,) * 3,
                        pto_stiffness=(-5e3,) * 3)
    path = tmp_path / "design.json"
    path.write_text(design.to_json())
    return str(path)


def test_evaluate_with_a_scheduler_gives_the_local_numbers(client, tmp_path, capsys):
    import json

    from wecviz.cli import main

    args = ["evaluate", _design_file(tmp_path), "--site", "NAWC24", "--method", "ms", "--n-omega", "24", "--json"]
    assert main(args) == 0
    local = json.loads(capsys.readouterr().out)
    assert main([*args, "--scheduler", client.scheduler.address]) == 0
    remote = json.loads(capsys.readouterr().out)
    assert remote["p_v_kw_per_m3"] == pytest.approx(local["p_v_kw_per_m3"], rel=1e-12)
    np.testing.assert_allclose(remote["device_power_w"], local["device_power_w"], rtol=1e-12)


@pytest.mark.parametrize("address, why", [("nonsense", "missing port"), ("tcp://127.0.0.1:1", "Timed out")])
def test_evaluate_with_a_bad_scheduler_address_is_a_usage_error(address, why, tmp_path, capsys, monkeypatch):
    from wecviz import cluster
    from wecviz.cli import main

    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 0.5)
    code = main(["evaluate", _design_file(tmp_path), "--site", "NAWC24", "--method", "ms", "--scheduler", address])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("wecviz evaluate: error: --scheduler: cannot reach a Dask scheduler")
    assert address in err and why in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_scheduler_needs_method_ms(tmp_path, capsys):
    from wecviz.cli import main

    code = main(["evaluate", _design_file(tmp_path), "--site", "NAWC24", "--method", "ms-mbe", "--scheduler", "local"])
    assert code == 2 and "--scheduler" in capsys.readouterr().err
