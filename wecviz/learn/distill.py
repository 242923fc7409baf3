"""Distillation of the surrogate committees into one network per family (``wecviz distill``).

The GA's fast path evaluates the committee *mean*; K members cost K forward passes. A student
(a :class:`~wecviz.hydro.surrogate.Committee` of one member, same input box, output
standardisation and training grid as its teacher, so the rest of the pipeline is unchanged) is
trained to reproduce the teacher's mean output, for the pair families (:class:`DistillConfig`). Teacher samples are unlimited: every
``refresh`` steps a fresh pool of inputs is drawn (:func:`teacher_inputs`) and labelled by the
committee. The student starts from the first member's weights (already within the committee
spread of the mean), so the budget goes into closing the member-to-mean gap. Loss: mean
squared error of the standardised outputs. Adam, cosine learning-rate decay.

Training is resumable: each family's weights, Adam moments and step are checkpointed in
safetensors every ``refresh`` steps under the work folder (the random streams are seeded per
pool, so a resumed run repeats an uninterrupted one).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wecviz.design import PAPER_BOUNDS
from wecviz.files import atomic_path
from wecviz.hydro.mbe import pair_geometry
from wecviz.hydro.surrogate import FAMILIES, PAIR_FAMILIES, Committee, SurrogateModels, family_inputs
from wecviz.learn.space import DOMAIN, N_DEVICES, TrainingDomain
from wecviz.learn.validation import random_designs


@dataclass(frozen=True)
class DistillConfig:
    """Student training settings.

    Attributes:
        steps: optimiser steps per family.
        batch_rows: minibatch rows.  pool_rows: teacher samples per pool.
        refresh: steps per pool (a fresh pool, and a checkpoint, every ``refresh`` steps).
        lr: peak Adam rate (cosine decay to ``lr_floor`` times it).
        ga_fraction: share of pair samples from random 5-WEC layouts in the Table 1 box (where the
            GA looks); ``box_fraction``: share uniform over the whole input box (AR-infeasible
            plants and gaps beyond the layout box included); the rest is the training domain's own
            sampler (log-uniform gap, uniform wave angle).
        check_rows: held-out teacher samples per family for the reported errors.
        seed: base seed.
        families: the families distilled. By default the pair families only: they are the
            population's rows (20 per 5-WEC design against 1 for the one-body families) and its
            forward cost; the one-body families stay the committee (its mean exactly, at no
            measurable cost), since a one-body student's error goes straight into p_v (the
            ``single_f`` student alone moved p_v by 0.1 % at p99, docs/validation.md).
    """

    steps: int = 7000
    batch_rows: int = 2048
    pool_rows: int = 65536
    refresh: int = 500
    lr: float = 1e-3
    lr_floor: float = 0.01
    ga_fraction: float = 0.5
    box_fraction: float = 0.1
    check_rows: int = 16384
    seed: int = 2027
    families: tuple[str, ...] = PAIR_FAMILIES


QUICK = DistillConfig(steps=40, batch_rows=256, pool_rows=2048, refresh=20, check_rows=512)
"""Smoke configuration (seconds; never written to data/models by the command)."""


# --- teacher samples ----------------------------------------------------------------------------


def _box(teacher: Committee) -> tuple[NDArray, NDArray]:
    return teacher.x_lo.double().numpy(), teacher.x_hi.double().numpy()


def _layout_pairs(n: int, rng: np.random.Generator) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """(R, D, L, psi) of ``n`` ordered pairs from random feasible 5-WEC designs (Table 1 box, beta = 0)."""
    per = N_DEVICES * (N_DEVICES - 1)
    designs = random_designs(-(-n // per), seed=int(rng.integers(2**31)), n_devices=N_DEVICES, bounds=PAPER_BOUNDS)
    R = np.repeat([d.radius for d in designs], per)
    D = np.repeat([d.draft for d in designs], per)
    _, _, L, psi = pair_geometry(np.array([d.x for d in designs]), np.array([d.y for d in designs]), 0.0)
    return R[:n], D[:n], L.reshape(-1)[:n], psi.reshape(-1)[:n]


def teacher_inputs(family: str, n: int, rng: np.random.Generator, box: tuple[NDArray, NDArray],
                   ga_fraction: float = 0.5, box_fraction: float = 0.1,
                   domain: TrainingDomain = DOMAIN) -> NDArray:
    """``n`` raw network inputs (n, n_in) of a family where the student must match its teacher.

    Three parts: ``box_fraction`` uniform over the input ``box`` (lo, hi) of raw inputs; for pair
    families ``ga_fraction`` from random feasible 5-WEC designs (:func:`wecviz.learn.validation.random_designs`,
    the GA's and the benchmarks' distribution); the rest from the training domain (plant by
    :meth:`TrainingDomain.plant_from_unit`, gap log-uniform, wave angle uniform).
    """
    lo, hi = box
    n_box = int(round(box_fraction * n))
    n_ga = int(round(ga_fraction * n)) if family in PAIR_FAMILIES else 0
    n_dom = n - n_box - n_ga
    parts = [lo + rng.random((n_box, lo.size)) * (hi - lo)]
    if n_ga:
        R, D, L, psi = _layout_pairs(n_ga, rng)
        parts.append(family_inputs(family, R, D, L, psi))
    R, D = domain.plant_from_unit(rng.random((n_dom, 2)))
    L = domain.distance_from_unit(R, rng.random(n_dom))
    psi = rng.uniform(-math.pi, math.pi, n_dom)
    parts.append(family_inputs(family, R, D, L, psi))
    return np.concatenate(parts)[rng.permutation(n)]


def teacher_mean(teacher: Committee, x: Any) -> Any:
    """The committee's mean output in standardised units (N, n_out), torch float32, no gradient."""
    import torch

    with torch.no_grad():
        return teacher.standardised(x).mean(0)


