"""wecviz: design wave-energy-converter farms with exact and surrogate hydrodynamics.

The package follows the data flow of the physics:
site -> waves -> hydrodynamics -> dynamics -> metrics -> optimisation -> dashboard.
Conventions (time factor, wave direction, phase reference, units) live in
:mod:`wecviz.conventions` and ``docs/conventions.md``.

The public names below are imported lazily, on first use, so ``import wecviz`` stays cheap
(no numpy, torch or panel)::

    from wecviz import FarmDesign, FarmEvaluator, load_site

    FarmEvaluator(load_site("NAWC24"), method="ms-mbe").evaluate(FarmDesign.from_layout("row"))
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from typing import Any

try:
    __version__ = version("wecviz")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+source"

_EXPORTS: dict[str, str] = {
    "Environment": "wecviz.conventions",
    "CONVENTIONS_BLOCK": "wecviz.conventions",
    "SITE_IDS": "wecviz.sites",
    "SiteClimate": "wecviz.sites",
    "SiteDataError": "wecviz.sites",
    "list_sites": "wecviz.sites",
    "load_site": "wecviz.sites",
    "load_csv_site": "wecviz.sites",
    "FarmDesign": "wecviz.design",
    "DesignBounds": "wecviz.design",
    "DesignError": "wecviz.design",
    "PAPER_BOUNDS": "wecviz.design",
    "PRESCRIBED_LAYOUTS": "wecviz.design",
    "designs_from_json": "wecviz.design",
    "HydroCoefficients": "wecviz.hydro.interaction",
    "solve_array": "wecviz.hydro.interaction",
    "wave_field": "wecviz.hydro.interaction",
    "FarmEvaluator": "wecviz.evaluate",
    "FarmMetrics": "wecviz.evaluate",
    "GARunner": "wecviz.optimize.runner",
    "make_problem": "wecviz.optimize.problems",
}
"""Public name -> module that defines it."""

__all__ = ["__version__"] + list(_EXPORTS)


def __getattr__(name: str) -> Any:
    """Import a public name from its module on first access (PEP 562)."""
    if name not in _EXPORTS:
        raise AttributeError(f"module 'wecviz' has no attribute {name!r}")
    value = getattr(import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
