"""Second-order many-body expansion (MBE) of array hydrodynamics.

Any array quantity is approximated from one-body terms (the isolated cylinder)
and two-body terms (every pair solved alone):

    A_pp ~= A1 + sum_{q != p} (A_pp^(pq) - A1),     A_pq ~= A_pq^(pq)   (p != q),   same for B,
    F_p  ~= e^{i k (x_p cos beta + y_p sin beta)} [F1 + sum_{q != p} (f_p^(pq) - F1)],

where F1 is the isolated force phased at the body centre and f_p^(pq) is the
force on p in the pair problem, phased at p. Terms come from an
:class:`MBETerms` object (exact MS in :class:`MSTerms`, neural surrogates in
:mod:`wecviz.hydro.surrogate`); :func:`assemble` turns them into batched
(A, B, F) for a population of layouts.

Canonical pair frame: body p at the origin, body q at (L, 0), L = |x_q - x_p|,
theta_pq = atan2(y_q - y_p, x_q - x_p) the direction from p to q, and the wave
travels in direction psi = beta - theta_pq in that frame. For identical
axisymmetric bodies the radiation terms depend only on L (and omega); the
excitation also on psi, with the symmetries (docs: hydrodynamics brief §7)

* mirror: f(L, -psi) = f(L, psi), so psi can be folded into [0, pi];
* partner: the force on q in the same canonical problem, phased at q, is
  f(L, psi + pi) (and phased at p it is e^{i k L cos psi} f(L, psi + pi)).

Everything in :func:`assemble` is written for numpy or torch (the array library
follows the terms' outputs), so gradients flow through surrogate terms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from wecviz.arrays import array_namespace, as_array, to_numpy
from wecviz.conventions import Environment
from wecviz.hydro.cylinder import isolated_coefficients, resolve_truncation
from wecviz.hydro.interaction import solve_array
from wecviz.waves import incident_elevation, wavenumber

Array = Any


@dataclass(frozen=True)
class PairTerms:
    """Two-body terms for K pairs per design, each (P, K, nw), in the canonical frame.

    Attributes:
        a_self: A_pp^(pq) (kg), added mass of p in the presence of q.
        a_cross: A_pq^(pq) (kg).
        b_self: B_pp^(pq) (N s/m).
        b_cross: B_pq^(pq) (N s/m).
        f_self: f_p^(pq)(psi) complex (N per m), force on p phased at p.
    """

    a_self: Array
    a_cross: Array
    b_self: Array
    b_cross: Array
    f_self: Array


@runtime_checkable
class MBETerms(Protocol):
    """Source of one- and two-body terms for identical heaving cylinders.

    ``radius`` and ``draft`` are (P,) arrays (m), ``omega`` is (nw,) rad/s, and
    ``distance`` and ``psi`` are (P, K) arrays (m, rad). Implementations may
    return numpy arrays or torch tensors (then :func:`assemble` stays in torch).
    A committee implementation may also expose ``members() -> Sequence[MBETerms]``
    for uncertainty; the providers then report the spread of the metrics over them.
    """

    def single(self, radius: Array, draft: Array, omega: Array) -> tuple[Array, Array, Array]:
        """Isolated (A1, B1, F1), each (P, nw); F1 complex, phased at the body centre."""
        ...

    def pair(self, radius: Array, draft: Array, distance: Array, psi: Array, omega: Array) -> PairTerms:
        """Pair terms for K pairs per design (canonical frame; see the module docstring)."""
        ...


def pair_geometry(x: Array, y: Array, beta: float | Array) -> tuple[Array, Array, Array, Array]:
    """Ordered pairs (p, q), p != q, of every layout.

    Args:
        x, y: (P, n) device centres (m).
        beta: wave direction (rad), scalar or (P,).

    Returns:
        (p_index (K,), q_index (K,), distance (P, K) m, psi (P, K) rad), with
        K = n (n - 1), psi = beta - theta_pq wrapped to (-pi, pi].
    """
    xp = array_namespace(x, y, beta)
    x = as_array(xp, x)
    y = as_array(xp, y)
    n = x.shape[-1]
    p_idx, q_idx = (np.array(v, dtype=int) for v in zip(*[(p, q) for p in range(n) for q in range(n) if p != q])) \
        if n > 1 else (np.zeros(0, dtype=int), np.zeros(0, dtype=int))
    dx = x[..., q_idx] - x[..., p_idx]
    dy = y[..., q_idx] - y[..., p_idx]
    distance = xp.sqrt(dx**2 + dy**2)
    theta = xp.arctan2(dy, dx) if xp is np else xp.atan2(dy, dx)
    beta_arr = as_array(xp, beta)
    beta_arr = beta_arr[..., None] if beta_arr.ndim else beta_arr
    psi = beta_arr - theta
    psi = xp.remainder(psi + math.pi, 2 * math.pi) - math.pi
    return p_idx, q_idx, distance, psi


def assemble(terms: MBETerms, radius: Array, draft: Array, x: Array, y: Array, beta: float | Array,
             omega: Array, env: Environment = Environment(), incident: Array | None = None
             ) -> tuple[Array, Array, Array]:
    """Second-order MBE coefficients for P layouts.

    Args:
        terms: one- and two-body terms (any :class:`MBETerms`).
        radius, draft: (P,) m.
        x, y: (P, n) device centres (m).
        beta: wave direction (rad), scalar or (P,).
        omega: (nw,) rad/s.
        env: fluid and depth (the wavenumber of the phase factors).
        incident: the incident wave at the bodies (P, nw, n) complex
            (:func:`wecviz.waves.incident_elevation` of these layouts in ``env``), when the caller
            has it already; by default computed here in the precision of the one-body terms.

    Returns:
        added_mass (P, nw, n, n) kg, radiation_damping (P, nw, n, n) N s/m,
        excitation_force (P, nw, n) complex N per m, phased at the global origin.
    """
    omega_np = np.asarray(omega, dtype=float)
    A1, B1, F1 = terms.single(radius, draft, omega_np)
    xp = array_namespace(A1, B1, F1, x, y, radius)
    A1, B1, F1 = as_array(xp, A1), as_array(xp, B1), as_array(xp, F1)
    x, y = as_array(xp, x), as_array(xp, y)
    P, n = x.shape
    nw = omega_np.shape[0]
    if incident is None:
        incident = incident_elevation(omega_np, x, y, beta, env.depth, env.g, dtype=getattr(F1, "dtype", None))
    # incident-wave phase at each body, stored device-first (n, P, nw) like every output below
    phase = xp.moveaxis(as_array(xp, incident), -1, 0)

    if n == 1:
        A, B = A1[:, :, None, None], B1[:, :, None, None]
        F = F1[:, :, None] * xp.moveaxis(phase, 0, -1)
        return A, B, F
    _, _, distance, psi = pair_geometry(x, y, beta)
    pt = terms.pair(radius, draft, distance, psi, omega_np)
    a_self, a_cross = as_array(xp, pt.a_self), as_array(xp, pt.a_cross)
    b_self, b_cross = as_array(xp, pt.b_self), as_array(xp, pt.b_cross)
    f_self = as_array(xp, pt.f_self)
    A = _matrices(xp, A1 + _partner_sum(a_self, A1, n), a_cross, n)
    B = _matrices(xp, B1 + _partner_sum(b_self, B1, n), b_cross, n)
    F = xp.moveaxis((F1 + _partner_sum(f_self, F1, n)) * phase, 0, -1)  # (P, nw, n)
    assert A.shape == (P, nw, n, n)
    return A, B, F


POPULATION_CHUNK_BYTES = 512 * 2**20
"""Working-memory budget of one batch of designs in :func:`population_chunk` (bytes)."""


def population_chunk(n: int, nw: int, coefficient_sets: int = 1, budget_bytes: int = POPULATION_CHUNK_BYTES) -> int:
    """Designs per batch so that a batch of n-device farms stays within ``budget_bytes``.

    Per design: ``coefficient_sets`` assembled (A, B) pairs held at once (the committee mean and
    its members, float64 upper bound, 16 n^2 nw bytes each) plus the transients of one set (the
    n (n - 1) pair terms, 24 bytes per pair and frequency, and the equation of motion's complex128
    system with its copies, about 48 n^2 nw bytes). Measured at n = 100, nw = 200, 6 sets: peak
    RSS growth 240 MB for one design against 336 MB estimated. Always at least 1.
    """
    if n < 1 or nw < 1 or coefficient_sets < 1:
        raise ValueError(f"population_chunk: n, nw and coefficient_sets must be >= 1, got {n}, {nw}, {coefficient_sets}")
    per_design = n * n * nw * (16 * coefficient_sets + 24 + 48)
    return max(1, int(budget_bytes) // per_design)


def _partner_sum(pair_term: Array, single_term: Array, n: int) -> Array:
    """sum over q != p of (pair_term[p, q] - single_term), device-first (n, P, nw).

    pair_geometry lists the ordered pairs grouped by p (its n - 1 partners in a row), so the
    sum over partners is a reshape and a sum over (P, K, nw) pair terms.
    """
    P, _, nw = pair_term.shape
    return pair_term.reshape(P, n, n - 1, nw).sum(2).swapaxes(0, 1) - (n - 1) * single_term


def _matrices(xp: Any, diagonal: Array, cross: Array, n: int) -> Array:
    """(P, nw, n, n) matrices from the diagonal (n, P, nw) and the ordered-pair entries (P, K, nw).

    The result is a view of a device-first (n, n, P, nw) array, the layout in which
    :func:`wecviz.dynamics.solve_motion` eliminates (numpy: filled in place; torch: one
    differentiable gather). Off-diagonal entries are in pair_geometry's row-major order.
    """
    _, P, nw = diagonal.shape
    off = ~np.eye(n, dtype=bool).reshape(-1)
    if xp is np:
        out = np.empty((n * n, P, nw), dtype=np.result_type(diagonal, cross))
        out[~off] = diagonal
        out[off] = cross.swapaxes(0, 1)
    else:
        order = np.empty(n * n, dtype=np.int64)
        order[~off] = np.arange(n)
        order[off] = n + np.arange(n * (n - 1))
        out = xp.concatenate([diagonal, cross.swapaxes(0, 1)], 0)[xp.as_tensor(order)]
    return xp.moveaxis(out.reshape(n, n, P, nw), (0, 1), (2, 3))


class MSTerms:
    """Exact one- and two-body terms from the multiple-scattering solver, cached.

    Radiation terms are cached per (R, D, L, omega grid) and the excitation per
    (R, D, L, |psi| folded to [0, pi], omega grid), for this instance's
    environment and truncation: one pair solve
    at psi also yields f(L, psi + pi) (the partner, see the module docstring),
    which is stored too. Distances and angles are rounded to ``round_m`` (m) and
    ``round_rad`` (rad) for the cache keys; the solve uses the rounded values, so
    a cache hit returns exactly what a fresh solve at the key would. Each cache
    keeps at most ``max_entries`` entries (oldest dropped first; about 3-6 kB each
    on a 200-frequency grid).
    """

    name = "ms"

    def __init__(self, env: Environment = Environment(), truncation: Any = None, min_gap: float | None = None,
                 round_m: float = 1e-10, round_rad: float = 1e-12, max_entries: int = 20000):
        self.max_entries = max_entries
        self.env = env
        self.truncation = truncation
        self.min_gap = min_gap
        self._resolved: dict[tuple, Any] = {}
        self.round_m = round_m
        self.round_rad = round_rad
        self._single: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._radiation: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        self._excitation: dict[tuple, np.ndarray] = {}
        self.pair_solves = 0

    def clear(self) -> None:
        """Drop every cached term."""
        self._single.clear()
        self._radiation.clear()
        self._excitation.clear()
        self._resolved.clear()

    @staticmethod
    def _omega_key(omega: np.ndarray) -> bytes:
        return np.ascontiguousarray(omega, dtype=float).tobytes()

    def single(self, radius: Array, draft: Array, omega: Array) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Isolated (A33, B33, F3) per design, (P, nw); F3 phased at the body centre."""
        omega = np.asarray(omega, dtype=float)
        radius = np.atleast_1d(to_numpy(radius).astype(float))
        draft = np.atleast_1d(to_numpy(draft).astype(float))
        wk = self._omega_key(omega)
        out = []
        for R, D in zip(radius, draft):
            key = (float(R), float(D), wk)
            if key not in self._single:
                A, B, F = isolated_coefficients(float(R), float(D), omega, self.env, self.truncation)
                self._single[key] = (np.asarray(A, float), np.asarray(B, float), np.asarray(F, complex))
            out.append(self._single[key])
        return tuple(np.stack([o[i] for o in out]) for i in range(3))  # type: ignore[return-value]

    def _fold(self, psi: float) -> float:
        a = abs(math.remainder(psi, 2 * math.pi))  # in [0, pi]
        return round(a / self.round_rad) * self.round_rad

    def pair_truncation(self, radius: float, draft: float, omega: np.ndarray, distance: float | None = None) -> Any:
        """The truncation of the pair solve at centre distance ``distance`` (m).

        With ``min_gap=None`` (default) unset orders follow the solver's own rule for
        the pair's gap L - 2R (what ``solve_array`` would choose for these two bodies;
        at most a dozen distinct operator sets per plant and grid). With a number, one
        truncation resolved for that gap (m) serves every pair.
        """
        gap = self.min_gap if self.min_gap is not None else (None if distance is None else distance - 2 * radius)
        key = (radius, draft, self._omega_key(omega), gap)
        if key not in self._resolved:
            self._resolved[key] = resolve_truncation(radius, draft, omega, self.env, self.truncation, min_gap=gap)
        return self._resolved[key]

    def _solve_pair(self, R: float, D: float, L: float, psis: list[float], omega: np.ndarray) -> None:
        """One MS solve of the canonical pair for several psi; fills both caches."""
        wk = self._omega_key(omega)
        hc = solve_array(R, D, np.array([0.0, L]), np.array([0.0, 0.0]), omega, beta=np.asarray(psis, float),
                         env=self.env, truncation=self.pair_truncation(R, D, omega, L))
        self.pair_solves += 1
        A, B = np.asarray(hc.added_mass), np.asarray(hc.radiation_damping)
        self._radiation[(R, D, L, wk)] = (A[:, 0, 0].copy(), A[:, 0, 1].copy(), B[:, 0, 0].copy(), B[:, 0, 1].copy())
        F = np.asarray(hc.excitation_force)
        if F.ndim == 2:
            F = F[:, None, :]
        k = wavenumber(omega, self.env.depth, self.env.g)
        for j, psi in enumerate(psis):
            self._excitation[(R, D, L, self._fold(psi), wk)] = F[:, j, 0].copy()
            partner = F[:, j, 1] * np.exp(-1j * k * L * math.cos(psi))  # force on q phased at q
            self._excitation.setdefault((R, D, L, self._fold(psi + math.pi), wk), partner)
        for cache in (self._radiation, self._excitation):  # bounded memory: drop the oldest entries
            while len(cache) > self.max_entries:
                cache.pop(next(iter(cache)))

    def pair(self, radius: Array, draft: Array, distance: Array, psi: Array, omega: Array) -> PairTerms:
        """Exact pair terms (P, K, nw) from cached two-body MS solves."""
        omega = np.asarray(omega, dtype=float)
        radius, draft = np.atleast_1d(to_numpy(radius).astype(float)), np.atleast_1d(to_numpy(draft).astype(float))
        distance = np.atleast_2d(to_numpy(distance).astype(float))
        psi = np.atleast_2d(to_numpy(psi).astype(float))
        P, K = distance.shape
        wk = self._omega_key(omega)
        keys = []
        todo: dict[tuple, list[float]] = {}
        for p in range(P):
            R, D = float(radius[p]), float(draft[p])
            for j in range(K):
                L = round(float(distance[p, j]) / self.round_m) * self.round_m
                a = self._fold(float(psi[p, j]))
                keys.append((R, D, L, a))
                if (R, D, L, a, wk) not in self._excitation:
                    todo.setdefault((R, D, L), [])
                    if a not in todo[(R, D, L)]:
                        todo[(R, D, L)].append(a)
        for (R, D, L), angles in todo.items():
            # one solve at psi also gives the partner angle pi - psi: skip angles already covered
            chosen: list[float] = []
            covered: set[float] = set()
            for a in sorted(angles):
                if a in covered:
                    continue
                chosen.append(a)
                covered.update((a, self._fold(a + math.pi)))
            self._solve_pair(R, D, L, chosen, omega)
        nw = omega.size
        out = {name: np.empty((P, K, nw)) for name in ("a_self", "a_cross", "b_self", "b_cross")}
        f = np.empty((P, K, nw), dtype=complex)
        for idx, (R, D, L, a) in enumerate(keys):
            p, j = divmod(idx, K)
            rad = self._radiation.get((R, D, L, wk))
            fe = self._excitation.get((R, D, L, a, wk))
            if rad is None or fe is None:
                self._solve_pair(R, D, L, [a], omega)
                rad, fe = self._radiation[(R, D, L, wk)], self._excitation[(R, D, L, a, wk)]
            out["a_self"][p, j], out["a_cross"][p, j], out["b_self"][p, j], out["b_cross"][p, j] = rad
            f[p, j] = fe
        return PairTerms(f_self=f, **out)


__all__ = ["POPULATION_CHUNK_BYTES", "MBETerms", "MSTerms", "PairTerms", "assemble", "pair_geometry", "population_chunk"]
