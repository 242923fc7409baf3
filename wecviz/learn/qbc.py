"""Query-by-committee (QBC) active learning of the SM-MBE surrogates (``wecviz train``).

Pipeline (every stage resumable from the sample store):

1. **Held-out set**: random plant points (uniform in the unit square of
   :mod:`wecviz.learn.space`), random distances; never trained on.
2. **Initial design**: scrambled Sobol plant points, each with a stratified set of
   distances (one MS task per plant point; see :mod:`wecviz.learn.training_data`).
3. **QBC rounds**: train the committees, score a large random pool of candidate plant
   points (each with candidate distances) by committee disagreement (the variance of
   the K members, in standardised target units, averaged over frequencies, families and
   angles), run MS on the most uncertain plant points at their most uncertain distances,
   repeat until the held-out error target is met or the round budget is spent.
4. **Final training** on everything but the held-out set; the held-out errors go into the
   manifest next to the weights.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

import wecviz
from wecviz.cluster import open_client
from wecviz.hydro.surrogate import SINGLE_FAMILIES, family_inputs, save_models
from wecviz.learn.space import DOMAIN, sobol
from wecviz.learn.train import build_family_data, committee_errors, physical_errors, train_all
from wecviz.learn.training_data import OMEGA_TRAIN, PlantTask, SampleStore, plan_tasks, run_tasks


@dataclass(frozen=True)
class TrainConfig:
    """Sizes of the QBC pipeline (the defaults are the shipped models' configuration)."""

    n_heldout: int = 40
    n_heldout_distances: int = 6
    n_initial: int = 256
    n_distances: int = 12
    qbc_rounds: int = 2
    qbc_batch: int = 24
    qbc_pool: int = 2048
    qbc_pool_distances: int = 24
    target_rel_error: float = 0.01
    members: int = 5
    hidden: int = 64
    layers: int = 3
    steps: int = 2000
    qbc_steps: int = 400
    single_step_factor: float = 2.5
    batch_rows: int = 512
    lr: float = 3e-3
    n_omega: int = 64
    seed: int = 2026
    truncation: dict[str, int] | None = None

    @property
    def omega(self) -> np.ndarray:
        return np.linspace(OMEGA_TRAIN[0], OMEGA_TRAIN[-1], self.n_omega)


SMOKE = TrainConfig(
    n_heldout=2, n_heldout_distances=2, n_initial=6, n_distances=3, qbc_rounds=1, qbc_batch=2, qbc_pool=64,
    qbc_pool_distances=4, members=2, hidden=16, layers=2, steps=60, qbc_steps=30, batch_rows=64, n_omega=12,
    truncation={"n_modes": 24, "n_angular": 3, "n_exchange": 2},
)
"""A tiny configuration for CI (a few samples, coarse truncation, tiny nets)."""


def _log_to(path: Path | None, stream: Any = None) -> Callable[[str], None]:
    def log(msg: str) -> None:
        line = f"{time.strftime('%H:%M:%S')} {msg}"
        print(line, flush=True, file=stream)
        if path is not None:
            with open(path, "a") as fh:
                fh.write(line + "\n")

    return log


def ensure_plan(store: SampleStore, cfg: TrainConfig) -> list[PlantTask]:
    """Create the held-out and initial tasks in the plan if missing; returns the plan."""
    plan = store.load_plan()
    stages = {t.stage for t in plan}
    new: list[PlantTask] = []
    nid = store.next_id()
    if "heldout" not in stages:
        rng = np.random.default_rng(cfg.seed + 1)
        u = rng.random((cfg.n_heldout, 2))
        new += plan_tasks(u, cfg.n_heldout_distances, nid, "heldout", cfg.seed + 2)
        nid += cfg.n_heldout
    if "initial" not in stages:
        u = sobol(cfg.n_initial, 2, cfg.seed)
        new += plan_tasks(u, cfg.n_distances, nid, "initial", cfg.seed + 3)
    if new:
        plan = store.add_tasks(new)
    return plan


def generate(store: SampleStore, cfg: TrainConfig, stages: tuple[str, ...] | None = None,
             log: Callable[[str], None] | None = None, **run_kwargs: Any) -> int:
    """Run every planned task (optionally only some stages) not yet on disk."""
    plan = ensure_plan(store, cfg)
    todo = [t for t in plan if stages is None or t.stage in stages]
    return run_tasks(store, todo, omega=cfg.omega, truncation=cfg.truncation, log=log, **run_kwargs)


def _family_data(store: SampleStore, heldout: bool):
    data = store.load()
    mask = data["stage"] == "heldout"
    stages = sorted(set(data["stage"][mask if heldout else ~mask].tolist()))
    if not stages:
        raise RuntimeError(f"{store.root}: no {'held-out' if heldout else 'training'} samples completed yet")
    sub = store.load(stages=stages)
    return build_family_data(sub), sub


def fit(store: SampleStore, cfg: TrainConfig, steps: int, log: Callable[[str], None] | None = None):
    """Train all committees on every non-held-out sample on disk; returns (models, train arrays).

    The one-body families get ``single_step_factor`` times more steps (their steps are cheap:
    one row per plant point).
    """
    fams, sub = _family_data(store, heldout=False)
    by_family = {f: int(round(steps * cfg.single_step_factor)) for f in SINGLE_FAMILIES}
    models = train_all(fams, sub["omega"], cfg.members, cfg.hidden, cfg.layers, steps, cfg.batch_rows, cfg.lr,
                       cfg.seed, log=log, steps_by_family=by_family)
    return models, sub


def heldout_errors(models: Any, store: SampleStore) -> dict[str, dict[str, float]]:
    """Per-family errors of the committee means on the held-out samples."""
    fams, held = _family_data(store, heldout=True)
    phys = physical_errors(models, held)
    return {name: {**committee_errors(models.committees[name], fams[name]), "rel_to_isolated": phys[name]}
            for name in models.committees}


def select_qbc(models: Any, cfg: TrainConfig, n_tasks: int, first_id: int, stage: str, seed: int) -> list[PlantTask]:
    """The ``n_tasks`` most uncertain plant points of a random pool, each at its most uncertain distances.

    Disagreement = committee variance in standardised target units, averaged over outputs;
    a plant's score adds its one-body disagreement and the mean over its candidate distances
    of the pair disagreement (radiation families + excitation at 5 angles). Selected plants
    keep a minimum separation in the unit square (diversity), and each gets the top half of
    its candidate distances by disagreement plus a random half of the rest.
    """
    import torch


    rng = np.random.default_rng(seed)
    u = rng.random((cfg.qbc_pool, 2))
    R, D = DOMAIN.plant_from_unit(u)
    nd = cfg.qbc_pool_distances
    ud = (np.arange(nd)[None, :] + rng.random((cfg.qbc_pool, nd))) / nd
    L = DOMAIN.distance_from_unit(R[:, None], ud)

    def disagreement(family: str, x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            y = models.committees[family].standardised(torch.as_tensor(x, dtype=torch.float32))
        return y.var(0).mean(-1).double().numpy()

    xs = family_inputs("single_a", R, D)
    s_single = sum(disagreement(f, xs) for f in ("single_a", "single_b", "single_f"))
    Rb, Db = np.repeat(R, nd), np.repeat(D, nd)
    x3 = family_inputs("pair_self", Rb, Db, L.ravel())
    s_pair = disagreement("pair_self", x3) + disagreement("pair_cross", x3)
    psis = np.linspace(0, math.pi, 5)
    x4 = family_inputs("pair_exc", np.repeat(Rb, 5), np.repeat(Db, 5), np.repeat(L.ravel(), 5), np.tile(psis, Rb.size))
    s_exc = disagreement("pair_exc", x4).reshape(-1, 5).mean(1)
    s_dist = (s_pair + s_exc).reshape(cfg.qbc_pool, nd)
    score = s_single + s_dist.mean(1)
    order = np.argsort(-score)
    d_min = 0.3 / math.sqrt(max(n_tasks, 1))
    chosen: list[int] = []
    for i in order:
        if all(np.hypot(*(u[i] - u[j])) >= d_min for j in chosen):
            chosen.append(int(i))
        if len(chosen) == n_tasks:
            break
    tasks = []
    for t, i in enumerate(chosen):
        by_score = np.argsort(-s_dist[i])
        top = list(by_score[: cfg.n_distances // 2])
        rest = [j for j in range(nd) if j not in top]
        top += list(rng.choice(rest, cfg.n_distances - len(top), replace=False))
        psi_r = np.sort(rng.uniform(0.0, math.pi, 4))
        tasks.append(PlantTask(first_id + t, float(R[i]), float(D[i]), tuple(float(v) for v in np.sort(L[i, top])),
                               tuple(float(v) for v in psi_r), stage))
    return tasks


def versions() -> dict[str, str]:
    import platform

    import scipy
    import torch


    return {"wecviz": wecviz.__version__, "torch": torch.__version__, "numpy": np.__version__,
            "scipy": scipy.__version__, "python": platform.python_version()}


def run_pipeline(data_dir: Path, out_dir: Path, cfg: TrainConfig, scheduler: str | None = None, n_workers: int = 2,
                 progress: bool = True, budget_minutes: float | None = None,
                 log: Callable[[str], None] | None = None, processes: bool = True) -> dict[str, Any]:
    """The full QBC pipeline (resumable); writes the models and manifest to ``out_dir``.

    Args:
        data_dir: sample store directory (reused: completed tasks are not recomputed).
        out_dir: where ``surrogate.safetensors`` and ``manifest.json`` go.
        cfg: sizes.  scheduler, n_workers, processes: Dask cluster (LocalCluster of worker
            processes, or threads with ``processes=False``).  progress: tqdm bars.
        budget_minutes: wall-clock budget for MS generation in this call; the initial
            design gets 70 % of it and each QBC round an equal share of the rest (tasks not
            done by a deadline stay planned).

    Returns:
        The manifest dict written next to the weights.
    """
    log = log or _log_to(None)
    store = SampleStore(data_dir)
    t_start = time.time()
    deadline0 = None if budget_minutes is None else t_start + 60 * budget_minutes * (0.7 if cfg.qbc_rounds else 1.0)
    client = open_client(scheduler, n_workers, processes)
    rounds_done = []
    try:
        ensure_plan(store, cfg)
        n = generate(store, cfg, stages=("heldout", "initial"), client=client, progress=progress, log=log,
                     deadline=deadline0)
        log(f"initial design: {n} new tasks ({time.time() - t_start:.0f} s)")
        for r in range(1, cfg.qbc_rounds + 1):
            stage = f"qbc-{r}"
            planned = {t.stage for t in store.load_plan()}
            if stage not in planned:
                models, _ = fit(store, cfg, cfg.qbc_steps, log=None)
                errs = heldout_errors(models, store)
                worst = max(e["rel_to_isolated"] for e in errs.values())
                log(f"round {r}: held-out error relative to the isolated body by family "
                    + ", ".join(f"{k} {v['rel_to_isolated']:.4f}" for k, v in errs.items()))
                rounds_done.append({"round": r, "heldout_rel_to_isolated": {k: v["rel_to_isolated"]
                                                                            for k, v in errs.items()}})
                if worst <= cfg.target_rel_error:
                    log(f"round {r}: held-out target {cfg.target_rel_error} met; stopping QBC")
                    break
                tasks = select_qbc(models, cfg, cfg.qbc_batch, store.next_id(), stage, cfg.seed + 1000 * r)
                store.add_tasks(tasks)
            deadline = None
            if budget_minutes is not None:
                left = t_start + 60 * budget_minutes - time.time()
                deadline = time.time() + max(60.0, left / (cfg.qbc_rounds - r + 1))
            n = generate(store, cfg, stages=(stage,), client=client, progress=progress, log=log, deadline=deadline)
            log(f"{stage}: {n} new tasks ({time.time() - t_start:.0f} s)")
    finally:
        cluster = getattr(client, "cluster", None)
        client.close()
        if cluster is not None:
            cluster.close()
    t_gen = time.time() - t_start
    t1 = time.time()
    models, sub = fit(store, cfg, cfg.steps, log=log)
    t_train = time.time() - t1
    errs = heldout_errors(models, store)
    _, held = _family_data(store, heldout=True)
    stages = sorted(set(sub["stage"].tolist()))
    manifest = {
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "versions": versions(),
        "config": {k: v for k, v in asdict(cfg).items()},
        "training_data": {
            "plant_tasks": int(sub["task_id"].size), "pair_samples": int(sub["distance"].size),
            "excitation_rows": int(np.isfinite(sub["psi"]).sum()), "stages": stages,
            "ms_cpu_seconds": float(np.sum(sub["seconds"])),
        },
        "heldout": {"plant_tasks": int(held["task_id"].size), "pair_samples": int(held["distance"].size),
                    "errors": errs},
        "qbc_rounds": rounds_done,
        "timing_s": {"generation_wall": t_gen, "final_training": t_train, "total": time.time() - t_start},
        "domain": {"radius_m": list(DOMAIN.radius), "draft_m": list(DOMAIN.draft),
                   "aspect_ratio": list(DOMAIN.aspect_ratio), "min_gap_m": DOMAIN.min_gap,
                   "max_distance_m": DOMAIN.max_distance, "depth_m": DOMAIN.depth},
    }
    models.manifest = manifest
    save_models(models, out_dir)
    log(f"saved models to {out_dir} ({manifest['timing_s']['total']:.0f} s total)")
    return manifest


def main(argv: list[str] | None = None) -> int:
    """``python -m wecviz.learn.qbc generate --root DIR``: run the planned MS tasks (background use)."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m wecviz.learn.qbc")
    p.add_argument("action", choices=["generate"])
    p.add_argument("--root", required=True)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--scheduler", default=None)
    p.add_argument("--smoke", action="store_true")
    a = p.parse_args(argv)
    cfg = SMOKE if a.smoke else TrainConfig()
    root = Path(a.root)
    root.mkdir(parents=True, exist_ok=True)
    log = _log_to(root / "train.log")
    t0 = time.time()
    n = generate(SampleStore(root), cfg, log=log, n_workers=a.workers, scheduler=a.scheduler)
    log(f"generate: {n} tasks in {time.time() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
