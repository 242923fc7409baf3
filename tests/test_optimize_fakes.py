"""A cheap analytical stand-in for FarmEvaluator, shared by the optimisation tests.

It honours the evaluator contract (``evaluate_population`` -> PopulationMetrics-like
arrays) with smooth closed-form metrics, so the problems, the GA, the refinement and
the batch runner are tested in milliseconds and independently of the hydrodynamics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wecviz.design import FarmDesign


@dataclass
class FakeMetrics:
    p_v_kw_per_m3: np.ndarray
    farm_power_w: np.ndarray
    farm_power_delivered_w: np.ndarray
    q_factor: np.ndarray
    max_significant_heave_over_draft: np.ndarray
    device_power_w: np.ndarray
    aep_mwh: np.ndarray

    def to_dict(self) -> dict:
        return {k: np.asarray(v).tolist() for k, v in self.__dict__.items()}


class FakeEvaluator:
    """p_v peaks at R = 3 m, at the lowest draft, B = 2e5 N s/m, K = -1e5 N/m, and rewards ~60 m spacing."""

    def __init__(self, scale: float = 1.0, method: str = "fake") -> None:
        self.scale = scale
        self.method = method
        self.calls = 0
        self.n_designs = 0

    def evaluate_population(self, radius, draft, x, y, pto_damping, pto_stiffness) -> FakeMetrics:
        radius = np.asarray(radius, float)
        draft = np.asarray(draft, float)
        x, y = np.asarray(x, float), np.asarray(y, float)
        b, k = np.asarray(pto_damping, float), np.asarray(pto_stiffness, float)
        self.calls += 1
        self.n_designs += len(radius)
        n = x.shape[1]
        p, q = np.triu_indices(n, k=1)
        dist = np.hypot(x[:, q] - x[:, p], y[:, q] - y[:, p])
        layout = 1.0 + 0.05 * np.mean(np.exp(-((dist - 60.0) / 25.0) ** 2), axis=1)
        plant = np.exp(-((radius - 3.0) / 2.0) ** 2) / draft**0.5
        control = np.exp(-((b - 2e5) / 3e5) ** 2 - ((k + 1e5) / 4e5) ** 2)  # (P, n)
        device = self.scale * plant[:, None] * control * layout[:, None] * 1e4 * radius[:, None] ** 2
        volume = n * np.pi * radius**2 * draft
        farm = device.sum(axis=1)
        isolated = self.scale * plant[:, None] * control * 1e4 * radius[:, None] ** 2
        return FakeMetrics(
            p_v_kw_per_m3=farm / volume / 1e3,
            farm_power_w=farm,
            farm_power_delivered_w=0.8 * farm,
            q_factor=farm / isolated.sum(axis=1),
            max_significant_heave_over_draft=0.3 / draft * control.max(axis=1),
            device_power_w=0.8 * device,
            aep_mwh=0.8 * farm * 8760.0 / 1e6,
        )

    def evaluate(self, design: FarmDesign) -> FakeMetrics:
        """One design: scalar fields, (n,) per-device fields (as FarmMetrics)."""
        m = self.evaluate_population(np.array([design.radius]), np.array([design.draft]),
                                        np.array([design.x]), np.array([design.y]),
                                        np.array([design.pto_damping]), np.array([design.pto_stiffness]))
        return FakeMetrics(**{k: v[0] for k, v in m.__dict__.items()})
