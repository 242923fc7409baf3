"""Farm designs: plant (R, D), layout (x, y), control (B_pto, K_pto), bounds and JSON.

A :class:`FarmDesign` is ``n`` identical heaving truncated cylinders of radius R (m)
and draft D (m) at centres (x_i, y_i) (m), each with its own linear PTO damping
B_i (N s/m) and stiffness K_i (N/m), in water of depth h (m) under waves
travelling in direction beta (rad, 0 = towards +x). The paper's plant variable is
the aspect ratio AR = R / D; :attr:`FarmDesign.aspect_ratio` gives it and
:meth:`FarmDesign.from_aspect_ratio` builds a design from it, so both views stay
consistent (D is the stored quantity).

Bounds (the seed paper's Table 1) live in :class:`DesignBounds`; a design lists
its violations with :meth:`FarmDesign.violations` (the same objects are used by
the optimiser, the CLI and the dashboard) and :meth:`FarmDesign.validate` raises
:class:`DesignError` if there are any.

JSON schema (``FarmDesign.to_json`` / ``from_json``), one object per design::

    {
      "schema": "wecviz.farm-design/1",      optional on input
      "radius": 3.0,                          m
      "draft": 0.5,                           m   (or "aspect_ratio": R / D; both allowed if consistent)
      "x": [0, 30, ...], "y": [0, 0, ...],    m, one entry per device
      "pto_damping": [5e5, ...],              N s/m, a list (one per device) or one number for all
      "pto_stiffness": [-5e3, ...],           N/m, a list or one number
      "depth": 50.0,                          m, optional (default 50)
      "beta": 0.0                             rad, optional (default 0)
    }

Unknown fields are rejected with a message naming them and the allowed fields.
"""

from __future__ import annotations

import json
import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

from wecviz.conventions import BETA, DEPTH

SCHEMA = "wecviz.farm-design/1"
"""Value of the optional ``schema`` field of the JSON form."""

FIXED_PTO_DAMPING: float = 5.0e5
"""The seed paper's fixed PTO damping B_pto (N s/m): Study I and the prescribed layouts."""

FIXED_PTO_STIFFNESS: float = -5.0e3
"""The seed paper's fixed PTO stiffness K_pto (N/m): Study I and the prescribed layouts."""

_FIELDS = ("radius", "draft", "x", "y", "pto_damping", "pto_stiffness", "depth", "beta")
_JSON_FIELDS = frozenset(_FIELDS) | {"schema", "aspect_ratio"}
_MAX_MAGNITUDE = 1e12
"""Largest |value| accepted for any number of the JSON form (SI units); beyond it a value is a typo."""


