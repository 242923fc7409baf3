"""Training of the surrogate committees (torch MLPs, bootstrap + random initialisation).

Each family (see :mod:`wecviz.hydro.surrogate`) is one committee of K MLPs with
identical architecture, trained together as one batched network: member k sees
minibatches drawn from its own bootstrap resample of the *samples* (a pair sample
with all its wave angles is one unit, so out-of-bag really means unseen geometry) and
starts from its own random initialisation. Loss: mean squared error of the
standardised outputs (per output mean/scale of the training set). Adam with a cosine
learning-rate decay.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wecviz.conventions import Environment
from wecviz.hydro.surrogate import (
    COMPLEX,
    FAMILIES,
    N_INPUTS,
    Committee,
    SurrogateModels,
    SurrogateTerms,
    family_inputs,
    pair_targets,
    scale_inputs,
    single_targets,
)
from wecviz.learn.space import DOMAIN, TrainingDomain


@dataclass
class FamilyData:
    """Rows of one family: inputs X (n, n_in), targets Y (n, n_out), sample group of each row."""

    X: NDArray
    Y: NDArray
    groups: NDArray


def input_box(family: str, domain: TrainingDomain = DOMAIN) -> tuple[NDArray, NDArray]:
    """The raw-input box of a family (log R, log D[, log gap[, cos psi]])."""
    lo = [math.log(domain.radius[0]), math.log(domain.draft[0])]
    hi = [math.log(domain.radius[1]), math.log(domain.draft[1])]
    if family.startswith("pair"):
        lo.append(math.log(domain.min_gap))
        hi.append(math.log(domain.max_distance - 2 * domain.radius[0]))
    if family == "pair_exc":
        lo.append(-1.0)
        hi.append(1.0)
    return np.array(lo), np.array(hi)


def build_family_data(data: dict[str, NDArray], env: Environment = Environment()) -> dict[str, FamilyData]:
    """Inputs/targets of every family from a store's arrays (:meth:`SampleStore.load`)."""
    omega = data["omega"]
    out: dict[str, FamilyData] = {}
    R, D = data["radius"], data["draft"]
    xs = family_inputs("single_a", R, D)
    st = single_targets(R, omega, data["A1"], data["B1"], data["F1"], env)
    for name in ("single_a", "single_b", "single_f"):
        out[name] = FamilyData(xs, st[name], data["task_id"].copy())
    # pair rows: look up the plant of each pair sample
    pos = {int(t): i for i, t in enumerate(data["task_id"])}
    idx = np.array([pos[int(t)] for t in data["pair_task"]], dtype=int)
    Rp, Dp, L = R[idx], D[idx], data["distance"]
    pt = pair_targets(Rp, L, omega, data["A1"][idx], data["B1"][idx], data["F1"][idx], data["a_self"],
                      data["a_cross"], data["b_self"], data["b_cross"], data["psi"], data["f_self"], env)
    x3 = family_inputs("pair_self", Rp, Dp, L)
    group = np.arange(L.size)
    for name in ("pair_self", "pair_cross"):
        out[name] = FamilyData(x3, pt[name], group)
    psi = data["psi"]
    valid = np.isfinite(psi)
    rows, cols = np.nonzero(valid)
    x4 = family_inputs("pair_exc", Rp[rows], Dp[rows], L[rows], psi[rows, cols])
    out["pair_exc"] = FamilyData(x4, pt["pair_exc"][rows, cols], group[rows])
    return out


def _init_layers(sizes: list[int], K: int, gen: Any) -> tuple[list[Any], list[Any]]:
    import torch

    Ws, bs = [], []
    for a, b in zip(sizes[:-1], sizes[1:]):
        bound = 1.0 / math.sqrt(a)
        Ws.append(((torch.rand(K, a, b, generator=gen) * 2 - 1) * bound * math.sqrt(3.0)).requires_grad_())
        bs.append(((torch.rand(K, 1, b, generator=gen) * 2 - 1) * bound).requires_grad_())
    return Ws, bs


