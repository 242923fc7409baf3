"""MS training data for the surrogates: tasks, the resumable on-disk store, the Dask runner.

One **task** is one plant point (R, D) with a list of centre distances L. A worker
computes the single-body operators of (R, D) once (the expensive part: N ~ 6 h/R
exterior modes) and from them

* the one-body sample (A1, B1, F1) on the training grid :data:`OMEGA_TRAIN`, and
* one two-body sample per L: the canonical pair (p at the origin, q at (L, 0)) solved
  ONCE for all wave angles psi of :data:`PSI_GRID` plus a few random ones (the
  diffraction right-hand sides share one LU factorisation). The radiation terms
  A_pp, A_pq, B_pp, B_pq do not depend on psi; the excitation f_p(L, psi) (phased at
  p) is stored for every psi, together with the partner force on q phased at q,
  which is f(L, pi - psi) by the mirror symmetry.

Each L uses the automatic exchange truncation of the MS solver for its gap (the
same orders the ``ms`` / ``ms-mbe`` providers use), obtained exactly by slicing the
operators computed for the smallest gap (the evanescent exchange modes are the
leading rows/columns of the same single-body solution), so the single-body solve is
never repeated.

**Store.** ``root/plan.json`` lists every task (id, R, D, L, psi, stage); completed tasks
are written in batches to ``root/batches/*.nc`` (NetCDF via h5netcdf, written to a
temporary name and renamed, so a file is either complete or absent). A rerun skips
every task already on disk: an interrupted run loses only the tasks in flight and
never duplicates one.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wecviz.cluster import open_client
from wecviz.conventions import Environment
from wecviz.files import atomic_path, write_text_atomic
from wecviz.hydro import cylinder
from wecviz.hydro.cylinder import Truncation, resolve_truncation, single_body_operators
from wecviz.hydro.interaction import solve_array
from wecviz.learn.space import DOMAIN, latin_strata

OMEGA_TRAIN: NDArray = np.linspace(0.3, 2.0, 64)
"""Training frequency grid (rad/s): 64 points; the surrogate interpolates (cubic) to any grid inside."""

PSI_GRID: NDArray = np.linspace(0.0, math.pi, 13)
"""Fixed wave angles psi (rad) of every pair sample (15 degree steps, both ends included)."""

N_PSI_RANDOM = 4
"""Random extra angles per pair sample (their mirror partners pi - psi come for free)."""

@dataclass(frozen=True)
class PlantTask:
    """One MS task: a plant point and its pair distances.

    Attributes:
        task_id: unique integer id within a store.
        radius, draft: R, D (m).
        distances: centre distances L (m) of the pair samples.
        psi_random: extra wave angles (rad, in [0, pi]) solved with :data:`PSI_GRID`.
        stage: provenance label ("initial", "heldout", "qbc-1", ...).
    """

    task_id: int
    radius: float
    draft: float
    distances: tuple[float, ...]
    psi_random: tuple[float, ...] = ()
    stage: str = "initial"

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PlantTask:
        return cls(int(d["task_id"]), float(d["radius"]), float(d["draft"]), tuple(map(float, d["distances"])),
                   tuple(map(float, d.get("psi_random", ()))), str(d.get("stage", "initial")))


# --- MS evaluation of one task (runs on a worker) ----------------------------------------------


def _sliced_operators(ops: Any, n_angular: int, n_exchange: int) -> Any:
    """The single-body operators restricted to angular orders 0..n_angular and the first
    ``n_exchange`` evanescent exchange modes.

    Exact: both are leading blocks of the same single-body solution (one solve per order m;
    the exchange modes are the leading incident columns, see
    :func:`wecviz.hydro.cylinder._compute_operators`).
    """
    t = ops.truncation
    if n_angular > t.n_angular or n_exchange > t.n_exchange:
        raise ValueError("can only restrict operators to lower orders")
    return dataclasses.replace(
        ops,
        truncation=Truncation(t.n_modes, t.n_interior, n_angular, n_exchange),
        scattered=ops.scattered[:, : n_angular + 1, :, : n_exchange + 1],
        force=ops.force[:, : n_exchange + 1],
    )


def solve_task(task: dict[str, Any], omega: Sequence[float], env: dict[str, float] | None = None,
               truncation: dict[str, int] | None = None) -> dict[str, Any]:
    """MS one-body and pair samples of one :class:`PlantTask` (given as a dict).

    Args:
        task: ``PlantTask.to_dict()``.
        omega: frequency grid (rad/s).
        env: ``{"rho", "g", "depth"}`` (default :class:`Environment`).
        truncation: optional fixed orders ``{"n_modes", "n_interior", "n_angular", "n_exchange"}``
            (tests use coarse ones); by default the solver's automatic rule.

    Returns:
        A record dict of numpy arrays (see :meth:`SampleStore.write_batch`).
    """
    t0 = time.perf_counter()
    pt = PlantTask.from_dict(task)
    w = np.asarray(omega, dtype=float)
    environment = Environment(**env) if env else Environment()
    base = Truncation(**truncation) if truncation else None
    R, D = pt.radius, pt.draft
    gaps = [L - 2.0 * R for L in pt.distances]
    nearest = min(gaps) if gaps else None
    t_max = resolve_truncation(R, D, w, environment, base, nearest)
    t_all = [resolve_truncation(R, D, w, environment, base, g) for g in gaps]
    if t_all:  # orders large enough for every gap of the task (the nearest need not set all of them)
        t_max = dataclasses.replace(t_max, n_angular=max(t.n_angular for t in t_all + [t_max]),
                                    n_exchange=max(t.n_exchange for t in t_all + [t_max]))
    ops = single_body_operators(R, D, w, environment, t_max)
    k0 = np.asarray(ops.k0)

    psi = np.concatenate([PSI_GRID, np.asarray(pt.psi_random, float)])
    n_fixed = PSI_GRID.size
    nw, nL = w.size, len(pt.distances)
    a_self, a_cross = np.empty((nL, nw)), np.empty((nL, nw))
    b_self, b_cross = np.empty((nL, nw)), np.empty((nL, nw))
    psi_all = np.concatenate([psi, math.pi - psi[n_fixed:]])
    f = np.empty((nL, psi_all.size, nw), dtype=complex)
    for i, (L, t_L) in enumerate(zip(pt.distances, t_all)):
        if t_L != ops.truncation:
            # exact restriction of the operators; seeded so the solver finds them instead of re-solving
            key = (float(R), float(D), environment, w.tobytes(), t_L)
            cylinder._CACHE[key] = _sliced_operators(ops, t_L.n_angular, t_L.n_exchange)
        hc = solve_array(R, D, np.array([0.0, L]), np.array([0.0, 0.0]), w, beta=psi, env=environment,
                         truncation=t_L)
        A, B = np.asarray(hc.added_mass), np.asarray(hc.radiation_damping)
        a_self[i], a_cross[i] = A[:, 0, 0], A[:, 0, 1]
        b_self[i], b_cross[i] = B[:, 0, 0], B[:, 0, 1]
        F = np.asarray(hc.excitation_force)  # (nw, npsi, 2), phased at p (the origin)
        f[i, : psi.size] = F[:, :, 0].T
        # partner: force on q phased at q is f(L, psi + pi) = f(L, pi - psi) (mirror)
        partner = F[:, n_fixed:, 1] * np.exp(-1j * k0[:, None] * L * np.cos(psi[None, n_fixed:]))
        f[i, psi.size:] = partner.T
    return {
        "task_id": pt.task_id,
        "stage": pt.stage,
        "radius": R,
        "draft": D,
        "omega": w,
        "A1": np.asarray(ops.added_mass, float).copy(),
        "B1": np.asarray(ops.radiation_damping, float).copy(),
        "F1": np.asarray(ops.excitation_force, complex).copy(),
        "distance": np.asarray(pt.distances, float),
        "a_self": a_self, "a_cross": a_cross, "b_self": b_self, "b_cross": b_cross,
        "psi": np.broadcast_to(psi_all, (nL, psi_all.size)).copy(),
        "f_self": f,
        "seconds": time.perf_counter() - t0,
    }


# --- the on-disk store --------------------------------------------------------------------------


class StoreError(RuntimeError):
    """A malformed or inconsistent sample store."""


@dataclass
class SampleStore:
    """Resumable on-disk dataset of MS samples (see the module docstring).

    Attributes:
        root: directory (created on demand).
    """

    root: Path
    _done_cache: dict[str, set[int]] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self.root = Path(self.root)

    @property
    def plan_path(self) -> Path:
        return self.root / "plan.json"

    @property
    def batch_dir(self) -> Path:
        return self.root / "batches"

    # plan
    def load_plan(self) -> list[PlantTask]:
        """Every planned task (empty if there is no plan yet)."""
        if not self.plan_path.exists():
            return []
        try:
            data = json.loads(self.plan_path.read_text())
            return [PlantTask.from_dict(d) for d in data["tasks"]]
        except (ValueError, KeyError, TypeError) as exc:
            raise StoreError(f"{self.plan_path}: malformed plan ({exc})") from exc

    def add_tasks(self, tasks: Iterable[PlantTask]) -> list[PlantTask]:
        """Append tasks to the plan (ids must be new); returns the full plan."""
        plan = self.load_plan()
        ids = {t.task_id for t in plan}
        new = list(tasks)
        for t in new:
            if t.task_id in ids:
                raise StoreError(f"task id {t.task_id} already planned")
            ids.add(t.task_id)
        plan.extend(new)
        self.root.mkdir(parents=True, exist_ok=True)
        write_text_atomic(self.plan_path, json.dumps({"tasks": [t.to_dict() for t in plan]}))
        return plan

    def next_id(self) -> int:
        plan = self.load_plan()
        return 1 + max((t.task_id for t in plan), default=-1)

    # batches
    def batch_files(self) -> list[Path]:
        return sorted(self.batch_dir.glob("batch_*.nc")) if self.batch_dir.exists() else []

    def completed_ids(self) -> list[int]:
        """Task ids of every completed task on disk (a list: duplicates would show)."""
        import h5netcdf

        out: list[int] = []
        for path in self.batch_files():
            key = path.name
            if key not in self._done_cache:
                try:
                    with h5netcdf.File(path, "r") as fh:
                        self._done_cache[key] = [int(v) for v in fh.variables["task_id"][...]]
                except (OSError, KeyError) as exc:
                    raise StoreError(f"{path}: unreadable batch file ({exc})") from exc
            out.extend(self._done_cache[key])
        return out

    def write_batch(self, records: Sequence[dict[str, Any]]) -> Path | None:
        """Write completed task records to one new NetCDF batch file (atomic rename)."""
        if not records:
            return None
        import xarray as xr

        omega = records[0]["omega"]
        for r in records:
            if not np.array_equal(r["omega"], omega):
                raise StoreError("records of one batch must share the frequency grid")
        npsi = max(r["psi"].shape[1] if r["psi"].size else 0 for r in records)
        pair_task, dist, psi, fre, fim = [], [], [], [], []
        rad = {k: [] for k in ("a_self", "a_cross", "b_self", "b_cross")}
        for r in records:
            nL = r["distance"].size
            pair_task.append(np.full(nL, r["task_id"]))
            dist.append(r["distance"])
            for k in rad:
                rad[k].append(r[k].reshape(nL, omega.size))
            p = np.full((nL, npsi), np.nan)
            f = np.full((nL, npsi, omega.size), np.nan, dtype=complex)
            if nL:
                p[:, : r["psi"].shape[1]] = r["psi"]
                f[:, : r["psi"].shape[1]] = r["f_self"]
            psi.append(p)
            fre.append(f.real)
            fim.append(f.imag)
        ds = xr.Dataset(
            {
                "task_id": ("task", np.array([r["task_id"] for r in records], dtype=np.int64)),
                "stage": ("task", np.array([r["stage"] for r in records], dtype=object).astype(str)),
                "radius": ("task", np.array([r["radius"] for r in records])),
                "draft": ("task", np.array([r["draft"] for r in records])),
                "seconds": ("task", np.array([r["seconds"] for r in records])),
                "A1": (("task", "omega"), np.stack([r["A1"] for r in records])),
                "B1": (("task", "omega"), np.stack([r["B1"] for r in records])),
                "F1_re": (("task", "omega"), np.stack([r["F1"].real for r in records])),
                "F1_im": (("task", "omega"), np.stack([r["F1"].imag for r in records])),
                "pair_task": ("pair", np.concatenate(pair_task).astype(np.int64)),
                "distance": ("pair", np.concatenate(dist)),
                **{k: (("pair", "omega"), np.concatenate(v)) for k, v in rad.items()},
                "psi": (("pair", "angle"), np.concatenate(psi)),
                "f_re": (("pair", "angle", "omega"), np.concatenate(fre)),
                "f_im": (("pair", "angle", "omega"), np.concatenate(fim)),
            },
            coords={"omega": omega},
            attrs={"units": "SI: A kg, B N s/m, F N per m of wave amplitude (f phased at p), L m, psi rad",
                   "conventions": "exp(-i omega t); canonical pair p=(0,0), q=(L,0); psi = beta - theta_pq"},
        )
        self.batch_dir.mkdir(parents=True, exist_ok=True)
        stamp = f"{time.time_ns()}_{os.getpid()}"
        path = self.batch_dir / f"batch_{stamp}.nc"
        with atomic_path(path) as tmp:
            ds.to_netcdf(tmp, engine="h5netcdf")
        return path

    def load(self, stages: Iterable[str] | None = None) -> dict[str, NDArray]:
        """All completed samples as arrays (tasks sorted by id); duplicates raise.

        Keys: task_id, stage, radius, draft, A1, B1, F1 (task, nw); pair_task, distance,
        a_self, a_cross, b_self, b_cross (pair, nw), psi (pair, angle), f_self (pair, angle, nw);
        omega (nw,).
        """
        import xarray as xr

        files = self.batch_files()
        if not files:
            raise StoreError(f"{self.root}: no completed samples")
        parts = []
        for path in files:
            with xr.open_dataset(path, engine="h5netcdf") as ds:
                parts.append(ds.load())
        omega = parts[0]["omega"].values
        for p in parts:
            if not np.array_equal(p["omega"].values, omega):
                raise StoreError("batches with different frequency grids in one store")
        npsi = max(p.sizes.get("angle", 0) for p in parts)
        cat = lambda name: np.concatenate([p[name].values for p in parts])

        def cat_angle(name: str, extra: tuple[int, ...] = ()) -> NDArray:
            out = []
            for p in parts:
                v = p[name].values
                pad = np.full((v.shape[0], npsi) + extra, np.nan)
                pad[:, : v.shape[1]] = v
                out.append(pad)
            return np.concatenate(out)

        task_id = cat("task_id")
        if len(set(task_id.tolist())) != task_id.size:
            raise StoreError(f"{self.root}: duplicated task ids on disk")
        out = {
            "omega": omega, "task_id": task_id, "stage": cat("stage").astype(str),
            "radius": cat("radius"), "draft": cat("draft"), "seconds": cat("seconds"),
            "A1": cat("A1"), "B1": cat("B1"), "F1": cat("F1_re") + 1j * cat("F1_im"),
            "pair_task": cat("pair_task"), "distance": cat("distance"),
            "a_self": cat("a_self"), "a_cross": cat("a_cross"), "b_self": cat("b_self"), "b_cross": cat("b_cross"),
            "psi": cat_angle("psi"),
            "f_self": cat_angle("f_re", (omega.size,)) + 1j * cat_angle("f_im", (omega.size,)),
        }
        order = np.argsort(out["task_id"], kind="stable")
        for k in ("task_id", "stage", "radius", "draft", "seconds", "A1", "B1", "F1"):
            out[k] = out[k][order]
        porder = np.argsort(out["pair_task"], kind="stable")
        for k in ("pair_task", "distance", "a_self", "a_cross", "b_self", "b_cross", "psi", "f_self"):
            out[k] = out[k][porder]
        if stages is not None:
            keep = set(stages)
            tmask = np.isin(out["stage"], list(keep))
            ids = set(out["task_id"][tmask].tolist())
            pmask = np.isin(out["pair_task"], list(ids))
            for k in ("task_id", "stage", "radius", "draft", "seconds", "A1", "B1", "F1"):
                out[k] = out[k][tmask]
            for k in ("pair_task", "distance", "a_self", "a_cross", "b_self", "b_cross", "psi", "f_self"):
                out[k] = out[k][pmask]
        return out


# --- planning -----------------------------------------------------------------------------------


def plan_tasks(unit_plant: NDArray, n_distances: int, first_id: int, stage: str, seed: int,
               domain=DOMAIN) -> list[PlantTask]:
    """Tasks from unit-square plant points, each with ``n_distances`` stratified distances.

    The distances of a task are one stratified (Latin) draw of the gap coordinate, the
    random angles uniform in [0, pi].
    """
    rng = np.random.default_rng(seed)
    R, D = domain.plant_from_unit(unit_plant)
    tasks = []
    for i, (r, d) in enumerate(zip(R, D)):
        L = np.sort(domain.distance_from_unit(np.full(n_distances, r), latin_strata(n_distances, rng)))
        psi = np.sort(rng.uniform(0.0, math.pi, N_PSI_RANDOM))
        tasks.append(PlantTask(first_id + i, float(r), float(d), tuple(float(v) for v in L),
                               tuple(float(v) for v in psi), stage))
    return tasks


# --- the Dask runner ----------------------------------------------------------------------------


def _raise_on_sigterm() -> Any:
    """Turn SIGTERM (and SIGINT, which background jobs ignore) into KeyboardInterrupt (main thread only)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt(f"signal {signum}")

    return {sig: signal.signal(sig, handler) for sig in (signal.SIGTERM, signal.SIGINT)}