# --- training -----------------------------------------------------------------------------------


def _checkpoint_path(work: Path, family: str) -> Path:
    return work / f"{family}.safetensors"


def _save_checkpoint(path: Path, params: list[Any], opt: Any, step: int, seconds: float, config_key: str) -> None:
    from safetensors.torch import save_file

    tensors = {f"p{i}": p.detach().contiguous() for i, p in enumerate(params)}
    for i, p in enumerate(params):
        state = opt.state.get(p)
        if state:
            tensors[f"m{i}"] = state["exp_avg"].contiguous()
            tensors[f"v{i}"] = state["exp_avg_sq"].contiguous()
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp), metadata={"step": str(step), "seconds": repr(float(seconds)), "config": config_key})


def _load_checkpoint(path: Path, params: list[Any], opt: Any, config_key: str) -> tuple[int, float]:
    """Restore weights and Adam moments from ``path``; returns (step reached, training seconds so far); (0, 0) if none."""
    import torch
    from safetensors import safe_open

    if not path.exists():
        return 0, 0.0
    with safe_open(str(path), framework="pt") as fh:
        meta = fh.metadata() or {}
        if meta.get("config") != config_key:
            return 0, 0.0
        step = int(meta["step"])
        keys = set(fh.keys())
        with torch.no_grad():
            for i, p in enumerate(params):
                t = fh.get_tensor(f"p{i}")
                if t.shape != p.shape:
                    return 0, 0.0
                p.copy_(t)
                if f"m{i}" in keys:
                    opt.state[p] = {"step": torch.tensor(float(step)), "exp_avg": fh.get_tensor(f"m{i}"),
                                    "exp_avg_sq": fh.get_tensor(f"v{i}")}
    return step, float(meta.get("seconds", 0.0))