@dataclass(frozen=True)
class Violation:
    """One violated bound or constraint.

    Attributes:
        field: the design field, with an index where relevant, e.g. ``"x[3]"``,
            ``"spacing[0,2]"``, ``"aspect_ratio"``.
        value: the offending value (SI units).
        allowed: the allowed range or condition, as text (SI units).
        message: a one-line human-readable explanation.
    """

    field: str
    value: float
    allowed: str
    message: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict with keys field, value, allowed, message."""
        return {"field": self.field, "value": float(self.value), "allowed": self.allowed, "message": self.message}


class DesignError(ValueError):
    """A design that violates its bounds or is malformed; ``.violations`` lists why."""

    def __init__(self, violations: list[Violation]):
        self.violations = list(violations)
        text = "; ".join(v.message for v in self.violations[:5])
        more = f" (+{len(self.violations) - 5} more)" if len(self.violations) > 5 else ""
        super().__init__(f"invalid design: {text}{more}")


@dataclass(frozen=True)
class DesignBounds:
    """Bounds on the design variables (the seed paper's Table 1; SI units).

    The layout box is x in [0, box_factor sqrt(area_per_device n)],
    y in [-box_factor sqrt(area_per_device n), +...], i.e. x in [0, 0.5 sqrt(20000 n)] m
    by default, and centres must be at least 2R + min_gap apart (s_d = 10 m).
    """

    radius: tuple[float, float] = (0.5, 10.0)
    aspect_ratio: tuple[float, float] = (0.2, 10.0)
    draft: tuple[float, float] = (0.5, 20.0)
    pto_damping: tuple[float, float] = (0.0, 5.0e5)
    pto_stiffness: tuple[float, float] = (-5.0e5, 5.0e5)
    area_per_device: float = 20000.0
    box_factor: float = 0.5
    min_gap: float = 10.0

    def half_width(self, n: int) -> float:
        """Half-width of the layout box (m) for ``n`` devices: 0.5 sqrt(20000 n)."""
        return self.box_factor * math.sqrt(self.area_per_device * n)

    def x_range(self, n: int) -> tuple[float, float]:
        """Allowed x range (m) for ``n`` devices."""
        return (0.0, self.half_width(n))

    def y_range(self, n: int) -> tuple[float, float]:
        """Allowed y range (m) for ``n`` devices."""
        w = self.half_width(n)
        return (-w, w)

    def min_spacing(self, radius: float) -> float:
        """Minimum centre-to-centre distance (m): 2R + min_gap."""
        return 2.0 * radius + self.min_gap


PAPER_BOUNDS = DesignBounds()
"""The seed paper's Table 1 bounds."""


def _range_violation(name: str, value: float, lo: float, hi: float, unit: str) -> Violation | None:
    if lo <= value <= hi:
        return None
    return Violation(name, float(value), f"[{lo:g}, {hi:g}] {unit}".strip(),
                     f"{name} = {value:g} {unit} is outside [{lo:g}, {hi:g}] {unit}".replace("  ", " "))


def _as_float_tuple(name: str, value: Any) -> tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DesignError([Violation(name, float("nan"), "a list of numbers", f"{name} must be a list of numbers")]) from exc
    if arr.ndim != 1:
        raise DesignError([Violation(name, float("nan"), "a 1-D list of numbers", f"{name} must be a 1-D list of numbers")])
    return tuple(float(v) for v in arr)


def _malformed(name: str, allowed: str, message: str) -> DesignError:
    return DesignError([Violation(name, float("nan"), allowed, f"{name}: {message}")])


def _json_number(name: str, value: Any) -> float:
    """A JSON value that must be one finite number (bool, null, text, lists and objects are refused)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        kind = "a list" if isinstance(value, list) else "null" if value is None else type(value).__name__
        raise _malformed(name, "a finite number", f"expected a finite number, got {kind} {_short(value)}")
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number) or abs(number) > _MAX_MAGNITUDE:
        raise _malformed(name, f"a finite number of magnitude <= {_MAX_MAGNITUDE:g}",
                         f"expected a finite number of magnitude <= {_MAX_MAGNITUDE:g}, got {_short(value)}")
    return number


def _json_numbers(name: str, value: Any) -> tuple[float, ...]:
    """A JSON list of finite numbers (one per device)."""
    if not isinstance(value, (list, tuple)):
        raise _malformed(name, "a list of numbers",
                         f"expected a list of numbers (one per device), got {_short(value)}")
    return tuple(_json_number(f"{name}[{i}]", v) for i, v in enumerate(value))


class _OversizedInt(float):
    """A JSON integer too long for a float (it reads as inf): keeps its digit count for the error message."""

    digits: int

    def __repr__(self) -> str:
        return f"an integer of {self.digits} digits"


def _json_int(text: str) -> float:
    """JSON integers read as floats (Python's int refuses more than 4300 digits; a float has no such limit)."""
    number = float(text)
    if math.isfinite(number):
        return number
    out = _OversizedInt(number)
    out.digits = len(text.lstrip("-"))
    return out


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


@dataclass(frozen=True)
class FarmDesign:
    """A farm of identical heaving cylinders (SI units).

    Attributes:
        radius: cylinder radius R (m).
        draft: draft D (m); ``aspect_ratio = radius / draft``.
        x, y: device centres (m); the paper fixes x[0] = y[0] = 0.
        pto_damping: B_pto per device (N s/m).
        pto_stiffness: K_pto per device (N/m).
        depth: water depth (m).
        beta: wave direction of travel (rad), 0 = towards +x.

    Construction checks only the structure (equal lengths, finite numbers, at
    least one device, depth > draft > 0, radius > 0); bounds are checked by
    :meth:`violations` so that an infeasible design can still be evaluated.
    """

    radius: float
    draft: float
    x: tuple[float, ...]
    y: tuple[float, ...]
    pto_damping: tuple[float, ...]
    pto_stiffness: tuple[float, ...]
    depth: float = DEPTH
    beta: float = BETA

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("x", "y", "pto_damping", "pto_stiffness"):
            set_(self, name, _as_float_tuple(name, getattr(self, name)))
        for name in ("radius", "draft", "depth", "beta"):
            try:
                set_(self, name, float(getattr(self, name)))
            except (TypeError, ValueError) as exc:
                raise DesignError([Violation(name, float("nan"), "a number", f"{name} must be a number")]) from exc
        problems: list[Violation] = []
        n = len(self.x)
        if n < 1:
            problems.append(Violation("x", 0.0, "at least one device", "a design needs at least one device"))
        for name in ("y", "pto_damping", "pto_stiffness"):
            if len(getattr(self, name)) != n:
                problems.append(Violation(name, float(len(getattr(self, name))), f"{n} entries (as x)",
                                          f"{name} has {len(getattr(self, name))} entries, x has {n}"))
        for name in _FIELDS:
            values = getattr(self, name)
            for i, v in enumerate(values if isinstance(values, tuple) else (values,)):
                if not math.isfinite(v):
                    label = f"{name}[{i}]" if isinstance(values, tuple) else name
                    problems.append(Violation(label, v, "a finite number", f"{label} must be finite, got {v}"))
        if not problems:
            if self.radius <= 0:
                problems.append(Violation("radius", self.radius, "> 0 m", f"radius must be > 0 m, got {self.radius:g}"))
            if self.draft <= 0:
                problems.append(Violation("draft", self.draft, "> 0 m", f"draft must be > 0 m, got {self.draft:g}"))
            if not self.depth > self.draft:
                problems.append(Violation("depth", self.depth, f"> draft ({self.draft:g} m)",
                                          f"depth = {self.depth:g} m must exceed the draft {self.draft:g} m"))
        if problems:
            raise DesignError(problems)

    # ----------------------------------------------------------------- views
    @property
    def n(self) -> int:
        """Number of devices."""
        return len(self.x)

    @property
    def aspect_ratio(self) -> float:
        """The paper's slenderness ratio AR = R / D (dimensionless)."""
        return self.radius / self.draft

    @property
    def volume(self) -> float:
        """Total submerged volume n pi R^2 D (m^3), the denominator of p_v."""
        return self.n * math.pi * self.radius**2 * self.draft

    def positions(self) -> np.ndarray:
        """Device centres as an (n, 2) array (m)."""
        return np.column_stack([self.x, self.y])

    def smallest_spacing(self) -> float:
        """Smallest centre-to-centre distance (m); inf for one device."""
        if self.n < 2:
            return math.inf
        pos = self.positions()
        dist = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
        return float(dist[np.triu_indices(self.n, 1)].min())

    def replace(self, **changes: Any) -> FarmDesign:
        """A copy with some fields changed (same semantics as dataclasses.replace)."""
        data = {name: getattr(self, name) for name in _FIELDS}
        data.update(changes)
        return FarmDesign(**data)

    # ------------------------------------------------------------ constraints
    def violations(self, bounds: DesignBounds = PAPER_BOUNDS) -> list[Violation]:
        """Every violated bound: R, AR, D, B_pto, K_pto, layout box and minimum spacing."""
        out: list[Violation] = []

        def add(v: Violation | None) -> None:
            if v is not None:
                out.append(v)

        add(_range_violation("radius", self.radius, *bounds.radius, "m"))
        add(_range_violation("aspect_ratio", self.aspect_ratio, *bounds.aspect_ratio, ""))
        add(_range_violation("draft", self.draft, *bounds.draft, "m"))
        for i, b in enumerate(self.pto_damping):
            add(_range_violation(f"pto_damping[{i}]", b, *bounds.pto_damping, "N s/m"))
        for i, k in enumerate(self.pto_stiffness):
            add(_range_violation(f"pto_stiffness[{i}]", k, *bounds.pto_stiffness, "N/m"))
        xr, yr = bounds.x_range(self.n), bounds.y_range(self.n)
        for i, (xi, yi) in enumerate(zip(self.x, self.y)):
            add(_range_violation(f"x[{i}]", xi, *xr, "m"))
            add(_range_violation(f"y[{i}]", yi, *yr, "m"))
        s_min = bounds.min_spacing(self.radius)
        pos = self.positions()
        for i in range(self.n):
            for j in range(i + 1, self.n):
                dist = float(np.hypot(*(pos[j] - pos[i])))
                if dist < s_min:
                    overlap = ""
                    if dist <= 2 * self.radius:
                        overlap = " (the cylinders overlap: no method evaluates this layout)"
                    out.append(Violation(f"spacing[{i},{j}]", dist, f">= {s_min:g} m (2R + {bounds.min_gap:g} m)",
                                         f"devices {i} and {j} are {dist:g} m apart, less than 2R + "
                                         f"{bounds.min_gap:g} = {s_min:g} m{overlap}"))
        return out

    def is_feasible(self, bounds: DesignBounds = PAPER_BOUNDS) -> bool:
        """True when :meth:`violations` is empty."""
        return not self.violations(bounds)

    def validate(self, bounds: DesignBounds = PAPER_BOUNDS) -> FarmDesign:
        """Return ``self`` if feasible, else raise :class:`DesignError` listing the violations."""
        found = self.violations(bounds)
        if found:
            raise DesignError(found)
        return self

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict in the documented schema (the aspect ratio is included for reading)."""
        return {
            "schema": SCHEMA,
            "radius": self.radius,
            "draft": self.draft,
            "aspect_ratio": self.aspect_ratio,
            "x": list(self.x),
            "y": list(self.y),
            "pto_damping": list(self.pto_damping),
            "pto_stiffness": list(self.pto_stiffness),
            "depth": self.depth,
            "beta": self.beta,
        }

    def to_json(self, indent: int | None = 2) -> str:
        """Serialise to JSON text (schema in the module docstring)."""
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FarmDesign:
        """Build from a dict in the documented schema; unknown fields raise :class:`DesignError`."""
        if not isinstance(data, dict):
            raise DesignError([Violation("design", float("nan"), "a JSON object", "a design must be a JSON object")])
        unknown = sorted(set(data) - _JSON_FIELDS)
        if unknown:
            raise DesignError([Violation(name, float("nan"), "one of " + ", ".join(sorted(_JSON_FIELDS)),
                                         f"unknown field {name!r}; allowed fields: {', '.join(sorted(_JSON_FIELDS))}")
                               for name in unknown])
        if "schema" in data and data["schema"] != SCHEMA:
            raise DesignError([Violation("schema", float("nan"), SCHEMA,
                                         f"schema {data['schema']!r} is not supported (expected {SCHEMA!r})")])
        missing = [name for name in ("radius", "x", "y", "pto_damping", "pto_stiffness") if name not in data]
        if "draft" not in data and "aspect_ratio" not in data:
            missing.append("draft (or aspect_ratio)")
        if missing:
            raise DesignError([Violation(name, float("nan"), "required", f"missing field {name!r}") for name in missing])
        radius = _json_number("radius", data["radius"])
        if "draft" in data:
            draft = _json_number("draft", data["draft"])
            if "aspect_ratio" in data:
                if not draft > 0:  # before radius / draft
                    raise DesignError([Violation("draft", draft, "> 0 m", f"draft must be > 0 m, got {draft:g}")])
                ar = _json_number("aspect_ratio", data["aspect_ratio"])
                if not math.isclose(radius / draft, ar, rel_tol=1e-9):
                    raise DesignError([Violation("aspect_ratio", ar, f"radius / draft = {radius / draft:.12g}",
                                                 f"aspect_ratio {ar:g} disagrees with radius / draft = "
                                                 f"{radius / draft:g}; give one of draft or aspect_ratio")])
        else:
            ar = _json_number("aspect_ratio", data["aspect_ratio"])
            if not ar > 0:
                raise DesignError([Violation("aspect_ratio", ar, "> 0", f"aspect_ratio must be > 0, got {ar:g}")])
            draft = radius / ar
        x = _json_numbers("x", data["x"])
        y = _json_numbers("y", data["y"])

        def per_device(name: str) -> tuple[float, ...]:
            value = data[name]
            if isinstance(value, (list, tuple)):
                return _json_numbers(name, value)
            return (_json_number(name, value),) * len(x)

        return cls(radius=radius, draft=draft, x=x, y=y, pto_damping=per_device("pto_damping"),
                   pto_stiffness=per_device("pto_stiffness"), depth=_json_number("depth", data.get("depth", DEPTH)),
                   beta=_json_number("beta", data.get("beta", BETA)))

    @classmethod
    def from_json(cls, text: str) -> FarmDesign:
        """Parse one design from JSON text (see :func:`designs_from_json` for lists)."""
        return cls.from_dict(parse_json(text))

    @classmethod
    def from_aspect_ratio(cls, radius: float, aspect_ratio: float, **kwargs: Any) -> FarmDesign:
        """Build with the paper's plant variables (R, AR); D = R / AR."""
        return cls(radius=radius, draft=radius / aspect_ratio, **kwargs)

    @classmethod
    def from_layout(cls, name: str, n: int = 5, radius: float = 3.0, draft: float = 0.5,
                    pto_damping: float = FIXED_PTO_DAMPING, pto_stiffness: float = FIXED_PTO_STIFFNESS,
                    depth: float = DEPTH, beta: float = BETA) -> FarmDesign:
        """A prescribed layout with farm-wide control: one of the reference toolbox's 5-WEC
        layouts (:data:`PRESCRIBED_LAYOUTS`) or a grid / staggered rows of any ``n``
        (:data:`SCALABLE_LAYOUTS`, pitch :func:`layout_pitch` of ``radius``).

        Defaults: R = 3 m, D = 0.5 m (AR = 6, the paper's NAWC24 optimum) and the
        paper's fixed control (:data:`FIXED_PTO_DAMPING`, :data:`FIXED_PTO_STIFFNESS`).
        """
        if name in SCALABLE_LAYOUTS:
            if int(n) != n or n < 1:
                raise ValueError(f"n: number of devices must be an integer >= 1, got {n}")
            x, y = SCALABLE_LAYOUTS[name](int(n), layout_pitch(radius))
        elif name in PRESCRIBED_LAYOUTS:
            x, y = PRESCRIBED_LAYOUTS[name]
            if n != len(x):
                raise ValueError(f"n: the layout {name!r} is defined for {len(x)} devices, got n={n}; "
                                 f"for any n use {' or '.join(SCALABLE_LAYOUTS)}")
        else:
            raise ValueError(f"layout: unknown name {name!r}; choose one of {', '.join(LAYOUT_NAMES)}")
        return cls(radius=radius, draft=draft, x=tuple(x), y=tuple(y), pto_damping=(pto_damping,) * n,
                   pto_stiffness=(pto_stiffness,) * n, depth=depth, beta=beta)


def _symmetric_layout(r1: float, a1: float, r2: float, a2: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """A device at the origin and two mirrored pairs at (r, +-a)."""
    c1, s1, c2, s2 = r1 * math.cos(a1), r1 * math.sin(a1), r2 * math.cos(a2), r2 * math.sin(a2)
    return (0.0, c1, c1, c2, c2), (0.0, s1, -s1, s2, -s2)


PRESCRIBED_LAYOUTS: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    "near-symmetrical": _symmetric_layout(30.0, math.pi / 6, 60.0, math.pi / 9),
    "row": ((0.0, 30.0, 60.0, 90.0, 120.0), (0.0, 0.0, 0.0, 0.0, 0.0)),
    "column": ((0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 30.0, -30.0, 60.0, -60.0)),
    "far-symmetrical": _symmetric_layout(600.0, math.pi / 3.8, 1200.0, math.pi / 3.8),
}
"""The reference toolbox's prescribed 5-WEC layouts: name -> (x, y) in m.

``far-symmetrical`` lies outside the paper's layout box (it is the reference
for negligible interaction, q -> 1), so it reports box violations.
"""


LAYOUT_PITCH = 30.0
"""Centre spacing (m) of the grid and staggered layouts for small radii (the 5-WEC row's 30 m)."""


def layout_pitch(radius: float) -> float:
    """Pitch (m) of the grid and staggered layouts: 30 m, or 1.5 x the minimum spacing when larger."""
    return max(LAYOUT_PITCH, 1.5 * PAPER_BOUNDS.min_spacing(radius))


def _row_offsets(rows: int) -> list[int]:
    """Row indices 0, 1, -1, 2, -2, ... (``rows`` of them): rows centred on y = 0, WEC 0's row first."""
    return [0] + [s * k for k in range(1, rows) for s in (1, -1)][: rows - 1]


def _rows_layout(n: int, pitch: float, stagger: bool) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """n devices in rows along x, ceil(sqrt(n / 2)) per row (the box is twice as tall as wide), rows
    centred on y = 0 and filled from WEC 0 at the origin outwards; ``stagger``: every other row shifted
    by pitch / 2 along x and rows pitch sqrt(3) / 2 apart (a triangular lattice, all neighbours at pitch)."""
    if not pitch > 0:
        raise ValueError(f"pitch: must be > 0 m, got {pitch}")
    per_row = max(1, math.ceil(math.sqrt(n / 2.0)))
    rows = math.ceil(n / per_row)
    row_gap = pitch * math.sqrt(3.0) / 2.0 if stagger else pitch
    xs: list[float] = []
    ys: list[float] = []
    for j in _row_offsets(rows):
        shift = 0.5 * pitch if stagger and j % 2 else 0.0
        for i in range(per_row):
            if len(xs) < n:
                xs.append(round(shift + i * pitch, 6))
                ys.append(round(j * row_gap, 6))
    return tuple(xs), tuple(ys)


def grid_layout(n: int, pitch: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """x, y (m) of ``n`` devices on a square grid of ``pitch`` (m), WEC 0 at the origin (:func:`_rows_layout`)."""
    return _rows_layout(n, pitch, stagger=False)


def staggered_layout(n: int, pitch: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """x, y (m) of ``n`` devices in staggered rows (triangular lattice of side ``pitch``, m), WEC 0 at the origin."""
    return _rows_layout(n, pitch, stagger=True)


SCALABLE_LAYOUTS: dict[str, Any] = {"grid": grid_layout, "staggered": staggered_layout}
"""Prescribed layouts for any n: name -> function (n, pitch in m) -> (x, y) in m."""

LAYOUT_NAMES: tuple[str, ...] = (*PRESCRIBED_LAYOUTS, *SCALABLE_LAYOUTS)
"""Every name :meth:`FarmDesign.from_layout` takes."""


def parse_json(text: str) -> Any:
    """JSON text -> Python data, with malformed text as :class:`DesignError` (field ``json``).

    Integers are read as floats, so a 5000-digit integer becomes inf (named by its digit count) and is
    refused by the field check.
    """
    try:
        return json.loads(text, parse_int=_json_int)
    except json.JSONDecodeError as exc:
        raise _malformed("json", "a JSON object or list", f"not valid JSON ({exc})") from None
    except RecursionError:
        raise _malformed("json", "a JSON object or list", "nested too deeply to be a design") from None


def designs_from_data(data: Any) -> list[FarmDesign]:
    """Designs from parsed JSON: one object or a list of objects (list errors are prefixed ``[i].``)."""
    items = data if isinstance(data, list) else [data]
    out = []
    for i, item in enumerate(items):
        try:
            out.append(FarmDesign.from_dict(item))
        except DesignError as exc:
            if isinstance(data, list):
                raise DesignError([Violation(f"[{i}].{v.field}", v.value, v.allowed, f"design {i}: {v.message}")
                                   for v in exc.violations]) from exc
            raise
    return out


def designs_from_json(text: str) -> list[FarmDesign]:
    """Parse a JSON object (one design) or a JSON list of designs (malformed JSON: :class:`DesignError`)."""
    return designs_from_data(parse_json(text))

__all__ = [
    "FIXED_PTO_DAMPING",
    "FIXED_PTO_STIFFNESS",
    "LAYOUT_NAMES",
    "PAPER_BOUNDS",
    "PRESCRIBED_LAYOUTS",
    "SCALABLE_LAYOUTS",
    "SCHEMA",
    "DesignBounds",
    "DesignError",
    "FarmDesign",
    "Violation",
    "designs_from_data",
    "designs_from_json",
    "grid_layout",
    "layout_pitch",
    "parse_json",
    "staggered_layout",
]