def _restore_sigterm(previous: Any) -> None:
    import signal

    for sig, h in (previous or {}).items():
        signal.signal(sig, h)


def run_tasks(store: SampleStore, tasks: Sequence[PlantTask], omega: NDArray = OMEGA_TRAIN,
              client: Any = None, scheduler: str | None = None, n_workers: int = 2, processes: bool = True,
              batch_size: int = 8, flush_seconds: float = 60.0, progress: bool = True,
              env: Environment = Environment(), truncation: dict[str, int] | None = None,
              on_record: Callable[[dict[str, Any]], None] | None = None, log: Callable[[str], None] | None = None,
              deadline: float | None = None) -> int:
    """Solve every task of ``tasks`` not yet on disk, on Dask, flushing batches as they arrive.

    Args:
        store: the sample store (plan must already contain ``tasks``).
        tasks: tasks to run (those already completed are skipped).
        omega: frequency grid (rad/s).
        client: an existing ``distributed.Client`` (else one is opened and closed here).
        scheduler: scheduler address for a real cluster (``tcp://host:8786``).
        n_workers, processes: LocalCluster size and kind when no client/scheduler is given.
        batch_size, flush_seconds: flush the buffer to a batch file after this many records
            or seconds; it is always flushed on exit (also on KeyboardInterrupt).
        progress: show a tqdm bar.
        env, truncation: passed to :func:`solve_task`.
        on_record: called with each record as it arrives (tests use it to interrupt).
        log: optional line logger.
        deadline: ``time.time()`` after which no further result is awaited (the tasks still
            running are cancelled and stay planned, so a later call resumes them).

    Returns:
        The number of tasks completed by this call.
    """
    done = set(store.completed_ids())
    todo = [t for t in tasks if t.task_id not in done]
    if not todo:
        return 0
    # plan order: Sobol order within a stage, so any completed prefix is space-filling
    own = client is None
    if own:
        client = open_client(scheduler, n_workers, processes)
    from distributed import as_completed
    from distributed.utils import TimeoutError as _DaskTimeout

    env_d = {"rho": env.rho, "g": env.g, "depth": env.depth}
    buffer: list[dict[str, Any]] = []
    n_done = 0
    last = time.monotonic()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), desc="MS samples", unit="task", smoothing=0.05)
    futures = [client.submit(solve_task, t.to_dict(), np.asarray(omega), env_d, truncation, pure=False,
                             key=f"wecviz-task-{t.task_id}-{time.time_ns()}") for t in todo]
    timeout = None if deadline is None else max(1.0, deadline - time.time())
    previous = _raise_on_sigterm()
    try:
        try:
            for fut in as_completed(futures, timeout=timeout):
                rec = fut.result()
                buffer.append(rec)
                n_done += 1
                if bar is not None:
                    bar.update(1)
                if on_record is not None:
                    on_record(rec)
                if len(buffer) >= batch_size or time.monotonic() - last > flush_seconds:
                    store.write_batch(buffer)
                    if log:
                        log(f"flushed {len(buffer)} tasks ({n_done}/{len(todo)})")
                    buffer = []
                    last = time.monotonic()
        except (TimeoutError, _DaskTimeout):
            if log:
                log(f"deadline reached: {n_done}/{len(todo)} tasks done, the rest stay planned")
    finally:
        store.write_batch(buffer)
        _restore_sigterm(previous)
        for fut in futures:
            fut.cancel()
        if bar is not None:
            bar.close()
        if own:
            cluster = getattr(client, "cluster", None)
            client.close()
            if cluster is not None:
                cluster.close()
    return n_done


__all__ = [
    "OMEGA_TRAIN",
    "PSI_GRID",
    "PlantTask",
    "SampleStore",
    "StoreError",
    "plan_tasks",
    "run_tasks",
    "solve_task",
]