def distill_family(teacher: Committee, family: str, config: DistillConfig, work: Path | None = None,
                   log: Callable[[str], None] | None = None, budget_s: float | None = None
                   ) -> tuple[Committee, int, float]:
    """Train the student of one family; returns (student, steps done, training seconds including earlier runs).

    ``work``: checkpoint folder (resumed when it holds this family's checkpoint of the same
    configuration). ``budget_s``: stop (after a checkpoint) once this many seconds have passed;
    the run resumes from there next time.
    """
    import torch

    torch.set_num_threads(1)
    steps = config.steps
    Ws = [W[:1].clone().requires_grad_() for W in teacher.weights]  # start from the first member
    bs = [b[:1].clone().requires_grad_() for b in teacher.biases]
    params = Ws + bs
    opt = torch.optim.Adam(params, lr=config.lr)
    settings = {k: v for k, v in asdict(config).items() if k not in ("steps", "check_rows", "families")}
    key = json.dumps([settings, steps, family, teacher.members, teacher.weights[0].shape[2]])  # what this family's run depends on
    ckpt = None if work is None else _checkpoint_path(Path(work), family)
    done, before = (0, 0.0) if ckpt is None else _load_checkpoint(ckpt, params, opt, key)
    if done and log:
        log(f"  {family}: resumed at step {done}/{steps}")
    net = Committee(Ws, bs, teacher.x_lo, teacher.x_hi, teacher.y_mean, teacher.y_scale, teacher.activation)
    box = _box(teacher)
    fam_index = FAMILIES.index(family)
    t0 = time.perf_counter()
    seconds = before
    while done < steps:
        pool_index = done // config.refresh
        rng = np.random.default_rng([config.seed, fam_index, pool_index])
        gen = torch.Generator().manual_seed(config.seed * 1000 + fam_index * 100003 + pool_index)
        raw = teacher_inputs(family, config.pool_rows, rng, box, config.ga_fraction, config.box_fraction)
        x = torch.as_tensor(raw, dtype=torch.float32)
        target = teacher_mean(teacher, x)
        end = min(steps, (pool_index + 1) * config.refresh)
        for step in range(done, end):
            for group in opt.param_groups:  # cosine decay from lr to lr_floor * lr
                group["lr"] = config.lr * (config.lr_floor + (1 - config.lr_floor) * 0.5
                                           * (1 + math.cos(math.pi * step / steps)))
            idx = torch.randint(0, x.shape[0], (config.batch_rows,), generator=gen)
            loss = ((net.standardised(x[idx])[0] - target[idx]) ** 2).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        done = end
        seconds = before + time.perf_counter() - t0
        if ckpt is not None:
            _save_checkpoint(ckpt, params, opt, done, seconds, key)
        if log:
            log(f"  {family}: step {done}/{steps} loss {loss.item():.3e} ({seconds:.0f} s)")
        if budget_s is not None and time.perf_counter() - t0 > budget_s and done < steps:
            break
    student = Committee([W.detach().clone() for W in Ws], [b.detach().clone() for b in bs], teacher.x_lo,
                        teacher.x_hi, teacher.y_mean, teacher.y_scale, teacher.activation)
    return student, done, seconds


def student_errors(teacher: Committee, student: Committee, family: str, rows: int, seed: int,
                   ga_fraction: float = 0.5) -> dict[str, float]:
    """Held-out RMS errors (standardised output units) against the committee mean, on fresh teacher samples.

    ``student``: the student's; ``member``: the first committee member's (where the student
    started); ``spread``: RMS committee standard deviation. ``*_ga``: the same on samples from random
    5-WEC designs only (pair families; the GA's distribution).
    """
    import torch

    out: dict[str, float] = {}
    parts = [("", 0.5 if family in PAIR_FAMILIES else 0.0, 0.1)]
    if family in PAIR_FAMILIES:
        parts.append(("_ga", 1.0, 0.0))
    for suffix, ga, box in parts:
        rng = np.random.default_rng([seed, FAMILIES.index(family), 10**6])
        x = torch.as_tensor(teacher_inputs(family, rows, rng, _box(teacher), ga if suffix else ga_fraction, box),
                            dtype=torch.float32)
        with torch.no_grad():
            y = teacher.standardised(x)
            mean = y.mean(0)
            rms = lambda v: float(torch.sqrt((v**2).mean()))
            out["student" + suffix] = rms(student.standardised(x)[0] - mean)
            out["member" + suffix] = rms(y[0] - mean)
            out["spread" + suffix] = rms(y.std(0))
    return out


def distill(models: SurrogateModels, config: DistillConfig = DistillConfig(), work: Path | None = None,
            log: Callable[[str], None] | None = None, budget_minutes: float | None = None
            ) -> tuple[SurrogateModels | None, dict[str, Any]]:
    """Distil the families ``config.families`` of ``models``; returns (students or None if the budget ran out first, info).

    ``info`` (for the manifest's ``student`` entry): ``config``, ``errors`` per family
    (:func:`student_errors`), ``training_s`` per family (optimiser time, earlier resumed runs
    included) and ``wall_s`` (this call).
    """
    t0 = time.perf_counter()
    students: dict[str, Committee] = {}
    training_s: dict[str, float] = {}
    complete = True
    for family in config.families:
        left = None if budget_minutes is None else budget_minutes * 60 - (time.perf_counter() - t0)
        if left is not None and left <= 0:
            complete = False
            break
        student, done, training_s[family] = distill_family(models.committees[family], family, config, work, log, left)
        if done < config.steps:
            complete = False
            break
        students[family] = student
    info: dict[str, Any] = {"config": asdict(config) | {"families": list(config.families)},
                            "training_s": training_s, "wall_s": time.perf_counter() - t0}
    if not complete:
        return None, info
    info["errors"] = {f: student_errors(models.committees[f], students[f], f, config.check_rows, config.seed + 1)
                      for f in config.families}
    return SurrogateModels(students, models.omega, {}, models.env), info


__all__ = ["QUICK", "DistillConfig", "distill", "distill_family", "student_errors", "teacher_inputs", "teacher_mean"]
