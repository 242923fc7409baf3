"""Optimisation results: the typed :class:`StudyResult` and its JSON file, written atomically.

A result file is one JSON object (schema ``wecviz.optimize-result/1``): ``design``
(the :class:`~wecviz.design.FarmDesign` schema, control included), ``p_v_kw_per_m3``
(by the method optimised with), ``method``, ``objective``, ``feasible``, ``metrics``
(the study metrics of :mod:`wecviz.schema`), ``ga`` (:class:`GAOutcome`),
``refinement`` (:meth:`wecviz.optimize.refine.RefineResult.to_dict` or null),
``check`` (:class:`CheckOutcome` or null), ``history`` (one record per generation),
``settings``, ``versions``, ``timings`` (:class:`StudyTimings`), ``stopped`` and,
when baselines were run, ``baselines``. :meth:`StudyResult.from_dict` rejects unknown
keys. Files are written to a temporary file in the same folder and moved into place
with ``os.replace``, so an interrupted run never leaves a half-written file.
"""

from __future__ import annotations

import json
import math
import platform
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from wecviz import files
from wecviz.design import FarmDesign

__all__ = [
    "RESULT_SCHEMA",
    "CheckOutcome",
    "GAOutcome",
    "StudyResult",
    "StudyTimings",
    "jsonable",
    "read_result",
    "versions",
    "write_json_atomic",
]

RESULT_SCHEMA = "wecviz.optimize-result/1"


def jsonable(value: Any) -> Any:
    """Convert numpy scalars/arrays, tuples and non-finite floats (-> None) to JSON-ready values."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, FarmDesign):
        return value.to_dict()
    if hasattr(value, "to_dict"):
        return jsonable(value.to_dict())
    return value


def write_json_atomic(data: dict[str, Any], path: str | Path, indent: int | None = 1) -> Path:
    """Write ``data`` (numpy values converted by :func:`jsonable`) as JSON to ``path`` atomically."""
    return files.write_json_atomic(path, jsonable(data), indent=indent)


def _checked_keys(data: Any, cls: type, where: str, optional: tuple[str, ...] = ()) -> dict[str, Any]:
    """``data`` as a dict with exactly the fields of ``cls`` (those in ``optional`` may be absent)."""
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a JSON object, got {type(data).__name__}")  # noqa: TRY004 (bad file)
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - names)
    missing = sorted(names - set(data) - set(optional))
    if unknown or missing:
        raise ValueError(f"{where}: unknown keys {unknown}, missing keys {missing}; "
                         f"allowed: {', '.join(sorted(names))}")
    return data


@dataclass(frozen=True)
class GAOutcome:
    """The GA's answer: best design, its p_v (kW/m^3) and objective, metrics, generations and evaluations."""

    design: FarmDesign
    p_v_kw_per_m3: float | None
    objective: float | None
    feasible: bool
    metrics: dict[str, Any]
    n_gen: int
    n_evals: int
    stopped: bool

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)} | {"design": self.design.to_dict()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> GAOutcome:
        data = _checked_keys(data, cls, "ga")
        return cls(**(data | {"design": FarmDesign.from_dict(data["design"])}))


@dataclass(frozen=True)
class CheckOutcome:
    """The check of the answer by another method: its metrics of the final and of the GA design."""

    method: str
    metrics: dict[str, Any]
    ga_metrics: dict[str, Any] | None
    p_v_kw_per_m3: float | None

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CheckOutcome:
        return cls(**_checked_keys(data, cls, "check"))


@dataclass(frozen=True)
class StudyTimings:
    """Wall-clock times of a study (s)."""

    setup_s: float
    ga_s: float
    per_generation_s: float
    refine_s: float
    check_s: float
    total_s: float

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> StudyTimings:
        return cls(**_checked_keys(data, cls, "timings"))


@dataclass(frozen=True)
class StudyResult:
    """One study's result (:func:`wecviz.optimize.studies.run_study`); JSON keys as the module docstring.

    Attributes:
        design: the final design (after the polish when it ran).
        p_v_kw_per_m3: its p_v by ``method`` (kW/m^3).
        method: the hydrodynamics optimised with.  objective: ``p_v``, ``farm_power`` or ``aep``.
        feasible: the final design meets the bounds and constraints.
        metrics: study metrics of the final design (:func:`wecviz.schema.study_metric_names`).
        ga: the GA's answer.  refinement: the polish's summary or None.  check: the check or None.
        history: one record per generation.  settings: the request and the problem's set-up.
        versions: software versions.  timings: wall-clock times.  stopped: the GA was stopped early.
        baselines: random-layout percentile and sensitivity maps (``wecviz optimize``), or None.
    """

    design: FarmDesign
    p_v_kw_per_m3: float | None
    method: str
    objective: str
    feasible: bool
    metrics: dict[str, Any]
    ga: GAOutcome
    refinement: dict[str, Any] | None
    check: CheckOutcome | None
    history: list[dict[str, Any]]
    settings: dict[str, Any]
    versions: dict[str, str]
    timings: StudyTimings
    stopped: bool
    baselines: dict[str, Any] | None = None

    def replace(self, **changes: Any) -> StudyResult:
        """A copy with some fields changed."""
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready dict of the result file (``baselines`` only when present; nan -> None)."""
        out: dict[str, Any] = {"schema": RESULT_SCHEMA}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "baselines" and value is None:
                continue
            out[f.name] = value.to_dict() if hasattr(value, "to_dict") else value
        return jsonable(out)

    def to_json(self, indent: int | None = 1) -> str:
        """Serialise to JSON text."""
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> StudyResult:
        """Build from a result dict; a wrong schema, unknown or missing keys raise ValueError."""
        if not isinstance(data, dict) or data.get("schema") != RESULT_SCHEMA:
            schema = data.get("schema") if isinstance(data, dict) else None
            raise ValueError(f"schema: not a wecviz optimisation result (schema {schema!r}, "
                             f"expected {RESULT_SCHEMA!r})")
        if not isinstance(data.get("design"), dict):
            raise ValueError("design: the result has no design object")
        design = FarmDesign.from_dict(data["design"])  # a bad value raises DesignError naming the field
        if not isinstance(data.get("settings"), dict):
            raise ValueError("settings: missing or not an object")
        body = _checked_keys({k: v for k, v in data.items() if k != "schema"}, cls, "result", ("baselines",))
        return cls(**(body | {
            "design": design,
            "ga": GAOutcome.from_dict(body["ga"]),
            "check": None if body["check"] is None else CheckOutcome.from_dict(body["check"]),
            "timings": StudyTimings.from_dict(body["timings"]),
        }))

    @classmethod
    def from_json(cls, text: str) -> StudyResult:
        """Parse JSON text (see :meth:`from_dict`)."""
        return cls.from_dict(json.loads(text))

    def write(self, path: str | Path) -> Path:
        """Write the result file atomically (:func:`write_json_atomic`)."""
        return write_json_atomic(self.to_dict(), path)


def read_result(path: str | Path) -> StudyResult:
    """Read a result file (``wecviz.optimize-result/1``) as a :class:`StudyResult`."""
    try:
        return StudyResult.from_json(Path(path).read_text(encoding="utf-8"))
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def versions() -> dict[str, str]:
    """Versions of the software that produced a result."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for name in ("wecviz", "numpy", "scipy", "torch", "pymoo"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "unknown"
    return out
