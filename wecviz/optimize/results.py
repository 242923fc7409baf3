"""Optimisation result files: JSON written atomically, read back with the design parsed.

A result file is one JSON object (schema ``wecviz.optimize-result/1``) with at least
``design`` (the :class:`~wecviz.design.FarmDesign` schema, control included),
``p_v_kw_per_m3`` (by the method optimised with), ``history`` (one record per
generation), ``settings``, ``versions`` and ``timings``. Files are written to a
temporary file in the same folder and moved into place with ``os.replace``, so an
interrupted run never leaves a half-written file.
"""

from __future__ import annotations

import json
import math
import platform
from pathlib import Path
from typing import Any

import numpy as np

from wecviz import files
from wecviz.design import FarmDesign

__all__ = ["RESULT_SCHEMA", "jsonable", "read_result", "versions", "write_json_atomic"]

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


def read_result(path: str | Path) -> dict[str, Any]:
    """Read a result file; ``result["design"]`` (and refinement designs) become FarmDesign objects."""
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    if not isinstance(data, dict) or data.get("schema") != RESULT_SCHEMA:
        found = data.get("schema") if isinstance(data, dict) else f"a JSON {type(data).__name__}"
        raise ValueError(f"{path}: not a wecviz optimisation result (schema {found!r}, expected {RESULT_SCHEMA!r})")
    if not isinstance(data.get("design"), dict):
        raise ValueError(f"{path}: the result has no design object")
    data["design"] = FarmDesign.from_dict(data["design"])
    if data.get("ga") and isinstance(data["ga"].get("design"), dict):
        data["ga"]["design"] = FarmDesign.from_dict(data["ga"]["design"])
    return data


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
