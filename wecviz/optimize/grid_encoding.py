"""A layout encoding that scales with the number of devices: a staggered grid plus small offsets.

The per-device (x, y) encoding of :class:`~wecviz.optimize.problems.FarmProblem` has 2 (n - 1)
free coordinates in a box whose feasible fraction (all n (n - 1) / 2 spacing constraints met)
falls exponentially with n, so a GA at n = 20-50 spends its budget on infeasible layouts. This
encoding decodes *every* vector to a feasible layout in the box (``DesignBounds.x_range(n)``,
``y_range(n)``, spacing ``2R + s_d``), with few variables that matter:

* ``grid_columns`` in [0, 1]: the number of columns c, from the fewest to the most that fit;
  rows = ceil(n / c), filled row by row (device 1 first, at the origin);
* ``pitch_x``, ``pitch_y`` in [0, 1]: the column and row pitch, each from its smallest feasible
  value to the largest that keeps the farm in the box;
* ``stagger`` in [0, 0.5]: odd rows shifted along x by this fraction of the column pitch;
* ``dx[i]`` in [0, offset], ``dy[i]`` in [-offset, offset] (m), i = 2..n: per-device offsets.

Rows alternate about y = 0 (row offsets 0, +1, -1, +2, -2, ... pitches), so the farm uses both
halves of the box. Feasibility by construction: the smallest pitches are ``2R + s_d + offset``
along x (x offsets are one-sided) and ``2R + s_d + 2 offset`` along y.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wecviz.design import PAPER_BOUNDS, DesignBounds

__all__ = ["DEFAULT_OFFSET_M", "GridEncoding", "grid_baseline_layout"]

DEFAULT_OFFSET_M: float = 5.0
"""Largest per-device offset from the grid point (m)."""

_MARGIN_M = 1e-6
"""Slack (m) on the smallest pitch so that round-off never breaks a spacing constraint."""


@dataclass(frozen=True)
class GridEncoding:
    """Grid-plus-perturbation layout variables for ``n`` devices in the box of ``bounds``.

    Attributes:
        n: number of devices (>= 2).
        bounds: the design bounds (box and spacing).
        offset_m: largest per-device offset (m, >= 0).
    """

    n: int
    bounds: DesignBounds = PAPER_BOUNDS
    offset_m: float = DEFAULT_OFFSET_M

    def __post_init__(self) -> None:
        if int(self.n) != self.n or self.n < 2:
            raise ValueError(f"n: the grid encoding needs an integer number of devices >= 2, got {self.n!r}")
        if not 0.0 <= self.offset_m < self.bounds.half_width(self.n):
            raise ValueError(f"offset_m: must be in [0, {self.bounds.half_width(self.n):g}) m, got {self.offset_m!r}")

    @property
    def variables(self) -> tuple[tuple[str, tuple[float, float]], ...]:
        """(name, (low, high)) of each variable, in decision-vector order."""
        d = self.offset_m
        grid = (("grid_columns", (0.0, 1.0)), ("pitch_x", (0.0, 1.0)), ("pitch_y", (0.0, 1.0)),
                ("stagger", (0.0, 0.5)))
        dx = tuple((f"dx[{i}]", (0.0, d)) for i in range(1, self.n))
        dy = tuple((f"dy[{i}]", (-d, d)) for i in range(1, self.n))
        return grid + dx + dy

    @property
    def n_var(self) -> int:
        return 4 + 2 * (self.n - 1)

    def column_range(self, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fewest and most columns (P,) that fit n devices of ``radius`` (P,) m in the box.

        Raises ValueError when no grid fits (the box is too small for n devices of that radius).
        """
        radius = np.asarray(radius, dtype=float)
        room = self.bounds.half_width(self.n) - self.offset_m
        lo_x, lo_y = self._smallest_pitches(radius)
        c_max = np.minimum(np.floor(room / lo_x + 0.5), self.n)  # (c - 1 + stagger 0.5) lo_x <= room
        cols = np.arange(1, self.n + 1)
        half_rows = (-(-self.n // cols)) // 2  # largest |row offset| for c columns
        fits = half_rows[None, :] * lo_y[:, None] <= room
        c_min = np.where(fits.any(axis=1), np.argmax(fits, axis=1) + 1, self.n + 1)
        if np.any(c_min > c_max):
            bad = float(radius[np.argmax(c_min > c_max)])
            raise ValueError(f"radius: {self.n} devices of R = {bad:g} m do not fit the layout box "
                             f"(half-width {self.bounds.half_width(self.n):g} m) on any grid")
        return c_min.astype(float), c_max

    def positions(self, u: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Decision vectors ``u`` (P, n_var) and radii (P,) m -> centres x, y (P, n) in m."""
        u = np.atleast_2d(np.asarray(u, dtype=float))
        radius = np.broadcast_to(np.asarray(radius, dtype=float), (u.shape[0],))
        if u.shape[1] != self.n_var:
            raise ValueError(f"u: expected {self.n_var} grid variables per design, got {u.shape[1]}")
        room = self.bounds.half_width(self.n) - self.offset_m
        lo_x, lo_y = self._smallest_pitches(radius)
        c_min, c_max = self.column_range(radius)
        cols = np.minimum(c_min + np.floor(np.clip(u[:, 0], 0.0, 1.0) * (c_max - c_min + 1)), c_max)
        stagger = np.clip(u[:, 3], 0.0, 0.5)
        rows = np.ceil(self.n / cols)
        span_x = cols - 1 + np.where(rows > 1, stagger, 0.0)
        hi_x = np.where(span_x > 0, room / np.maximum(span_x, 1e-12), lo_x)
        half_rows = np.floor(rows / 2)
        hi_y = np.where(half_rows > 0, room / np.maximum(half_rows, 1.0), lo_y)
        pitch_x = lo_x + np.clip(u[:, 1], 0.0, 1.0) * np.maximum(hi_x - lo_x, 0.0)
        pitch_y = lo_y + np.clip(u[:, 2], 0.0, 1.0) * np.maximum(hi_y - lo_y, 0.0)
        k = np.arange(self.n)[None, :]
        col, row = k % cols[:, None], k // cols[:, None]
        odd = row % 2 == 1
        row_offset = np.where(odd, (row + 1) // 2, -(row // 2))
        d = self.offset_m
        zero = np.zeros((u.shape[0], 1))
        dx = np.hstack([zero, np.clip(u[:, 4 : 4 + self.n - 1], 0.0, d)])
        dy = np.hstack([zero, np.clip(u[:, 4 + self.n - 1 :], -d, d)])
        x = (col + np.where(odd, stagger[:, None], 0.0)) * pitch_x[:, None] + dx
        y = row_offset * pitch_y[:, None] + dy
        return x, y

    def _smallest_pitches(self, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Smallest column and row pitch (m) that keep every pair 2R + s_d apart whatever the offsets."""
        spacing = self.bounds.min_spacing(np.asarray(radius, dtype=float)) + _MARGIN_M
        return spacing + self.offset_m, spacing + 2.0 * self.offset_m


def grid_baseline_layout(n: int, radius: float = 3.0, bounds: DesignBounds = PAPER_BOUNDS) -> tuple[np.ndarray, np.ndarray]:
    """A near-square grid of ``n`` devices at the smallest pitch (no stagger, no offsets): x, y (n,) in m.

    The baseline of a study whose layout is not optimised (or the GA's frame) at ``n`` devices.
    """
    enc = GridEncoding(n, bounds)
    c_min, c_max = enc.column_range(np.array([radius]))
    square = np.clip(np.ceil(np.sqrt(n)), c_min[0], c_max[0])
    u = np.zeros((1, enc.n_var))
    u[0, 0] = (square - c_min[0] + 0.5) / (c_max[0] - c_min[0] + 1)
    x, y = enc.positions(u, radius)
    return x[0], y[0]
