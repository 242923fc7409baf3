"""A cheap analytical stand-in for FarmEvaluator, shared by the optimisation tests.

It honours the evaluator contract (``evaluate_population`` -> PopulationMetrics-like
arrays, ``evaluate`` -> one design, ``evaluate_tensors`` -> torch dict) with smooth
closed-form metrics, so the problems, the GA, the refinement and the batch runner are
tested in milliseconds and independently of the hydrodynamics.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from wecviz.design import FarmDesign
from wecviz.dynamics import array_namespace


@dataclass
class FakeMetrics:
    p_v_kw_per_m3: np.ndarray
    farm_power_w: np.ndarray
    farm_power_delivered_w: np.ndarray
    q_factor: np.ndarray
    max_significant_heave_over_draft: np.ndarray
    device_power_w: np.ndarray
    device_power_delivered_w: np.ndarray
    aep_mwh: np.ndarray

    def to_dict(self) -> dict:
        return {k: np.asarray(v).tolist() for k, v in self.__dict__.items()}


class FakeEvaluator:
    """p_v peaks at R = 3 m, at the lowest draft, B = 2e5 N s/m, K = -1e5 N/m, and rewards ~60 m spacing."""

    efficiencies = SimpleNamespace(total=0.8)

    def __init__(self, scale: float = 1.0, method: str = "fake", torch_path: bool = False) -> None:
        self.scale = scale
        self.method = method
        self.calls = 0
        self.n_designs = 0
        if torch_path:
            self.evaluate_tensors = self._evaluate_tensors

    def _core(self, radius, draft, x, y, b, k) -> dict:
        xp = array_namespace(radius, draft, x, y, b, k)
        n = x.shape[1]
        p, q = np.triu_indices(n, k=1)
        dist = xp.sqrt((x[:, q] - x[:, p]) ** 2 + (y[:, q] - y[:, p]) ** 2)
        layout = 1.0 + 0.05 * xp.mean(xp.exp(-(((dist - 60.0) / 25.0) ** 2)), 1)
        plant = xp.exp(-(((radius - 3.0) / 2.0) ** 2)) / draft**0.5
        control = xp.exp(-(((b - 2e5) / 3e5) ** 2) - ((k + 1e5) / 4e5) ** 2)  # (P, n)
        device = self.scale * plant[:, None] * control * layout[:, None] * 1e4 * radius[:, None] ** 2
        isolated = self.scale * plant[:, None] * control * 1e4 * radius[:, None] ** 2
        volume = n * np.pi * radius**2 * draft
        farm = device.sum(1)
        heave = 0.3 / draft * (control.amax(1) if xp is not np else control.max(1))
        return {"p_v_kw_per_m3": 0.8 * farm / volume / 1e3, "farm_power_w": farm, "farm_power_delivered_w": 0.8 * farm,
                "q_factor": farm / isolated.sum(1), "max_significant_heave_over_draft": heave,
                "device_power_w": device, "device_power_delivered_w": 0.8 * device,
                "aep_mwh": 0.8 * farm * 8760.0 / 1e6}

    def evaluate_population(self, radius, draft, x, y, pto_damping, pto_stiffness) -> FakeMetrics:
        self.calls += 1
        self.n_designs += len(radius)
        arrays = (np.asarray(a, float) for a in (radius, draft, x, y, pto_damping, pto_stiffness))
        return FakeMetrics(**self._core(*arrays))

    def _evaluate_tensors(self, radius, draft, x, y, pto_damping, pto_stiffness) -> dict:
        return self._core(radius, draft, x, y, pto_damping, pto_stiffness)

    def evaluate(self, design: FarmDesign) -> FakeMetrics:
        """One design: scalar fields, (n,) per-device fields (as FarmMetrics)."""
        m = self.evaluate_population(np.array([design.radius]), np.array([design.draft]),
                                     np.array([design.x]), np.array([design.y]),
                                     np.array([design.pto_damping]), np.array([design.pto_stiffness]))
        return FakeMetrics(**{k: v[0] for k, v in m.__dict__.items()})
