"""Option parsing shared by the sub-commands: every bad value raises a UsageError naming the option.

Ranges are written in interval notation in the messages: ``(0, 50]`` means 0 < value <= 50.
The caps (:data:`wecviz.cli.MAX_DEVICES`, :data:`wecviz.cli.MAX_OMEGA`) and the physical
ranges below are checked before anything is computed.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

from wecviz.cli import MAX_DEVICES, MAX_OMEGA, UsageError
from wecviz.cluster import CONNECT_TIMEOUT_S, open_client

RADIUS_RANGE_M: tuple[float, float] = (0.0, 50.0)
"""Open-closed range (m) of a cylinder radius the CLI solves for (kR beyond ~200 needs thousands of modes)."""
DEPTH_RANGE_M: tuple[float, float] = (0.0, 1000.0)
"""Open-closed range (m) of the water depth."""
OMEGA_RANGE: tuple[float, float] = (0.0, 10.0)
"""Open-closed range (rad/s) of a wave frequency (10 rad/s is a 0.6 s wave; the sites' spectra end far below)."""
COORDINATE_LIMIT_M: float = 1.0e5
"""Largest |x|, |y| (m) of a device centre (100 km: beyond it no farm interacts and metrics lose precision)."""


def _interval(lo: float | None, hi: float | None, lo_open: bool, unit: str) -> str:
    left = "(-inf" if lo is None else f"{'(' if lo_open else '['}{lo:g}"
    right = "inf)" if hi is None else f"{hi:g}]"
    return f"{left}, {right}{' ' + unit if unit else ''}"


def number(
    text: object, name: str, lo: float | None = None, hi: float | None = None, *, lo_open: bool = True, unit: str = ""
) -> float:
    """A finite float in ``(lo, hi]`` (``[lo, hi]`` with ``lo_open=False``; None: unbounded)."""
    try:
        value = float(str(text))
    except ValueError:
        raise UsageError(name, f"expected a number in {_interval(lo, hi, lo_open, unit)}, got {text!r}") from None
    below = lo is not None and (value <= lo if lo_open else value < lo)
    if not math.isfinite(value) or below or (hi is not None and value > hi):
        raise UsageError(name, f"must be in {_interval(lo, hi, lo_open, unit)}, got {text!r}")
    return value


def integer(text: object, name: str, lo: int, hi: int | None = None) -> int:
    """An integer in ``[lo, hi]``; an integral number written like ``1e3`` is accepted."""
    allowed = f"an integer in [{lo}, {hi}]" if hi is not None else f"an integer >= {lo}"
    try:
        value = int(str(text))
    except ValueError:
        try:
            as_float = float(str(text))
        except ValueError:
            raise UsageError(name, f"expected {allowed}, got {text!r}") from None
        if not (math.isfinite(as_float) and as_float == int(as_float)):
            raise UsageError(name, f"expected {allowed}, got {text!r}") from None
        value = int(as_float)
    if value < lo or (hi is not None and value > hi):
        raise UsageError(name, f"must be {allowed}, got {text!r}")
    return value


def n_omega(text: object, name: str = "--n-omega") -> int:
    """A frequency count in [2, MAX_OMEGA]."""
    return integer(text, name, 2, MAX_OMEGA)


def choice(value: str, name: str, allowed: Iterable[str]) -> str:
    """``value`` if it is one of ``allowed``."""
    allowed = tuple(allowed)
    if value not in allowed:
        raise UsageError(name, f"must be one of {', '.join(allowed)}, got {value!r}")
    return value


def device_count(n: int, name: str) -> None:
    """Refuse more than MAX_DEVICES devices."""
    if n > MAX_DEVICES:
        raise UsageError(name, f"{n} devices; at most {MAX_DEVICES} are supported")


def output_folder(path: str, name: str) -> Path:
    """A folder that exists or can be created (not an existing file)."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise UsageError(name, f"{path} is an existing file; give a folder")
    parent = next((p for p in (folder, *folder.parents) if p.exists()), Path("."))
    if not parent.is_dir():
        raise UsageError(name, f"{parent} is a file, so the folder {path} cannot be created")
    return folder


def output_file(path: str, name: str) -> Path:
    """A file path whose folder exists (the file itself may exist: it is replaced atomically)."""
    target = Path(path)
    if target.is_dir():
        raise UsageError(name, f"{path} is a folder; give a file name")
    if not target.parent.is_dir():
        raise UsageError(name, f"the folder {target.parent} does not exist")
    return target


__all__ = [
    "COORDINATE_LIMIT_M",
    "DEPTH_RANGE_M",
    "OMEGA_RANGE",
    "RADIUS_RANGE_M",
    "choice",
    "device_count",
    "integer",
    "n_omega",
    "number",
    "output_file",
    "output_folder",
]


LOCAL_SCHEDULER = "local"
"""The ``--scheduler`` value that starts a LocalCluster instead of connecting to an address."""


def scheduler_client(address: str, n_workers: int, name: str = "--scheduler"):
    """A Dask client of the scheduler at ``address`` (``tcp://host:8786``), or of a new LocalCluster of
    ``n_workers`` worker processes for ``"local"``; a malformed or unreachable address is a UsageError."""
    import gc

    if address == LOCAL_SCHEDULER:
        return open_client(None, n_workers=n_workers)
    try:
        return open_client(address, timeout_s=CONNECT_TIMEOUT_S)
    except (OSError, ValueError, TypeError) as exc:
        gc.collect()  # close the half-made client now, while its event loop still runs (quiet exit)
        raise UsageError(name, f"cannot reach a Dask scheduler at {address!r} ({exc}); give its address as "
                         f"tcp://HOST:PORT, or {LOCAL_SCHEDULER!r} for a local cluster") from None
