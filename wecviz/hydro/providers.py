"""Hydrodynamics providers behind one interface: ``ms``, ``ms-mbe``, ``sm-mbe``.

A provider turns a population of P layouts of identical cylinders into batched
coefficients (:class:`BatchCoefficients`): added mass and radiation damping
(P, nw, n, n), excitation force (P, nw, n) complex phased at the global origin,
and the isolated-body terms (P, nw) used for the q-factor (taken from the same
provider, so that q compares like with like).

* ``ms``: the full multiple-scattering solve of every layout
  (:func:`wecviz.hydro.interaction.solve_array`), with a small cache of recent
  geometries (control changes do not change the hydrodynamics).
* ``ms-mbe``: second-order many-body expansion from cached one- and two-body MS
  solves (:class:`wecviz.hydro.mbe.MSTerms`).
* ``sm-mbe``: the same expansion with neural-network terms from
  :func:`wecviz.hydro.surrogate.load_default_terms`; when the terms expose
  ``members()`` (a committee) the member coefficients come back in
  ``BatchCoefficients.members`` for the spread of the metrics. The GA's fast path
  (:func:`get_fast_provider`) uses the distilled students instead, without spread.

:func:`get_provider` returns one shared instance per (name, environment,
truncation), so caches persist across evaluators in a process.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np

from wecviz import optional
from wecviz.arrays import to_numpy
from wecviz.conventions import Environment
from wecviz.hydro.cylinder import resolve_truncation
from wecviz.hydro.dask_solve import solve_array_on_cluster
from wecviz.hydro.interaction import HydroCoefficients, smallest_gap, solve_array, solve_array_motion
from wecviz.hydro.mbe import MBETerms, MSTerms, assemble
from wecviz.waves import incident_elevation

Array = Any
Progress = Callable[[int, int], object]
"""``progress(done, total)``: frequencies solved so far (over every layout of a batch) and in all."""

METHODS: tuple[str, ...] = ("ms", "ms-mbe", "sm-mbe")
"""Provider names accepted by :func:`get_provider`."""


@dataclass(frozen=True)
class BatchCoefficients:
    """Batched heave coefficients of P layouts (SI units; numpy arrays or torch tensors).

    Attributes:
        omega: (nw,) rad/s.
        added_mass, radiation_damping: (P, nw, n, n) kg and N s/m.
        excitation_force: (P, nw, n) complex N per m, phased at the global origin.
        isolated_added_mass, isolated_damping: (P, nw) A33, B33 of one body alone.
        isolated_force: (P, nw) complex F3 of one body alone (phase irrelevant here).
        members: committee members' coefficients (same shapes) or None.
        incident_elevation: (P, nw, n) complex unit-amplitude incident wave at each body centre,
            phased at the global origin (:func:`wecviz.waves.incident_elevation`; the evaluator's
            ``hydrodynamics`` attaches it, :meth:`with_incident_elevation`), or None.
    """

    omega: np.ndarray
    added_mass: Array
    radiation_damping: Array
    excitation_force: Array
    isolated_added_mass: Array
    isolated_damping: Array
    isolated_force: Array
    members: tuple[BatchCoefficients, ...] | None = None
    incident_elevation: Array | None = None

    def take(self, index: int) -> BatchCoefficients:
        """The coefficients of design ``index`` as a population of one."""
        sl = slice(index, index + 1)
        members = tuple(m.take(index) for m in self.members) if self.members else None
        eta = None if self.incident_elevation is None else self.incident_elevation[sl]
        return BatchCoefficients(self.omega, self.added_mass[sl], self.radiation_damping[sl],
                                 self.excitation_force[sl], self.isolated_added_mass[sl], self.isolated_damping[sl],
                                 self.isolated_force[sl], members, eta)

    def with_incident_elevation(self, incident_elevation: Array) -> BatchCoefficients:
        """These coefficients (and their members') with the incident wave at the bodies (P, nw, n)."""
        members = tuple(m.with_incident_elevation(incident_elevation) for m in self.members) if self.members else None
        return replace(self, members=members, incident_elevation=incident_elevation)

    def as_double(self) -> BatchCoefficients:
        """The same coefficients in float64 / complex128 (numpy; the surrogates return single precision).

        The GA's hot path solves single-precision coefficients in complex64 (:func:`wecviz.dynamics.solve_motion`);
        reported evaluations use this double-precision copy, so their numbers do not depend on that speed choice.
        """
        def double(a: Array) -> Array:
            a = np.asarray(a)
            return a.astype(np.complex128 if np.iscomplexobj(a) else np.float64, copy=False)

        members = tuple(m.as_double() for m in self.members) if self.members else None
        eta = None if self.incident_elevation is None else double(self.incident_elevation)
        return BatchCoefficients(self.omega, *(double(a) for a in (
            self.added_mass, self.radiation_damping, self.excitation_force, self.isolated_added_mass,
            self.isolated_damping, self.isolated_force)), members, eta)


class HydroProvider(Protocol):
    """What the evaluator needs from a hydrodynamics provider."""

    name: str
    env: Environment

    def batch(self, radius: Array, draft: Array, x: Array, y: Array, omega: Array,
              beta: float | Array = 0.0, progress: Progress | None = None) -> BatchCoefficients:
        """Coefficients of P layouts: radius, draft (P,) m; x, y (P, n) m; omega (nw,) rad/s.

        ``progress(done, total)`` (optional) follows the work in frequencies; raising in it stops the batch.
        """
        ...

    def coefficients(self, radius: float, draft: float, x: Array, y: Array, omega: Array,
                     beta: float = 0.0, env: Environment | None = None) -> Any:
        """One layout as :class:`wecviz.hydro.interaction.HydroCoefficients`."""
        ...


class _SingleLayout:
    """``coefficients`` for one layout, from ``batch`` (shared by the providers)."""

    env: Environment

    def coefficients(self, radius: float, draft: float, x: Array, y: Array, omega: Array, beta: float = 0.0,
                     env: Environment | None = None):
        """One layout as :class:`wecviz.hydro.interaction.HydroCoefficients` (numpy).

        ``env`` (optional, as in the architecture contract) must equal the provider's own.
        """
        if env is not None and env != self.env:
            raise ValueError(f"env: this provider was built for {self.env}; use get_provider(name, env)")

        bc = self.batch([radius], [draft], np.asarray(x, float)[None], np.asarray(y, float)[None], omega, beta)
        return HydroCoefficients(omega=np.asarray(omega, float), added_mass=np.asarray(bc.added_mass[0]),
                                 radiation_damping=np.asarray(bc.radiation_damping[0]),
                                 excitation_force=np.asarray(bc.excitation_force[0]), beta=float(beta),
                                 x=np.asarray(x, float), y=np.asarray(y, float), radius=float(radius),
                                 draft=float(draft), env=self.env)


def _population(radius: Array, draft: Array, x: Array, y: Array) -> tuple[np.ndarray, ...]:
    radius = np.atleast_1d(to_numpy(radius).astype(float))
    draft = np.atleast_1d(to_numpy(draft).astype(float))
    x = np.atleast_2d(to_numpy(x).astype(float))
    y = np.atleast_2d(to_numpy(y).astype(float))
    P = x.shape[0]
    if y.shape != x.shape or radius.shape != (P,) or draft.shape != (P,):
        raise ValueError(f"population shapes: radius {radius.shape}, draft {draft.shape} must be (P,) and "
                         f"x {x.shape}, y {y.shape} must be (P, n) with the same P")
    return radius, draft, x, y


def overlapping(radius: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(P,) True where two cylinders of a layout overlap or touch (centre distance <= 2R)."""
    n = x.shape[1]
    if n < 2:
        return np.zeros(x.shape[0], dtype=bool)
    i, j = np.triu_indices(n, 1)
    dist = np.hypot(x[:, i] - x[:, j], y[:, i] - y[:, j])
    return np.any(dist <= 2.0 * radius[:, None], axis=1)


def _solvable_only(solve, radius: np.ndarray, draft: np.ndarray, x: np.ndarray, y: np.ndarray, omega: np.ndarray,
                   beta: float | Array) -> BatchCoefficients:
    """``solve`` on the layouts without overlapping cylinders; the others get NaN coefficients.

    Every method treats an overlapping layout the same way (no physical answer: NaN, and the
    design's violations name the overlap), and one such layout never makes a batch fail.
    """
    bad = overlapping(radius, x, y)
    if not bad.any():
        return solve(radius, draft, x, y, beta)
    ok = ~bad
    betas = np.broadcast_to(np.asarray(beta, dtype=float), radius.shape)
    part = solve(radius[ok], draft[ok], x[ok], y[ok], betas[ok]) if ok.any() else None
    return _scatter(part, ok, omega, x.shape[1])


def _scatter(part: BatchCoefficients | None, ok: np.ndarray, omega: np.ndarray, n: int) -> BatchCoefficients:
    """Coefficients of all len(ok) layouts: ``part`` where ``ok``, NaN elsewhere."""
    P, nw = ok.size, omega.size

    def fill(name: str, shape: tuple[int, ...], dtype: type) -> np.ndarray:
        out = np.full((P, *shape), np.nan, dtype=dtype)
        if part is not None:
            out[ok] = getattr(part, name)
        return out

    members = tuple(_scatter(m, ok, omega, n) for m in part.members) if part is not None and part.members else None
    return BatchCoefficients(omega, fill("added_mass", (nw, n, n), float), fill("radiation_damping", (nw, n, n), float),
                             fill("excitation_force", (nw, n), complex), fill("isolated_added_mass", (nw,), float),
                             fill("isolated_damping", (nw,), float), fill("isolated_force", (nw,), complex), members)


class MSProvider(_SingleLayout):
    """Full multiple scattering of every layout (exact; seconds per design).

    The isolated-body terms (for the q-factor) come from a one-body solve with the
    layout's truncation, so they reuse the layout's single-body operators. With a Dask
    ``client`` each layout's frequency grid is solved in chunks on the cluster
    (:func:`wecviz.hydro.dask_solve.solve_array_on_cluster`; same numbers).
    """

    name = "ms"

    def __init__(self, env: Environment = Environment(), truncation: Any = None, cache_size: int = 64,
                 client: Any = None):
        self.env = env
        self.truncation = truncation
        self.cache_size = cache_size
        self.client = client
        self._cache: OrderedDict[tuple, Any] = OrderedDict()  # layouts' (A, B, F) and designs' motions
        self._isolated: dict[tuple, tuple[np.ndarray, ...]] = {}
        self.solves = 0

    def layout(self, radius: float, draft: float, x: np.ndarray, y: np.ndarray, omega: np.ndarray,
               beta: float, progress: Progress | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, F) of one layout, (nw, n, n), (nw, n, n), (nw, n); cached (a hit reports all frequencies done)."""
        def solve() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            args = (float(radius), float(draft), x, y, omega)
            kwargs = {"beta": float(beta), "env": self.env, "progress": progress,
                      "truncation": self.layout_truncation(radius, draft, x, y, omega)}
            hc = solve_array(*args, **kwargs) if self.client is None else solve_array_on_cluster(self.client, *args,
                                                                                                  **kwargs)
            self.solves += 1
            return np.asarray(hc.added_mass), np.asarray(hc.radiation_damping), np.asarray(hc.excitation_force)

        key = (float(radius), float(draft), np.asarray(x, float).tobytes(), np.asarray(y, float).tobytes(),
               float(beta), np.asarray(omega, float).tobytes())
        return self._cached(key, solve, progress, len(omega))

    def motion(self, radius: float, draft: float, x: np.ndarray, y: np.ndarray, omega: np.ndarray, beta: float,
               mechanical_impedance: np.ndarray, progress: Progress | None = None) -> np.ndarray:
        """Heave amplitudes xi (nw, n) of one layout with given bodies and control (m per m, phase at the origin).

        :func:`wecviz.hydro.interaction.solve_array_motion` (one GMRES right-hand side per frequency)
        with the layout's truncation; ``mechanical_impedance`` (nw, n) complex N/m as there. Solved
        locally (also with a ``client``); cached with the layouts (a hit reports all frequencies done).
        """
        z_mech = np.asarray(mechanical_impedance, dtype=complex)

        def solve() -> np.ndarray:
            return solve_array_motion(float(radius), float(draft), x, y, omega, float(beta), z_mech, env=self.env,
                                      truncation=self.layout_truncation(radius, draft, x, y, omega), progress=progress)

        key = ("motion", float(radius), float(draft), np.asarray(x, float).tobytes(), np.asarray(y, float).tobytes(),
               float(beta), np.asarray(omega, float).tobytes(), z_mech.tobytes())
        return self._cached(key, solve, progress, len(omega))

    def _cached(self, key: tuple, solve: Callable[[], Any], progress: Progress | None, n_omega: int) -> Any:
        """``solve()`` once per key (the ``cache_size`` most recent kept); a hit reports all frequencies done."""
        hit = self._cache.get(key)
        if hit is None:
            hit = solve()
            self._cache[key] = hit
            while len(self._cache) > self.cache_size:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(key)
            if progress is not None:
                progress(n_omega, n_omega)
        return hit

    def layout_truncation(self, radius: float, draft: float, x: np.ndarray, y: np.ndarray, omega: np.ndarray) -> Any:
        """The truncation solve_array would choose for this layout (smallest gap), made explicit."""
        pos = np.column_stack([np.asarray(x, float), np.asarray(y, float)])
        dist = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
        return resolve_truncation(float(radius), float(draft), omega, self.env, self.truncation,
                                  min_gap=smallest_gap(float(radius), dist))

    def isolated(self, radius: float, draft: float, truncation: Any, omega: np.ndarray) -> tuple[np.ndarray, ...]:
        """(A33, B33, F3) of one body, (nw,) each, from the same single-body operators as the layout."""
        key = (float(radius), float(draft), truncation, np.asarray(omega, float).tobytes())
        if key not in self._isolated:
            hc = solve_array(float(radius), float(draft), [0.0], [0.0], omega, env=self.env, truncation=truncation)
            self._isolated[key] = (np.asarray(hc.added_mass)[:, 0, 0], np.asarray(hc.radiation_damping)[:, 0, 0],
                                   np.asarray(hc.excitation_force)[:, 0])
            while len(self._isolated) > self.cache_size:
                self._isolated.pop(next(iter(self._isolated)))
        return self._isolated[key]

    def batch(self, radius: Array, draft: Array, x: Array, y: Array, omega: Array,
              beta: float | Array = 0.0, progress: Progress | None = None) -> BatchCoefficients:
        """Solve each layout in turn (beta scalar or (P,)); overlapping layouts get NaN.

        ``progress(done, total)`` counts frequencies over the solvable layouts (total = their number x nw).
        """
        radius, draft, x, y = _population(radius, draft, x, y)
        omega = np.asarray(omega, dtype=float)

        def solve(radius, draft, x, y, beta) -> BatchCoefficients:
            betas = np.broadcast_to(np.asarray(beta, dtype=float), radius.shape)
            nw, total = omega.size, radius.size * omega.size

            def layout_progress(p: int) -> Progress | None:  # layout p's frequencies, offset by those before it
                return None if progress is None else (lambda done, _: progress(p * nw + done, total))

            parts = [self.layout(radius[p], draft[p], x[p], y[p], omega, betas[p], layout_progress(p))
                     for p in range(radius.size)]
            iso = [self.isolated(radius[p], draft[p],
                                 self.layout_truncation(radius[p], draft[p], x[p], y[p], omega), omega)
                   for p in range(radius.size)]
            return BatchCoefficients(omega, *(np.stack([p[i] for p in parts]) for i in range(3)),
                                     *(np.stack([t[i] for t in iso]) for i in range(3)))

        return _solvable_only(solve, radius, draft, x, y, omega, beta)

    def clear(self) -> None:
        """Drop the cached layouts and isolated terms."""
        self._cache.clear()
        self._isolated.clear()


class MBEProvider(_SingleLayout):
    """Second-order many-body expansion over any :class:`~wecviz.hydro.mbe.MBETerms`.

    Args:
        terms: the one- and two-body terms.
        name: the method name reported by evaluators ("ms-mbe", "sm-mbe").
        env: fluid and depth.
        spread: for committee terms (with ``members()``), also assemble every member's
            coefficients so that evaluators report the spread of the metrics; ``False`` is the
            optimiser's hot path (committee mean only).
    """

    def __init__(self, terms: MBETerms, name: str, env: Environment = Environment(), spread: bool = True):
        self.terms = terms
        self.name = name
        self.env = env
        self.spread = spread

    def _one(self, terms: MBETerms, radius: Array, draft: Array, x: Array, y: Array, omega: np.ndarray,
             beta: float | Array) -> BatchCoefficients:
        A1, B1, F1 = terms.single(radius, draft, omega)
        # the incident wave at the bodies, once: the phase of F here and the relative heave in the evaluator
        eta = incident_elevation(omega, x, y, beta, self.env.depth, self.env.g, dtype=getattr(F1, "dtype", None))
        A, B, F = assemble(terms, radius, draft, x, y, beta, omega, self.env, incident=eta)
        return BatchCoefficients(omega, A, B, F, A1, B1, F1, incident_elevation=eta)

    def batch(self, radius: Array, draft: Array, x: Array, y: Array, omega: Array,
              beta: float | Array = 0.0, progress: Progress | None = None) -> BatchCoefficients:
        """MBE coefficients; numpy in -> numpy out (overlapping layouts get NaN), torch stays torch (autograd).

        The expansion assembles every frequency at once: ``progress`` is called once, (nw, nw), at the end.
        """
        omega = np.asarray(omega, dtype=float)

        def solve(radius, draft, x, y, beta) -> BatchCoefficients:
            main = self._one(self.terms, radius, draft, x, y, omega, beta)
            members_fn = getattr(self.terms, "members", None)
            if self.spread and callable(members_fn):
                members = tuple(self._one(m, radius, draft, x, y, omega, beta) for m in members_fn())
                main = replace(main, members=members or None)
            return main

        if _is_torch(radius, draft, x, y):
            out = solve(radius, draft, x, y, beta)
        else:
            out = _solvable_only(solve, *_population(radius, draft, x, y), omega, beta)
        if progress is not None:
            progress(omega.size, omega.size)
        return out


def _is_torch(*arrays: Any) -> bool:
    return any(type(a).__module__.startswith("torch") for a in arrays)


_PROVIDERS: dict[tuple, Any] = {}


class ModelsUnavailable(RuntimeError):
    """The sm-mbe surrogate models cannot be loaded (missing, malformed or incompatible); use ms or ms-mbe."""


def get_provider(name: str, env: Environment = Environment(), truncation: Any = None) -> HydroProvider:
    """The shared provider called ``name`` (one of :data:`METHODS`).

    Raises:
        ValueError: unknown name.
        ModelsUnavailable: ``sm-mbe`` when no trained surrogate models are available (a RuntimeError).
    """
    if name not in METHODS:
        raise ValueError(f"method: unknown hydrodynamics method {name!r}; choose one of {', '.join(METHODS)}")
    key = (name, env, truncation)
    if key in _PROVIDERS:
        return _PROVIDERS[key]
    if name == "ms":
        provider: Any = MSProvider(env, truncation)
    elif name == "ms-mbe":
        provider = MBEProvider(MSTerms(env, truncation), "ms-mbe", env)
    else:
        try:
            surrogate = optional.load("wecviz.hydro.surrogate", "the sm-mbe method (its networks run on torch)")
        except ImportError as exc:
            raise ModelsUnavailable("sm-mbe models not available: wecviz.hydro.surrogate is missing "
                               f"({exc}); use --method ms or ms-mbe") from exc
        loader = getattr(surrogate, "load_default_terms", None)
        if loader is None:
            raise ModelsUnavailable("sm-mbe models not available: wecviz.hydro.surrogate has no load_default_terms(); "
                               "use --method ms or ms-mbe")
        try:
            terms = loader() if env == Environment() else loader(env=env)
        except (FileNotFoundError, OSError, RuntimeError) as exc:
            hint = "" if "--method" in str(exc) else "; use --method ms or ms-mbe"
            raise ModelsUnavailable(f"sm-mbe models not available: {exc}{hint}") from exc
        provider = MBEProvider(terms, "sm-mbe", env)
    _PROVIDERS[key] = provider
    return provider


def get_fast_provider(env: Environment = Environment()) -> HydroProvider:
    """The GA's fast sm-mbe provider: the distilled students (one network per family), no spread.

    The students (:func:`wecviz.hydro.surrogate.load_student`) reproduce the committee mean at
    a fifth of its forward cost; where none are shipped (e.g. after ``wecviz train``) the
    committee mean itself. Reported numbers never come from here: they use :func:`get_provider`.

    Raises:
        ModelsUnavailable: as :func:`get_provider` for ``sm-mbe``.
    """
    key = ("sm-mbe-fast", env, None)
    if key in _PROVIDERS:
        return _PROVIDERS[key]
    base = get_provider("sm-mbe", env)
    surrogate = optional.load("wecviz.hydro.surrogate", "the sm-mbe fast path (its networks run on torch)")
    try:
        student = surrogate.load_student_terms(env)
    except surrogate.SurrogateLoadError as exc:
        raise ModelsUnavailable(f"sm-mbe fast path: {exc}") from exc
    provider = MBEProvider(base.terms if student is None else student, "sm-mbe", env, spread=False)
    _PROVIDERS[key] = provider
    return provider


__all__ = [
    "METHODS",
    "BatchCoefficients",
    "HydroProvider",
    "MBEProvider",
    "MSProvider",
    "ModelsUnavailable",
    "get_fast_provider",
    "get_provider",
    "overlapping",
]
