"""Training domain of the surrogates and its samplers (unit cube -> physical parameters).

Plant: R in [0.5, 10] m, D in [0.5, 20] m with AR = R/D in [0.2, 10] (the seed paper's
Table 1, :data:`wecviz.design.PAPER_BOUNDS`). Pairs: centre distance L from the minimum
spacing 2R + 10 m up to the diagonal of the 5-device layout box (x in [0, 158.1] m,
y in [-158.1, 158.1] m, so L <= 353.6 m). No smaller cut-off is used: the cross terms
decay only like (k0 L)^(-1/2) and at 0.3 rad/s k0 L is about 8 at the box diagonal.

A unit-cube point u maps to parameters so that every u is feasible:

* u0 -> log R uniform;
* u1 -> log D uniform in the AR-feasible interval [max(D_min, R/AR_max), min(D_max, R/AR_min)];
* u2 -> log(L - 2R) uniform in [log 10, log(L_max - 2R)] (dense at small gaps, where the
  near field and the evanescent exchange vary fastest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.stats import qmc

from wecviz.conventions import DEPTH, OMEGA_MAX, OMEGA_MIN
from wecviz.design import PAPER_BOUNDS

N_DEVICES = 5
"""The farm size the layout box (and hence L_max) is sized for."""


@dataclass(frozen=True)
class TrainingDomain:
    """Parameter ranges of the training data (SI units)."""

    radius: tuple[float, float] = PAPER_BOUNDS.radius
    draft: tuple[float, float] = PAPER_BOUNDS.draft
    aspect_ratio: tuple[float, float] = PAPER_BOUNDS.aspect_ratio
    min_gap: float = PAPER_BOUNDS.min_gap
    max_distance: float = math.hypot(PAPER_BOUNDS.half_width(N_DEVICES), 2 * PAPER_BOUNDS.half_width(N_DEVICES))
    depth: float = DEPTH
    omega: tuple[float, float] = (OMEGA_MIN, OMEGA_MAX)

    def draft_range(self, radius: NDArray) -> tuple[NDArray, NDArray]:
        """Feasible draft interval (m) for each radius (m)."""
        lo = np.maximum(self.draft[0], radius / self.aspect_ratio[1])
        hi = np.minimum(self.draft[1], radius / self.aspect_ratio[0])
        return lo, hi

    def plant_from_unit(self, u: NDArray) -> tuple[NDArray, NDArray]:
        """(R, D) in m from unit points u (n, >=2)."""
        u = np.asarray(u, dtype=float)
        lr = np.log(self.radius[0]) + u[:, 0] * np.log(self.radius[1] / self.radius[0])
        radius = np.exp(lr)
        lo, hi = self.draft_range(radius)
        draft = np.exp(np.log(lo) + u[:, 1] * np.log(hi / lo))
        return radius, draft

    def distance_from_unit(self, radius: NDArray, u: NDArray) -> NDArray:
        """Centre distance L (m) from unit values u, log-uniform in the gap L - 2R."""
        radius = np.asarray(radius, dtype=float)
        g0 = self.min_gap
        g1 = self.max_distance - 2.0 * radius
        return 2.0 * radius + np.exp(np.log(g0) + np.asarray(u, dtype=float) * np.log(g1 / g0))

    def contains(self, radius: NDArray, draft: NDArray, distance: NDArray | None = None) -> NDArray:
        """Boolean mask of parameters inside the domain (1e-9 relative slack)."""
        r, d = np.asarray(radius, float), np.asarray(draft, float)
        ok = (r >= self.radius[0] * (1 - 1e-9)) & (r <= self.radius[1] * (1 + 1e-9))
        ok &= (d >= self.draft[0] * (1 - 1e-9)) & (d <= self.draft[1] * (1 + 1e-9))
        ar = r / d
        ok &= (ar >= self.aspect_ratio[0] * (1 - 1e-9)) & (ar <= self.aspect_ratio[1] * (1 + 1e-9))
        if distance is not None:
            L = np.asarray(distance, float)
            ok &= (L >= (2 * r + self.min_gap) * (1 - 1e-9)) & (L <= self.max_distance * (1 + 1e-9))
        return ok


DOMAIN = TrainingDomain()
"""The default training domain."""


def sobol(n: int, dim: int, seed: int) -> NDArray:
    """``n`` scrambled Sobol points in [0, 1)^dim (deterministic for a seed)."""
    if n <= 0:
        return np.zeros((0, dim))
    sampler = qmc.Sobol(d=dim, scramble=True, seed=seed)
    m = int(math.ceil(math.log2(max(n, 2))))
    return sampler.random_base2(m)[:n]


def latin_strata(n: int, rng: np.random.Generator) -> NDArray:
    """``n`` stratified values in [0, 1): one uniform draw per stratum, shuffled."""
    return rng.permutation((np.arange(n) + rng.random(n)) / n)
