"""Save, load and share a farm: the design as ``wecviz evaluate`` JSON, metrics as JSON or CSV, URL state.

Pure functions (no Panel): the Layout tab offers them as downloads and an upload, and the session
puts :func:`query_state` into the page's URL and reads it back with :func:`design_from_query`.
"""

from __future__ import annotations

import csv
import io
import json
from typing import Any

import numpy as np

from wecviz.design import DesignError, FarmDesign
from wecviz.schema import METRICS

MAX_DESIGN_BYTES = 200_000
"""Largest design JSON accepted by the upload (bytes); a 10-WEC design is about 1 kB."""

QUERY_KEYS = ("site", "scenario", "method", "design")
"""URL query parameters that carry a shared farm."""


def design_json(design: FarmDesign) -> str:
    """The design as the JSON that ``wecviz evaluate DESIGN.json`` reads."""
    return design.to_json()


def metrics_json(metrics: Any) -> str:
    """The metrics as ``wecviz evaluate --json`` writes them (:meth:`FarmMetrics.to_dict`)."""
    return json.dumps(metrics.to_dict(), indent=2)


def metrics_csv(metrics: Any) -> str:
    """The scalar and per-device metrics of :data:`wecviz.schema.METRICS` as CSV, SI units.

    Columns: ``metric``, ``unit``, ``device`` (empty for farm-level values), ``value``.
    """
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["metric", "unit", "device", "value"])
    for m in METRICS:
        value = getattr(metrics, m.name, None)
        if value is None or m.role == "coordinate" or m.dims not in ((), ("device",)):
            continue
        if m.dims:
            for i, v in enumerate(np.asarray(value, float)):
                writer.writerow([m.json_key, m.unit, i, repr(float(v))])
        else:
            writer.writerow([m.json_key, m.unit, "", repr(float(value))])
    return out.getvalue()


def parse_design_upload(data: bytes, filename: str = "design.json") -> FarmDesign:
    """A validated FarmDesign from uploaded bytes. Raises ValueError with a message for the page."""
    if len(data) > MAX_DESIGN_BYTES:
        raise ValueError(f"{filename}: {len(data):,} bytes, more than the {MAX_DESIGN_BYTES:,} allowed for a design")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{filename}: not a UTF-8 text file (a design is JSON text)") from None
    try:
        return FarmDesign.from_json(text).validate()  # malformed JSON is a DesignError naming line and column
    except DesignError as exc:
        raise ValueError(f"{filename}: {exc}") from None


def query_state(site: str, scenario: str, method: str, design: FarmDesign | None) -> dict[str, str]:
    """The URL query parameters of a farm (the design as compact JSON)."""
    out = {"site": site, "scenario": scenario, "method": method}
    if design is not None:
        out["design"] = design.to_json(indent=None)
    return out


def design_from_query(args: dict[str, Any]) -> tuple[dict[str, str], FarmDesign | None, str]:
    """Read :func:`query_state`'s parameters (values as str, bytes or lists of them, as Tornado gives them).

    Returns the context (site, scenario, method, when present), the design (None when absent or
    invalid) and a message ('' when all is well).
    """
    def first(v: Any) -> str:
        v = v[0] if isinstance(v, (list, tuple)) and v else v
        return v.decode("utf-8", "replace") if isinstance(v, bytes) else str(v)

    values = {k: first(args[k]) for k in QUERY_KEYS if k in args}
    context = {k: values[k] for k in ("site", "scenario", "method") if k in values}
    if "design" not in values:
        return context, None, ""
    try:
        return context, parse_design_upload(values["design"].encode("utf-8"), "the link's design"), ""
    except ValueError as exc:
        return context, None, str(exc)