def train_committee(fd: FamilyData, family: str, members: int, hidden: int, layers: int, steps: int,
                    batch_rows: int, lr: float, seed: int, domain: TrainingDomain = DOMAIN,
                    activation: str = "silu", log: Any = None) -> Committee:
    """Train one committee on a family's rows (bootstrap over groups).

    Args:
        fd: the family's rows.
        family: family name (sets the input box).
        members: K.  hidden: width.  layers: number of weight layers (>= 2).
        steps: optimiser steps.  batch_rows: minibatch rows per member.  lr: peak Adam rate.
        seed: base seed (member k uses its own resample and initialisation from it).
    """
    import torch

    torch.set_num_threads(1)
    rng = np.random.default_rng(seed)
    gen = torch.Generator().manual_seed(seed)
    X = torch.as_tensor(fd.X, dtype=torch.float32)
    Y = torch.as_tensor(fd.Y, dtype=torch.float32)
    lo, hi = input_box(family, domain)
    x_lo, x_hi = torch.as_tensor(lo, dtype=torch.float32), torch.as_tensor(hi, dtype=torch.float32)
    y_mean = Y.mean(0)
    y_std = Y.std(0)
    y_scale = torch.clamp(y_std, min=1e-3 * float(y_std.max()) + 1e-12)
    Ys = (Y - y_mean) / y_scale
    Xs = scale_inputs(X, x_lo, x_hi)
    # bootstrap over groups: the row pool of each member
    uniq, inverse = np.unique(fd.groups, return_inverse=True)
    rows_of = np.split(np.argsort(inverse, kind="stable"), np.cumsum(np.bincount(inverse))[:-1])
    pools = []
    for _ in range(members):
        pick = rng.integers(0, uniq.size, uniq.size)
        pools.append(torch.as_tensor(np.concatenate([rows_of[i] for i in pick])))
    sizes = [X.shape[1]] + [hidden] * (layers - 1) + [Y.shape[1]]
    Ws, bs = _init_layers(sizes, members, gen)
    act = torch.nn.functional.silu if activation == "silu" else torch.tanh
    opt = torch.optim.Adam(Ws + bs, lr=lr)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: 0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * min(s / steps, 1.0))))
    t0 = time.perf_counter()
    B = min(batch_rows, max(8, min(len(p) for p in pools)))
    for step in range(steps):
        idx = torch.stack([p[torch.randint(0, len(p), (B,), generator=gen)] for p in pools])  # (K, B)
        h = Xs[idx]
        target = Ys[idx]
        for i, (W, b) in enumerate(zip(Ws, bs)):
            h = torch.baddbmm(b, h if i == 0 else act(h), W)
        loss = ((h - target) ** 2).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        if log and (step + 1) % max(1, steps // 4) == 0:
            log(f"  {family}: step {step + 1}/{steps} loss {loss.item():.3e} ({time.perf_counter() - t0:.0f} s)")
    return Committee([W.detach().clone() for W in Ws], [b.detach().clone() for b in bs], x_lo, x_hi,
                     y_mean, y_scale, activation)


def committee_errors(c: Committee, fd: FamilyData) -> dict[str, float]:
    """Held-out errors of a committee mean on a family's rows.

    Returns ``mse`` (mean squared error of the non-dimensional target, averaged over
    rows and frequencies: the seed paper's metric), ``nmse`` (divided by the target
    variance), ``rel_rms`` (RMS error / RMS target) and the mean committee standard
    deviation ``spread`` (same units as the target).
    """
    import torch

    with torch.no_grad():
        y = c(torch.as_tensor(fd.X, dtype=torch.float32)).double()
    pred = y.mean(0).numpy()
    err = pred - fd.Y
    var = float(np.var(fd.Y))
    return {"mse": float(np.mean(err**2)), "nmse": float(np.mean(err**2) / var) if var > 0 else float("nan"),
            "rel_rms": float(np.sqrt(np.mean(err**2) / np.mean(fd.Y**2))),
            "spread": float(y.std(0).mean()), "rows": int(fd.X.shape[0])}


def physical_errors(models: SurrogateModels, data: dict[str, NDArray], env: Environment = Environment()
                    ) -> dict[str, float]:
    """Held-out errors through the full inference path, relative to the isolated body.

    For each family: RMS over samples, frequencies (and angles) of the error of the
    non-dimensional physical quantity (A/(rho pi R^3), B/(omega rho pi R^3), F/(rho g pi R^2);
    for ``pair_self`` the corrections A_pp - A1, B_pp - B1, for ``pair_exc`` f_p - F1), divided
    by the RMS of the isolated-body value. ``pair_self``/``pair_cross`` report the larger of
    their A and B parts. This is the scale that matters for the farm power: the error of one
    pair term compared with the one-body term it corrects.
    """
    terms = SurrogateTerms(models, env)
    w = data["omega"]
    R, D = data["radius"], data["draft"]
    sa = env.rho * math.pi * R[:, None] ** 3
    sb = sa * w[None, :]
    sf = env.rho * env.g * math.pi * R[:, None] ** 2
    A1, B1, F1 = terms.single(R, D, w)
    tA, tB, tF = data["A1"], data["B1"], data["F1"]
    rms = lambda v: float(np.sqrt(np.mean(np.abs(v) ** 2)))
    ref_a, ref_b, ref_f = rms(tA / sa), rms(tB / sb), rms(tF / sf)
    out = {"single_a": rms((A1 - tA) / sa) / ref_a, "single_b": rms((B1 - tB) / sb) / ref_b,
           "single_f": rms((F1 - tF) / sf) / ref_f}
    pos = {int(t): i for i, t in enumerate(data["task_id"])}
    idx = np.array([pos[int(t)] for t in data["pair_task"]], dtype=int)
    psi = data["psi"]
    valid = np.isfinite(psi)
    L = np.repeat(data["distance"][:, None], psi.shape[1], 1)
    pt = terms.pair(R[idx], D[idx], L, np.where(valid, psi, 0.0), w)
    sa_p, sb_p, sf_p = sa[idx], sb[idx], sf[idx]
    dA = (pt.a_self[:, 0] - A1[idx]) - (data["a_self"] - tA[idx])
    dB = (pt.b_self[:, 0] - B1[idx]) - (data["b_self"] - tB[idx])
    out["pair_self"] = max(rms(dA / sa_p) / ref_a, rms(dB / sb_p) / ref_b)
    out["pair_cross"] = max(rms((pt.a_cross[:, 0] - data["a_cross"]) / sa_p) / ref_a,
                            rms((pt.b_cross[:, 0] - data["b_cross"]) / sb_p) / ref_b)
    df = (pt.f_self - F1[idx][:, None, :]) - (data["f_self"] - tF[idx][:, None, :])
    out["pair_exc"] = rms((df / sf_p[:, None, :])[valid]) / ref_f
    return out


def train_all(fams: dict[str, FamilyData], omega: NDArray, members: int, hidden: int, layers: int,
              steps: int, batch_rows: int, lr: float, seed: int, env: Environment = Environment(),
              log: Any = None, steps_by_family: dict[str, int] | None = None) -> SurrogateModels:
    """Train every family's committee; returns models with an empty manifest."""
    committees = {}
    for i, name in enumerate(FAMILIES):
        if name not in fams:
            raise ValueError(f"no training rows for family {name!r}")
        assert fams[name].X.shape[1] == N_INPUTS[name]
        assert fams[name].Y.shape[1] == (2 if COMPLEX[name] else 1) * omega.size
        n_steps = (steps_by_family or {}).get(name, steps)
        committees[name] = train_committee(fams[name], name, members, hidden, layers, n_steps, batch_rows, lr,
                                           seed + 101 * i, log=log)
    return SurrogateModels(committees, np.asarray(omega, float), {}, env)


def subset(fd: FamilyData, groups: NDArray) -> FamilyData:
    """Rows of ``fd`` whose group is in ``groups``."""
    m = np.isin(fd.groups, groups)
    return FamilyData(fd.X[m], fd.Y[m], fd.groups[m])


__all__ = [
    "FamilyData",
    "build_family_data",
    "committee_errors",
    "input_box",
    "physical_errors",
    "subset",
    "train_all",
    "train_committee",
]
