"""The test doubles shared by the test suite (one home; ``from fakes import ...``).

* :class:`FakeEvaluator`: a cheap analytical stand-in for FarmEvaluator for the optimisation
  tests. It honours the evaluator contract (``evaluate_population`` -> PopulationMetrics-like
  arrays, ``evaluate`` -> one design, ``evaluate_tensors`` -> torch dict) with smooth
  closed-form metrics, so the problems, the GA, the refinement and the batch runner are
  tested in milliseconds and independently of the hydrodynamics.
* :class:`AnalyticTerms` and :func:`analytic_evaluator`: closed-form MBE terms under the real
  FarmEvaluator pipeline; :class:`SmoothTerms` (numpy only), :class:`ScaledTerms` and
  :class:`SmoothCommittee` for the evaluator's batching, metric and committee-spread tests.
* :class:`CountingEvaluator` and :func:`evaluator_factory`: the dashboard's layout-sensitive
  double (logic, not physics), also served by tests/ui/double_app.py.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from wecviz.arrays import array_namespace, to_numpy
from wecviz.bookkeeping import PHYSICAL, get_bookkeeping
from wecviz.design import FarmDesign
from wecviz.evaluate import FarmEvaluator
from wecviz.hydro.mbe import PairTerms
from wecviz.hydro.providers import MBEProvider
from wecviz.sites import load_site
from wecviz.waves import wavenumber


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
    objective_toolbox_mw: np.ndarray | None = None
    p_v_toolbox_kw_per_m3: np.ndarray | None = None

    def to_dict(self) -> dict:
        return {k: np.asarray(v).tolist() for k, v in self.__dict__.items() if v is not None}


class FakeEvaluator:
    """p_v peaks at R = 3 m, at the lowest draft, B = 2e5 N s/m, K = -1e5 N/m, and rewards ~60 m spacing.

    With ``bookkeeping="toolbox"`` it also books a stand-in toolbox objective (not the toolbox's
    formulas): P = 30 x the delivered power x (R / 3 m)^-2 in MW, over the volume n pi R^2 2D.
    """

    efficiencies = SimpleNamespace(total=0.8)

    def __init__(self, scale: float = 1.0, method: str = "fake", torch_path: bool = False,
                 bookkeeping: str = "physical") -> None:
        self.scale = scale
        self.method = method
        self.bookkeeping = get_bookkeeping(bookkeeping)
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
        booked = {}
        if self.bookkeeping != PHYSICAL:
            power_mw = 30 * 0.8 * farm * (radius / 3.0) ** -2 / 1e6
            booked = {"objective_toolbox_mw": power_mw, "p_v_toolbox_kw_per_m3": 1e3 * power_mw / (2 * volume)}
        return booked | {
            "p_v_kw_per_m3": 0.8 * farm / volume / 1e3,
            "farm_power_w": farm,
            "farm_power_delivered_w": 0.8 * farm,
            "q_factor": farm / isolated.sum(1),
            "max_significant_heave_over_draft": heave,
            "device_power_w": device,
            "device_power_delivered_w": 0.8 * device,
            "aep_mwh": 0.8 * farm * 8760.0 / 1e6,
        }

    def evaluate_population(self, radius, draft, x, y, pto_damping, pto_stiffness) -> FakeMetrics:
        self.calls += 1
        self.n_designs += len(radius)
        arrays = (np.asarray(a, float) for a in (radius, draft, x, y, pto_damping, pto_stiffness))
        return FakeMetrics(**self._core(*arrays))

    def _evaluate_tensors(self, radius, draft, x, y, pto_damping, pto_stiffness) -> dict:
        return self._core(radius, draft, x, y, pto_damping, pto_stiffness)

    def evaluate(self, design: FarmDesign) -> FakeMetrics:
        """One design: scalar fields, (n,) per-device fields (as FarmMetrics)."""
        m = self.evaluate_population(
            np.array([design.radius]),
            np.array([design.draft]),
            np.array([design.x]),
            np.array([design.y]),
            np.array([design.pto_damping]),
            np.array([design.pto_stiffness]),
        )
        return FakeMetrics(**{k: None if v is None else v[0] for k, v in m.__dict__.items()})



def fake_make_evaluator(check_scale: float = 1.0, made: list[tuple[str, ...]] | None = None,
                        with_bookkeeping: bool = False) -> Callable:
    """A stand-in for ``optimize.studies.make_evaluator``: a :class:`FakeEvaluator` per call.

    ``sm-mbe`` gets scale 1, any other (checking) method ``check_scale``; each call's
    (site, scenario, method) is appended to ``made`` when given, with its bookkeeping when
    ``with_bookkeeping``.
    """

    def make(site: str, scenario: str = "hist", method: str = "sm-mbe", n_omega: int | None = None,
             spread: bool = False, bookkeeping: str = "physical") -> FakeEvaluator:
        if made is not None:
            made.append((site, scenario, method, bookkeeping) if with_bookkeeping else (site, scenario, method))
        return FakeEvaluator(scale=1.0 if method == "sm-mbe" else check_scale, method=method, bookkeeping=bookkeeping)

    return make

class AnalyticTerms:
    """Cheap closed-form one- and two-body terms (an MBETerms), numpy or torch.

    Not hydrodynamics: smooth, positive-definite stand-ins with the right units and a weak
    distance-dependent interaction, so the real FarmEvaluator pipeline (dynamics, site
    weights, metrics, torch path) runs in milliseconds in tests and timing of the GA layer.
    """

    name = "analytic"

    def __init__(self, rho: float = 1025.0, g: float = 9.81, depth: float = 50.0) -> None:
        self.rho, self.g, self.depth = rho, g, depth

    def _k(self, xp, omega):
        k = wavenumber(np.asarray(omega, float), self.depth, self.g)
        return k if xp is np else xp.as_tensor(k, dtype=xp.float64)

    def single(self, radius, draft, omega):
        xp = array_namespace(radius, draft)
        k = self._k(xp, omega)
        w = np.asarray(omega, float) if xp is np else xp.as_tensor(np.asarray(omega, float), dtype=xp.float64)
        R, D = radius[:, None], draft[:, None]
        A1 = self.rho * np.pi * R**3 * (0.4 + 0.3 * xp.exp(-k * R))
        F_abs = self.rho * self.g * np.pi * R**2 * xp.exp(-k * D)
        B1 = (
            k
            * F_abs**2
            / (8.0 * self.rho * self.g * w * 0.5 * (1 + 2 * k * self.depth / xp.sinh(2 * k * self.depth)))
            / (2 * np.pi)
        )
        F1 = F_abs * xp.exp(1j * 0.1 * k * R)
        return A1, B1, F1

    def pair(self, radius, draft, distance, psi, omega):
        xp = array_namespace(radius, draft, distance, psi)
        A1, B1, F1 = self.single(radius, draft, omega)
        k = self._k(xp, omega)
        kL = k * distance[..., None]
        decay = 1.0 / xp.sqrt(1.0 + kL)
        A1k, B1k, F1k = A1[:, None, :], B1[:, None, :], F1[:, None, :]
        return PairTerms(
            a_self=A1k * (1 + 0.05 * xp.cos(2 * kL) * decay**2),
            a_cross=0.05 * A1k * xp.cos(kL) * decay,
            b_self=B1k * (1 + 0.1 * xp.cos(2 * kL) * decay**2),
            b_cross=0.3 * B1k * xp.cos(kL) * decay,
            f_self=F1k * (1 + 0.1 * decay * xp.exp(1j * kL * (1 + xp.cos(psi[..., None])))),
        )


class SmoothTerms:
    """Cheap analytic MBE terms with cylinder-like magnitudes (for batching and metric tests only)."""

    def single(self, radius, draft, omega):
        R, D, w = to_numpy(radius)[:, None], to_numpy(draft)[:, None], np.asarray(omega)[None]
        k = w**2 / 9.81
        A1 = 0.6 * 1025 * np.pi * R**3 * np.ones_like(w)
        F1 = 1025 * 9.81 * np.pi * R**2 * np.exp(-k * D) * np.exp(-0.5j * k * R)
        B1 = k * np.abs(F1) ** 2 / (4 * 1025 * 9.81 * 4.905 / w)  # deep-water Haskind
        return A1, B1, F1

    def pair(self, radius, draft, distance, psi, omega):
        A1, B1, F1 = self.single(radius, draft, omega)
        kL = (np.asarray(omega)[None, None] ** 2 / 9.81) * to_numpy(distance)[..., None]
        s = to_numpy(radius)[:, None, None] / to_numpy(distance)[..., None]
        return PairTerms(a_self=A1[:, None] * (1 + 0.1 * s * np.cos(2 * kL)), a_cross=A1[:, None] * 0.3 * s * np.cos(kL),
                         b_self=B1[:, None] * (1 + 0.1 * s * np.sin(2 * kL)), b_cross=B1[:, None] * np.cos(kL) * s,
                         f_self=F1[:, None] * (1 + 0.5 * s * np.cos(to_numpy(psi)[..., None]) * np.exp(1j * kL)))


class ScaledTerms(SmoothTerms):
    """SmoothTerms with the excitation scaled (a stand-in committee member)."""

    def __init__(self, scale=1.0):
        self.scale = scale

    def single(self, radius, draft, omega):
        A1, B1, F1 = super().single(radius, draft, omega)
        return A1, B1, self.scale * F1


class SmoothCommittee(SmoothTerms):
    """SmoothTerms exposing three members (excitation x 0.9, 1, 1.2), as a surrogate committee does."""

    def members(self):
        return [ScaledTerms(s) for s in (0.9, 1.0, 1.2)]

def analytic_evaluator(site: str = "NAWC24", **kwargs):
    """The real FarmEvaluator on a packaged site, with the analytic terms as its provider."""
    return FarmEvaluator(load_site(site), provider=MBEProvider(AnalyticTerms(), "analytic"), **kwargs)


class CountingEvaluator:
    """Metrics that depend on R, D, B, K and every position (not physics; logic only).

    Counts its calls; ``delay_s`` makes each evaluation slow; ``site_factor`` scales the power;
    ``ms`` differs from the other methods by 1 % and ``sm-mbe`` reports a committee spread.
    """

    PROGRESS_STEPS = 20

    def __init__(self, method: str, delay_s: float = 0.0) -> None:
        self.method, self.calls, self.delay_s = method, 0, delay_s
        self.progress_reports: list = []  # (design, done) of every progress report
        self.site_factor = 1.0
        self.lock = threading.Lock()

    def evaluate(self, d, progress=None):
        """``progress(done, total)``: with a delay, called after each of PROGRESS_STEPS equal sleeps (may raise)."""
        with self.lock:
            self.calls += 1
        if self.delay_s:
            steps = self.PROGRESS_STEPS if progress is not None else 1
            for done in range(1, steps + 1):
                time.sleep(self.delay_s / steps)
                if progress is not None:
                    self.progress_reports.append((d, done))
                    progress(done, steps)
        x, y = np.asarray(d.x), np.asarray(d.y)
        dist = np.hypot(x[:, None] - x[None], y[:, None] - y[None])
        inter = np.cos(0.1 * dist[np.triu_indices(len(x), 1)]).sum() if len(x) > 1 else 0.0
        q_dev = 1.0 + 0.01 * np.cos(0.05 * x + 0.03 * y)
        base = 1e3 * d.radius**2 * (d.pto_damping[0] / 5e5 + 1e-6 * d.pto_stiffness[0] + 1.0)
        dev_p = self.site_factor * base * q_dev * (1.0 + (0.01 if self.method == "ms" else 0.0))
        omega = np.linspace(0.3, 2.0, 20)
        vol = len(x) * math.pi * d.radius**2 * d.draft
        return SimpleNamespace(
            p_v_kw_per_m3=dev_p.sum() / 1e3 / vol * (1 + 0.001 * inter), farm_power_w=dev_p.sum(),
            farm_power_delivered_w=0.745 * dev_p.sum(),
            aep_mwh=dev_p.sum() * 8.76e-3, q_factor=float(q_dev.mean()), device_power_w=dev_p,
            device_q_factor=q_dev, max_significant_heave_over_draft=0.3 / d.draft,
            max_significant_relative_heave_over_draft=0.2 / d.draft, max_significant_pto_stroke_m=0.3, omega=omega,
            power_spectrum_w=np.outer(np.exp(-(omega - 1.0) ** 2), dev_p) / 10.0,
            p_v_std_kw_per_m3=0.01 if self.method == "sm-mbe" else None, method=self.method)

    def evaluate_population(self, radius, draft, x, y, pto_damping, pto_stiffness):
        rows = [self.evaluate(FarmDesign(radius=r, draft=d, x=xi, y=yi, pto_damping=b, pto_stiffness=k))
                for r, d, xi, yi, b, k in zip(radius, draft, x, y, pto_damping, pto_stiffness)]
        if self.delay_s:
            time.sleep(self.delay_s)
        return SimpleNamespace(**{name: np.array([getattr(r, name) for r in rows]) for name in (
            "p_v_kw_per_m3", "farm_power_w", "q_factor", "max_significant_heave_over_draft")},
            farm_power_delivered_w=np.array([r.farm_power_w * 0.745 for r in rows]))


def evaluator_factory(delay_s: Callable[[str], float] = lambda method: 0.0) -> Callable[[str, str, str], CountingEvaluator]:
    """A dashboard ``evaluator_factory``: one :class:`CountingEvaluator` per (site, scenario, method).

    The doubles made so far are in the returned function's ``evaluators`` dict.
    """
    evaluators: dict[tuple[str, str, str], CountingEvaluator] = {}

    def make(site: str, scenario: str, method: str) -> CountingEvaluator:
        key = (site, scenario, method)
        if key not in evaluators:
            evaluators[key] = CountingEvaluator(method, delay_s(method))
        return evaluators[key]

    make.evaluators = evaluators  # type: ignore[attr-defined]
    return make
